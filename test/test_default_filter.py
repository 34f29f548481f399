"""``--filters default``: the tracker's shipped configuration as a Monte Carlo cell."""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path

import pytest

from ppf_tma.cli import main
from ppf_tma.core.cells import CellSpec
from ppf_tma.core.filters import PPFOptions
from ppf_tma.core.tracking import TrackerConfig
from ppf_tma.interface.default_tracker import (
    TRACKER_CELL_FIELDS,
    default_cell,
    default_tracker_config,
    ppf_variant_of,
    shipped_tracker_file,
)
from ppf_tma.interface.params import ConfigError

REPO = Path(__file__).resolve().parents[1]


def test_the_shipped_file_resolves_to_the_trackers_defaults() -> None:
    assert shipped_tracker_file().read_text() == (REPO / "config" / "tracker.yaml").read_text()
    assert default_tracker_config() == TrackerConfig()
    cell = default_cell()
    defaults = TrackerConfig()
    assert cell.label == "default" and cell.alias == "default"
    assert cell.filter == defaults.filter and cell.init_scans == defaults.init_scans
    assert cell.likelihood == defaults.likelihood
    assert cell.particles == (defaults.particles if defaults.filter in ("pf", "ppf") else 0)
    names = {f.name for f in fields(CellSpec)} & {f.name for f in fields(TrackerConfig)}
    assert set(TRACKER_CELL_FIELDS) | {"particles"} == names  # a shared field is copied


def test_a_params_file_and_the_noise_fields_reach_the_cell(tmp_path: Path) -> None:
    path = tmp_path / "tracker.yaml"
    path.write_text(
        "tracker:\n  ros__parameters:\n    filter: ekf\n    init_scans: 4\n    particles: 10\n"
    )
    cell = default_cell(default_tracker_config(path), nu=3.0, run_offset=7)
    assert (cell.filter, cell.particles, cell.init_scans, cell.nu) == ("ekf", 0, 4, 3.0)
    assert cell.run_offset == 7 and cell.label == "default"
    assert cell.filter_options() == {
        "filter": "ekf",
        "particles": 0,
        "ppf_variant": "default",
        "likelihood": "student-t",
        "likelihood_nu": 3.0,
        "init_scans": 4,
        "gate_sigma": 4.0,
        "gate_max_consecutive": 3,
        "gate_guard": "restart",
        "vb_iterations": 10,
        "regularise": True,
        "ambiguity_threshold": 9.0,
        "ambiguity_min_turn_deg": 5.0,
        "mle_window_scans": 600,
        "mle_restarts": 2,
        "mle_iterations": 10,
        "mle_window_s": 7200.0,
        "mle_restart_s": 30.0,
        "mle_restart_converged_s": 600.0,
        "mle_covariance": "sandwich",
        "mle_fold_noise": 1e-9,
        "leg_threshold": 16.0,
        "leg_min_scans": 3,
        "leg_test_s": 30.0,
        "leg_search_s": 1800.0,
        "leg_turn_rate_deg_s": 0.5,
        "leg_test_nu": 0.0,
    }
    path.write_text("tracker:\n  ros__parameters:\n    init_scans: 0\n")
    with pytest.raises(ConfigError, match="init_scans"):
        default_tracker_config(path)
    assert ppf_variant_of(PPFOptions(estimate="map")) == "map"
    with pytest.raises(ValueError, match="no named variant"):
        ppf_variant_of(PPFOptions(estimate="map", init_sampling="max_entropy"))


def test_montecarlo_runs_default_beside_a_filter_and_records_what_it_ran(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "mc.json"
    argv = ["montecarlo", "--filters", "default,ekf", "--particles", "300,400", "--nu", "inf"]
    argv += ["--init-scans", "1,3", "--runs", "2", "--workers", "1", "--json", str(out)]
    assert main(argv) == 0
    cells = json.loads(out.read_text())["cells"]
    labels = [c["filter"] for c in cells]
    assert labels.count("default") == 1  # not once per particle count and window
    assert set(labels) == {"default", "ekf", "ekf init=3"}
    default = next(c for c in cells if c["filter"] == "default")
    assert default["resolved"]["filter"] == TrackerConfig().filter
    shipped = TrackerConfig()
    particles = shipped.particles if shipped.filter in ("pf", "ppf") else 0
    assert default["resolved"]["particles"] == particles == default["particles"]
    assert all("resolved" not in c for c in cells if c["filter"] != "default")
    assert "default" in capsys.readouterr().out


def test_run_takes_default_and_a_bad_filter_names_the_choices(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with pytest.raises(SystemExit):
        main(["run", "--filter", "nonsense"])
    assert "or default" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["run", "--init-scans", "11"])
    assert "must be <= 10" in capsys.readouterr().err
