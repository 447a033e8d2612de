"""Calibration check of the simulator's defaults: a uniformly random policy's mean crash-free duration (no ROS).

The report's first epochs on the real car last about 2 to 7 s; with the
default speed and control period a random policy, the report's crash rule and
its three-step random reverse recovery (qpicar_ros.recovery) should land there.

    python -m sim_bridge.calibration [--minutes 60] [--seed 0] [--speed 0.25] [--period 0.1]
"""
import argparse
import dataclasses
import statistics

import numpy as np

from qpicar_ros.recovery import RecoveryConfig, RecoveryController
from sim_bridge.world import World, WorldConfig


def random_policy_durations(config: WorldConfig, sim_seconds: float, seed: int = 0) -> dict:
    """Drive a uniformly random policy for `sim_seconds`; return crash-free durations and contact statistics."""
    world = World(config, seed=seed)
    recovery = RecoveryController(RecoveryConfig(car=config.car), seed=seed + 1)
    policy = np.random.default_rng(seed + 2)
    result = world.reset()
    durations, contacts_driving, ticks = [], 0, 0
    while result.time < sim_seconds:
        step = recovery.tick(result.time, result.readings)
        if step.crash is not None:
            durations.append(step.crash.duration)
        if step.command is None:
            command = config.car.action_twist(int(policy.integers(0, 3)))
            contacts_driving += result.contact
            ticks += 1
        else:
            command = step.command
        result = world.step(*command)
    return {
        "episodes": len(durations),
        "mean_duration": statistics.fmean(durations) if durations else float("nan"),
        "median_duration": statistics.median(durations) if durations else float("nan"),
        "driving_ticks_in_contact": contacts_driving / max(ticks, 1),
    }


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=60.0, help="simulated minutes (default 60)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--speed", type=float, help="forward speed m/s (default: CarModel's)")
    parser.add_argument("--reverse-speed", type=float, help="recovery reverse speed m/s (default: CarModel's)")
    parser.add_argument("--period", type=float, help="control period s (default: WorldConfig's)")
    args = parser.parse_args(argv)
    config = WorldConfig()
    if args.speed is not None:
        config = dataclasses.replace(config, car=dataclasses.replace(config.car, forward_speed=args.speed))
    if args.reverse_speed is not None:
        config = dataclasses.replace(config, car=dataclasses.replace(config.car, reverse_speed=args.reverse_speed))
    if args.period is not None:
        config = dataclasses.replace(config, control_period=args.period)
    stats = random_policy_durations(config, args.minutes * 60.0, args.seed)
    print(
        f"forward_speed={config.car.forward_speed} m/s reverse_speed={config.car.reverse_speed} m/s "
        f"control_period={config.control_period} s "
        f"simulated={args.minutes} min seed={args.seed}: episodes={stats['episodes']} "
        f"mean crash-free duration={stats['mean_duration']:.2f} s median={stats['median_duration']:.2f} s "
        f"driving ticks in wall contact={100 * stats['driving_ticks_in_contact']:.2f} %"
    )


if __name__ == "__main__":
    main()
