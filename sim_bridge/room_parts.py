"""Which part of the stress room a policy loses in: the room, its four walls alone, its two pillars alone in the
circle, its walls with each pillar (no ROS; msg_notes/car_learner.md, "Rooms in training").

    python -m sim_bridge.room_parts --out docs/results/room_parts reactive full_left docs/results/best/policy.npz

Each policy is evaluated as `qpicar evaluate POLICY --profile car --seeds 100-109 --minutes 10` on each part
(sim_bridge.evaluation.evaluate); writes OUT/room_parts.json (every evaluation) and OUT/table.md.
"""
import argparse
import json
from pathlib import Path

from qpicar_ros.core.atomic_io import atomic_write_bytes
from sim_bridge import evaluation, stress
from sim_bridge.reports.stats import Estimate, format_estimate

SEEDS = range(100, 110)
MINUTES = 10.0


def parts() -> dict[str, dict]:
    """sim overrides of the stress room, of its walls and its pillars alone, and of its walls with each pillar."""
    room = stress.overrides("room")["sim"]
    centre, corner = room["circle_obstacles"][:3], room["circle_obstacles"][3:]  # stress.ROOM_PILLARS' order
    return {"room": room,
            "walls": {k: v for k, v in room.items() if k != "circle_obstacles"},
            "pillars": {k: v for k, v in room.items() if k != "segment_obstacles"},
            "walls + centre pillar": {**room, "circle_obstacles": centre},
            "walls + corner pillar": {**room, "circle_obstacles": corner}}


def table(results: dict[str, dict[str, dict]]) -> str:
    names = list(parts())
    lines = ["| policy | " + " | ".join(f"{n}: seconds per crash (forward share)" for n in names) + " |",
             "|---|" + "---|" * len(names)]
    for policy, by_part in results.items():
        cells = [f"{format_estimate(Estimate(**s['seconds_per_crash']), 1)} ({s['forward_share']['mean']:.3f})"
                 for s in (by_part[n]["summary"] for n in names)]
        lines.append(f"| {policy} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("policies", nargs="+", help="checkpoint paths or baseline names, as qpicar evaluate takes")
    parser.add_argument("--out", type=Path, required=True, help="folder for room_parts.json and table.md")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    results = {p: {name: evaluation.evaluate(p, SEEDS, MINUTES, sim, args.workers) for name, sim in parts().items()}
               for p in args.policies}
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(args.out / "room_parts.json", (json.dumps(results, indent=1) + "\n").encode())
    atomic_write_bytes(args.out / "table.md", table(results).encode())
    print(table(results), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
