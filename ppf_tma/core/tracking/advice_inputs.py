"""Leg advice from a :class:`~ppf_tma.core.tracking.Tracker`: its contacts' latest solutions
and its newest odometry as the inputs of :func:`ppf_tma.core.advice.advise`.

The one place the ``tracker`` node's ``~/advise_leg`` service, ``ppf-tma advise`` and the sim's
``ownship_mode: advised`` (a simulation tracked up to the time of the advice:
:mod:`ppf_tma.interface.simulated_advice`) turn a tracker into advice, so all three give the
same answer for the same bearings.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ppf_tma.core.advice import Advice, advise
from ppf_tma.core.advice_legs import LegRequest, OwnshipNow
from ppf_tma.core.advice_scores import ContactSolution
from ppf_tma.core.tracking.tracker import Tracker


def contact_solutions(
    tracker: Tracker, contact_ids: Sequence[str] = (), default_interval_s: float = 0.0
) -> tuple[list[ContactSolution], list[tuple[str, str]]]:
    """The contacts' latest solutions, and why some could not be used.

    A contact's scan interval is the median interval of its recent bearings; its bearing
    information is the tracker's likelihood model's
    (:meth:`~ppf_tma.core.noise.NoiseModel.information`) at the sigma of its latest bearing.

    :param tracker: the tracker.
    :param contact_ids: the contacts to use (empty: every contact with an estimate).
    :param default_interval_s: the scan interval of a contact with one bearing (0: such a
        contact is skipped).
    :returns: the solutions and ``(contact_id, why)`` of the contacts skipped.
    """
    cfg = tracker.config
    model = cfg.filter_config().likelihood_model
    default_sigma = math.radians(cfg.bearing_sigma_deg)
    latest = tracker.latest_outputs()
    wanted = list(contact_ids) or list(latest)
    solutions, skipped = [], []
    for cid in wanted:
        output = latest.get(cid)
        if output is None:
            skipped.append((cid, "no estimate yet"))
            continue
        if not output.valid:
            skipped.append((cid, f"estimate not valid ({output.status})"))
            continue
        recent = tracker.recent_scans(cid)
        intervals = np.diff([s.time_s for s in recent])
        interval = float(np.median(intervals)) if intervals.size else default_interval_s
        if not interval > 0.0:
            skipped.append((cid, "one bearing only: its scan interval is unknown"))
            continue
        sigma = recent[-1].sigma_rad if recent and recent[-1].sigma_rad else default_sigma
        solutions.append(
            ContactSolution(
                cid,
                output.time_s,
                np.asarray(output.state, dtype=np.float64),
                np.asarray(output.covariance, dtype=np.float64),
                interval,
                model.information(sigma),
            )
        )
    return solutions, skipped


def ownship_now(tracker: Tracker, now_s: float | None = None) -> OwnshipNow:
    """The ownship at *now_s* (default: the newest odometry's stamp), interpolated or
    extrapolated by the odometry buffer.

    :param tracker: the tracker.
    :param now_s: the present time, s.
    :raises ValueError: without odometry at that time.
    """
    newest = tracker.odometry.newest_time
    if newest is None:
        raise ValueError("no odometry received yet")
    at = tracker.odometry.at(newest if now_s is None else now_s)
    if isinstance(at, str):
        raise ValueError(f"no ownship state at {now_s!r} s: {at}")
    return OwnshipNow(newest if now_s is None else float(now_s), np.asarray(at[0]))


def advise_tracker(
    tracker: Tracker,
    request: LegRequest | None = None,
    contact_ids: Sequence[str] = (),
    now_s: float | None = None,
) -> Advice:
    """Leg advice on the tracker's contacts (:func:`ppf_tma.core.advice.advise`).

    :param tracker: the tracker.
    :param request: what to advise on (default: :class:`LegRequest`'s defaults).
    :param contact_ids: the contacts to score (empty: every contact with an estimate).
    :param now_s: the present time (default: the newest odometry's stamp).
    :raises ValueError: without odometry, or with no contact to score (the reasons named).
    """
    ownship = ownship_now(tracker, now_s)
    solutions, skipped = contact_solutions(tracker, contact_ids)
    if not solutions:
        reasons = "; ".join(f"{cid}: {why}" for cid, why in skipped) or "no contact tracked"
        raise ValueError(f"no contact to advise on ({reasons})")
    advice = advise(solutions, ownship, request or LegRequest())
    if skipped:
        advice = Advice(
            advice.time_s,
            advice.end_s,
            advice.criterion,
            advice.contacts,
            advice.candidates,
            advice.skipped + tuple(skipped),
        )
    return advice
