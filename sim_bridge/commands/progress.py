"""Progress lines of `qpicar experiment`: the CLI's view of the RunProgress and EvalOutcome the core reports."""
import math
import sys
import time


class ProgressBar:
    """One status line per run: simulated time, episodes, crashes, mean crash-free duration, speed.

    The core reports often; on a terminal the line is redrawn every 0.2 s, elsewhere (a log file) one
    line every `every_s`; a run's first and last reports always print.
    """

    def __init__(self, stream=None, every_s: float = 10.0):
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.every_s = 0.2 if self.tty else every_s
        self._label = None
        self._last = -math.inf

    def update(self, p) -> None:
        """Show `p`, a sim_bridge.experiment.outcome.RunProgress."""
        now = time.monotonic()
        if p.label != self._label:
            self._label, self._last = p.label, -math.inf
        if not p.final and now - self._last < self.every_s:
            return
        self._last = now
        line = progress_line(p)
        if self.tty:
            self.stream.write("\r" + line + ("\n" if p.final else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()


def progress_line(p) -> str:
    frac = min(1.0, p.sim_time / p.total_s) if p.total_s > 0 else 1.0
    bar = "#" * int(frac * 20) + "-" * (20 - int(frac * 20))
    speed = p.sim_time / p.wall_s if p.wall_s > 0 else 0.0
    mean = "  -  " if math.isnan(p.mean_duration) else f"{p.mean_duration:5.2f}"
    return (f"[{p.label:>17}] |{bar}| {p.sim_time / 60:6.2f}/{p.total_s / 60:.1f} sim min  "
            f"episodes {p.crashes + 1:4d}  crashes {p.crashes:4d}  mean crash-free {mean} s  x{speed:5.1f}")


def print_evaluation(e, stream=None) -> None:
    """One line for a policy's greedy evaluation (a sim_bridge.experiment.outcome.EvalOutcome)."""
    stream = stream or sys.stderr
    stream.write(f"[{'greedy ' + e.name:>17}] {e.runs} runs x {e.minutes:g} sim min: "
                 f"{e.clean_runs} without a crash, crashes per run {e.crashes}, {e.wall_time:.1f} s wall\n")
    stream.flush()
