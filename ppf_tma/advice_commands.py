"""``ppf-tma advise``: leg advice on a preset (no ROS).  The ownship follows the preset until
``--at-s``, the shipped tracker (or ``--params``') runs on the simulated bearings
(:func:`~ppf_tma.interface.simulated_advice.track_simulation`) and the candidate legs are
ranked (:func:`~ppf_tma.core.tracking.advice_inputs.advise_tracker`)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ppf_tma.argtypes import (
    add_params_option,
    list_of,
    nonnegative_float,
    positive_float,
    positive_int,
)
from ppf_tma.command_options import add_scenario_options, write_json
from ppf_tma.core.advice_legs import CRITERIA, DEFAULT_COURSES, DEFAULT_TURN_RATE_DEG_S, LegRequest
from ppf_tma.core.models import GAUSSIAN_NOISE
from ppf_tma.core.quality import QUALITY_NAMES
from ppf_tma.core.sim_config import NOISES as NOISE_MODELS
from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import Simulation
from ppf_tma.core.tracking.advice_inputs import advise_tracker
from ppf_tma.interface.advice_fields import advice_json, advice_lines
from ppf_tma.interface.default_tracker import default_tracker_config
from ppf_tma.interface.simulated_advice import track_simulation
from ppf_tma.studies.results_file import finite_json


def register_advise(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``advise`` (:mod:`ppf_tma.commands` calls it, in ``--help``'s order).

    :param sub: the ``ppf-tma`` subparsers.
    """
    p = sub.add_parser(
        "advise",
        help="leg advice on a preset: the ownship follows it until --at-s, the shipped tracker "
        "runs on the bearings, the candidate legs are ranked",
    )
    add_scenario_options(p)
    p.add_argument(
        "--at-s", type=nonnegative_float, required=True, help="scenario time of the advice, s"
    )
    p.add_argument(
        "--horizon-s",
        type=positive_float,
        default=None,
        help="the legs' horizon, s (default: to the preset's last scan)",
    )
    p.add_argument(
        "--turn-rate",
        type=positive_float,
        default=DEFAULT_TURN_RATE_DEG_S,
        help=f"turn rate, deg/s (default {DEFAULT_TURN_RATE_DEG_S:g})",
    )
    p.add_argument(
        "--courses",
        type=positive_int,
        default=DEFAULT_COURSES,
        help=f"courses of the grid (default {DEFAULT_COURSES})",
    )
    p.add_argument("--criterion", choices=CRITERIA, default=CRITERIA[0])
    p.add_argument(
        "--contacts",
        type=list_of(str),
        default=["target"],
        help="contacts, 'id' or 'id:preset', as the sim's (default: target)",
    )
    p.add_argument("--noise", choices=NOISE_MODELS, default=GAUSSIAN_NOISE)
    p.add_argument("--seed", type=int, default=0, help="the sim's seed (default 0)")
    add_params_option(p, "tracker params file (default: the shipped config/tracker.yaml)")
    p.add_argument("--json", type=Path, help="write the advice as JSON")
    p.set_defaults(handler=cmd_advise)


def cmd_advise(args: argparse.Namespace) -> int:
    """``ppf-tma advise``: the ranked legs at ``--at-s`` of a preset."""
    sim = SimConfig(
        preset=args.preset,
        contacts=tuple(args.contacts),
        noise=args.noise,
        seed=args.seed,
        presets_file=str(args.presets_file or ""),
    )
    simulation = Simulation(sim)
    if not 0.0 < args.at_s < simulation.duration_s:
        raise ValueError(
            f"--at-s must be in (0, {simulation.duration_s:g}) s, the preset's scans, "
            f"got {args.at_s:g}"
        )
    config = default_tracker_config(args.params)
    horizon = args.horizon_s or simulation.duration_s - args.at_s
    request = LegRequest(
        horizon_s=horizon,
        turn_rate_deg_s=args.turn_rate,
        courses=args.courses,
        criterion=args.criterion,
    )
    origin = sim.stamp_origin_s
    tracker = track_simulation(simulation, args.at_s, config)
    advice = advise_tracker(tracker, request, now_s=origin + args.at_s)
    print(
        f"advice at {args.at_s:g} s on preset {args.preset!r} ({config.filter}+"
        f"{config.likelihood}, seed {args.seed}): horizon {horizon:g} s, turn "
        f"{args.turn_rate:g} deg/s, {args.courses} courses, ranked by {args.criterion}"
    )
    latest = tracker.latest_outputs()
    for cid in advice.contacts:
        out = latest[cid]
        print(
            f"  {cid}: range {out.range_m / 1e3:.2f} km +- {out.range_sigma_m / 1e3:.2f} km, "
            f"bearing {math.degrees(out.bearing_rad):.1f} deg, {QUALITY_NAMES[out.quality]}"
        )
    for cid, why in advice.skipped:
        print(f"  {cid}: skipped ({why})")
    print("\n".join(advice_lines(advice, origin)))
    best = advice.best.leg
    print(
        f"best: course {best.course_deg:.0f} deg, turn {best.turn_rate_deg_s:+.2f} deg/s "
        f"from {best.start_s - origin:.0f} s (predicted range sigma "
        f"{advice.best.range_sigma_m:.0f} m at {advice.end_s - origin:.0f} s)"
    )
    if args.json:
        data = advice_json(advice, origin)
        data.update(preset=args.preset, at_s=args.at_s, horizon_s=horizon, seed=args.seed)
        write_json(args.json, finite_json(data))
    return 0
