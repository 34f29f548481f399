"""Intervals for Monte Carlo figures: binomial (Wilson) and bootstrap, and the NEES.

Every interval is a 95 % interval unless told otherwise.  Bootstrap intervals take an explicit
generator, so a study's intervals are the same numbers on every rerun.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.models import STATE_DIM

BOOTSTRAP_RESAMPLES = 1000
"""Resamples of a bootstrap interval."""


def wilson_interval(successes: int, trials: int, level: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion, as fractions in ``[0, 1]``.

    Unlike the normal approximation it stays inside ``[0, 1]`` and is informative at 0 and
    ``trials`` successes (e.g. 0 of 200 gives ``[0, 0.019]``).  Computed by scipy
    (``binomtest(k, n).proportion_ci(method="wilson")``, Newcombe 1998 eq. 3), clipped to
    ``[0, 1]``.

    :param successes: number of successes ``k``.
    :param trials: number of trials ``n`` (>= 1).
    :param level: coverage of the two-sided interval.
    :raises ValueError: for counts outside ``0 <= k <= n, n >= 1``.
    """
    from scipy.stats import binomtest  # scipy.stats is slow to import; only reports need it

    if trials < 1 or not 0 <= successes <= trials:
        raise ValueError(
            f"need 0 <= successes <= trials and trials >= 1, got {successes}/{trials}"
        )
    ci = binomtest(successes, trials).proportion_ci(confidence_level=level, method="wilson")
    return max(0.0, float(ci.low)), min(1.0, float(ci.high))


def bootstrap_interval(
    values: npt.ArrayLike,
    statistic: Callable[[FloatArray], float],
    rng: np.random.Generator,
    resamples: int = BOOTSTRAP_RESAMPLES,
    level: float = 0.95,
) -> tuple[float, float]:
    """Percentile bootstrap interval of *statistic* over the runs (first axis) of *values*.

    :param values: per-run values ``(R, ...)``.
    :param statistic: maps a resample ``(R, ...)`` to a number.
    :param rng: the bootstrap's generator.
    :param resamples: number of resamples.
    :param level: coverage of the interval.
    :returns: ``(low, high)``; ``(nan, nan)`` without values.
    """
    data = np.asarray(values, dtype=np.float64)
    if data.shape[0] == 0:
        return math.nan, math.nan
    picks = rng.integers(0, data.shape[0], size=(resamples, data.shape[0]))
    stats = np.array([statistic(data[idx]) for idx in picks])
    tail = 100.0 * (1.0 - level) / 2.0
    low, high = np.percentile(stats, [tail, 100.0 - tail])
    return float(low), float(high)


def nees(estimate: npt.ArrayLike, covariance: npt.ArrayLike, truth: npt.ArrayLike) -> FloatArray:
    """Normalised estimation error squared ``e^T P^-1 e`` of 4-d states.

    A consistent filter's NEES is chi-square with 4 degrees of freedom (mean 4).  Computed per
    row with a solve; a singular covariance gives ``inf``.

    :param estimate: estimated states ``(R, 4)``.
    :param covariance: their covariances ``(R, 4, 4)``.
    :param truth: true states ``(R, 4)``.
    :returns: ``(R,)``.
    """
    e = np.asarray(estimate, dtype=np.float64) - np.asarray(truth, dtype=np.float64)
    cov = np.asarray(covariance, dtype=np.float64)
    try:  # LAPACK solves each 4x4 system on its own: a row does not depend on the batch
        solved = np.linalg.solve(cov, e[..., None])[..., 0]
    except np.linalg.LinAlgError:
        return np.array([_one_nees(e[r], cov[r]) for r in range(e.shape[0])])
    return np.asarray((e * solved).sum(axis=-1))


def _one_nees(error: FloatArray, covariance: FloatArray) -> float:
    try:
        return float(error @ np.linalg.solve(covariance, error))
    except np.linalg.LinAlgError:
        return math.inf


def chi2_band(runs: int, dof: int = STATE_DIM, level: float = 0.95) -> tuple[float, float]:
    """Where the mean NEES of *runs* consistent runs falls with probability *level*.

    The sum of ``runs`` independent chi-square(dof) values is chi-square(``runs * dof``).

    :param runs: number of runs averaged.
    :param dof: state dimension.
    :param level: coverage.
    """
    from scipy.stats import chi2  # scipy.stats is slow to import; only reports need it

    tail = (1.0 - level) / 2.0
    total = runs * dof
    return float(chi2.ppf(tail, total) / runs), float(chi2.ppf(1.0 - tail, total) / runs)
