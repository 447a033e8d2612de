"""One control tick, in one place (no ROS): sonar set -> state -> crash rule -> recovery or agent -> command.

The rules are msg_notes/topics.md's "One control tick". Three parts, one per node, so separate nodes
(processes, over DDS) and one loop (the headless runner, the Gymnasium env) run the same code:

    StateSide     the discretiser's: readings -> a StateRecord per fresh set of the five state sonars
    RecoverySide  the recovery's: readings -> a RecoveryTick per fresh set of front, diagonals and rear, whose
                  outputs `deliver` hands on in the protocol's order (crash, end, active, command)
    AgentSide     the agent's: states, recovery/active, recovery/end (and ranges, input=ranges) -> at most one
                  command per state, silent on crash states and on the ticks recovery commands

    tick = ControlTick(state, recovery, agent_core, car)   # the whole tick, for one process
    command = tick.run(readings, min_range, max_range, now, capture_times)   # capture times: StepResult's

A part reports to an `out` object (qpicar_ros/core/outputs.py): AgentSide to an AgentOutput (command, episode_ended,
warn, bad), RecoverySide.deliver to a RecoveryOutput (crash, end, active, command). The nodes publish; the
ControlTick feeds them to the other parts.
"""
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from qpicar_ros.core.car_model import CarModel
from qpicar_ros.core.crashlog import CrashLogWriter
from qpicar_ros.core.discretise import Thresholds, is_crash, levels
from qpicar_ros.core.layout import RECOVERY_SENSORS, SONAR_NAMES, STATE_SENSORS
from qpicar_ros.core.message_records import CrashEvent, RecoveryEnd, StateRecord
from qpicar_ros.core.outputs import AgentOutput, RecoveryOutput
from qpicar_ros.core.range_lineup import RangeLineup
from qpicar_ros.core.rate_guard import RateGuard
from qpicar_ros.core.recovery import STOP, RecoveryController, RecoveryStep
from qpicar_ros.core.recovery_gate import RecoveryGate
from qpicar_ros.core.sonar_input import SonarInput, capture_stamps, valid_range


class StateSide:
    """Readings of the six sonars in, one StateRecord (levels, crash flag, the set's stamp) per fresh set out."""

    def __init__(self, thresholds: Thresholds, stale_timeout: float, **trust):
        self.thresholds = thresholds  # the discretiser changes them at run time
        self.input = SonarInput(STATE_SENSORS, SONAR_NAMES, stale_timeout, **trust)  # trust: stamp_tolerance, ...

    def take(self, now: float) -> tuple[StateRecord, dict[str, float]] | None:
        """The state of a fresh complete set (and its ranges), or None (incomplete, already taken, or stale)."""
        fresh = self.input.take_fresh(now)
        if fresh is None:
            return None
        ranges, stamp_ns = fresh
        return StateRecord.at(levels(ranges, self.thresholds), is_crash(ranges, self.thresholds), stamp_ns), ranges


@dataclass(slots=True)  # one per tick: plain slots are the cheapest to build
class RecoveryTick:
    step: RecoveryStep
    set_ns: int  # stamp of the sonar set it answers
    ranges: dict[str, float]  # the set's ranges (front, diagonals, rear)
    end: RecoveryEnd | None  # to publish: recovery ended on this tick
    announce_active: bool  # recovery/active changes to step.active on this tick
    log_error: OSError | None  # the crash row could not be written


class RecoverySide:
    """Readings of front, diagonals and rear in, one RecoveryController tick per fresh set out."""

    def __init__(self, controller: RecoveryController, stale_timeout: float, writer: CrashLogWriter | None = None,
                 **trust):
        self.controller = controller
        self.writer = writer
        self.input = SonarInput(RECOVERY_SENSORS, RECOVERY_SENSORS, stale_timeout, **trust)
        self.announced_active = False
        self.log_failures = 0
        self.last_log_error: OSError | None = None

    def take(self, now: float) -> RecoveryTick | None:
        fresh = self.input.take_fresh(now)
        if fresh is None:
            return None
        ranges, set_ns = fresh
        # The set's stamp dates the tick: a node's /clock may lag the sonars by ticks in lockstep, and mixing the
        # two would make time run backwards (which the controller takes for a restarted simulator). Only a
        # driver that does not stamp its readings leaves the clock to date them.
        step = self.controller.tick(set_ns * 1e-9 if set_ns > 0 else now, ranges)
        log_error = self._log(step.episode_start, step.crash) if step.crash is not None else None
        end = RecoveryEnd(self.controller.episode, *divmod(set_ns, 1_000_000_000)) if step.ended else None
        announce = step.active != self.announced_active
        self.announced_active = step.active
        return RecoveryTick(step, set_ns, ranges, end, announce, log_error)

    def _log(self, episode_start: float, crash: CrashEvent) -> OSError | None:
        """Every crash is appended to the crash log before it is published; a full disk must not stop recovery."""
        if self.writer is None:
            return None
        try:
            self.writer.append(episode_start, crash.crash_time, crash.episode)
        except OSError as err:
            self.log_failures += 1
            self.last_log_error = err
            return err
        return None

    @staticmethod
    def deliver(tick: RecoveryTick, out: RecoveryOutput) -> None:
        """Hand a tick's outputs to `out` in the protocol's order (msg_notes/topics.md, step 4)."""
        if tick.step.crash is not None:
            out.crash(tick.step.crash)
        if tick.end is not None:  # stamped, unlike the Bool: the agent answers only states sensed after this set
            out.end(tick.end)
        if tick.announce_active:  # before the command: the state the last stop produces finds the agent driving
            out.active(tick.step.active)
        if tick.step.command is not None:
            out.command(*tick.step.command, tick.set_ns)


class AgentSide:
    """Which states the agent answers, and with what: the RecoveryGate's stamp rules, the held state of
    input=ranges and the early state answered at recovery/end, around an AgentCore."""

    def __init__(self, core, car: CarModel, out: AgentOutput, clock: Callable[[], float], ranges_window: float = 0.05,
                 recovery_timeout: float | None = None, control_period: float | None = None):
        self.core, self.car, self.out, self.clock = core, car, out, clock
        # control_period: at most one action per period of the states' stamps (None: no guard, the headless loop,
        # which makes one state per tick itself)
        self.rate = None if control_period is None else RateGuard(control_period)
        # recovery_timeout: a recovery without recovery/end for this long (sensor s) is silent (msg_notes/faults.md)
        self.gate = RecoveryGate(silence_ns=None if recovery_timeout is None else round(recovery_timeout * 1e9))
        self.lineup = RangeLineup(ranges_window) if core.needs_ranges else None
        self.misaligned_states = 0  # input=ranges: states dropped because their ranges never arrived
        self._held: tuple[StateRecord, float] | None = None  # (record, received) of a state waiting for its ranges
        self._early: tuple[StateRecord, float] | None = None  # the newest state seen while recovering, the same

    def state(self, record: StateRecord, received: float = 0.0) -> None:
        if self._answered_by_recovery(record.stamp_ns, record.crash):
            return  # sensed before recovery ended (a slow agent may read it late): recovery owned that tick
        if self.gate.recovery_silent:
            return  # the recovery node is gone mid-recovery: the node stops the car until recovery speaks again
        if record.crash:
            self.gate.on_crash_state()
        self.core.set_recovering(self.gate.recovering)  # while recovering, the core learns crashes, drops the rest
        # The newest state seen while recovering may be the first one after recovery's last tick, having
        # overtaken recovery/end: it is answered when recovery/end comes, instead of the sim waiting out its
        # lockstep timeout.
        self._early = (record, received) if self.gate.recovering and not record.crash else None
        if self._held is not None:  # its ranges never came: acting on it now would be a second command this tick
            self._held = None
            self.misaligned_states += 1
            self.out.warn(f"input=ranges: a state's ranges never arrived ({self.misaligned_states} dropped so far)",
                          True)
        if self.lineup is not None and not record.crash and not self.lineup.ready(record.stamp_ns):
            self._held = (record, received)
            return
        self._decide(record, received)

    def range(self, name: str, value: float, min_range: float, max_range: float, stamp_ns: int) -> None:
        """A sonar reading (input=ranges only). An invalid one still completes the set with the last valid range,
        as the discretiser does (it counts and reports invalid readings)."""
        assert self.lineup is not None, "input=ranges only"
        self.lineup.update(name, valid_range(value, min_range, max_range), stamp_ns)
        self._decide_held()

    def sonar_set(self, tick_ns: int, captures: Mapping[str, int | None]) -> None:
        """A `sonar/set` (input=ranges only): which readings make up the set of the state stamped `tick_ns`."""
        assert self.lineup is not None, "input=ranges only"
        self.lineup.sonar_set(tick_ns, captures)
        self._decide_held()

    def _decide_held(self) -> None:
        if self._held is not None and self.lineup is not None and self.lineup.ready(self._held[0].stamp_ns):
            self._decide(*self._held)

    def active(self, active: bool) -> None:
        self.gate.on_active(active)
        self.core.set_recovering(self.gate.recovering)

    def end(self, end: RecoveryEnd) -> None:
        self.gate.on_end(end.stamp_ns)
        self.core.set_recovering(False)
        early, self._early = self._early, None
        if early is not None and early[0].stamp_ns > end.stamp_ns:
            self.state(*early)

    def _answered_by_recovery(self, stamp_ns: int, crash: bool) -> bool:
        fallbacks = self.gate.fallbacks
        answered = self.gate.answered(stamp_ns, crash)
        if self.gate.fallbacks != fallbacks:
            self.out.warn("a crash or recovery/active=false without the rest of the recovery messages: driving "
                          f"again after {self.gate.grace} states (latest: {', '.join(self.gate.trail)})", False)
        return answered

    def _decide(self, record: StateRecord, received: float) -> None:
        self._held = None
        ranges = self.lineup.ranges() if self.lineup is not None else None
        if self.lineup is not None and ranges is None and not record.crash:
            self.out.bad(f"input={self.core.config.input}: no reading yet from every state sonar")
            return
        # Only a state acted on spends (one seen while recovering comes back at recovery/end: the early state).
        spend = not (record.crash or self.gate.recovering)
        if self.rate is not None and not self.rate.admit(record.stamp_ns, spend=spend):
            self.out.warn(f"a state stamped {record.stamp_ns * 1e-9:.3f} s, sooner than the control period "
                          f"({self.rate.period_ns * 1e-9:g} s) after the last one acted on: dropped "
                          f"({self.rate.dropped} so far)", True)
            return
        ages = self.lineup.ages(record.stamp_ns) if self.lineup is not None and ranges is not None else None
        episode = self.core.episode
        action = self.core.act(record.levels, record.crash, ranges, self.clock(), ages)
        if action is not None:  # the command goes out before the transition is learned
            self.out.command(*self.car.action_twist(action), record.stamp_ns, received)
        self.core.learn_pending()
        if self.core.episode != episode:
            self.out.episode_ended()


@dataclass(slots=True)
class Tick:
    """What one sonar set gave: the state (None: no fresh set, or a stale sonar) and the recovery's tick."""

    now: float
    state: StateRecord | None
    state_ranges: dict[str, float]  # the state's ranges ({} without a state)
    recovery: RecoveryTick | None

    @property
    def ranges(self) -> dict[str, float]:
        """The state's ranges and the recovery's (front, diagonals, rear): the latest valid reading of each."""
        return {**self.state_ranges, **(self.recovery.ranges if self.recovery is not None else {})}

    @property
    def recovery_command(self) -> tuple[float, float] | None:
        return self.recovery.step.command if self.recovery is not None else None

    @property
    def crash(self) -> CrashEvent | None:
        return self.recovery.step.crash if self.recovery is not None else None

    @property
    def agent_turn(self) -> bool:
        """The agent commands this tick: a fresh state while recovery is driving-free."""
        return self.state is not None and self.recovery is not None and self.recovery.step.command is None


class ControlTick:
    """The three parts in one process, in the order one executor delivers a tick: state, then recovery's outputs.

    With an agent core, run() is a whole tick; without (the Gymnasium env), sense() and pick() let the
    caller act in the agent's place.
    """

    def __init__(self, state: StateSide, recovery: RecoverySide, agent_core=None, car: CarModel | None = None,
                 ranges_window: float = 0.05, on_episode: Callable[[], None] | None = None):
        self.state_side, self.recovery_side = state, recovery
        self.on_episode = on_episode  # after each of the agent's episodes, as the agent node's end of episode
        self.now = 0.0
        if agent_core is not None and car is None:
            raise ValueError("an agent core needs the car model its actions are commands of")
        self.agent = None if agent_core is None or car is None else AgentSide(agent_core, car, self,
                                                                                  lambda: self.now, ranges_window)
        self._to_agent = None if self.agent is None else _RecoveryToAgent(self.agent)
        # Per sonar, the inputs that read it (the tick's hot loop: 6 sonars x 2 inputs per tick).
        self._inputs = [(name, tuple(side.input for side in (state, recovery) if name in side.input.health))
                        for name in SONAR_NAMES]
        self._set_inputs = (state.input, recovery.input)
        # The agent part, if it reads the ranges itself (input=ranges).
        self._ranges_agent = self.agent if self.agent is not None and self.agent.lineup is not None else None
        self.crashes = 0
        self.durations_total = 0.0  # crash-free durations of the crashed episodes, s
        self.stale_ticks = 0  # ticks nobody commanded (a stale sonar): the discretiser's stop
        self._agent_command: tuple[float, float] | None = None

    def sense(self, readings: Mapping[str, float], min_range: float, max_range: float, now: float,
              capture_times: Mapping[str, float] | None = None) -> Tick:
        """One tick's sonar set at `now` (s), through the nodes' inputs, as the sim node publishes it: each
        reading stamped with its capture time (s; StepResult.capture_times), then the tick's `sonar/set`.
        Without capture times every reading is stamped `now` and no `sonar/set` is sent (an older driver)."""
        self.now, tick_ns = now, round(now * 1e9)
        captures = None if capture_times is None else capture_stamps(capture_times)
        for name, inputs in self._inputs:  # as the sim publishes them; each input validates (REP 117) and counts
            value, stamp_ns = readings[name], tick_ns if captures is None else captures[name]
            for sonar_input in inputs:
                sonar_input.reading(name, value, min_range, max_range, stamp_ns, now)
            if self._ranges_agent is not None and name in STATE_SENSORS:
                self._ranges_agent.range(name, value, min_range, max_range, stamp_ns)
        if captures is not None:
            for sonar_input in self._set_inputs:
                sonar_input.sonar_set(tick_ns, captures, now)
            if self._ranges_agent is not None:
                self._ranges_agent.sonar_set(tick_ns, captures)
        state = self.state_side.take(now)
        recovery = self.recovery_side.take(now)
        if recovery is not None and recovery.step.crash is not None:
            self.crashes += 1
            self.durations_total += recovery.step.crash.duration
        return Tick(now, state[0], state[1], recovery) if state else Tick(now, None, {}, recovery)

    def run(self, readings: Mapping[str, float], min_range: float, max_range: float, now: float,
            capture_times: Mapping[str, float] | None = None):
        """A whole tick: sense, the agent's answer to the state, recovery's outputs; the one command of the tick."""
        if self.agent is None or self._to_agent is None:
            raise ValueError("run() needs an agent core; without one, sense() and pick()")
        tick = self.sense(readings, min_range, max_range, now, capture_times)
        self._agent_command = None
        if tick.state is not None:
            self.agent.state(tick.state)
        if tick.recovery is not None:
            RecoverySide.deliver(tick.recovery, self._to_agent)
        return self.pick(tick, self._agent_command)

    def pick(self, tick: Tick, agent_command: tuple[float, float] | None) -> tuple[float, float]:
        """Recovery's command, else the agent's, else (no fresh set: a stale sonar) the discretiser's stop."""
        if tick.recovery_command is not None:
            return tick.recovery_command
        if agent_command is not None:
            return agent_command
        self.stale_ticks += 1
        return STOP

    @property
    def mean_duration(self) -> float:
        return self.durations_total / self.crashes if self.crashes else math.nan

    # -- the agent part's `out`: its command is kept for pick(), the rest is for a node's log and diagnostics ----
    def command(self, linear_x: float, angular_z: float, answers_ns: int, received: float) -> None:
        self._agent_command = (linear_x, angular_z)

    def episode_ended(self) -> None:
        if self.on_episode is not None:
            self.on_episode()

    def warn(self, text: str, throttle: bool) -> None:
        pass

    def bad(self, text: str) -> None:
        pass  # no command: the tick's stop


class _RecoveryToAgent:
    """The recovery part's `out` in one process: recovery/end and recovery/active go straight to the agent part."""

    def __init__(self, agent: AgentSide):
        self.agent = agent

    def crash(self, event: CrashEvent) -> None:
        pass  # the agent node counts crash events only for /diagnostics

    def end(self, end: RecoveryEnd) -> None:
        self.agent.end(end)

    def active(self, active: bool) -> None:
        self.agent.active(active)

    def command(self, linear_x: float, angular_z: float, answers_ns: int) -> None:
        pass  # pick() takes recovery's command from the tick itself
