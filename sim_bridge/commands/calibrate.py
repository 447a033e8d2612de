"""`qpicar calibrate [RECORDING.mcap ...] [--standing STAND.mcap ...] [-o PROFILE.yaml]`: sim sensor parameters.

Estimates the sonar noise (readings while the car stands still), the dropout rate (NaN fraction), the spurious
short-echo rate and the ping period (how often a sonar's held reading changes while the car moves, or its capture
stamps) from the sonar topics of recordings (`qpicar record`), pooled, and writes a simulator profile file the sim node
takes as it is (`--params-file config/sim.yaml --params-file PROFILE.yaml`). The procedure on the real car:
msg_notes/sim.md, "Calibration from a recording".
"""
import argparse
import sys
from pathlib import Path

from qpicar_ros.core.atomic_io import atomic_write_bytes
from sim_bridge.calibrate_recording import SETTLE, estimate, profile_yaml, read_sonars
from sim_bridge.fidelity import CAR
from sim_bridge.reports.recording_reader import RecordingError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "calibrate", help="estimate the sim's sensor parameters from a recording; write a sim profile",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="exit codes: 0 written; 1 no recording, one cannot be read, or the output exists",
    )
    p.add_argument("recordings", nargs="*", metavar="RECORDING.mcap",
                   help="recordings with the sonar topics; standing stretches found from sim/odom or cmd_vel")
    p.add_argument("-o", "--output", metavar="PROFILE.yaml", help="the profile to write (default: print it)")
    p.add_argument("--overwrite", action="store_true", help="replace PROFILE.yaml if it exists")
    p.add_argument("--standing", nargs="+", default=[], metavar="STAND.mcap",
                   help="recordings during which the car stood still throughout (no sim/odom or cmd_vel needed)")
    p.add_argument("--settle", type=float, default=SETTLE, metavar="S",
                   help=f"s without motion before readings count as standing (default {SETTLE})")
    p.add_argument("--board-channels", type=int, default=CAR.sensing.board_channels, metavar="N",
                   help=f"slots per board cycle: ping period = cycle / N (default {CAR.sensing.board_channels})")
    p.set_defaults(func=run)


def run(args) -> int:
    out = Path(args.output) if args.output else None
    if out is not None and out.exists() and not args.overwrite:
        print(f"qpicar calibrate: {out} exists: not overwritten (--overwrite replaces it)", file=sys.stderr)
        return 1
    files = [(path, False) for path in args.recordings] + [(path, True) for path in args.standing]
    if not files:
        print("qpicar calibrate: no recording given", file=sys.stderr)
        return 1
    try:
        sonars = [read_sonars(path, standing=standing) for path, standing in files]
    except (OSError, RecordingError) as err:
        print(f"qpicar calibrate: {err}", file=sys.stderr)
        return 1
    est = estimate(sonars, settle=args.settle, board_channels=args.board_channels)
    text = profile_yaml(est, [Path(path).name + (" (standing)" if standing else "") for path, standing in files])
    if out is None:
        print(text, end="")
    else:
        atomic_write_bytes(out, text.encode())
        print(f"qpicar calibrate: wrote {out}", file=sys.stderr)
    return 0
