"""``ppf-tma demo``, ``ppf-tma ros-bench``, ``ppf-tma launch``: the ROS 2 nodes in action (no
rclpy here).

``demo`` (:mod:`ppf_tma.launch.demo`) starts ``sim`` and ``tracker`` as separate processes,
prints a line per scan and a summary, and plots the tracks; ``ros-bench``
(:mod:`ppf_tma.launch.rosbench`) measures bearing-in -> estimate-out latency over DDS and how
many contacts one tracker sustains.  Both run on loopback-only DDS with their own domain id.
``launch`` (:mod:`ppf_tma.launch.launch_cli`) runs a ROS 2 launch XML file without ros2 launch.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ppf_tma.argtypes import list_of, nonnegative_float, positive_float, unit_fraction
from ppf_tma.core.filters import FILTERS
from ppf_tma.core.filters.config import LIKELIHOODS
from ppf_tma.core.models import GAUSSIAN_NOISE
from ppf_tma.core.sim_config import NOISES, REFERENCE_NAMES
from ppf_tma.interface.default_tracker import DEFAULT_FILTER
from ppf_tma.launch import launch_cli
from ppf_tma.launch.demo import run_demo
from ppf_tma.launch.rosbench import run_ros_bench


def _int_list(text: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected integers like 5000,20000, got {text!r}"
        ) from None
    if not values or min(values) < 1:
        raise argparse.ArgumentTypeError(f"expected integers >= 1, got {text!r}")
    return values


def _filter_list(text: str) -> list[str]:
    names = [v.strip() for v in text.split(",") if v.strip()]
    known = (DEFAULT_FILTER, *FILTERS)
    unknown = [n for n in names if n not in known]
    if not names or unknown:
        raise argparse.ArgumentTypeError(
            f"expected filters among {', '.join(known)}, got {text!r}"
        )
    return names


def register(subparsers: Any) -> None:
    """Add ``demo``, ``ros-bench`` and ``launch`` to the ``ppf-tma`` parser.

    :param subparsers: the ``add_subparsers()`` object of ``ppf-tma``.
    """
    demo = subparsers.add_parser(
        "demo",
        help="live ROS 2 demo: sim + tracker nodes, a line per scan, a plot",
        description=__doc__,
    )
    demo.add_argument(
        "--filter",
        choices=[*FILTERS, DEFAULT_FILTER],
        default=DEFAULT_FILTER,
        help="the tracker's filter; default: the tracker with no parameter overridden",
    )
    demo.add_argument(
        "--filters",
        type=list_of(str),
        default=None,
        help="several filters, e.g. ppf,rpekf: one tracker each (namespaced /NAME), printed "
        "side by side; default is the tracker with no parameter overridden",
    )
    demo.add_argument(
        "--likelihood",
        choices=LIKELIHOODS,
        default=None,
        help="every tracker's likelihood (Kalman filters: the robust update; default: the "
        "params file's)",
    )
    demo.add_argument(
        "--likelihood-nu",
        type=positive_float,
        default=None,
        help="degrees of freedom of the student-t likelihood (default: the params file's)",
    )
    demo.add_argument(
        "--gate-sigma",
        type=nonnegative_float,
        default=None,
        metavar="G",
        help="Kalman filters' innovation gate in sigmas, 0: off (default: the params file's)",
    )
    demo.add_argument(
        "--preset",
        default="paper",
        help="scenario preset of the sim (default: paper; manoeuvre60: a contact that turns)",
    )
    demo.add_argument(
        "--presets-file", default=None, help="TOML file of presets (default: the package's)"
    )
    demo.add_argument("--noise", choices=NOISES, default=GAUSSIAN_NOISE)
    demo.add_argument("--nu", type=positive_float, default=3.0, help="Student-t dof")
    demo.add_argument(
        "--outlier-fraction",
        type=unit_fraction,
        default=0.05,
        help="spurious bearings, uniform on the circle (with --noise contaminated)",
    )
    demo.add_argument(
        "--detection-probability",
        type=unit_fraction,
        default=1.0,
        help="probability that a scan has a bearing (default 1)",
    )
    demo.add_argument(
        "--bearing-reference",
        choices=REFERENCE_NAMES,
        default="true_north",
        help="what the sim publishes: true bearings, relative to the bow, or a towed "
        "array's cone angles (conical: the tracker shows each contact's mirror until an "
        "ownship turn resolves it)",
    )
    demo.add_argument("--time-scale", type=positive_float, default=100.0)
    demo.add_argument(
        "--particles",
        type=int,
        default=None,
        help="particles of each named filter's tracker (default 5000; the default tracker "
        "keeps its own unless given)",
    )
    demo.add_argument(
        "--init-scans",
        type=int,
        default=None,
        help="bearings every tracker initiates a track from (default: the tracker's own)",
    )
    demo.add_argument("--seed", type=int, default=1, help="sim seed (the tracker's is 0)")
    demo.add_argument(
        "--contacts", default="target", help="comma-separated contacts ('id' or 'id:preset')"
    )
    demo.add_argument(
        "--advised",
        action="store_true",
        help="the ownship follows the preset until --advise-at-s, then flies the leg the "
        "tracker's ~/advise_leg ranks best (the sim's ownship_mode: advised)",
    )
    demo.add_argument(
        "--advise-at-s",
        type=positive_float,
        default=600.0,
        help="scenario time of the advice, s (default 600)",
    )
    demo.add_argument("--out", type=Path, default=Path("out/demo"), help="output directory")
    demo.add_argument("--domain-id", type=int, default=None, help="ROS domain (default: free)")
    demo.add_argument("--echo", action="store_true", help="show the nodes' own output")
    demo.set_defaults(handler=run_demo)

    bench = subparsers.add_parser(
        "ros-bench",
        help="tracker latency over DDS and contact capacity",
        description=__doc__,
    )
    bench.add_argument(
        "--filters",
        type=_filter_list,
        default=[DEFAULT_FILTER],
        help="comma-separated filters, each measured in turn (e.g. default,ppf,ekf,rpekf; "
        "default, the default: the tracker as shipped, no parameter set)",
    )
    bench.add_argument("--particles", type=_int_list, default=[5000, 20000])
    bench.add_argument(
        "--no-latency", action="store_true", help="measure the contact capacity only"
    )
    bench.add_argument("--samples", type=int, default=300, help="timed bearings per N")
    bench.add_argument("--rate", type=positive_float, default=10.0, help="bearings/s")
    bench.add_argument("--capacity-particles", type=int, default=2000)
    bench.add_argument(
        "--contacts",
        type=_int_list,
        default=[50, 100, 200, 300, 400, 500, 600, 800, 1000, 1200, 1500],
        help="contact counts tried, in order, until one is not sustained (per filter)",
    )
    bench.add_argument("--duration", type=positive_float, default=10.0, help="s per count")
    bench.add_argument(
        "--warmup-s",
        type=int,
        default=None,
        help="scenario seconds of bearings fed to every contact before the timing, untimed "
        "(default: the filter's window, mle_window_s capped at mle_window_scans bearings, for "
        "mle; 0 for the others): the timed bearings then work on full windows",
    )
    bench.add_argument(
        "--shards",
        type=_int_list,
        default=[1],
        help="tracker processes sharing the contacts (shard i/n each), e.g. 1,2",
    )
    bench.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="extra tracker parameter for every run (e.g. max_published_particles=0)",
    )
    bench.add_argument("--json", type=Path, default=None, help="write the results here")
    bench.add_argument("--domain-id", type=int, default=None)
    bench.set_defaults(handler=run_ros_bench)

    launch_cli.register(subparsers)
