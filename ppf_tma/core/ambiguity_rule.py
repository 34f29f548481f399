"""When a towed array's mirror pair resolves: the rule that keeps one hypothesis and drops
its mirror (:func:`resolves`), the published leader until then (:func:`next_leader`), the
merged pair (:func:`same_contact`) and the rule replayed over a recorded pair
(:func:`replay`: one recording serves every threshold).  The pair itself is
:class:`~ppf_tma.core.ambiguity.MirrorPair`.

**Why a turn.**  While the array axis keeps its heading and the array moves along it, the
mirror of a constant-velocity contact about the array's track is a constant-velocity contact
that gives exactly the same cone angles: the two hypotheses are equally good whatever the
data, and any ratio is noise.  After a turn of the axis by ``d`` the mirror's true bearing
jumps by about ``2 d`` against its track, which no constant-velocity mirror explains.  So the
pair is **resolved** only when both

* the axis has turned: its heading (unwrapped) has spanned at least ``min_turn_rad`` over
  the contact's bearings (:attr:`~ppf_tma.core.ambiguity.MirrorPair.turn_rad`), an
  explicit guard: on a straight leg the pair never resolves, whatever its ratio; and
* ``|log_ratio| >= threshold_nats``, or the pair has **merged**: both hypotheses took the
  same side at the scan and their states are within :data:`MERGE_CHI2` of each other
  (:func:`same_contact`), and one leads by :data:`LEADER_HYSTERESIS_NATS`.  A contact near
  endfire at the turn (within about the turn's size of the axis) leaves both hypotheses near
  it: after the turn the mirror's cone angles are far from both, both read the contact's
  side and each filter's refit comes onto the same track, so the ratio stops growing (both
  explain the bearings) short of the threshold.  Then there is no mirror left to be wrong
  about: dropping either hypothesis drops a copy of the contact, and the more likely is
  kept.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ppf_tma.core.filters import Estimate

DEFAULT_THRESHOLD_NATS = 9.0
"""Log likelihood ratio (nats) at which a pair resolves: odds of about 8000 to 1 (measured
by ``ppf-tma towed-study``, docs/towed/report.md)."""
DEFAULT_MIN_TURN_DEG = 5.0
"""Turn of the array axis, degrees, before which a pair never resolves."""
LEADER_HYSTERESIS_NATS = 1.0
"""Lead in log likelihood ratio the other hypothesis needs to become the published one
before the pair resolves."""
MERGE_CHI2 = 13.28
"""Two hypotheses whose states differ by at most this squared Mahalanobis distance (under
the sum of their covariances; the 99 % point of chi-square with 4 degrees of freedom) are
one contact: a *merged* pair (module doc)."""


@dataclass(frozen=True)
class AmbiguityConfig:
    """When a pair resolves (module doc).

    :param threshold_nats: ``|log_ratio|`` needed, nats (> 0).
    :param min_turn_rad: the axis's heading span needed, radians (> 0).
    :param merge: also resolve a merged pair (False: by the ratio only, as a recording for
        :func:`replay` runs).
    """

    threshold_nats: float = DEFAULT_THRESHOLD_NATS
    min_turn_rad: float = math.radians(DEFAULT_MIN_TURN_DEG)
    merge: bool = True

    def __post_init__(self) -> None:
        for name in ("threshold_nats", "min_turn_rad"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"ambiguity {name} must be finite and > 0, got {value!r}")


def same_contact(
    sides: Sequence[int], estimates: Sequence[Estimate | None], chi2: float = MERGE_CHI2
) -> bool:
    """Whether two hypotheses are one contact: both took the same side at their last
    bearing and their states differ by at most *chi2* in squared Mahalanobis distance under
    the sum of their covariances.

    :param sides: the side each took.
    :param estimates: their estimates (None: dropped).
    :param chi2: the bound (:data:`MERGE_CHI2`).
    """
    a, b = estimates
    if a is None or b is None or sides[0] != sides[1]:
        return False
    if a.covariance is None or b.covariance is None:
        return False
    gap = np.asarray(a.state[0] - b.state[0], dtype=np.float64)
    total = np.asarray(a.covariance[0] + b.covariance[0], dtype=np.float64)
    try:
        distance = float(gap @ np.linalg.solve(total, gap))
    except np.linalg.LinAlgError:
        return False
    return math.isfinite(distance) and distance <= chi2


def resolves(
    log_ratio: float, turn_rad: float, config: AmbiguityConfig, merged: bool = False
) -> bool:
    """The resolution rule: the axis has turned ``min_turn_rad`` and either ``|log_ratio|``
    has reached ``threshold_nats`` or the pair has *merged* and one hypothesis leads by
    :data:`LEADER_HYSTERESIS_NATS` (with ``config.merge``; the module doc).

    :param log_ratio: the log likelihood ratio so far, nats.
    :param turn_rad: the axis's heading span so far, radians.
    :param config: the rule's numbers.
    :param merged: whether the two hypotheses are one contact (:func:`same_contact`).
    """
    if turn_rad < config.min_turn_rad:
        return False
    if abs(log_ratio) >= config.threshold_nats:
        return True
    return config.merge and merged and abs(log_ratio) >= LEADER_HYSTERESIS_NATS


def next_leader(leader: int, log_ratio: float, turned: bool) -> int:
    """The published hypothesis after a scan of an unresolved pair: unchanged until the axis
    has *turned*, then the other one when it leads by :data:`LEADER_HYSTERESIS_NATS`.

    :param leader: the published hypothesis before the scan.
    :param log_ratio: the log likelihood ratio after it.
    :param turned: whether the axis has turned ``min_turn_rad``.
    """
    if turned and leader == 0 and log_ratio < -LEADER_HYSTERESIS_NATS:
        return 1
    if turned and leader == 1 and log_ratio > LEADER_HYSTERESIS_NATS:
        return 0
    return leader


@dataclass(frozen=True)
class Replay:
    """A recorded pair's outcome under a resolution rule (:func:`replay`).

    :param resolved_scan: ``(R,)`` the scan index at which each run resolves (-1: never).
    :param winner: ``(R,)`` the hypothesis it resolves to (-1: never).
    :param leader: ``(R, K)`` the published hypothesis at every scan.
    """

    resolved_scan: npt.NDArray[np.int64]
    winner: npt.NDArray[np.int64]
    leader: npt.NDArray[np.int64]


def replay(
    log_ratio: npt.ArrayLike,
    turn_rad: npt.ArrayLike,
    config: AmbiguityConfig,
    merged: npt.ArrayLike | None = None,
) -> Replay:
    """What pairs would have published under *config*, from their recorded log likelihood
    ratios, turns and merges (the pairs run without resolving, both hypotheses to the end:
    ``merge`` False): the rule of :class:`~ppf_tma.core.ambiguity.MirrorPair` (:func:`resolves`,
    :func:`next_leader`), scan by scan.  Dropping the loser changes nothing of the winner's
    filter, so a replay is what the pair would have done; one recording serves every
    threshold.

    :param log_ratio: ``(R, K)`` the ratio after each scan (NaN: a scan before the first).
    :param turn_rad: ``(R, K)`` the axis's span after each scan.
    :param config: the rule.
    :param merged: ``(R, K)`` whether the pair was merged after each scan (None: never).
    """
    ratio = np.asarray(log_ratio, dtype=np.float64)
    turn = np.asarray(turn_rad, dtype=np.float64)
    joined = (
        np.zeros(ratio.shape, dtype=bool) if merged is None else np.asarray(merged, dtype=bool)
    )
    runs, scans = ratio.shape
    resolved = np.full(runs, -1, dtype=np.int64)
    winner = np.full(runs, -1, dtype=np.int64)
    leader = np.zeros((runs, scans), dtype=np.int64)
    for r in range(runs):
        current = 0
        for k in range(scans):
            if resolved[r] < 0:
                turned = bool(turn[r, k] >= config.min_turn_rad)
                current = next_leader(current, float(ratio[r, k]), turned)
                if resolves(float(ratio[r, k]), float(turn[r, k]), config, bool(joined[r, k])):
                    resolved[r], winner[r] = k, 0 if ratio[r, k] > 0.0 else 1
                    current = int(winner[r])
            leader[r, k] = current
    return Replay(resolved, winner, leader)
