"""Leg advice: which ownship leg to steer next, scored by the Fisher information of the
bearings each candidate will bring.

A bearings-only solution is as good as the geometry: the range becomes observable only when
the ownship manoeuvres, and some manoeuvres are worth far more than others (the Monte Carlo
of docs/advice/report.md: on the paper's start, the final error of the default tracker ranges
from about 200 m to 3 km over twelve courses steered from 600 s).  The Fisher information of
the bearings a leg will bring is known before the ownship turns, from the current solution
(Le Cadre & Laurent-Michel 1999 optimise the ownship's manoeuvres on it; Oshman & Davidson
1999 on its determinant; Doğançay gives its closed forms for bearings-only geometries).

* **Candidates** (:func:`~ppf_tma.core.advice_legs.candidate_legs`): from ``start_s`` the ownship
  turns at ``turn_rate_deg_s`` the shorter way (starboard for a reversal) to each course of a grid
  of ``courses`` courses (``0, 360/n, ...`` degrees), then holds it to the end of the horizon
  ``start_s + horizon_s``; before ``start_s`` it holds its present course, at its present speed
  throughout (:func:`~ppf_tma.core.advice_legs.ownship_states`, the exact arcs of a constant-rate
  turn, as :class:`~ppf_tma.core.scenario.Ownship` integrates them).
* **Information** (:func:`~ppf_tma.core.advice_scores.leg_information`): the contact moves at
  constant velocity from its solution ``x_c`` (absolute, at the solution's time ``t_c``); a bearing
  at ``t_k`` of the contact's scan interval adds ``I (h_k F_k)^T (h_k F_k)`` to the information
  about ``x_c``, with ``h_k`` the bearing Jacobian ``[y, 0, -x, 0] / r^2`` at the predicted
  relative state, ``F_k = F(t_k - t_c)`` and ``I`` the bearing's Fisher information under the
  tracker's likelihood (:meth:`~ppf_tma.core.noise.NoiseModel.information`).  The current
  information is the inverse of the published covariance (what issue 19 makes honest), so ``J =
  P^-1 + sum_k I (h_k F_k)^T (h_k F_k)``: the recursion of :mod:`ppf_tma.core.crlb` without process
  noise, whose information at the end is ``F^-T J F^-1`` (the tests check them against each
  other).  More than :data:`~ppf_tma.core.advice_scores.MAX_PREDICTED_SCANS` scans (a 1-Hz sonar
  over 20 minutes) are summed on a coarser grid, each point's information scaled by the scans it
  stands for.
* **Criterion**: ``range_sigma`` (default), the predicted range sigma at the end of the horizon,
  ``sqrt(g^T F J^-1 F^T g)`` with ``g`` the range's gradient at the predicted end; ``det_fim``, the
  predicted ``log det J`` (D-optimality); ``position_error``, the predicted final position error,
  ``sqrt(tr(G J^-1 G^T))`` with ``G`` the position at the end (the expected error of an efficient
  estimator, what the study's final RMS measures); or ``rollout``, the same error found by
  refitting: each hypothesis's noise-free bearings along the leg are refitted by the batch
  estimator's cost and solver (:mod:`~ppf_tma.core.filters.mle_cost`,
  :mod:`~ppf_tma.core.filters.mle_solver`: Gaussian loss at the bearings' information, the present
  solution as its Gaussian prior, started from it), and the refit's error at the end squared plus
  the bearings' share of the bound, ``tr(G J^-1 I_leg J^-1 G^T)``, is the predicted squared error
  (:func:`~ppf_tma.core.advice_scores.rollout_bias`; in a linear-Gaussian problem, averaged over
  the cubature points, exactly ``tr(G J^-1 G^T)``: the rollout measures what the linearisation
  leaves out).  Every prediction but the rollout's is computed for every candidate; the request's
  criterion ranks them.
* **Hypotheses**: a solution before the first manoeuvre barely knows its range, and the
  information of a leg depends on it (``1 / r^2``).  With ``hypotheses = 3`` each contact is
  scored on the solution and the solution moved to ``r +- sqrt(3) sigma_r`` along its
  regression on the range (``x + P g (r' - r) / sigma_r^2``), weighted ``2/3, 1/6, 1/6`` (the
  three-point Gauss-Hermite rule); with ``hypotheses = 8`` on the spherical cubature rule's
  points ``x +- 2 L e_i`` of ``N(x, P)`` (``P = L L^T``, weights 1/8; Arasaratnam and Haykin
  2009); a hypothesis is kept at a fifth of the range at least.  ``range_sigma`` and
  ``det_fim`` take the weighted mean of ``log sigma_r^2`` (of ``log det J``),
  ``position_error`` and ``rollout`` of the squared error (an RMS, like the study's).  The
  default, ``hypotheses = 0``, is 1 (the solution alone) but for ``rollout`` 8 (on the
  solution alone a rollout has no bias to find).  Measured (``ppf-tma advise-study``,
  docs/advice/report.md; ``benchmarks/advice_criteria.py``): none of the criteria or
  hypothesis sets ranks the legs as the tracker flies them better than ``range_sigma`` on
  the solution, which stays the default; ``rollout`` costs tens of milliseconds a contact.
* **Several contacts**: a leg is as good as its worst contact: the largest predicted range
  sigma or position error, the smallest ``log det J``.
* **Safety**: a leg that brings the ownship closer than ``min_range_m`` to a contact's
  predicted track is ranked after every other (it is listed, marked ``too_close``).

Everything is vectorised over contacts, hypotheses, candidates and scans: one advice for 12
candidates and 3 contacts is a few milliseconds (``ppf-tma bench --advice``), with
``rollout`` 20-60 ms of CPU (``--criterion rollout``; above the 50-ms goal at 1-Hz scans:
an option, not the default).

The candidate legs and the ownship along them are in :mod:`~ppf_tma.core.advice_legs`, one
contact's scores in :mod:`~ppf_tma.core.advice_scores`; this module ranks the legs over the
contacts (:func:`advise`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ppf_tma.core.advice_legs import Leg, LegRequest, OwnshipNow, candidate_legs
from ppf_tma.core.advice_scores import ContactSolution, score_contact


@dataclass(frozen=True)
class ScoredLeg:
    """A leg and what it is predicted to bring.

    :param leg: the leg.
    :param range_sigma_m: the worst contact's predicted range sigma at the horizon, m.
    :param log_det_fim: the worst contact's predicted ``log det J``.
    :param position_error_m: the worst contact's predicted final position error (RMS over
        the hypotheses), m: the position bound's, or the rollout's with ``rollout``.
    :param contact_range_sigma_m: each contact's predicted range sigma, m (advice order).
    :param min_range_m: the closest the leg comes to a contact's predicted track, m.
    :param too_close: whether that is below the request's ``min_range_m``.
    """

    leg: Leg
    range_sigma_m: float
    log_det_fim: float
    position_error_m: float
    contact_range_sigma_m: tuple[float, ...]
    min_range_m: float
    too_close: bool


@dataclass(frozen=True)
class Advice:
    """The ranked legs (best first).

    :param time_s: the present time, s.
    :param end_s: the end of the horizon, s.
    :param criterion: what ranked them.
    :param contacts: the contacts scored, in the order of the per-contact sigmas.
    :param candidates: the scored legs, best first.
    :param skipped: ``(contact_id, why)`` of the contacts that could not be scored.
    """

    time_s: float
    end_s: float
    criterion: str
    contacts: tuple[str, ...]
    candidates: tuple[ScoredLeg, ...]
    skipped: tuple[tuple[str, str], ...] = ()

    @property
    def best(self) -> ScoredLeg:
        """The best leg."""
        return self.candidates[0]


def advise(
    solutions: Sequence[ContactSolution],
    ownship: OwnshipNow,
    request: LegRequest | None = None,
) -> Advice:
    """Score the request's legs on every contact and rank them (module doc).

    :param solutions: the contacts' solutions (one that cannot be scored is skipped, with why).
    :param ownship: the ownship now.
    :param request: what to advise on (default: :class:`~ppf_tma.core.advice_legs.LegRequest`'s
        defaults).
    :raises ValueError: when no contact can be scored.
    """
    request = request or LegRequest()
    legs = candidate_legs(ownship, request)
    end_s = ownship.time_s + request.start_delay_s + request.horizon_s
    rollout = request.ranking.rollout
    sigmas, dets, errors, closest, used, skipped = [], [], [], [], [], []
    for solution in solutions:
        try:
            scores = score_contact(
                solution, ownship, legs, end_s, request.hypothesis_count, rollout=rollout
            )
        except ValueError as exc:
            skipped.append((solution.contact_id, str(exc)))
            continue
        sigmas.append(scores.range_sigma_m)
        dets.append(scores.mean_log_det)
        errors.append(scores.position_error_m)
        closest.append(scores.closest_m)
        used.append(solution.contact_id)
    if not used:
        reasons = "; ".join(f"{cid}: {why}" for cid, why in skipped) or "no contact"
        raise ValueError(f"no contact to advise on ({reasons})")
    sigma = np.array(sigmas)  # (J, C)
    worst_sigma, worst_det = sigma.max(axis=0), np.array(dets).min(axis=0)
    worst_error = np.array(errors).max(axis=0)
    nearest = np.array(closest).min(axis=0)
    too_close = nearest < request.min_range_m
    key = request.ranking.key(worst_sigma, worst_det, worst_error)
    order = np.lexsort((key, too_close))
    scored = tuple(
        ScoredLeg(
            legs[i],
            float(worst_sigma[i]),
            float(worst_det[i]),
            float(worst_error[i]),
            tuple(float(v) for v in sigma[:, i]),
            float(nearest[i]),
            bool(too_close[i]),
        )
        for i in order
    )
    return Advice(ownship.time_s, end_s, request.criterion, tuple(used), scored, tuple(skipped))
