"""The study's target-motion factor (issue 19): the geometries' ``target_motions`` cycle,
turning geometries drawn under the manoeuvring bound, NCV geometries, ``target_motion`` in
the cells, the JSON and the report, and ``--target-motions``."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ppf_tma.cli import main
from ppf_tma.core.crlb import scenario_bound
from ppf_tma.core.geometries import draw_geometries, load_distribution, motion_of
from ppf_tma.core.presets import ScenarioError, load_scenario
from ppf_tma.studies.robust import run_robust_study, write_study_outputs

PRESETS = Path(__file__).parents[1] / "ppf_tma/core/presets.toml"
DIST = load_distribution()


def _cv_only(tmp_path: Path) -> Path:
    """The package's presets with the [geometries] table as it was before the motion
    factor (no target_motions: every geometry constant velocity)."""
    text = PRESETS.read_text()
    text = re.sub(r"\ntarget_motions = \[[^\]]*\]", "", text)
    path = tmp_path / "cv_only.toml"
    path.write_text(text)
    assert load_distribution(path).target_motions == ("cv",)
    return path


def test_motions_cycle_over_the_geometries() -> None:
    assert DIST.target_motions == ("cv", "turn", "ncv")
    assert [motion_of(DIST, k) for k in range(1, 8)] == [
        "cv",
        "turn",
        "ncv",
        "cv",
        "turn",
        "ncv",
        "cv",
    ]
    geometries = draw_geometries(6)
    assert [g.target_motion for g in geometries] == ["cv", "turn", "ncv"] * 2


def test_cv_and_ncv_geometries_are_the_draws_they_always_were(tmp_path: Path) -> None:
    old = draw_geometries(6, path=_cv_only(tmp_path))
    new = draw_geometries(6)
    for k in (0, 3):  # cv: the same scenario, number for number
        assert new[k] == old[k]
    for k in (2, 5):  # ncv: the same path, process noise in the truth
        assert new[k].truth_process_noise == DIST.ncv_process_noise > 0
        assert (new[k].ownship, new[k].target, new[k].scans) == (
            old[k].ownship,
            old[k].target,
            old[k].scans,
        )
        # the bound is the posterior one (process noise), not the deterministic truth's (it
        # can lie below it where the geometry is weakly observable: the truths it averages
        # over wander, and their bearings tell more than the straight path's)
        assert scenario_bound(new[k])[-1] != scenario_bound(old[k])[-1]
        assert new[k].divergence_threshold_m == max(1000.0, 5 * scenario_bound(new[k])[-1])


def test_turning_geometries_turn_once_then_the_ownship_turns_under_the_bound() -> None:
    turning = [g for g in draw_geometries(15) if g.target_motion == "turn"]
    assert len(turning) == 5
    for g in turning:
        (turn,) = g.target.turns
        size = abs(turn.rate_deg_s * turn.duration_s)
        assert DIST.target_turn_size_deg[0] <= size <= DIST.target_turn_size_deg[1]
        assert DIST.target_turn_start_s[0] <= turn.start_s <= DIST.target_turn_start_s[1]
        first, second = g.ownship.turns
        delay = second.start_s - turn.end_s
        assert DIST.second_turn_delay_s[0] <= delay <= DIST.second_turn_delay_s[1]
        assert first.end_s < turn.start_s and second.end_s < g.scan_times[-1]
        assert g.scans == DIST.turn_scans == 120
        bound = scenario_bound(g)[-1]
        assert bound <= DIST.max_final_bound_m
        assert g.divergence_threshold_m == max(1000.0, 5 * bound) <= 1500.0
        rel = g.target.state(g.scan_times) - g.ownship.state(g.scan_times)
        assert np.hypot(rel[:, 0], rel[:, 2]).min() >= 1000.0 * DIST.min_range_km
        assert "target turn" in g.description and "ownship turn" in g.description
    signs = {np.sign(g.target.turns[0].rate_deg_s) for g in turning}
    assert signs == {-1.0, 1.0}  # either way


def test_turn_sizes_are_stratified_over_the_turning_geometries(tmp_path: Path) -> None:
    turning = [g for g in draw_geometries(24) if g.target_motion == "turn"]
    signed = [g.target.turns[0].rate_deg_s * g.target.turns[0].duration_s for g in turning]
    low, high = DIST.target_turn_size_deg
    width = (high - low) / DIST.target_turn_strata
    assert DIST.target_turn_strata == 4
    for j, size in enumerate(signed):  # quarter j mod 4; sides +, -, +, - then -, +, -, +
        assert low + (j % 4) * width <= abs(size) <= low + (j % 4 + 1) * width
        assert np.sign(size) == (1.0 if (j + j // 4) % 2 == 0 else -1.0)
    # one stratum: every size from the whole interval, the draws of an unstratified table
    path = tmp_path / "p.toml"
    path.write_text(
        PRESETS.read_text().replace("target_turn_strata = 4", "target_turn_strata = 1")
    )
    plain = draw_geometries(6, path=path)
    path.write_text(PRESETS.read_text().replace("target_turn_strata = 4\n", ""))
    assert draw_geometries(6, path=path) == plain
    # the stratified draws keep the other numbers of the same generator (start, ownship turn)
    stratified = draw_geometries(6)
    assert stratified[1].target.turns[0].start_s == plain[1].target.turns[0].start_s
    assert stratified[0] == plain[0] and stratified[2] == plain[2]  # cv and ncv unchanged


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        (
            'target_motions = ["cv", "turn", "ncv"]',
            'target_motions = ["cv", "loop"]',
            "geometries.target_motions: expected a non-empty list of cv, turn, ncv",
        ),
        ("turn_scans = 120", "turn_scans = 1", "geometries.turn_scans: expected an integer >= 2"),
        (
            "target_turn_strata = 4",
            "target_turn_strata = 0",
            "geometries.target_turn_strata: expected an integer >= 1",
        ),
        (
            "max_final_bound_m = 300.0",
            "max_final_bound_m = 0.0",
            "geometries.max_final_bound_m: must be > 0",
        ),
        (
            "ncv_process_noise = 1e-5",
            "ncv_process_noise = 0.0",
            "geometries.ncv_process_noise: must be > 0",
        ),
        (
            "max_final_bound_m = 300.0",
            "max_final_bound_m = 1.0",
            "no draw of geometry 2 (turn) keeps min_range_km and max_final_bound_m",
        ),
    ],
)
def test_motion_fields_are_checked(tmp_path: Path, old: str, new: str, message: str) -> None:
    text = PRESETS.read_text()
    assert old in text
    path = tmp_path / "p.toml"
    path.write_text(text.replace(old, new))
    with pytest.raises(ScenarioError, match=re.escape(message)):
        draw_geometries(2, path=path)


SLICE: dict[str, Any] = {
    "runs": 4,
    "geometries": 3,
    "seed": 5,
    "filters": ["ekf"],
    "noises": ["gaussian"],
    "particles": [150],
}


@pytest.fixture(scope="module")
def motion_study() -> dict[str, Any]:
    return run_robust_study(**SLICE, workers=1)


def test_cells_and_geometries_carry_their_target_motion(motion_study: dict[str, Any]) -> None:
    geos = {g["name"]: g for g in motion_study["geometries"]}
    assert {n: g["target_motion"] for n, g in geos.items()} == {
        "paper": "cv",
        "geometry-1": "cv",
        "geometry-2": "turn",
        "geometry-3": "ncv",
    }
    assert geos["geometry-2"]["scans"] == 120 and geos["geometry-2"]["final_crlb_m"] <= 300.0
    for cell in motion_study["cells"]:
        assert cell["target_motion"] == geos[cell["geometry"]]["target_motion"]
        assert len(cell["rms_m"]) == geos[cell["geometry"]]["scans"]
        assert cell["final_crlb_m"] == pytest.approx(geos[cell["geometry"]]["final_crlb_m"])


def test_a_slice_of_motions_keeps_each_geometrys_runs(motion_study: dict[str, Any]) -> None:
    turning = run_robust_study(**SLICE, workers=1, target_motions=["turn"])
    assert [g["name"] for g in turning["geometries"]] == ["paper", "geometry-2"]
    assert turning["target_motions"] == ["turn"]
    full = {c["geometry"]: c for c in motion_study["cells"]}
    for cell in turning["cells"]:  # the same runs as in the full study
        assert cell["rms_m"] == full[cell["geometry"]]["rms_m"]
    with pytest.raises(ValueError, match="unknown target motion"):
        run_robust_study(**SLICE, workers=1, target_motions=["loop"])


def test_report_tables_show_the_motion(motion_study: dict[str, Any], tmp_path: Path) -> None:
    report = write_study_outputs(motion_study, tmp_path).read_text()
    assert "| geometry | target motion | scans |" in report
    assert "| geometry-2 | turn | 120 |" in report
    assert "## By target motion" in report
    assert "| filter | cv | turn | ncv |" in report
    # older results (no target motion) make the report they made
    old = {
        **motion_study,
        "geometries": [
            {k: v for k, v in g.items() if k not in ("target_motion", "scans")}
            for g in motion_study["geometries"]
        ],
    }
    old_report = write_study_outputs(old, tmp_path / "old").read_text()
    assert "target motion" not in old_report and "## By target motion" not in old_report


def test_study_command_takes_target_motions(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["study", "--runs", "2", "--geometries", "3", "--filters", "ekf", "--noise"]
    out = ["--out", str(tmp_path), "--workers", "1", "--target-motions", "ncv"]
    assert main([*args, "gaussian", *out]) == 0
    results = json.loads((tmp_path / "results.json").read_text())
    geometries = [g["name"] for g in results["geometries"]]
    assert geometries == ["paper", "geometry-3"]
    with pytest.raises(SystemExit):
        main([*args, "gaussian", "--target-motions", "spiral"])
    assert "expected one of cv, turn, ncv" in capsys.readouterr().err


def test_the_paper_scenario_is_constant_velocity() -> None:
    paper = load_scenario("paper")
    assert paper.target_motion == "cv" and paper.summary()["target_motion"] == "cv"
    assert load_scenario("manoeuvre60").target_motion == "turn"
    assert replace(paper, truth_process_noise=1e-5).target_motion == "ncv"
    both = replace(load_scenario("manoeuvre60"), truth_process_noise=1e-5)
    assert both.target_motion == "turn+ncv"


def test_a_faster_target_turn_rate_draws_turns_at_it_and_leaves_the_other_draws() -> None:
    """``target_turn_rate_deg_s`` (``ppf-tma study --target-turn-rate``): every turning
    geometry's target turns at that rate, within its size and start intervals and under the
    bound; the constant-velocity geometries are the default draws; the default rate's draws
    are those of no option (the committed study's); a rate <= 0 is refused by name."""
    default = draw_geometries(6)
    assert draw_geometries(6, target_turn_rate_deg_s=DIST.target_turn_rate_deg_s) == default
    fast = draw_geometries(6, target_turn_rate_deg_s=2.0)
    for new, old in zip(fast, default, strict=True):
        assert new.target_motion == old.target_motion
        if new.target_motion == "cv":
            assert new == old
        if new.target_motion == "turn":
            (turn,) = new.target.turns
            assert abs(turn.rate_deg_s) == 2.0
            size = abs(turn.rate_deg_s * turn.duration_s)
            assert DIST.target_turn_size_deg[0] <= size <= DIST.target_turn_size_deg[1]
            assert scenario_bound(new)[-1] <= DIST.max_final_bound_m
    with pytest.raises(ScenarioError, match="target_turn_rate_deg_s"):
        draw_geometries(3, target_turn_rate_deg_s=0.0)


def test_study_command_takes_a_target_turn_rate(tmp_path: Path) -> None:
    args = ["study", "--runs", "2", "--geometries", "2", "--filters", "ekf", "--noise"]
    out = ["--out", str(tmp_path), "--workers", "1", "--target-motions", "turn"]
    assert main([*args, "gaussian", *out, "--target-turn-rate", "2"]) == 0
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["target_turn_rate_deg_s"] == 2.0
    assert [g["name"] for g in results["geometries"]] == ["paper", "geometry-2"]
