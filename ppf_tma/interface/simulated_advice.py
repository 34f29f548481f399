"""Leg advice of a simulation: its odometry and bearings fed to a tracker up to the time of
the advice, in the order the sim publishes them and through the wait a tracker's feed has for
odometry (:class:`~ppf_tma.interface.waiting.OdometryHold`), then
:func:`~ppf_tma.core.tracking.advice_inputs.advise_tracker`; and the simulation whose ownship
flies the advised leg (the sim's ``ownship_mode: advised``, ``ppf-tma advise``, ``bag
record-sim``).
"""

from __future__ import annotations

import numpy as np

from ppf_tma.core.advice import Advice
from ppf_tma.core.advice_legs import LegRequest, OwnshipNow, leg_ownship, turn_to
from ppf_tma.core.scenario import Ownship
from ppf_tma.core.simulation import BearingEvent, OdometryEvent, Simulation
from ppf_tma.core.tracking import BearingInput, OdometrySample, Tracker, TrackerConfig
from ppf_tma.core.tracking.advice_inputs import advise_tracker
from ppf_tma.interface.waiting import OdometryHold


def track_simulation(
    simulation: Simulation, until_s: float, config: TrackerConfig, cycle: int = 0
) -> Tracker:
    """A tracker fed the simulation's odometry and bearings up to scenario time *until_s*
    (included), in the order the sim publishes them; a bearing that comes before the
    odometry of its stamp waits for it (:class:`~ppf_tma.interface.waiting.OdometryHold`).

    :param simulation: the simulation.
    :param until_s: the last scenario time fed, s.
    :param config: the tracker's configuration.
    :param cycle: the loop cycle.
    """
    tracker = Tracker(config)
    feed = OdometryHold(tracker)
    limit = simulation.config.stamp_origin_s + cycle * simulation.period_s + until_s
    for event in simulation.events(cycle):
        if event.time_s > limit + 1e-9:
            break
        if isinstance(event, OdometryEvent):
            feed.odometry(OdometrySample(event.time_s, event.ownship, event.heading_rad))
        elif isinstance(event, BearingEvent):
            bearing = BearingInput(
                event.time_s, event.contact_id, event.bearing_rad, event.sigma_rad, event.reference
            )
            feed.bearing(bearing)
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
