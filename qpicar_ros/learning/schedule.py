"""Decaying epsilon-greedy exploration (report): epsilon falls linearly per episode to a floor."""
from dataclasses import dataclass


@dataclass(frozen=True)
class EpsilonSchedule:
    start: float = 0.7
    decay: float = 0.005  # subtracted after every episode (epoch)
    floor: float = 0.005

    def __post_init__(self):
        if not 0.0 <= self.floor <= self.start <= 1.0:
            raise ValueError(f"need 0 <= floor <= start <= 1, got floor={self.floor}, start={self.start}")
        if self.decay < 0.0:
            raise ValueError(f"decay must be >= 0, got {self.decay}")

    def value(self, episodes_done: int) -> float:
        """Epsilon during the episode that follows `episodes_done` finished episodes."""
        return max(self.floor, self.start - self.decay * episodes_done)
