"""Run a sweep: keep the backend's slots busy with the runs not finished yet, save each as it finishes."""
import math
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

from sim_bridge.sweep.grid import Configuration
from sim_bridge.sweep.store import ResultStore


@dataclass
class SweepOutcome:
    records: list[dict]  # every finished run of the sweep (this call's and earlier ones'), in sweep order
    executed: list[tuple[str, int]]  # (configuration, seed) of the runs this call ran
    skipped: list[tuple[str, int]]  # finished before this call
    failed: dict = field(default_factory=dict)  # (configuration, seed) -> error message
    wall_s: float = 0.0


class Progress:
    """'runs 12/40 done, 2 running, 26 left, 3m10s elapsed, ETA 7m40s' on one line (a tty) or every few s."""

    def __init__(self, total: int, skipped: int, slots: int, stream=None, every_s: float = 15.0):
        self.total, self.skipped, self.slots = total, skipped, slots
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.every_s = 1.0 if self.tty else every_s
        self.started = time.monotonic()
        self._last = -math.inf
        self.walls: dict[str, list[float]] = {}  # configuration -> wall s of its runs finished in this call
        self.per_minute: list[float] = []  # wall s per simulated training minute of every finished run

    def finished(self, config: Configuration, wall_s: float) -> None:
        self.walls.setdefault(config.name, []).append(wall_s)
        self.per_minute.append(wall_s / config.minutes)

    def estimate(self, config: Configuration) -> float:
        """Expected wall s of one run: its configuration's mean so far, else the mean rate times its minutes."""
        if config.name in self.walls:
            return sum(self.walls[config.name]) / len(self.walls[config.name])
        if self.per_minute:
            return sum(self.per_minute) / len(self.per_minute) * config.minutes
        return math.nan

    def eta(self, running: dict, left: list[Configuration]) -> float:
        now = time.monotonic()
        work = sum(max(0.0, self.estimate(c) - (now - t0)) for c, t0 in running.values())
        work += sum(self.estimate(c) for c in left)
        return work / self.slots

    def show(self, done: int, running: dict, left: list[Configuration], final: bool = False) -> None:
        now = time.monotonic()
        if not final and now - self._last < self.every_s:
            return
        self._last = now
        eta = self.eta(running, left)
        skipped = f" ({self.skipped} finished before)" if self.skipped else ""
        line = (f"[sweep] runs {done}/{self.total} done{skipped}, {len(running)} running, {len(left)} left, "
                f"{_clock(now - self.started)} elapsed, ETA {'?' if math.isnan(eta) else _clock(eta)}")
        self.stream.write(("\r" + line + ("\n" if final else "")) if self.tty else line + "\n")
        self.stream.flush()


def _clock(seconds: float) -> str:
    m, s = divmod(int(round(seconds)), 60)
    return f"{m}m{s:02d}s" if m < 60 else f"{m // 60}h{m % 60:02d}m"


def run_sweep(store: ResultStore, backend, progress: bool = True, stream=None,
              on_record: Callable[[dict], None] | None = None) -> SweepOutcome:
    """Every unfinished run of `store`'s sweep on `backend`; each record is saved the moment it arrives."""
    started = time.monotonic()
    runs = store.spec.runs()
    skipped = [(c.name, s) for c, s in runs if store.done(c, s)]
    outcome = SweepOutcome([], [], skipped)
    queue = [(c, s) for c, s in runs if not store.done(c, s)]
    inflight: dict = {}  # handle -> (configuration, seed, start)
    with backend:
        bar = Progress(len(runs), len(skipped), backend.slots, stream) if progress else None
        try:
            while queue or inflight:
                while queue and len(inflight) < backend.slots:
                    config, seed = queue.pop(0)
                    task = {"sweep": store.spec.as_dict(), "configuration": asdict(config), "seed": seed,
                            "run_dir": str(store.fresh_run_dir(config, seed))}
                    inflight[backend.submit(task)] = (config, seed, time.monotonic())
                for handle in backend.wait(list(inflight), timeout=1.0):
                    config, seed, _ = inflight.pop(handle)
                    _collect(store, backend, handle, config, seed, outcome, bar, stream, on_record)
                if bar is not None:
                    bar.show(len(skipped) + len(outcome.executed), {h: (c, t0) for h, (c, _, t0) in inflight.items()},
                             [c for c, _ in queue], final=not queue and not inflight)
        except BaseException:  # Ctrl-C, or an error of ours: no run may go on writing into the folder
            backend.cancel(list(inflight))
            raise
    outcome.records = store.records()
    outcome.wall_s = time.monotonic() - started
    return outcome


def _collect(store, backend, handle, config, seed, outcome, bar, stream, on_record) -> None:
    try:
        record = backend.result(handle)
    except Exception as err:  # one broken run does not stop the others; a resume retries it
        outcome.failed[(config.name, seed)] = f"{type(err).__name__}: {err}"
        (stream or sys.stderr).write(f"[sweep] {config.name} seed {seed} failed: {err}\n")
        return
    store.save(record)
    outcome.executed.append((config.name, seed))
    if bar is not None:
        bar.finished(config, record["timing"]["wall_s"])
    if on_record is not None:
        on_record(record)


def open_store(out_dir: Path, spec=None) -> ResultStore:
    """A new sweep folder for `spec`, the same sweep to resume, or (spec None) the sweep stored there."""
    return ResultStore.open(out_dir) if spec is None else ResultStore(out_dir, spec)
