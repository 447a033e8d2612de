"""Training curves for TensorBoard: scalars by step, and nothing at all where tensorboard is not installed.

    log = ScalarLogger("runs/dqn_seed1")          # None or "" as the directory: off
    log.scalars(episode, crash_free_time=12.5, epsilon=0.45, loss=0.031, reward=-1.0)
    log.close()

It writes TensorBoard event files through torch.utils.tensorboard (torch is a dependency already; the
`tensorboard` package is the optional extra `pip install '.[tensorboard]'`). Without it the logger says so once
(`ScalarLogger.missing`, and a warning through `warn`) and every call does nothing, so training never depends
on it. A value that is None (no loss yet) is left out; NaN and inf are written, as TensorBoard shows them.
"""
import warnings
from pathlib import Path


class ScalarLogger:
    def __init__(self, logdir: str | Path | None, warn=warnings.warn):
        self.writer = None
        self.missing = False
        if not logdir:
            return
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:
            self.missing = True
            warn(f"tensorboard is not installed (pip install '.[tensorboard]'): no scalars logged to {logdir}")
            return
        self.writer = SummaryWriter(log_dir=str(logdir))

    @property
    def enabled(self) -> bool:
        return self.writer is not None

    def scalars(self, step: int, **values) -> None:
        if self.writer is None:
            return
        for tag, value in values.items():
            if value is not None:
                self.writer.add_scalar(tag, float(value), step)

    def flush(self) -> None:
        if self.writer is not None:
            self.writer.flush()

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()
