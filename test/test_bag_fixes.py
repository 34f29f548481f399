"""``bag track`` on an ownship given by fixes (``sensor_msgs/NavSatFix``), in a temp dir.

``bag record-sim`` with a ``datum`` writes ``/ownship/fix`` (and, with ``publish_odometry``
false, no odometry); ``bag track`` reads it (``--fix-topic``), and its estimates are the
odometry bag's to well under a millimetre, with a latitude and longitude, and ``/track/fix``
in its output bag (decoded with the schemas the file embeds, as Foxglove does).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
from helpers.mcap_decode import decoded as _decoded

from ppf_tma.cli import main
from ppf_tma.core.datum import GeoPoint
from ppf_tma.interface.geodesy import LocalFrame

SIM_BAG = Path(__file__).resolve().parents[1] / "bags" / "paper_gaussian"

DATUM = "43.0, 5.9"


def _sim_bag(tmp_path: Path, name: str, odometry: bool) -> Path:
    params = tmp_path / f"{name}.yaml"
    text = f'sim:\n  ros__parameters:\n    datum: "{DATUM}"\n'
    params.write_text(text + ("" if odometry else "    publish_odometry: false\n"))
    bag = tmp_path / name
    assert main(["bag", "record-sim", "--out", str(bag), "--params", str(params)]) == 0
    return bag


def _track(bag: Path, tmp_path: Path, *extra: str) -> dict[str, Any]:
    out = tmp_path / f"{bag.name}.json"
    assert main(["bag", "track", str(bag), "--quiet", "--json", str(out), *extra]) == 0
    result: dict[str, Any] = json.loads(out.read_text())
    return result


@pytest.fixture(scope="module")
def gps(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _sim_bag(tmp_path_factory.mktemp("gps"), "gps", odometry=False)


def test_a_gps_only_ownship_tracks_as_the_odometry_does(
    gps: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fixes = _track(gps, tmp_path)
    text = capsys.readouterr().out
    assert "49 estimates from 49 bearings and 0 odometry messages and 1921 fixes" in text, text
    odometry = _track(SIM_BAG, tmp_path)
    a, b = fixes["estimates"], odometry["estimates"]
    assert len(a) == len(b) == 49
    pairs = zip(a, b, strict=True)
    worst = max(math.hypot(x["x_m"] - y["x_m"], x["y_m"] - y["y_m"]) for x, y in pairs)
    print(f"largest distance between the estimates from fixes and from odometry: {worst:.2e} m")
    assert worst < 1e-3
    assert a[-1]["error_m"] == pytest.approx(b[-1]["error_m"], abs=1e-3)


def test_the_output_bag_has_latitudes_and_track_fix(gps: Path, tmp_path: Path) -> None:
    out = tmp_path / "gps_track"
    assert main(["bag", "track", str(gps), "--quiet", "--out", str(out)]) == 0
    topics = _decoded(out)
    estimates, fixes = topics["/track/estimate"], topics["/track/fix"]
    assert len(estimates) == len(fixes) == 49
    local = LocalFrame(GeoPoint.parse(DATUM))  # type: ignore[arg-type]
    for (t_est, est), (t_fix, fix) in zip(estimates, fixes, strict=True):
        assert t_est == t_fix and est.header.frame_id == "map"
        lat, lon, _ = local.geodetic(est.state[0], est.state[2])
        assert (est.latitude, est.longitude) == pytest.approx((lat, lon), abs=1e-9)
        assert (fix.latitude, fix.longitude) == (est.latitude, est.longitude)
        assert fix.header.frame_id == est.contact_id
        assert fix.position_covariance[0] == pytest.approx(est.covariance[0])  # east
        assert fix.position_covariance[4] == pytest.approx(est.covariance[10])  # north


def test_no_ownship_topic_is_an_error_that_names_both(
    gps: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["bag", "track", str(gps), "--fix-topic", "/gps", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "no ownship in the bag: no /ownship/odom" in err and "no /gps" in err


def test_without_fixes_there_is_no_latitude(tmp_path: Path) -> None:
    odometry = _track(SIM_BAG, tmp_path)
    out = tmp_path / "plain"
    assert main(["bag", "track", str(SIM_BAG), "--quiet", "--out", str(out)]) == 0
    topics = _decoded(out)
    assert "/track/fix" not in topics
    assert all(math.isnan(e.latitude) for _, e in topics["/track/estimate"])
    assert odometry["summary"]["datum"] is None
