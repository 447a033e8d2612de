"""Summaries of a metric over seeds: mean with a 95 % bootstrap confidence interval, interquartile mean.

"Deep RL at the Edge of the Statistical Precipice" (Agarwal et al., 2021) asks for interval estimates
over runs and the interquartile mean (IQM: the mean of the middle 50 % of the runs). Its `rliable`
package computes both with scipy underneath: IQM is scipy.stats.trim_mean(x, 0.25), and its
stratified bootstrap is, for the one task a configuration is here, the plain percentile bootstrap
of scipy.stats.bootstrap. So this module calls scipy directly rather than adding rliable and its
dependencies. Written by hand (scipy has no answer for them): samples of fewer than two values (no
interval), samples whose values are all equal (scipy warns and returns NaN; the interval is the value),
and time to competence, a metric that some seeds never reach (a lower bound then, see below).

No ROS, no simulator: numbers in, numbers out.
"""
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats as sps

CONFIDENCE = 0.95
RESAMPLES = 10_000
# Fixed: the same sample always gets the same interval (results files are compared and committed).
BOOTSTRAP_SEED = 12345
# Percentile intervals, as rliable's: BCa is unstable for ten values with ties (ceilings of capped metrics).
METHOD = "percentile"


@dataclass(frozen=True)
class Estimate:
    """A metric over n seeds: mean and its bootstrap interval, IQM and its interval, the spread."""

    n: int
    mean: float
    low: float  # 95 % bootstrap interval of the mean
    high: float
    iqm: float
    iqm_low: float
    iqm_high: float
    std: float
    min: float
    max: float

    def as_dict(self) -> dict:
        return asdict(self)

    def above(self, value: float) -> bool:
        """The whole interval of the mean is above `value` (what "beats" means in the tables)."""
        return not math.isnan(self.low) and self.low > value


def iqm(values: Sequence[float]) -> float:
    """Interquartile mean: 25 % trimmed from each end (rliable's definition)."""
    return float(sps.trim_mean(np.asarray(values, dtype=float), 0.25))


def bootstrap_ci(values: Sequence[float], statistic=np.mean, confidence: float = CONFIDENCE,
                 resamples: int = RESAMPLES, seed: int = BOOTSTRAP_SEED) -> tuple[float, float]:
    """The percentile bootstrap interval of `statistic` of `values` (NaN, NaN for fewer than two values)."""
    x = np.asarray(values, dtype=float)
    if x.size < 2 or np.isnan(x).any():
        return math.nan, math.nan
    if np.all(x == x[0]):  # every resample is the sample: the interval is the value (scipy: NaN and a warning)
        return float(x[0]), float(x[0])
    result = sps.bootstrap((x,), lambda s, axis: statistic(s, axis=axis), confidence_level=confidence,
                           n_resamples=resamples, method=METHOD, vectorized=True, rng=np.random.default_rng(seed))
    return float(result.confidence_interval.low), float(result.confidence_interval.high)


def _trim_mean(s, axis):
    return sps.trim_mean(s, 0.25, axis=axis)


def estimate(values: Sequence[float]) -> Estimate:
    """Mean, IQM and their 95 % bootstrap intervals of one metric over seeds (NaN values are refused)."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        nan = math.nan
        return Estimate(0, nan, nan, nan, nan, nan, nan, nan, nan, nan)
    if np.isnan(x).any():
        raise ValueError(f"a metric over seeds has NaN values: {list(values)}")
    low, high = bootstrap_ci(x, np.mean)
    iqm_low, iqm_high = bootstrap_ci(x, _trim_mean)
    std = float(np.std(x, ddof=1)) if x.size > 1 else math.nan
    return Estimate(int(x.size), float(np.mean(x)), low, high, iqm(x), iqm_low, iqm_high, std,
                    float(np.min(x)), float(np.max(x)))


@dataclass(frozen=True)
class Competence:
    """Time to competence over seeds: how many reached it and, over all seeds, its estimate.

    A seed that never reached it counts with its whole training length, so when some did not, the
    estimate is a lower bound (`bounded`); when none did it is "not reached".
    """

    reached: int
    n: int
    estimate: Estimate | None  # None: no seed reached it

    @property
    def bounded(self) -> bool:
        return 0 < self.reached < self.n

    def as_dict(self) -> dict:
        return {"reached": self.reached, "n": self.n, "lower_bound": self.bounded,
                "estimate": self.estimate.as_dict() if self.estimate else None}


def competence(times: Sequence[float | None], budgets: Sequence[float]) -> Competence:
    """`times[i]`: seed i's time to competence, None if never reached within its training `budgets[i]`."""
    if len(times) != len(budgets):
        raise ValueError("one budget per seed")
    reached = sum(t is not None for t in times)
    if reached == 0:
        return Competence(0, len(times), None)
    counted = [b if t is None else t for t, b in zip(times, budgets, strict=True)]
    return Competence(reached, len(times), estimate(counted))


def format_estimate(e: Estimate | None, digits: int = 2) -> str:
    """'27.54 ± 0.61 [26.93, 28.15]': the mean, the half-width of its interval, the interval."""
    if e is None or e.n == 0 or math.isnan(e.mean):
        return "-"
    if math.isnan(e.low):
        return f"{e.mean:.{digits}f} (one seed, no interval)"
    half = max(e.mean - e.low, e.high - e.mean)
    return f"{e.mean:.{digits}f} ± {half:.{digits}f} [{e.low:.{digits}f}, {e.high:.{digits}f}]"
