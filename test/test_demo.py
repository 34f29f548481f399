"""``ppf-tma demo``, the main job, end to end: real sim and tracker processes over DDS.

The trackers take their bearings best effort (:mod:`helpers.best_effort`): each test asserts
the fraction of the bearings answered and how the track ends, not one named scan.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from helpers.best_effort import enough, least

from ppf_tma.core.tracking import TrackerConfig
from ppf_tma.launch.procs import ros_env

pytestmark = pytest.mark.ros


Demo = tuple[subprocess.CompletedProcess[str], dict[str, Any]]


def _demo(tmp_path: Path, domain: int, *args: str) -> Demo:
    out = tmp_path / "demo"
    env = ros_env(domain, log_dir=tmp_path / "ros_log")
    cmd = [
        sys.executable,
        "-m",
        "ppf_tma.cli",
        "demo",
        "--time-scale",
        "400",
        "--particles",
        "2000",
        "--out",
        str(out),
        "--domain-id",
        str(domain),
        *args,
    ]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=150)
    data = json.loads((out / "demo.json").read_text()) if (out / "demo.json").exists() else {}
    assert (out / "tracks.png").stat().st_size > 10_000, proc.stdout + proc.stderr
    return proc, data


def _launched(tmp_path: Path) -> list[str]:
    """The processes the demo's launch session started (their log files)."""
    return sorted(p.stem for p in (tmp_path / "demo" / "launch").glob("*.log"))


@pytest.mark.timeout(200)
def test_demo_tracks_the_paper_contact(tmp_path: Path, ros_domain: int) -> None:
    proc, data = _demo(tmp_path, ros_domain)
    assert proc.returncode == 0, proc.stdout + proc.stderr  # 1: the contact diverged
    assert set(data["codes"].values()) == {0}
    # Started through tracking.launch.xml (the sim, then the tracker), as ros2 launch would.
    assert _launched(tmp_path) == ["sim-1", "tracker-2"]
    assert data["bearings"] == {"target": 49}  # the probe's subscription is reliable
    shipped = TrackerConfig().filter  # the demo starts the tracker as shipped (mle)
    target = data["summary"][shipped]["target"]
    assert enough(target["estimates"], 49), proc.stdout
    assert target["diverged"] is False and target["final_error_m"] < 1000.0, target
    scans = [ln for ln in proc.stdout.splitlines() if ln.startswith(f"[{shipped}]   target scan")]
    assert len(scans) == target["estimates"], proc.stdout  # one line per estimate
    assert f"[{shipped}] contact target: final position error" in proc.stdout


@pytest.mark.timeout(200)
def test_demo_runs_one_namespaced_tracker_per_filter(tmp_path: Path, ros_domain: int) -> None:
    proc, data = _demo(tmp_path, ros_domain, "--filters", "ppf,ekf")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = [ln for ln in proc.stdout.splitlines() if "true range" in ln]
    # A scan one tracker did not answer (a best-effort bearing lost) is printed at the end,
    # marked incomplete.
    complete = [ln for ln in lines if "ppf" in ln and "ekf" in ln]
    assert enough(len(lines), 49) and enough(len(complete), 49), proc.stdout
    assert all(ln.endswith("(incomplete)") for ln in lines if ln not in complete), proc.stdout
    for flt in ("ppf", "ekf"):
        assert enough(data["summary"][flt]["target"]["estimates"], 49), (flt, proc.stdout)
        assert data["summary"][flt]["target"]["diverged"] is False, flt
    assert data["codes"] == {"ppf": 0, "ekf": 0, "probe": 0, "sim": 0}
    # One tracker.launch.xml per filter, then sim.launch.xml.
    assert _launched(tmp_path) == ["sim-3", "tracker-1", "tracker-2"]
    rows = [(r["filter"], r["time_s"]) for r in data["rows"]]
    assert len(set(rows)) == len(rows) >= 2 * least(49)  # each scan once per filter


@pytest.mark.timeout(200)
def test_demo_passes_contaminated_noise_and_missed_scans_to_the_sim(
    tmp_path: Path, ros_domain: int
) -> None:
    proc, data = _demo(
        tmp_path,
        ros_domain,
        "--filters",
        "ppf,ekf",
        "--noise",
        "contaminated",
        "--outlier-fraction",
        "0.2",
        "--detection-probability",
        "0.7",
    )
    # A contact that ends beyond the divergence threshold makes the demo exit 1; the nodes
    # themselves must all exit 0.
    assert proc.returncode in (0, 1), proc.stdout + proc.stderr
    assert data["codes"] == {"ppf": 0, "ekf": 0, "probe": 0, "sim": 0}
    assert "'noise': 'contaminated'" in proc.stdout
    assert "'detection_probability': 0.7" in proc.stdout
    counts = {flt: data["summary"][flt]["target"]["estimates"] for flt in ("ppf", "ekf")}
    # Missed scans publish no bearing: the sim published fewer than 49 (the probe hears them
    # all), and each tracker answered nearly all of those.
    published = data["bearings"]["target"]
    assert 20 < published < 49, published
    assert all(enough(n, published) and n <= published for n in counts.values()), counts


@pytest.mark.timeout(200)
@pytest.mark.parametrize(
    ("extra", "service"),
    [((), "(tracker/advise_leg"), (("--filters", "ekf,ukf"), "(/ekf/ekf/advise_leg")],
)
def test_demo_advised_flies_the_trackers_leg(
    tmp_path: Path, ros_domain: int, extra: tuple[str, ...], service: str
) -> None:
    proc, data = _demo(tmp_path, ros_domain, "--advised", "--advise-at-s", "600", *extra)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert set(data["codes"].values()) == {0}
    line = [ln for ln in proc.stdout.splitlines() if "advised leg from 600 s" in ln]
    assert line and f"{service}: predicted range sigma" in line[0], proc.stdout
    sim_log = next((tmp_path / "demo" / "launch").glob("sim-*.log")).read_text()
    assert "advised leg at 600 s" in sim_log
