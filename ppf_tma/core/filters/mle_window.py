"""The batch estimator's window (:mod:`~ppf_tma.core.filters.mle`): the solver's view of the
bearing history at a reference time, each run's bearings of its current leg and the range
prior where the run is still on its first leg."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.filters.config import PriorConfig
from ppf_tma.core.filters.mle_cost import GaussianPrior, RangePrior, Window
from ppf_tma.core.filters.mle_history import History
from ppf_tma.core.filters.mle_segments import Legs


def solver_window(
    history: History,
    t_ref: float,
    prior: GaussianPrior | None,
    rows: npt.NDArray[np.intp] | None,
    legs: Legs,
    prior_config: PriorConfig,
) -> Window:
    """The solver's view of the history at reference time ``t_ref`` (some runs' rows,
    repeated as given, or every run): each run's bearings of its current leg, the range
    prior where the run is on its first leg.

    :param history: the bearing history.
    :param t_ref: the reference time.
    :param prior: the window's Gaussian prior (None: none).
    :param rows: the runs' rows (None: every run).
    :param legs: each run's legs.
    :param prior_config: the first bearing's prior (the range prior's range and sigmas).
    """

    def pick(a: FloatArray) -> FloatArray:
        return a if rows is None else a[rows]

    range_prior = None
    if history.first_scan_time_s is not None:
        p = prior_config
        weight = legs.range_prior_weight
        range_prior = RangePrior(
            history.first_scan_time_s - t_ref,
            pick(history.own_x[:, 0]),
            pick(history.own_y[:, 0]),
            p.range_m,
            p.range_sigma_m,
            p.velocity_sigma_mps,
            None if weight.all() else pick(weight),
        )
    present = history.present
    if history.scans and (legs.start_s > history.times_s[0]).any():
        present = present * (history.times_s[None, :] >= legs.start_s[:, None])
    return Window(
        history.times_s - t_ref,
        history.inv_sigma,
        pick(history.sin_z),
        pick(history.cos_z),
        pick(history.own_x),
        pick(history.own_y),
        pick(present),
        range_prior,
        None if prior is None else (prior if rows is None else prior.take(rows)),
    )


def restart_starts(
    own_x: FloatArray, own_y: FloatArray, sin_z: FloatArray, cos_z: FloatArray, ranges: FloatArray
) -> FloatArray:
    """The starts of the restarts (:mod:`~ppf_tma.core.filters.mle`, *Restarts*): ``(n, M, 4)``
    a target at rest at each of the ``M`` ``ranges`` along each run's newest bearing.

    :param own_x: ``(n,)`` the ownship's east position at the newest bearing.
    :param own_y: ``(n,)`` its north position.
    :param sin_z: ``(n,)`` the newest bearing's sine (nautical: east over range).
    :param cos_z: ``(n,)`` its cosine.
    :param ranges: ``(M,)`` the restarts' ranges.
    """
    starts = np.zeros((own_x.shape[0], ranges.shape[0], 4))
    starts[..., 0] = own_x[:, None] + ranges[None, :] * sin_z[:, None]
    starts[..., 2] = own_y[:, None] + ranges[None, :] * cos_z[:, None]
    return starts


__all__ = ["restart_starts", "solver_window"]
