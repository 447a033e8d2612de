"""The simulator's sensor parameters estimated from a recording of the sonars (no ROS): `qpicar calibrate`.

    drive = read_sonars("drive.mcap")                # SonarRecording: readings per sonar, the motion timeline
    stand = read_sonars("stand.mcap", standing=True)  # the car stood still throughout
    est = estimate([drive, stand])                   # Estimate: noise, dropout, spurious rate, ping period, pooled
    text = profile_yaml(est, ["drive.mcap", "stand.mcap"])  # a sim profile file (msg_notes/sim.md "Profile files")

What is estimated from what (msg_notes/sim.md, "Calibration from a recording"):
- noise (`sonar_noise_std`): the std of each sonar's finite readings about its median within each stretch where
  the car stands still (sim/odom shows no motion, else cmd_vel is zero or has not come yet, for at least `settle`
  s; or the whole recording, read with standing=True), spurious echoes left out; readings on a whole-cm grid get
  Sheppard's correction (the grid adds h^2/12 to the variance).
- dropout (`sensing_dropout`): the NaN fraction of all readings (a held NaN counts as often as it is read, so
  the fraction is the per-ping probability in expectation).
- spurious short echoes (`sensing_crosstalk_probability`): runs of one reading (a held ping) far below both
  neighbouring finite runs, as a fraction of the non-NaN readings whose neighbours are both at least
  DETECTABLE_FLOOR (where a short echo of up to the car's crosstalk_max_range is always far below them).
- ping period (`sensing_ping_period`): while the car moves, a channel's held reading changes once per board cycle
  (board_channels slots); the cycle is the robust mean interval between changes. Where a sonar's stamps repeat
  (capture stamps: a held reading keeps its stamp) the stamp changes are the pings, moving or not.
Everything else stays at the car profile's value; the header of the written file says which.
"""
import bisect
import math
import statistics
from dataclasses import dataclass, field
from pathlib import Path

from qpicar_ros.core.layout import CMD_VEL_TOPIC, ODOM_TOPIC, SONARS
from sim_bridge.fidelity import CAR
from sim_bridge.reports.recording_reader import RecordingError, _seconds, _topic, open_reader

DETECTABLE_FLOOR = 0.40  # m: both neighbours at least this far, a short echo (<= 0.30 m) is always detected
SPURIOUS_DROP = 0.10  # m: a spurious reading is at least this far below both neighbours ...
SPURIOUS_RATIO = 0.7  # ... and below this fraction of the nearer one
SETTLE = 1.5  # s without motion before readings count as standing (two board cycles of the car, and margin)
MOVED = 1e-4  # m or rad between two odometries: the car moved


@dataclass
class SonarRecording:
    readings: dict = field(default_factory=dict)  # sonar name -> [(stamp s, range m)] in log order
    motion: list = field(default_factory=list)  # (t s, moving) events in time order, from odom or cmd_vel
    motion_source: str = "none"  # "sim/odom", "cmd_vel" or "none"
    standing: bool = False  # the car stood still for the whole recording (the caller says so)


@dataclass
class Estimate:
    readings: int = 0  # sonar readings in the recording
    noise_std: float | None = None
    noise_readings: int = 0  # standing readings the noise was estimated from
    whole_cm: bool = False  # every finite reading on a 1 cm grid (Sheppard's correction applied)
    dropout: float | None = None
    crosstalk: float | None = None
    crosstalk_readings: int = 0  # readings where a spurious echo would have been detected
    board_cycle: float | None = None  # s between two pings of one channel
    cycle_intervals: int = 0
    cycle_from: str = ""  # "value changes while moving" or "capture stamps"
    board_channels: int = CAR.sensing.board_channels

    @property
    def ping_period(self) -> float | None:
        return None if self.board_cycle is None else self.board_cycle / self.board_channels


def read_sonars(path, standing: bool = False) -> SonarRecording:
    """The six sonars' readings and the car's motion (sim/odom, else cmd_vel) of an MCAP recording; `standing`:
    the car stood still throughout."""
    path = Path(path)
    with open(path, "rb") as f:
        reader, channels = open_reader(f, path)
        sonar_topics = {t: s.name for s in SONARS if (t := _topic(channels, s.topic, path))}
        if not sonar_topics:
            raise RecordingError(f"{path}: no sonar topics recorded (topics: {', '.join(sorted(channels))})")
        odom, cmd = _topic(channels, ODOM_TOPIC, path), _topic(channels, CMD_VEL_TOPIC, path)
        out = SonarRecording(readings={name: [] for name in sonar_topics.values()}, standing=standing)
        wanted = [*sonar_topics, *(t for t in (odom or cmd,) if t)]
        last_pose, last_stamp, commands = None, None, []
        for _, channel, _, msg in reader.iter_decoded_messages(topics=wanted, log_time_order=True):
            if channel.topic in sonar_topics:
                if last_stamp is None:  # a driver without commands keeps the motors off: standing until one
                    commands.append((_seconds(msg.header.stamp), False))
                last_stamp = _seconds(msg.header.stamp)
                out.readings[sonar_topics[channel.topic]].append((last_stamp, float(msg.range)))
            elif channel.topic == odom:
                p, q = msg.pose.pose.position, msg.pose.pose.orientation
                pose = (p.x, p.y, 2.0 * math.atan2(q.z, q.w))
                if last_pose is not None:
                    moved = math.dist(pose[:2], last_pose[:2]) > MOVED or abs(
                        math.remainder(pose[2] - last_pose[2], math.tau)) > MOVED
                    out.motion.append((_seconds(msg.header.stamp), moved))
                last_pose = pose
            else:  # cmd_vel (Twist or TwistStamped): placed at the stamp of the sonar reading logged before it
                twist = getattr(msg, "twist", msg)
                if last_stamp is not None:
                    commands.append((last_stamp, bool(twist.linear.x or twist.angular.z)))
        if not odom and not cmd:
            commands = []  # nothing tells: no standing stretch (unless the caller says the car stood)
        out.motion_source = ODOM_TOPIC if odom else CMD_VEL_TOPIC if cmd else "none"
        out.motion = out.motion if odom else commands
    return out


class Motion:
    """Whether the car moved, by time: a step function of (t, moving) events."""

    def __init__(self, events: list, settle: float = SETTLE):
        self.times = [t for t, _ in events]
        self.moving = [m for _, m in events]
        self.settle = settle

    def moving_at(self, t: float) -> bool:
        k = bisect.bisect_right(self.times, t + 1e-9) - 1
        return k >= 0 and self.moving[k]

    def standing_at(self, t: float) -> bool:
        """No motion at t nor in the `settle` s before it (the held readings were all taken standing)."""
        if not self.times or t - self.settle < self.times[0] - 1e-9:
            return False  # no events back to t - settle: unknown
        lo = bisect.bisect_right(self.times, t - self.settle + 1e-9) - 1
        hi = bisect.bisect_right(self.times, t + 1e-9)
        return not any(self.moving[max(lo, 0):hi])


def _runs(values: list[float]) -> list[tuple[int, int]]:
    """[start, end) index runs of equal consecutive readings (NaN equals NaN): one held ping each, at most."""
    runs, start = [], 0
    for k in range(1, len(values) + 1):
        if k == len(values) or not _same(values[k], values[k - 1]):
            runs.append((start, k))
            start = k
    return runs


def _same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


def spurious_runs(values: list[float]) -> tuple[set[int], int]:
    """Indices of the readings that are spurious short echoes, and how many non-NaN readings were eligible."""
    runs = _runs(values)
    finite = [k for k, (s, _) in enumerate(runs) if math.isfinite(values[s])]
    spurious, eligible = set(), 0
    for j, k in enumerate(finite):
        if j == 0 or j == len(finite) - 1:
            continue
        near = min(values[runs[finite[j - 1]][0]], values[runs[finite[j + 1]][0]])
        if near < DETECTABLE_FLOOR:
            continue
        s, e = runs[k]
        eligible += e - s
        if values[s] < near - SPURIOUS_DROP and values[s] < SPURIOUS_RATIO * near:
            spurious.update(range(s, e))
    # +-inf runs between finite neighbours are readings too (not NaN): eligible when both neighbours are far
    for j in range(len(finite) - 1):
        a, b = finite[j], finite[j + 1]
        if min(values[runs[a][0]], values[runs[b][0]]) >= DETECTABLE_FLOOR:
            eligible += sum(e - s for s, e in runs[a + 1:b] if not math.isnan(values[s]))
    return spurious, eligible


def _on_cm_grid(values: list[float]) -> bool:
    """Every value a whole number of cm (within float32: Range.range is a float32)."""
    return bool(values) and all(abs(v * 100.0 - round(v * 100.0)) < 1e-3 for v in values)


def _robust_mean_interval(intervals: list[float]) -> float | None:
    """The mean interval between pings, without the doubled ones (a ping that read the same value is missed)."""
    if not intervals:
        return None
    median = statistics.median(intervals)
    kept = [d for d in intervals if d < 1.75 * median]
    return sum(kept) / len(kept)


def _change_intervals(series: list[tuple[float, float]], motion: Motion, standing_all: bool) -> tuple[list, str]:
    stamps = [t for t, _ in series]
    capture = any(a == b for a, b in zip(stamps, stamps[1:], strict=False))
    intervals, last = [], None
    for k in range(1, len(series)):
        t, v = series[k]
        if capture:
            changed, usable = stamps[k] != stamps[k - 1], True
        else:
            changed, usable = not _same(v, series[k - 1][1]), not standing_all and motion.moving_at(t)
        if not usable:
            last = None
            continue
        if changed:
            if last is not None:
                intervals.append(t - last)
            last = t
    return intervals, "capture stamps" if capture else "value changes while moving"


def estimate(recordings: list[SonarRecording], settle: float = SETTLE,
             board_channels: int = CAR.sensing.board_channels) -> Estimate:
    """The sensor parameters of the recordings, pooled (module docstring); None where they do not tell."""
    est = Estimate(board_channels=board_channels)
    deviations, finite_standing, nan, total, crosstalk, eligible = [], [], 0, 0, 0, 0
    cycle_intervals, sources, sample_periods = [], set(), []
    for recording, series in [(r, series) for r in recordings for series in r.readings.values()]:
        motion, standing = Motion(recording.motion, settle), recording.standing
        values = [v for _, v in series]
        total += len(values)
        nan += sum(math.isnan(v) for v in values)
        spurious, ok = spurious_runs(values)
        crosstalk += len(spurious)
        eligible += ok
        stretch = []  # one standing stretch of this sonar: deviations about its own median
        for k, (t, v) in enumerate([*series, (math.nan, math.nan)]):
            keep = k < len(series) and (standing or motion.standing_at(t))
            if keep and math.isfinite(v) and k not in spurious:
                stretch.append(v)
            elif not keep and stretch:
                deviations += _deviations(stretch)
                finite_standing += stretch
                stretch = []
        intervals, source = _change_intervals(series, motion, standing)
        cycle_intervals += intervals
        if intervals:
            sources.add(source)
        stamps = [t for t, _ in series]
        sample_periods += [b - a for a, b in zip(stamps, stamps[1:], strict=False) if b > a]
    est.readings = total
    if total:
        est.dropout = nan / total
    if eligible:
        est.crosstalk, est.crosstalk_readings = crosstalk / eligible, eligible
    if len(deviations) >= 2:
        est.whole_cm = _on_cm_grid(finite_standing)
        var = statistics.fmean(d * d for d in deviations) - (0.01 ** 2 / 12.0 if est.whole_cm else 0.0)
        est.noise_std, est.noise_readings = math.sqrt(max(var, 0.0)), len(deviations)
    cycle = _robust_mean_interval(cycle_intervals)
    sample = statistics.median(sample_periods) if sample_periods else None
    # Changes at every sample: the cycle is at most the sampling period and cannot be told from it.
    if cycle is not None and (sample is None or statistics.median(cycle_intervals) > 1.5 * sample
                              or sources == {"capture stamps"}):
        est.board_cycle, est.cycle_intervals = cycle, len(cycle_intervals)
        est.cycle_from = " and ".join(sorted(sources))
    return est


def _deviations(stretch: list[float]) -> list[float]:
    """Deviations about the median, without outliers beyond 5 MADs (at least 5 cm): a passing object, a wall echo."""
    median = statistics.median(stretch)
    mad = statistics.median(abs(v - median) for v in stretch)
    limit = max(0.05, 5.0 * 1.4826 * mad)
    return [v - median for v in stretch if abs(v - median) <= limit]


def profile_parameters(est: Estimate) -> dict:
    """The sim node parameters the estimate sets (the rest stay at the car profile's)."""
    out = {"profile": "car"}
    if est.noise_std is not None:
        out["sonar_noise_std"] = round(est.noise_std, 4)
    if est.dropout is not None:
        out["sonar_dropout"] = 0.0  # the estimate is the whole NaN rate: all of it the board's
        out["sensing_dropout"] = round(est.dropout, 4)
    if est.crosstalk is not None:
        out["sensing_crosstalk_probability"] = round(est.crosstalk, 4)
    if est.ping_period is not None:
        out["sensing_ping_period"] = round(min(est.ping_period, 1.0), 4)
        out["sensing_board_channels"] = est.board_channels
    return out


LEFT_AT_CAR = ("sensing_grazing_angle", "sensing_crosstalk_max_range", "sensing_integer_cm", "sensing_delay",
               "actuation_*")


def profile_yaml(est: Estimate, sources: list[str]) -> str:
    """A sim profile file (`sim: ros__parameters:`) with a header saying what was estimated from what."""
    values = profile_parameters(est)
    n = est.readings
    notes = [
        f"# Simulator profile estimated by `qpicar calibrate` from {', '.join(sources)} ({n} sonar readings).",
        "# Use: ros2 run qpicar_ros sim --ros-args --params-file config/sim.yaml --params-file THIS.yaml",
        "# (msg_notes/sim.md, \"Calibration from a recording\").",
        _line("sonar_noise_std", est.noise_std is not None,
              f"std about the median of {est.noise_readings} standing readings"
              + (" (whole cm: Sheppard's correction)" if est.whole_cm else "")),
        _line("sensing_dropout", est.dropout is not None, f"NaN fraction of {n} readings"),
        _line("sensing_crosstalk_probability", est.crosstalk is not None,
              f"isolated short readings among {est.crosstalk_readings} readings with far neighbours"),
        _line("sensing_ping_period", est.ping_period is not None,
              f"board cycle {est.board_cycle or 0:.4f} s from {est.cycle_intervals} intervals "
              f"({est.cycle_from}) / {est.board_channels} channels"),
        f"# left at the car profile's value: {', '.join(LEFT_AT_CAR)}",
    ]
    body = "".join(f"    {key}: {_yaml_value(v)}\n" for key, v in values.items())
    return "\n".join(notes) + "\nsim:\n  ros__parameters:\n" + body


def _line(key: str, estimated: bool, how: str) -> str:
    return f"# {key}: {how}" if estimated else f"# {key}: not estimated (the recordings do not tell): left as it is"


def _yaml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if isinstance(v, float) else str(v)
