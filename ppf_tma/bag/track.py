"""``ppf-tma bag track``: run the tracker over a bag and write what was asked for; ``ppf-tma
plot``: the same run, drawn for the operator."""

from __future__ import annotations

import argparse

from ppf_tma.bag import report
from ppf_tma.bag.errors import BagError
from ppf_tma.bag.offline import (
    Log,
    TrackTopics,
    run_tracker,
    tracker_settings_from,
)
from ppf_tma.bag.reader import storage_of
from ppf_tma.bag.track_bag import write_track_bag
from ppf_tma.bag.track_options import TRACK_OVERRIDES
from ppf_tma.bag.writer import check_storage
from ppf_tma.core.advice_legs import LegRequest


def run_track_command(args: argparse.Namespace, log: Log) -> int:
    """``ppf-tma bag track`` (options: :mod:`ppf_tma.bag.commands`).

    :param args: the parsed options.
    :param log: where warnings go.
    :returns: 0.
    """
    given = {override.name: getattr(args, override.name) for override in TRACK_OVERRIDES}
    config, options = tracker_settings_from(args.params, args.filter, **given)
    in_storage = storage_of(args.bag)
    out_storage = check_storage(args.storage or in_storage)
    if args.out is not None and args.out.exists():
        raise BagError(f"{args.out}: already exists, not overwriting")
    inputs = TrackTopics(args.odom_topic, args.bearing_topic, args.truth_topic, args.fix_topic)
    result = run_tracker(args.bag, config, inputs, log, options)
    if not args.quiet:
        print(report.table(result))
    print(report.summary(result))
    if args.out is not None:
        written = write_track_bag(result, args.out, out_storage, args.bag)
        print(f"wrote {written} messages to {args.out} ({out_storage})")
    if args.csv is not None:
        report.write_csv(result, args.csv)
    if args.json is not None:
        report.write_json(result, args.json, args.bag)
    if args.plot is not None:
        report.plot(result, args.plot)
    return 0


def run_plot_command(args: argparse.Namespace, log: Log) -> int:
    """``ppf-tma plot`` (options: :mod:`ppf_tma.bag.commands`).

    :param args: the parsed options.
    :param log: where warnings go.
    :returns: 0.
    """
    config, options = tracker_settings_from(args.params, args.filter)
    inputs = TrackTopics(args.odom_topic, args.bearing_topic, args.truth_topic)
    result = run_tracker(args.bag, config, inputs, log, options)
    if not result.ownship:
        raise BagError(f"{args.bag}: no odometry the tracker could use")
    advice_from = None
    if args.advise_at_s is not None:
        until = result.ownship[0][0] + args.advise_at_s
        advice_from = run_tracker(args.bag, config, inputs, lambda text: None, options, until)
    request = LegRequest() if args.horizon_s is None else LegRequest(horizon_s=args.horizon_s)
    print(report.summary(result))
    print(f"wrote {report.plot(result, args.out, advice_from, request)}")
    return 0
