"""Which states the agent answers around a recovery (no ROS; the tick protocol of msg_notes/topics.md).

Three inputs come from two nodes, in any order: the crash flag of a state
(discretiser), `recovery/active` (a latched Bool) and `recovery/end` (stamped
with the last sonar set recovery commanded; both from the recovery node). The
agent is silent from a crash state or `recovery/active=true` until
`recovery/end`, and then answers only states sensed after that stamp: the
states of ticks recovery already commanded would be a second command.

A message that never comes must not silence the car for ever: after a crash
state with no `recovery/active=true` (no recovery node running), or after
`recovery/active=false` with no `recovery/end` (a recovery node restarted
mid-recovery), the agent resumes after `grace` states and counts it.

A recovery node that is gone while recovering leaves the car with nobody to command it: either the node
sees no publisher of `recovery/active` any more (`on_recovery_gone`; stopped, or DDS dropped a dead
process), or states keep coming for longer than `silence_ns` after recovery began without recovery/end
(a kill -9 that DDS has not noticed yet). The gate stays recovering and `recovery_silent` says so, so the
node stops the car and reports it.
A third sign (issue 22) comes from the node's LivelinessWatch: the recovery process stopped running (its
liveliness lease ran out: a kill -9 is heard within 0.2 s, before any state says so). It silences the car
whether or not a recovery is on (`crashed=True`: with no recovery node, the next crash has nobody to free it),
and it also clears when that liveliness comes back (`on_recovery_alive`: the process was only stalled).
It clears only on a message from a recovery node: the next recovery/end, or `recovery/active` from a
restarted one (false, then the grace count). Until then the agent answers no state.
"""
from collections import deque


class RecoveryGate:
    def __init__(self, grace: int = 8, silence_ns: int | None = None):
        self.grace = grace
        self.silence_ns = silence_ns  # sensor time a confirmed recovery may take before it is silent (None: any)
        self.silent_reason = ""
        self._recovery_since_ns: int | None = None  # stamp of the first state of the confirmed recovery
        self.recovering = False
        self.confirmed = False  # recovery/active=true seen for this recovery
        self.answered_until_ns: int | None = None
        self.states_answered_by_recovery = 0  # states dropped because recovery commanded their tick
        self.fallbacks = 0  # recoveries ended by the grace count, not by recovery/end
        self.recovery_silent = False  # recovering, and the recovery node is gone
        self._until_alive = False  # recovery_silent from a lost liveliness: its return clears it too
        self.recoveries_lost = 0  # times the recovery node went away mid-recovery
        self._waiting: int | None = None  # states since a message that should have come, or None
        self.trail = deque(maxlen=32)  # the latest inputs, for the log line of a fallback

    def on_crash_state(self) -> None:
        self.trail.append("crash")
        self.recovering = True
        if not self.confirmed and self._waiting is None:
            self._waiting = 0

    def on_recovery_gone(self, reason: str = "recovery/active has no publisher", crashed: bool = False,
                         until_alive: bool = False) -> bool:
        """The recovery node is gone or silent; True when that leaves a recovery (or a crashed car) without it.
        `until_alive`: the sign is a lost liveliness, which on_recovery_alive takes back."""
        if not (self.recovering or crashed) or self.recovery_silent:
            return False
        self.trail.append("recovery gone")
        self.recovery_silent, self.silent_reason, self._until_alive = True, reason, until_alive
        self.recoveries_lost += 1
        return True

    def on_recovery_alive(self) -> None:
        """The recovery process asserts its liveliness again: a silence that only its loss caused is over."""
        if self.recovery_silent and self._until_alive:
            self.trail.append("recovery alive")
            self.recovery_silent = self._until_alive = False

    def on_active(self, active: bool) -> None:
        self.trail.append(f"active={active}")
        self.recovery_silent = self._until_alive = False
        self._recovery_since_ns = None
        if active:
            self.recovering = self.confirmed = True
            self._waiting = None
        elif self.recovering:
            self._waiting = 0  # recovery/end should follow at once

    def on_end(self, stamp_ns: int) -> None:
        self.trail.append(f"end@{stamp_ns * 1e-9:.2f}")
        self.recovering = self.confirmed = self.recovery_silent = self._until_alive = False
        self._waiting = self._recovery_since_ns = None
        self.answered_until_ns = stamp_ns

    def answered(self, stamp_ns: int, crash: bool = False) -> bool:
        """Whether recovery already commanded the tick of this state (`crash`: its flag); call once per state.

        A crash state sensed during the recovery that has ended, read late by a busy agent, is such a
        state too: it must neither start a new recovery nor end an episode.
        """
        self.trail.append(f"state@{stamp_ns * 1e-9:.2f}")
        if self.answered_until_ns is not None:
            if stamp_ns <= self.answered_until_ns:
                self.states_answered_by_recovery += 1
                return True
            self.answered_until_ns = None  # the first state after the end: the rule is done
        if self.recovering or crash:  # the car waits for recovery (grace fallbacks between crash states included)
            if self._recovery_since_ns is None:
                self._recovery_since_ns = stamp_ns
            elif self.silence_ns is not None and stamp_ns - self._recovery_since_ns > self.silence_ns:
                self.on_recovery_gone(f"no recovery/end {(stamp_ns - self._recovery_since_ns) * 1e-9:.1f} s "
                                      "into the recovery", crashed=crash)
        elif not self.recovery_silent:  # a free car the agent drives again: nobody is waiting for recovery
            self._recovery_since_ns = None
        if self.recovering and self._waiting is not None:
            self._waiting += 1
            if self._waiting > self.grace:
                self.recovering = self.confirmed = False  # recovery_silent stays: only recovery's messages end it
                self._waiting = None
                self.fallbacks += 1
        return False
