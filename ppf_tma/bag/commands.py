"""``ppf-tma bag …``: record-sim, play, record, track, info, compare.

Importing this module is cheap: the handlers import the modules that need rosbags or rclpy
(the ``bag`` and ``ros`` packages) when they run, so that ``ppf-tma --help`` starts fast and
works without them.  Every handler returns an exit status; a problem with a bag or an option
is one line on stderr (``ppf-tma bag <command>: error: …``) and status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import functools
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ppf_tma.argtypes import (
    add_params_option,
    add_rtol_option,
    nonnegative_float,
    positive_float,
)
from ppf_tma.bag.track_options import TRACK_OVERRIDES
from ppf_tma.core.filters import FILTERS
from ppf_tma.core.filters.config import LIKELIHOODS
from ppf_tma.core.sim_config import REFERENCE_NAMES
from ppf_tma.core.spelling import SPELLING_HELP
from ppf_tma.core.tolerance import BAG_RTOL
from ppf_tma.interface import topics
from ppf_tma.interface.dds_io import (
    LOOPBACK_PROFILE,
    PROFILE_VARIABLES,
    PlayOptions,
    RosIoError,
    require_loopback,
    use_loopback_profile,
)

Handler = Callable[[argparse.Namespace], int]
STORAGE_CHOICES = "mcap | sqlite3"


def warn(text: str) -> None:
    """Print a warning or progress line on stderr."""
    print(text, file=sys.stderr, flush=True)


def _guarded(name: str, func: Handler, command: str = "bag ") -> Handler:
    """Run *func*; turn the expected errors into one stderr line and status 2."""

    @functools.wraps(func)
    def run(args: argparse.Namespace) -> int:
        from ppf_tma.bag.errors import BagError, one_line  # lazy: start-up time (rosbags)

        try:
            return func(args)
        except (BagError, RosIoError, ValueError, OSError) as exc:
            print(f"ppf-tma {command}{name}: error: {one_line(exc)}", file=sys.stderr, flush=True)
            return 2
        except KeyboardInterrupt:
            print(f"ppf-tma {command}{name}: interrupted", file=sys.stderr, flush=True)
            return 130

    return run


def _add(sub: Any, name: str, help_text: str, func: Handler) -> argparse.ArgumentParser:
    parser: argparse.ArgumentParser = sub.add_parser(name, help=help_text, description=help_text)
    parser.set_defaults(handler=_guarded(name, func))
    return parser


def register(subparsers: Any) -> None:
    """Add ``bag`` and its subcommands.

    :param subparsers: the ``ppf-tma`` subparsers.
    """
    bag = subparsers.add_parser(
        "bag", help="ROS 2 bags: record-sim, play, record, track, info, compare"
    )
    sub = bag.add_subparsers(dest="bag_command", required=True, metavar="BAG_COMMAND")
    _register_record_sim(sub)
    _register_play(sub)
    _register_record(sub)
    _register_track(sub)
    _register_info(sub)
    _register_compare(sub)
    _register_plot(subparsers)


def _register_plot(subparsers: Any) -> None:
    text = (
        "the operator's plot of a bag: the tracker runs on its odometry and bearings (as bag "
        "track); ownship, bearings, estimates with their quality-coloured ellipses, the leg "
        "advice, and the bearing residuals and range sigmas over time"
    )
    p: argparse.ArgumentParser = subparsers.add_parser("plot", help=text, description=text)
    p.set_defaults(handler=_guarded("plot", cmd_plot, command=""))
    p.add_argument("bag", type=Path, help="bag directory or .mcap/.db3 file")
    p.add_argument("--out", type=Path, default=Path("plot.png"), help="PNG (default plot.png)")
    p.add_argument(
        "--advise-at-s",
        type=nonnegative_float,
        default=None,
        help="the leg advice at this many seconds after the first odometry (default: at the "
        "end of the bag)",
    )
    p.add_argument(
        "--horizon-s", type=positive_float, default=None, help="the legs' horizon, s (1200)"
    )
    add_params_option(p, "tracker params file")
    p.add_argument(
        "--filter", default=None, help="the tracker's filter spelling (as bag track --filter)"
    )
    p.add_argument("--odom-topic", default=topics.absolute(topics.OWNSHIP_ODOM_TOPIC))
    p.add_argument("--bearing-topic", default=topics.absolute(topics.BEARING_TOPIC))
    p.add_argument("--truth-topic", default=topics.absolute(topics.TRUTH_TOPIC))


def _register_record_sim(sub: Any) -> None:
    p = _add(
        sub,
        "record-sim",
        "write what the sim node publishes into a bag, without ROS",
        cmd_record_sim,
    )
    p.add_argument("--out", type=Path, required=True, help="bag directory to create")
    p.add_argument("--preset", default=None, help="scenario preset (default: paper)")
    p.add_argument(
        "--presets-file", default=None, help="TOML file of presets (default: the package's)"
    )
    p.add_argument(
        "--target-turns",
        type=float,
        nargs="+",
        default=None,
        metavar="X",
        help="every contact's target turns instead of its preset's: START_S END_S RATE_DEG_S "
        "triples (the sim's target_turns)",
    )
    p.add_argument("--noise", default=None, help="gaussian | student-t (default: gaussian)")
    p.add_argument(
        "--nu", type=positive_float, default=None, help="Student-t degrees of freedom (default: 3)"
    )
    p.add_argument(
        "--ownship-mode",
        default=None,
        help="preset | advised: the ownship flies the best leg of the leg advice from "
        "--advise-at-s (default: preset)",
    )
    p.add_argument(
        "--advise-at-s",
        type=positive_float,
        default=None,
        help="scenario time of the advice, s (with --ownship-mode advised; default: 600)",
    )
    p.add_argument(
        "--sigma-deg",
        type=positive_float,
        default=None,
        help="bearing sigma/scale, degrees (default: the preset's)",
    )
    p.add_argument("--seed", type=int, default=None, help="seed (default: 0)")
    p.add_argument(
        "--contacts",
        nargs="+",
        default=None,
        metavar="ID[:PRESET]",
        help="contacts (default: target)",
    )
    p.add_argument(
        "--odom-rate-hz",
        type=positive_float,
        default=None,
        help="ownship odometry rate, Hz (default: 1)",
    )
    p.add_argument(
        "--bearing-reference",
        default=None,
        choices=REFERENCE_NAMES,
        help="true_north | relative | conical (a towed array's cone angles about the "
        "ownship's heading; default: true_north)",
    )
    p.add_argument(
        "--start-time-s",
        type=positive_float,
        default=None,
        help="stamp of scenario time 0, s (default: 1e9)",
    )
    p.add_argument("--no-clock", action="store_true", help="do not write /clock")
    add_params_option(p, "sim node params file (ROS 2 YAML); options given here override it")
    p.add_argument("--storage", default="mcap", help=f"{STORAGE_CHOICES} (default: mcap)")


def _register_play(sub: Any) -> None:
    p = _add(
        sub,
        "play",
        "publish a bag's messages at their recorded pace (like ros2 bag play)",
        cmd_play,
    )
    p.add_argument("bag", type=Path, help="bag directory or .mcap/.db3 file")
    p.add_argument("--rate", type=positive_float, default=1.0, help="speed factor (default: 1)")
    p.add_argument("--loop", action="store_true", help="play again at the end, until Ctrl-C")
    p.add_argument(
        "--clock",
        type=positive_float,
        nargs="?",
        const=40.0,
        default=None,
        metavar="HZ",
        help="publish /clock with the bag time (default rate 40 Hz)",
    )
    p.add_argument("--topics", nargs="+", default=None, help="only these topics")
    p.add_argument(
        "--start-offset",
        type=nonnegative_float,
        default=0.0,
        metavar="S",
        help="skip the first S seconds of the bag",
    )
    p.add_argument(
        "--wait-for-subscribers",
        type=nonnegative_float,
        default=0.0,
        metavar="S",
        help="wait up to S s for subscribers (until every topic that has subscribers is matched)",
    )
    p.add_argument(
        "--delay",
        type=nonnegative_float,
        default=0.0,
        metavar="S",
        help="sleep S s before playing (discovery)",
    )
    p.add_argument(
        "--linger",
        type=nonnegative_float,
        default=0.5,
        metavar="S",
        help="stay up S s after the last message so best-effort subscribers get it (default: 0.5)",
    )


def _register_record(sub: Any) -> None:
    p = _add(sub, "record", "record live topics into a bag until Ctrl-C or --duration", cmd_record)
    p.add_argument("--out", type=Path, required=True, help="bag directory to create")
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--topics", nargs="+", help="topics to record")
    which.add_argument("--all", action="store_true", help="record every topic")
    p.add_argument("--storage", default="mcap", help=f"{STORAGE_CHOICES} (default: mcap)")
    p.add_argument(
        "--duration", type=positive_float, default=None, metavar="S", help="stop after S seconds"
    )
    p.add_argument(
        "--use-sim-time", action="store_true", help="stamp messages with the /clock time"
    )


def _register_track(sub: Any) -> None:
    p = _add(sub, "track", "run the tracker offline over a bag's odometry and bearings", cmd_track)
    p.add_argument("bag", type=Path, help="bag directory or .mcap/.db3 file")
    p.add_argument(
        "--filter",
        default=None,
        help=f"{' | '.join(FILTERS)}, optionally +LIKELIHOOD ({' | '.join(LIKELIHOODS)}), "
        f"e.g. ekf+student-t; {SPELLING_HELP}.  A spelling is the configuration it is in "
        "montecarlo and study: what it does not spell is the spelling's default (gaussian, "
        "no gate, one bearing) unless --gate-sigma, --init-scans give it, whatever --params "
        "says, so ekf is the textbook EKF and the tracker's shipped EKF is "
        "ekf+student-t:gate=4 (default: the params file's configuration, else the "
        "tracker's default)",
    )
    for override in TRACK_OVERRIDES:
        override.add_to(p)
    add_params_option(p, "tracker params file (ROS 2 YAML, e.g. config/tracker.yaml)")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output bag with track/estimate, track/odom, track/markers (and track/fix "
        "with a datum)",
    )
    p.add_argument(
        "--storage", default=None, help=f"output storage, {STORAGE_CHOICES} (default: the input's)"
    )
    p.add_argument("--csv", type=Path, default=None, help="write the estimates as CSV")
    p.add_argument("--json", type=Path, default=None, help="write the estimates as JSON")
    p.add_argument(
        "--plot",
        type=Path,
        default=None,
        help="the operator's plot (PNG; as ppf-tma plot, the advice at the bag's end)",
    )
    p.add_argument("--odom-topic", default=topics.absolute(topics.OWNSHIP_ODOM_TOPIC))
    p.add_argument("--bearing-topic", default=topics.absolute(topics.BEARING_TOPIC))
    p.add_argument("--truth-topic", default=topics.absolute(topics.TRUTH_TOPIC))
    p.add_argument(
        "--fix-topic",
        default=topics.absolute(topics.OWNSHIP_FIX_TOPIC),
        help="ownship fixes (sensor_msgs/NavSatFix), used as the tracker's ownship_source "
        "says (default auto: the fixes' positions once they come; the datum: --params' "
        "datum, else the first fix)",
    )
    p.add_argument("--quiet", action="store_true", help="no line per scan")


def _register_info(sub: Any) -> None:
    p = _add(
        sub, "info", "topics, types, counts and duration of a bag (like ros2 bag info)", cmd_info
    )
    p.add_argument("bag", type=Path, help="bag directory or .mcap/.db3 file")
    p.add_argument(
        "--verify",
        action="store_true",
        help="check every chunk CRC and the data section CRC (mcap) or run PRAGMA "
        "integrity_check (sqlite3); a damaged bag is exit status 2",
    )


def _register_compare(sub: Any) -> None:
    p = _add(
        sub,
        "compare",
        "check that two bags hold the same messages: byte for byte, or with --rtol the same "
        "fields with floats within a relative tolerance (between CPUs: AVX2, AVX-512)",
        cmd_compare,
    )
    p.add_argument("first", type=Path, help="a bag directory or .mcap/.db3 file")
    p.add_argument("second", type=Path, help="the other one")
    add_rtol_option(
        p, BAG_RTOL, f"floats within R relative (default R: {BAG_RTOL:g}) instead of equal bytes"
    )


# -- handlers --------------------------------------------------------------------------------


def cmd_plot(args: argparse.Namespace) -> int:
    """``ppf-tma plot``."""
    from ppf_tma.bag.track import run_plot_command  # lazy: start-up time (rosbags)

    return run_plot_command(args, warn)


def cmd_info(args: argparse.Namespace) -> int:
    """``bag info``."""
    from ppf_tma.bag.info import bag_info  # lazy: start-up time (rosbags)

    print(bag_info(args.bag, verify=args.verify))
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    """``bag compare``: 0 when the bags agree, 1 when not."""
    from ppf_tma.bag.compare import compare_bags  # lazy: start-up time (rosbags)

    found = compare_bags(args.first, args.second, args.rtol)
    for entry in found.fields.values():
        if entry.differing:
            print(entry.line())
    for line in found.problems:
        print(f"ppf-tma bag compare: {line}")
    if found.agree:
        how = "byte for byte" if args.rtol == 0 else f"within --rtol {args.rtol:g}"
        print(
            f"{args.first} and {args.second}: the same {found.messages} messages {how} "
            f"({found.differing_messages} with other bytes)"
        )
    return 0 if found.agree else 1


def cmd_record_sim(args: argparse.Namespace) -> int:
    """``bag record-sim``."""
    from ppf_tma.bag.simbag import record_sim, sim_config_from_args  # lazy: start-up time

    config = sim_config_from_args(args)
    summary = record_sim(config, args.out, args.storage, clock=not args.no_clock)
    print(summary)
    return 0


def check_dds() -> None:
    """Discovery on this machine only, and the loopback profile unless the user chose another
    (then say so)."""
    require_loopback()
    profile = use_loopback_profile()
    if profile.resolve() != LOOPBACK_PROFILE.resolve():
        warn(
            f"note: Fast DDS profile {profile} ({' / '.join(PROFILE_VARIABLES)}), not the "
            "loopback profile"
        )


def cmd_play(args: argparse.Namespace) -> int:
    """``bag play``."""
    from ppf_tma.bag.playback import play_bag  # lazy: start-up time (rosbags, rclpy)

    check_dds()
    options = PlayOptions(
        rate=args.rate,
        loop=args.loop,
        clock_hz=args.clock,
        wait_subscribers_s=args.wait_for_subscribers,
        delay_s=args.delay,
        linger_s=args.linger,
    )
    stats = play_bag(args.bag, options, args.topics, args.start_offset, warn)
    counts = ", ".join(f"{t} {n}" for t, n in stats.counts.items())
    print(f"played {stats.total} messages ({counts})")
    return 0


def cmd_record(args: argparse.Namespace) -> int:
    """``bag record``."""
    from ppf_tma.bag.recording import record_bag  # lazy: start-up time (rosbags, rclpy)
    from ppf_tma.bag.writer import check_storage

    check_dds()
    check_storage(args.storage)
    topics = None if args.all else list(args.topics)
    stats = record_bag(args.out, topics, args.storage, args.duration, args.use_sim_time, warn)
    counts = ", ".join(f"{t} {n}" for t, n in stats.counts.items()) or "nothing"
    print(f"recorded {stats.total} messages into {args.out} ({counts})")
    return 0


def cmd_track(args: argparse.Namespace) -> int:
    """``bag track``."""
    from ppf_tma.bag.track import run_track_command  # lazy: start-up time (rosbags)

    return run_track_command(args, warn)
