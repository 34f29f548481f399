"""What ``track/markers`` costs per bearing (docs/benchmarks.md, "Markers").

On one estimate of the sample bag ``bags/paper_gaussian`` (EKF), with a trail of
``--marker-trail`` (100): the trail update (every estimate, also when nobody subscribes), the
marker fields (``interface/markers.py``), the rclpy ``MarkerArray`` the node fills from them,
the rosbags one ``bag track --out`` writes, and ``bag track --out`` of the whole bag per scan.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import pytest
from support import ROOT, Benchmark

from ppf_tma.bag import offline, track_bag
from ppf_tma.bag.build import build_message
from ppf_tma.core.tracking import TrackerConfig
from ppf_tma.interface import topics
from ppf_tma.interface.markers import MarkerStyle, TacticalPicture

BAG = ROOT / "bags" / "paper_gaussian"


@pytest.fixture(scope="module")
def run() -> offline.OfflineRun:
    """The EKF over the sample bag."""
    return offline.run_tracker(BAG, TrackerConfig(filter="ekf"), log=lambda _: None)


@pytest.fixture
def picture(run: offline.OfflineRun, request: pytest.FixtureRequest) -> TacticalPicture:
    """A picture whose trail is full."""
    trail = int(request.config.getoption("--marker-trail"))
    picture = TacticalPicture("map", MarkerStyle(trail_length=trail))
    for _ in range(trail):
        picture.record(run.scans[-1].output)
    return picture


def _size(fields: dict[str, Any]) -> dict[str, int]:
    markers = fields["markers"]
    return {"markers": len(markers), "points": sum(len(m.get("points", [])) for m in markers)}


def bench_trail_update(
    benchmark: Benchmark, run: offline.OfflineRun, picture: TacticalPicture
) -> None:
    benchmark(picture.record, run.scans[-1].output)


def bench_marker_fields(
    benchmark: Benchmark,
    figures: dict[str, Any],
    run: offline.OfflineRun,
    picture: TacticalPicture,
) -> None:
    fields = benchmark(picture.markers, run.scans[-1].output)
    figures.update(_size(fields))


def bench_rclpy_marker_array(
    benchmark: Benchmark, run: offline.OfflineRun, picture: TacticalPicture
) -> None:
    markers = pytest.importorskip("visualization_msgs.msg")
    msgfill = pytest.importorskip("ppf_tma.ros.msgfill")
    fields = picture.markers(run.scans[-1].output)
    benchmark(msgfill.build, markers.MarkerArray, fields)


def bench_rosbags_marker_array(
    benchmark: Benchmark, run: offline.OfflineRun, picture: TacticalPicture
) -> None:
    fields = picture.markers(run.scans[-1].output)
    benchmark(build_message, topics.MARKER_ARRAY_TYPE, fields)


def bench_bag_track_out(
    benchmark: Benchmark, figures: dict[str, Any], run: offline.OfflineRun
) -> None:
    """``bag track --out``: the estimates, odometry and markers of every scan, written."""
    with tempfile.TemporaryDirectory() as tmp:
        rounds = iter(range(1_000_000))

        def write() -> int:
            return track_bag.write_track_bag(run, Path(tmp) / f"out{next(rounds)}", "mcap", BAG)

        written = benchmark.pedantic(write, rounds=5)
    scans = len(run.scans)
    figures.update(
        scans=scans, messages=written, ms_per_scan=1e3 * benchmark.stats.stats.min / scans
    )
