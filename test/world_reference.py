"""A recorded World trajectory: the `ideal` fidelity profile must reproduce the pre-fidelity World bit for bit.

    .venv/bin/python test/world_reference.py     # (re)writes test/data/world_reference.json

The reference was recorded from the World before sim_bridge/fidelity.py existed (commit 71b9477); do not
re-record it unless the World's ideal behaviour is meant to change.
"""
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from sim_bridge.world import World, WorldConfig  # noqa: E402

REFERENCE = Path(__file__).resolve().parent / "data" / "world_reference.json"
STEPS = 300
# Configurations covering the arc fast path, the substeps near walls, obstacles, dropouts and reverse.
CASES = {
    "default": {},
    "dropout_obstacles": {"sonar_dropout": 0.2, "circle_obstacles": ((0.3, 0.0, 0.08),),
                          "segment_obstacles": ((-0.4, -0.2, -0.4, 0.2),), "reset_clearance": 0.05},
}


def _num(v: float):
    return v if math.isfinite(v) else repr(v)  # JSON has no inf/nan: keep them as strings


def trajectory(config: WorldConfig, seed: int, steps: int = STEPS) -> list:
    """Readings, pose, contact and twist of every step of a seeded random drive (resets on contact)."""
    world = World(config, seed=seed)
    rng = np.random.default_rng(seed + 100)
    rows, result = [], world.reset()
    for _ in range(steps):
        rows.append([result.time, [_num(result.readings[n]) for n in sorted(result.readings)],
                     list(result.pose), bool(result.contact), list(result.twist)])
        a = int(rng.integers(0, 4))
        command = world.car.action_twist(a) if a < 3 else (-0.25, 0.0)
        result = world.reset() if result.contact else world.step(*command)
    return rows


def record() -> dict:
    return {name: trajectory(WorldConfig(profile="ideal", **overrides), seed=3) for name, overrides in CASES.items()}


if __name__ == "__main__":
    REFERENCE.write_text(json.dumps(record()))
    print(f"wrote {REFERENCE}")
