"""Calibration of the simulator against the real car (no ROS): the report's crash rule and recovery, fixed policies.

Random policy (the report's first epochs on the real car last about 2 to 7 s):

    python -m sim_bridge.calibration [--minutes 60] [--seed 0] [--speed 0.25] [--period 0.1] [--profile car]

The original DQN's behaviour against its real crash log (msg_notes/sim.md, "Calibration against the real car"):
its get_best_action took the argmax of a scalar, so its greedy action was always action 0 (full left); the run of
crash_log_dqn_relu.txt was a constant full-lock car plus the report's epsilon-random actions. This replays exactly
that: action 0, with probability epsilon (0.7 - 0.005 per episode, floor 0.005) a uniformly random action, the
report's crash rule and three-step random reverse (qpicar_ros.core.recovery), 75 simulated minutes, several seeds:

    python -m sim_bridge.calibration dqn [--profile car] [--seeds 5] [--minutes 75] [--log crash_log_dqn_relu.txt]

and the acceptance checks of issue 11 (constant full left without epsilon: crashes per minute; random policy:
mean crash-free time; 10 seeds each), with the false crashes of a car standing still (spurious echoes only):

    python -m sim_bridge.calibration checks [--profile car] [--seeds 10] [--minutes 10]
"""
import argparse
import dataclasses
import math
import statistics
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from qpicar_ros.core.crash_stats import load_log
from qpicar_ros.core.layout import ACTION_LEFT
from qpicar_ros.learning.baselines import BASELINES
from qpicar_ros.learning.reward import REWARDS
from qpicar_ros.learning.schedule import EpsilonSchedule
from sim_bridge.calibration_drive import Policy, drive  # one run of a fixed policy; re-exported
from sim_bridge.fidelity import PROFILES, FidelityProfile, fidelity_profile
from sim_bridge.world import WorldConfig

BLOCK = 20  # episodes per row of the calibration table
FLOOR_EPISODE = 140  # the first episode at the report's epsilon floor: 0.7 - 0.005 * 139 = 0.005


def baseline_policy(name: str, seed: int) -> Policy:
    """A baseline of qpicar_ros.learning.baselines (random, full_left, reactive) as a calibration policy."""
    act = BASELINES[name](seed)
    return lambda _episodes, levels: act(levels)


def original_dqn_policy(seed: int, schedule: EpsilonSchedule | None = None) -> Policy:
    """The report's DQN as it really ran: full left, or with probability epsilon a uniformly random action."""
    schedule = schedule or EpsilonSchedule()  # the report's 0.7, -0.005 per episode, floor 0.005
    rng = np.random.default_rng(seed)

    def act(episodes: int, _levels: Sequence[int]) -> int:
        # Both draws every tick, as the original drew its epsilon test and random action: a seed fixes the run.
        explore, action = rng.random(), int(rng.integers(0, 3))
        return action if explore < schedule.value(episodes) else ACTION_LEFT
    return act


def random_policy_durations(config: WorldConfig, sim_seconds: float, seed: int = 0) -> dict:
    """Drive a uniformly random policy for `sim_seconds`; return crash-free durations and contact statistics."""
    return drive(config, baseline_policy("random", seed + 2), sim_seconds, seed)


def block_means(durations: list[float], block: int = BLOCK) -> list[float]:
    return [statistics.fmean(durations[i:i + block]) for i in range(0, len(durations), block)]


def floor_mean(durations: list[float], first: int = FLOOR_EPISODE) -> float:
    tail = durations[first - 1:]
    return statistics.fmean(tail) if tail else math.nan


def dqn_calibration(config: WorldConfig, real_durations: list[float], seeds: int = 5, minutes: float = 75.0) -> dict:
    """The original DQN's behaviour on `config`, `seeds` runs, against the real episode durations."""
    from scipy.stats import ks_2samp  # only this tool needs scipy

    n_floor = max(len(real_durations) - (FLOOR_EPISODE - 1), 1)
    runs = [drive(config, original_dqn_policy(seed + 2), minutes * 60.0, seed, (n_floor, FLOOR_EPISODE))
            for seed in range(seeds)]
    pooled = [d for run in runs for d in run["durations"]]
    floor = [d for run in runs for d in run["all_durations"][FLOOR_EPISODE - 1:FLOOR_EPISODE - 1 + n_floor]]
    ks = ks_2samp(pooled, real_durations)
    return {
        "runs": runs,
        "real_episodes": len(real_durations),
        "real_blocks": block_means(real_durations),
        "sim_blocks": [block_means(run["durations"]) for run in runs],
        "real_floor_mean": floor_mean(real_durations),
        "sim_floor_mean": statistics.fmean(floor) if floor else math.nan,
        "sim_floor_means": [floor_mean(run["all_durations"][:FLOOR_EPISODE - 1 + n_floor]) for run in runs],
        "ks_statistic": float(ks.statistic),
        "ks_pvalue": float(ks.pvalue),
        "ks_per_seed": [float(ks_2samp(run["durations"], real_durations).statistic) for run in runs],
    }


def print_dqn_table(report: dict, real_name: str, out=sys.stdout) -> None:
    runs, real = report["runs"], report["real_blocks"]
    rows = max([len(real)] + [len(b) for b in report["sim_blocks"]])
    print(f"crash-free time per block of {BLOCK} episodes (s): real {real_name} | simulated seeds "
          f"0..{len(runs) - 1} | their mean", file=out)
    header = ["episodes", "real"] + [f"seed {i}" for i in range(len(runs))] + ["sim mean"]
    print(" | ".join(f"{h:>9}" for h in header), file=out)

    def cell(values, i):
        return f"{values[i]:9.1f}" if i < len(values) else f"{'-':>9}"
    for i in range(rows):
        sim = [b[i] for b in report["sim_blocks"] if i < len(b)]
        cells = [f"{i * BLOCK + 1:>4}-{(i + 1) * BLOCK:<4}", cell(real, i)]
        cells += [cell(b, i) for b in report["sim_blocks"]]
        cells.append(f"{statistics.fmean(sim):9.1f}" if sim else f"{'-':>9}")
        print(" | ".join(cells), file=out)
    counts = [run["episodes"] for run in runs]
    print(f"episodes within the run: real {report['real_episodes']}, simulated {counts} "
          f"(mean {statistics.fmean(counts):.1f})", file=out)
    print(f"mean crash-free time from episode {FLOOR_EPISODE} (epsilon at its floor): real "
          f"{report['real_floor_mean']:.1f} s, simulated {report['sim_floor_mean']:.1f} s (per seed "
          f"{', '.join(f'{m:.1f}' for m in report['sim_floor_means'])}); ratio "
          f"{report['sim_floor_mean'] / report['real_floor_mean']:.2f}", file=out)
    print(f"two-sample Kolmogorov-Smirnov of the episode durations (all seeds pooled vs real): "
          f"D = {report['ks_statistic']:.3f} (p = {report['ks_pvalue']:.3g}); per seed "
          f"{', '.join(f'{d:.3f}' for d in report['ks_per_seed'])}", file=out)


STANDING_SPEED = 1e-9  # m/s: far below the motor's dead band, so on the car profile the car never moves


def standing_config(config: WorldConfig) -> WorldConfig:
    """`config` with a car that stands where it starts (driving and recovery speeds ~0): every crash is false."""
    car = dataclasses.replace(config.car, forward_speed=STANDING_SPEED, reverse_speed=STANDING_SPEED)
    return dataclasses.replace(config, car=car)


def acceptance_checks(config: WorldConfig, seeds: int = 10, minutes: float = 10.0) -> dict:
    """Issue 11's acceptance numbers: the constant full-left car's crashes per minute, a random policy's mean;
    and the false crashes per minute of a car standing at the start pose (spurious echoes: no policy avoids them)."""
    left = [drive(config, baseline_policy("full_left", seed + 2), minutes * 60.0, seed) for seed in range(seeds)]
    rand = [drive(config, baseline_policy("random", seed + 2), minutes * 60.0, seed) for seed in range(seeds)]
    still = standing_config(config)
    standing = [drive(still, baseline_policy("full_left", seed + 2), minutes * 60.0, seed) for seed in range(seeds)]
    return {
        "standing_crashes_per_minute": statistics.fmean(r["episodes"] / minutes for r in standing),
        "standing_per_seed": [r["episodes"] for r in standing],
        "full_left_crashes_per_minute": statistics.fmean(r["episodes"] / minutes for r in left),
        "full_left_per_seed": [r["episodes"] for r in left],
        "random_mean_duration": statistics.fmean(d for r in rand for d in r["durations"]),
        "random_per_seed": [r["mean_duration"] for r in rand],
    }


def baseline_table(config: WorldConfig, seeds: int = 3, minutes: float = 10.0) -> dict[str, dict]:
    """Every baseline of qpicar_ros.learning.baselines driven `seeds` x `minutes`: the episodes, the driving
    metrics and the per-step rewards, each averaged over the seeds."""
    table = {}
    for name in BASELINES:
        runs = [drive(config, baseline_policy(name, seed + 2), minutes * 60.0, seed) for seed in range(seeds)]
        durations = [d for r in runs for d in r["durations"]]
        table[name] = {
            "crashes_per_minute": statistics.fmean(r["episodes"] for r in runs) / minutes,
            "mean_duration": statistics.fmean(durations) if durations else math.nan,
            **{f: statistics.fmean(getattr(r["metrics"], f) for r in runs)
               for f in ("forward_share", "laps", "coverage", "mean_wall_distance")},
            **{f"reward_{k}": statistics.fmean(r["mean_reward"][k] for r in runs) for k in REWARDS},
        }
    return table


def real_log_durations(path: Path) -> list[float]:
    return [d for session in load_log(path) for d in session.durations]


def with_settings(profile: FidelityProfile, settings: list[str]) -> FidelityProfile:
    """`profile` with 'sensing.NAME=VALUE' / 'actuation.NAME=LOW:HIGH' settings (angles in degrees if NAME ends in
    _deg: 'actuation.max_wheel_angle_deg=30')."""
    parts = {"sensing": profile.sensing, "actuation": profile.actuation}
    for setting in settings:
        key, _, text = setting.partition("=")
        part, _, name = key.partition(".")
        scale = 1.0
        if name.endswith("_deg"):
            name, scale = name[:-4], math.pi / 180.0
        if part not in parts or not hasattr(parts[part], name) or not text:
            raise ValueError(f"bad setting {setting!r}: expected sensing.NAME=VALUE or actuation.NAME=LOW:HIGH")
        values = tuple(float(v) * scale for v in text.split(":"))
        parts[part] = dataclasses.replace(parts[part], **{name: values if len(values) > 1 else values[0]})
    return FidelityProfile(**parts)


def _config(args) -> WorldConfig:
    config = WorldConfig(fidelity=with_settings(fidelity_profile(args.profile), args.set))
    car = config.car
    if getattr(args, "speed", None) is not None:
        car = dataclasses.replace(car, forward_speed=args.speed)
    if getattr(args, "reverse_speed", None) is not None:
        car = dataclasses.replace(car, reverse_speed=args.reverse_speed)
    config = dataclasses.replace(config, car=car)
    if getattr(args, "period", None) is not None:
        config = dataclasses.replace(config, control_period=args.period)
    return config


def _parser(command: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=f"python -m sim_bridge.calibration {command}",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="car", choices=sorted(PROFILES), help="fidelity profile (default car)")
    parser.add_argument("--set", action="append", default=[], metavar="PART.NAME=VALUE",
                        help="change one profile parameter, e.g. actuation.max_wheel_angle_deg=25 or "
                             "sensing.ping_period=0.05:0.07 (repeatable)")
    if command == "random":
        parser.add_argument("--minutes", type=float, default=60.0, help="simulated minutes (default 60)")
        parser.add_argument("--seed", type=int, default=0)
        parser.add_argument("--speed", type=float, help="forward speed m/s (default: CarModel's)")
        parser.add_argument("--reverse-speed", type=float, help="recovery reverse speed m/s (default: CarModel's)")
        parser.add_argument("--period", type=float, help="control period s (default: WorldConfig's)")
    elif command == "dqn":
        parser.add_argument("--minutes", type=float, default=75.0, help="simulated minutes per seed (default 75)")
        parser.add_argument("--seeds", type=int, default=5)
        parser.add_argument("--log", type=Path, required=True,
                            help="the real DQN crash log: crash_log_dqn_relu.txt (OzgeBegde/Deep-Q-Learning)")
    else:
        parser.add_argument("--minutes", type=float, default=10.0, help="simulated minutes per seed (default 10)")
        parser.add_argument("--seeds", type=int, default=10 if command == "checks" else 3)
    return parser


def _run_dqn(args, config: WorldConfig) -> None:
    log = args.log
    report = dqn_calibration(config, real_log_durations(log), args.seeds, args.minutes)
    print(f"profile {args.profile} {' '.join(args.set)}: the original DQN's behaviour (full left + epsilon-random, "
          f"{args.minutes:g} simulated min, seeds 0..{args.seeds - 1}) vs {log.name}")
    print_dqn_table(report, log.name)


def _run_baselines(args, config: WorldConfig) -> None:
    table = baseline_table(config, args.seeds, args.minutes)
    columns = next(iter(table.values())).keys()
    print(f"profile {args.profile} {' '.join(args.set)}, {args.seeds} seeds x {args.minutes:g} simulated min "
          "(laps: net turns around the centre; rewards: mean per driving step)")
    print(" | ".join(f"{c:>18}" for c in ("baseline", *columns)))
    for name, row in table.items():
        print(" | ".join([f"{name:>18}"] + [f"{v:18.3f}" for v in row.values()]))


def _run_checks(args, config: WorldConfig) -> None:
    c = acceptance_checks(config, args.seeds, args.minutes)
    print(f"profile {args.profile} {' '.join(args.set)}, {args.seeds} seeds x {args.minutes:g} simulated min:")
    print(f"constant full left: {c['full_left_crashes_per_minute']:.2f} crashes per simulated minute "
          f"(crashes per seed {c['full_left_per_seed']})")
    print(f"random policy: mean crash-free time {c['random_mean_duration']:.2f} s (per seed "
          f"{', '.join(f'{m:.2f}' for m in c['random_per_seed'])})")
    print(f"car standing still: {c['standing_crashes_per_minute']:.2f} false crashes per simulated minute "
          f"(per seed {c['standing_per_seed']})")


def _run_random(args, config: WorldConfig) -> None:
    stats = random_policy_durations(config, args.minutes * 60.0, args.seed)
    print(
        f"profile={args.profile} forward_speed={config.car.forward_speed} m/s "
        f"reverse_speed={config.car.reverse_speed} m/s control_period={config.control_period} s "
        f"simulated={args.minutes} min seed={args.seed}: episodes={stats['episodes']} "
        f"mean crash-free duration={stats['mean_duration']:.2f} s median={stats['median_duration']:.2f} s "
        f"driving ticks in wall contact={100 * stats['driving_ticks_in_contact']:.2f} %"
    )


COMMANDS = {"random": _run_random, "dqn": _run_dqn, "checks": _run_checks, "baselines": _run_baselines}


def main(argv=None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = argv.pop(0) if argv and argv[0] in COMMANDS else "random"
    args = _parser(command).parse_args(argv)
    COMMANDS[command](args, _config(args))


if __name__ == "__main__":
    main()
