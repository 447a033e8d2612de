"""Training curves for TensorBoard: scalars by step, and nothing at all where tensorboard is not installed.

    log = ScalarLogger("runs/dqn_seed1")          # None or "" as the directory: off
    log.scalars(episode, crash_free_time=12.5, epsilon=0.45, loss=0.031, reward=-1.0)
    log.close()

    curves = EpisodeScalars(ScalarLogger(logdir), core)   # an AgentCore's episodes: the agent node, the headless run
    curves.episode_ended()                                # after each crash; x is the steps so far

It writes TensorBoard event files through torch.utils.tensorboard (torch is a dependency already; the
`tensorboard` package is the optional extra `pip install '.[tensorboard]'`). Without it the logger says so once
(`ScalarLogger.missing`, and a warning through `warn`) and every call does nothing, so training never depends
on it; so does a folder that cannot be created. A value that is None (no loss yet) is left out; NaN and inf are
written, as TensorBoard shows them.
"""
import importlib.util
import math
import warnings
from pathlib import Path


def tensorboard_installed() -> bool:
    """Whether the optional tensorboard package is there (without importing it)."""
    return importlib.util.find_spec("tensorboard") is not None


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
        try:
            self.writer = SummaryWriter(log_dir=str(logdir))
        except OSError as err:  # a folder that cannot be made: training goes on without its curves
            warn(f"no scalars logged to {logdir}: {err}")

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


class EpisodeScalars:
    """An AgentCore's finished episodes as TensorBoard scalars, x = the run's steps at the episode's end.

    crash_free_time (s) and its mean over the core's stats window, epsilon (for the next episode), loss (the
    episode's mean; left out for an episode without learning steps) and reward: the mean per-step reward of the
    episode under the reward the learner learns, from the core's running sums (AgentCore.reward_sums). The steps
    are the learned transitions (they go on across a resumed checkpoint); a greedy evaluation learns none, so
    there they are the transitions driven.
    """

    def __init__(self, logger: ScalarLogger, core):
        self.logger, self.core = logger, core
        self._reward_mark = self._reward_so_far()

    def _reward_so_far(self) -> tuple[float, int]:
        return self.core.reward_sums[self.core.config.reward], self.core.scored_steps

    def episode_ended(self) -> None:
        if not self.logger.enabled:
            return
        s = self.core.stats()
        (total, steps), (total_before, steps_before) = self._reward_so_far(), self._reward_mark
        self._reward_mark = (total, steps)
        reward = (total - total_before) / (steps - steps_before) if steps > steps_before else None
        self.logger.scalars(s.steps if self.core.learning else steps, crash_free_time=s.duration,
                            mean_crash_free_time=s.mean_duration, epsilon=s.epsilon,
                            loss=None if math.isnan(s.loss) else s.loss, reward=reward)

    def close(self) -> None:
        self.logger.close()
