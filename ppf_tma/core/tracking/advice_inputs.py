"""Leg advice from a :class:`~ppf_tma.core.tracking.Tracker`: its contacts' latest solutions
and its newest odometry as the inputs of :func:`ppf_tma.core.advice.advise`; and from a
simulation, tracked up to the time of the advice.

The one place the ``tracker`` node's ``~/advise_leg`` service, ``ppf-tma advise`` and the sim's
``ownship_mode: advised`` turn a tracker into advice, so all three give the same answer for
the same bearings.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ppf_tma.core.advice import (
    Advice,
    ContactSolution,
    LegRequest,
    OwnshipNow,
    advise,
    leg_ownship,
    turn_to,
)
from ppf_tma.core.scenario import Ownship
from ppf_tma.core.simulation import BearingEvent, OdometryEvent, Simulation
from ppf_tma.core.tracking.config import TrackerConfig
from ppf_tma.core.tracking.inputs import BearingInput, OdometrySample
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


def track_simulation(
    simulation: Simulation, until_s: float, config: TrackerConfig, cycle: int = 0
) -> Tracker:
    """A tracker fed the simulation's odometry and bearings up to scenario time *until_s*
    (included), in the order the sim publishes them.

    :param simulation: the simulation.
    :param until_s: the last scenario time fed, s.
    :param config: the tracker's configuration.
    :param cycle: the loop cycle.
    """
    tracker = Tracker(config)
    limit = simulation.config.stamp_origin_s + cycle * simulation.period_s + until_s
    for event in simulation.events(cycle):
        if event.time_s > limit + 1e-9:
            break
        if isinstance(event, OdometryEvent):
            tracker.add_odometry(OdometrySample(event.time_s, event.ownship, event.heading_rad))
        elif isinstance(event, BearingEvent):
            bearing = BearingInput(
                event.time_s, event.contact_id, event.bearing_rad, event.sigma_rad, event.reference
            )
            tracker.process_bearing(bearing)
    return tracker


def simulation_request(simulation: Simulation) -> LegRequest:
    """The leg request of a simulation's ``advise_*`` settings (``advise_horizon_s`` 0: to
    the last scan).

    :param simulation: the simulation.
    """
    cfg = simulation.config
    horizon = cfg.advise_horizon_s or simulation.duration_s - cfg.advise_at_s
    return LegRequest(
        horizon_s=horizon,
        turn_rate_deg_s=cfg.advise_turn_rate_deg_s,
        courses=cfg.advise_courses,
    )


def advise_simulation(
    simulation: Simulation,
    config: TrackerConfig,
    at_s: float | None = None,
    request: LegRequest | None = None,
    cycle: int = 0,
) -> Advice:
    """Leg advice at scenario time *at_s* of a simulation: its ownship (the preset's) to
    there, a tracker of *config* on its bearings up to there, advice on every contact.

    :param simulation: the simulation.
    :param config: the tracker's configuration (the shipped one, for the sim and the CLI).
    :param at_s: when, s (default: the simulation's ``advise_at_s``).
    :param request: what to advise on (default: :func:`simulation_request`).
    :param cycle: the loop cycle.
    :raises ValueError: when no contact can be scored.
    """
    at = simulation.config.advise_at_s if at_s is None else at_s
    tracker = track_simulation(simulation, at, config, cycle)
    now = simulation.config.stamp_origin_s + cycle * simulation.period_s + at
    return advise_tracker(tracker, request or simulation_request(simulation), now_s=now)


def flown_ownship(simulation: Simulation, course_rad: float, rate_rad_s: float) -> Ownship:
    """The simulation's ownship flying a leg from its ``advise_at_s``: the turn at the signed
    *rate_rad_s* to *course_rad* (the way the advice turned), then that course.

    :param simulation: the simulation (its preset's ownship until ``advise_at_s``).
    :param course_rad: the leg's course, nautical.
    :param rate_rad_s: its signed turn rate (positive to starboard).
    """
    at = simulation.config.advise_at_s
    preset = simulation.scenario.ownship
    now = OwnshipNow(at, preset.state(np.array([at]))[0])
    return leg_ownship(preset, turn_to(now, course_rad, rate_rad_s, at))


def advised_simulation(
    simulation: Simulation, config: TrackerConfig, cycle: int = 0
) -> tuple[Simulation, Advice | None]:
    """The simulation its ``ownship_mode`` says: itself (``preset``), or with the ownship
    flying the best leg of its own advice from ``advise_at_s`` (``advised``: a tracker of
    *config* on its bearings up to then, :func:`advise_simulation`), and that advice.

    :param simulation: the simulation.
    :param config: the tracker's configuration (the shipped one).
    :param cycle: the loop cycle.
    :raises ValueError: when the advice has no contact to score.
    """
    if simulation.config.ownship_mode != "advised":
        return simulation, None
    advice = advise_simulation(simulation, config, cycle=cycle)
    leg = advice.best.leg
    ownship = flown_ownship(simulation, leg.course_rad, leg.turn_rate_rad_s)
    return simulation.with_ownship(ownship), advice
