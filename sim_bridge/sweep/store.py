"""A sweep's folder: its description, one atomically written record per finished run, the run folders.

    <out>/sweep.json                  the SweepSpec; a folder holds one sweep, never another one's runs
    <out>/runs/<config>/seed<k>.json  a finished run's record (written last, atomically: it exists => the run
                                      finished, and a resumed sweep skips it)
    <out>/runs/<config>/seed<k>/      the run's crash log and checkpoint; without its record it is the remains
                                      of an interrupted run and is emptied when the run starts again
"""
import json
import shutil
from pathlib import Path

from qpicar_ros.core.atomic_io import atomic_write_bytes
from sim_bridge.sweep.grid import Configuration, SweepError, SweepSpec

SPEC_FILE = "sweep.json"


class ResultStore:
    def __init__(self, out_dir: Path, spec: SweepSpec):
        self.out_dir = Path(out_dir)
        self.spec = spec
        stored = self.out_dir / SPEC_FILE
        if stored.exists():
            if json.loads(stored.read_text()) != _canonical(spec):
                raise SweepError(f"{self.out_dir} holds another sweep ({stored}); resume it with "
                                 f"`qpicar sweep --resume {self.out_dir}` or choose another --out")
        elif self.out_dir.exists() and any(self.out_dir.iterdir()):
            raise SweepError(f"{self.out_dir} exists, is not empty and holds no sweep: results are never overwritten")
        else:
            atomic_write_bytes(stored, json.dumps(_canonical(spec), indent=2).encode())

    @classmethod
    def open(cls, out_dir: Path) -> "ResultStore":
        """The sweep stored in `out_dir` (for --resume)."""
        stored = Path(out_dir) / SPEC_FILE
        if not stored.exists():
            raise SweepError(f"{out_dir}: no {SPEC_FILE}, not a sweep folder")
        return cls(out_dir, SweepSpec.from_dict(json.loads(stored.read_text())))

    def record_path(self, config: Configuration, seed: int) -> Path:
        return self.out_dir / "runs" / config.name / f"seed{seed}.json"

    def run_dir(self, config: Configuration, seed: int) -> Path:
        return self.out_dir / "runs" / config.name / f"seed{seed}"

    def done(self, config: Configuration, seed: int) -> bool:
        return self.record_path(config, seed).exists()

    def fresh_run_dir(self, config: Configuration, seed: int) -> Path:
        """The run's folder, empty: what an interrupted attempt left there (no record) is removed."""
        run_dir = self.run_dir(config, seed)
        if self.done(config, seed):
            raise SweepError(f"{config.name} seed {seed} has finished already ({self.record_path(config, seed)})")
        if run_dir.exists():
            shutil.rmtree(run_dir)
        run_dir.mkdir(parents=True)
        return run_dir

    def save(self, record: dict) -> Path:
        config = next(c for c in self.spec.configurations if c.name == record["configuration"])
        path = self.record_path(config, record["seed"])
        if path.exists():
            raise SweepError(f"{path} exists: a finished run is never overwritten")
        atomic_write_bytes(path, json.dumps(record, indent=1).encode())
        return path

    def load(self, config: Configuration, seed: int) -> dict:
        return json.loads(self.record_path(config, seed).read_text())

    def records(self) -> list[dict]:
        """The finished runs' records, in the sweep's order."""
        return [self.load(c, s) for c, s in self.spec.runs() if self.done(c, s)]


def _canonical(spec: SweepSpec) -> dict:
    """The spec as JSON reads it back (tuples as lists), so a stored spec compares equal to a parsed one."""
    return json.loads(json.dumps(spec.as_dict()))
