"""What every benchmark writes beside its numbers: the command line, date, machine and git commit.

    from bench_record import write_record        # scripts/ is on sys.path when a bench script runs
    write_record(path, "sim", {"...": ...}, quick=args.quick)

docs/bench/*.json (written by `bash scripts/bench.sh`) is what the README's benchmark section is generated from
(python -m sim_bridge.reports.readme_results --bench), so a figure there names the command and run that produced it.
"""
import datetime
import json
import os
import platform
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def git_commit() -> str:
    """The commit of the benchmarked tree, "-dirty" when tracked files differ from it (bench.sh's outputs aside)."""
    def git(*args):
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True).stdout.strip()

    commit = git("rev-parse", "--short", "HEAD") or "unknown"
    changed = git("status", "--porcelain", "--untracked-files=no", "--", ".", ":!docs/bench", ":!README.md")
    return commit + ("-dirty" if changed else "")


def run_info(quick: bool = False, program: tuple[str, ...] = ()) -> dict:
    """`program`: what the user typed in place of `.venv/bin/python SCRIPT` (bench_compare.sh)."""
    script = os.path.relpath(sys.argv[0], ROOT) if Path(sys.argv[0]).is_absolute() else sys.argv[0]
    return {"command": shlex.join([*(program or (".venv/bin/python", script)), *sys.argv[1:]]),
            "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
            "machine": {"nproc": os.cpu_count(), "cpu": cpu_model(), "load_average": round(os.getloadavg()[0], 2)},
            "commit": git_commit(), "quick": quick}


def write_record(path: Path | None, bench: str, numbers: dict, quick: bool = False,
                 program: tuple[str, ...] = ()) -> None:
    """Write {bench, run info, numbers} to `path` atomically (nothing when `path` is None)."""
    if path is None:
        return
    sys.path.insert(0, str(ROOT))
    from qpicar_ros.core.atomic_io import atomic_write_bytes

    record = {"bench": bench, **run_info(quick, program), "numbers": numbers}
    atomic_write_bytes(path, (json.dumps(record, indent=1) + "\n").encode())
