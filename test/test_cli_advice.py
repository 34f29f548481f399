"""The operator's subcommands of ``ppf-tma`` end to end (no ROS): ``quality-study``,
``advise``, ``bench --advice``, ``advise-study``, ``plot``."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.colors import to_rgb

from ppf_tma.bag import report
from ppf_tma.bag.offline import TrackTopics, run_tracker, tracker_settings_from
from ppf_tma.cli import main
from ppf_tma.core.advice_legs import LegRequest
from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import Simulation
from ppf_tma.core.tracking import TrackerConfig
from ppf_tma.interface.markers import QUALITY_COLORS
from ppf_tma.interface.simulated_advice import track_simulation
from ppf_tma.studies.advice_report import miss_causes, miss_text, prediction_rank_correlation
from ppf_tma.studies.operator_plot import PlotInputs, operator_figure, operator_plot


def test_quality_study_writes_results_and_report(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "quality"
    assert main(["quality-study", "--runs", "3", "--geometries", "1", "--out", str(out)]) == 0
    assert "2 geometries x 3 runs" in capsys.readouterr().out
    results = json.loads((out / "results.json").read_text())
    states = results["pooled"]["states"]
    assert set(states) == {"unobservable", "converging", "solid"}
    total = sum(s["estimates"] for s in states.values())
    assert total == 2 * 2 * 3 * 49  # noises x geometries x runs x scans
    assert results["thresholds"]["solid"] == 0.1
    report = (out / "report.md").read_text()
    assert "# Solution quality" in report and "| solid |" in report


def test_advise_ranks_the_legs_and_writes_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "advice.json"
    assert main(["advise", "--preset", "paper", "--at-s", "600", "--json", str(path)]) == 0
    out = capsys.readouterr().out
    assert "advice at 600 s on preset 'paper'" in out and "best: course" in out
    data = json.loads(path.read_text())
    assert len(data["candidates"]) == 12 and data["best"] == data["candidates"][0]
    for c in data["candidates"]:
        assert {"course_deg", "turn_rate_deg_s", "start_s", "predicted_range_sigma_m"} <= set(c)
        assert c["start_s"] == 600.0
    sigmas = [c["predicted_range_sigma_m"] for c in data["candidates"]]
    assert sigmas == sorted(sigmas)
    assert all(
        c["predicted_position_error_m"] >= c["predicted_range_sigma_m"] for c in data["candidates"]
    )
    assert data["horizon_s"] == 1320.0 and data["contacts"] == ["target"]
    # the Monte Carlo's best courses from 600 s on the paper's start are 0-60 deg
    assert round(data["best"]["course_deg"]) in (0, 30, 60)


def test_advise_several_contacts_and_the_other_criteria(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["advise", "--at-s", "400", "--horizon-s", "900", "--courses", "8"]
    assert main([*args, "--contacts", "a,b,c", "--criterion", "det_fim"]) == 0
    out = capsys.readouterr().out
    assert "ranked by det_fim" in out and "a: range" in out and "c: range" in out
    assert main([*args, "--criterion", "rollout", "--json", str(tmp_path / "r.json")]) == 0
    assert "ranked by rollout" in capsys.readouterr().out
    data = json.loads((tmp_path / "r.json").read_text())
    errors = [c["predicted_position_error_m"] for c in data["candidates"]]
    assert data["criterion"] == "rollout" and errors == sorted(errors)
    ranked = [line for line in out.splitlines() if re.match(r"^\s+\d+\s+\d+\u00b0", line)]
    assert len(ranked) == 8


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["advise", "--at-s", "5000"], "--at-s must be in (0, 1920)"),
        (["advise", "--at-s", "600", "--preset", "nowhere"], "unknown 'nowhere'"),
        (["advise", "--at-s", "600", "--turn-rate", "45"], "turn_rate_deg_s must be in"),
    ],
)
def test_advise_refuses_bad_arguments(
    args: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(args) == 2
    assert message in capsys.readouterr().err


def test_bench_advice_prints_its_table(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["bench", "--advice", "--contacts", "1,3", "--courses", "12", "--repeats", "5"]
    assert main(args) == 0
    out = capsys.readouterr().out.splitlines()
    assert "advice ms p50" in out[0] and "yardstick ms" in out[0]
    assert len(out) == 1 + 2 * 2  # two scan intervals x two contact counts
    assert all(float(line.split()[-1]) < 1e-2 for line in out[1:])  # agrees with the yardstick


def test_advise_study_writes_results_figure_and_report(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "advice"
    assert main(["advise-study", "--runs", "3", "--geometries", "1", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "paper's start: advised" in printed and "2 starts x 3 runs" in printed
    results = json.loads((out / "results.json").read_text())
    paper = results["paper"]
    assert paper["at_s"] == 600.0 and len(paper["legs"]) == 12
    assert paper["best_rms_m"] <= paper["median_rms_m"] <= paper["worst_rms_m"]
    default = paper["advised"][results["default_variant"]]
    assert default["over_best"] >= 1.0 - 1e-12  # the best candidate is a lower bound
    assert sum(default["legs_chosen"].values()) == 3
    assert set(results["summary"]) == {
        "range_sigma",
        "range_sigma_3",
        "range_sigma_1200s",
        "det_fim",
        "det_fim_3",
        "position_error_8",
        "rollout_8",
        "oracle",
    }
    assert results["variants"]["rollout_8"] == {
        "criterion": "rollout",
        "hypotheses": 8,
        "horizon_s": 0.0,
    }
    assert len(results["starts"]) == 1
    # each run's prior drawn about the truth (advice_conditions), recorded per start
    assert results["prior"] == "drawn" and paper["prior"]["mode"] == "drawn"
    assert paper["prior"]["true_range_m"] == pytest.approx(9986.0, abs=1.0)
    low, mid, high = paper["prior"]["range_over_truth_quantiles"]
    assert 0.4 < low <= mid <= high < 2.5
    assert set(paper["legs"][0]["predicted_score_median"]) == set(results["summary"])
    # the starts whose target holds its course flown again with a late target turn
    late = results["late_turn"]
    assert late["paper"]["index"] == 0 and [r["index"] for r in late["starts"]] == [1]
    assert late["paper"]["target_motion"] == "turn"
    assert set(late["paper"]["advised"]) == {"range_sigma", "oracle"}
    assert set(late["summary"]) == set(late["without_turn"]) == {"range_sigma", "oracle"}
    assert "target turning after the advice:" in printed
    report = (out / "report.md").read_text()
    assert "# Leg advice" in report and "## Misses" in report
    assert "## A target that turns after the advice" in report and "--prior drawn" in report
    assert (out / "fig_advice.png").read_bytes()[:4] == b"\x89PNG"


def test_advise_study_keeps_the_fixed_prior_reachable(tmp_path: Path) -> None:
    """``--prior fixed --no-late-turn`` is the study before the draw: the scenario's one prior
    on every run (10 km, within 10 % of the paper's truth at 9.99 km), no late turn, and the
    report's command says so."""
    out = tmp_path / "fixed"
    args = ["advise-study", "--runs", "2", "--geometries", "0", "--prior", "fixed"]
    assert main([*args, "--no-late-turn", "--out", str(out)]) == 0
    results = json.loads((out / "results.json").read_text())
    assert results["prior"] == "fixed" and "late_turn" not in results
    prior = results["paper"]["prior"]
    assert prior["mode"] == "fixed" and prior["within_10_percent"] == 1.0
    assert prior["range_over_truth_quantiles"] == pytest.approx([1.0014] * 3, abs=1e-4)
    report = (out / "report.md").read_text()
    assert "`ppf-tma advise-study --runs 2 --geometries 0 --prior fixed --no-late-turn`" in report
    assert "## A target that turns" not in report


def test_plot_draws_the_operators_picture(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    png = tmp_path / "plot.png"
    bag = Path(__file__).parents[1] / "bags" / "paper_gaussian"
    args = ["plot", str(bag), "--advise-at-s", "600", "--horizon-s", "1320", "--out", str(png)]
    assert main(args) == 0
    assert f"wrote {png}" in capsys.readouterr().out
    assert png.read_bytes()[:4] == b"\x89PNG" and png.stat().st_size > 50_000
    assert main(["plot", str(tmp_path / "nothing"), "--out", str(png)]) == 2
    assert "ppf-tma plot: error:" in capsys.readouterr().err


def test_the_plot_without_truth_or_advice(tmp_path: Path) -> None:
    sim = Simulation(SimConfig(seed=1))
    tracker = track_simulation(sim, 1920.0, TrackerConfig())
    outputs = list(tracker.latest_outputs().values())
    path = operator_plot(
        PlotInputs(outputs, [(0.0, 0.0, 0.0), (1.0, 1.0, 1.0)]), tmp_path / "p.png"
    )
    assert path.read_bytes()[:4] == b"\x89PNG"


def test_the_plots_axes_hold_the_operators_artists(tmp_path: Path) -> None:
    """The operator's plot of a sample bag (issue 22 item 4), artist by artist: the ownship's
    track, a line of sight per bearing, the estimates with their 2-sigma ellipses in their
    quality's colour, every candidate leg and the advised one, the numbers, and below the
    bearing residuals and the range sigmas over time with the advice's time marked."""
    bag = Path(__file__).parents[1] / "bags" / "paper_gaussian"
    config, options = tracker_settings_from(None)
    topics = TrackTopics()
    result = run_tracker(bag, config, topics, lambda text: None, options)
    until = result.ownship[0][0] + 600.0
    stopped = run_tracker(bag, config, topics, lambda text: None, options, until)
    inputs = report.plot_inputs(result, stopped, LegRequest(horizon_s=1320.0))
    outputs = [o for o in inputs.outputs if o.valid]
    assert len(outputs) == 49 and inputs.advice is not None and inputs.truth
    fig = operator_figure(inputs)
    try:
        picture, numbers, residuals, sigma = fig.axes
        lines = picture.get_lines()
        by_label = {line.get_label(): line for line in lines}
        assert {"ownship", "target estimates", "advised leg", "truth"} <= set(by_label)
        assert len(by_label["ownship"].get_xdata()) == len(result.ownship)
        assert len(by_label["target estimates"].get_xdata()) == 49
        sights = [ln for ln in lines if len(ln.get_xdata()) == 2 and ln.get_alpha() == 0.2]
        assert len(sights) == 49  # a line of sight per bearing
        ellipses = [ln for ln in lines if len(ln.get_xdata()) == 73]
        assert len(ellipses) == len(range(0, 49, 6)) + 1  # every 6th estimate, and the last
        quality_rgb = {to_rgb(c) for c in QUALITY_COLORS.values()}
        assert {to_rgb(ln.get_color()) for ln in ellipses} <= quality_rgb
        assert to_rgb(ellipses[-1].get_color()) == QUALITY_COLORS[outputs[-1].quality]
        assert to_rgb(ellipses[0].get_color()) == QUALITY_COLORS[outputs[0].quality]
        dashed = [ln for ln in lines if ln.get_linestyle() == "--"]
        assert len(dashed) == len(inputs.advice.candidates)  # the candidates and the advised
        best = inputs.advice.best.leg.course_deg
        assert any(f"advised {best:03.0f}" in t.get_text() for t in picture.texts)
        (text,) = numbers.texts
        assert "leg advice at t = 10 min" in text.get_text() and "range" in text.get_text()
        (residual,) = [ln for ln in residuals.get_lines() if ln.get_label() == "target"]
        assert len(residual.get_ydata()) == 49
        assert np.nanmax(np.abs(residual.get_ydata())) < 5.0  # degrees: 1-degree bearings
        (range_sigma,) = [ln for ln in sigma.get_lines() if ln.get_label() == "target range σ"]
        assert len(range_sigma.get_ydata()) == 49
        for ax in (residuals, sigma):
            marks = [ln for ln in ax.get_lines() if ln.get_linestyle() == ":"]
            assert [float(np.asarray(ln.get_xdata())[0]) for ln in marks] == [
                pytest.approx((inputs.advice.time_s - outputs[0].time_s) / 60.0)
            ]
    finally:
        plt.close(fig)
    png = operator_plot(inputs, tmp_path / "plot.png")
    assert png.read_bytes()[:4] == b"\x89PNG" and png.stat().st_size > 50_000


def _start(
    best: float, median: float, motion: str, advised: dict[str, Any], oracle: dict[str, Any]
) -> dict[str, Any]:
    return {
        "best_rms_m": best,
        "median_rms_m": median,
        "attainable": best <= 0.5 * median,
        "target_motion": motion,
        "error_at_advice_m_median": 900.0,
        "advised": {"range_sigma": advised, "oracle": oracle},
        "legs": [
            {"course_deg": c, "final_rms_m": rms, "predicted_range_sigma_m_median": pred}
            for c, rms, pred in ((0.0, 100.0, 300.0), (30.0, 200.0, 200.0), (60.0, 300.0, 400.0))
        ],
    }


def test_a_miss_is_given_its_causes() -> None:
    """The report's "why" of a miss (advice_report.miss_causes): the median goal out of reach,
    a target that turns later, the solution's error (the oracle meets what the advice
    missed) or the criterion (the oracle misses it too)."""
    met = {"meets_best": True, "meets_median": True, "over_best": 1.0, "over_median": 0.3}
    only_best = {**met, "meets_median": False, "over_median": 0.7}
    neither = {**met, "meets_best": False, "meets_median": False, "over_best": 2.0}
    for o in (met, only_best, neither):
        o["legs_chosen"] = {"30": 3}
    assert miss_causes(_start(100.0, 400.0, "cv", neither, met), "range_sigma") == ["solution"]
    assert miss_causes(_start(100.0, 400.0, "turn", neither, neither), "range_sigma") == [
        "target turn",
        "criterion",
    ]
    # unattainable: the median goal is no one's to miss; the best goal still is
    assert miss_causes(_start(300.0, 400.0, "cv", only_best, only_best), "range_sigma") == [
        "unattainable"
    ]
    record = _start(300.0, 400.0, "cv", neither, only_best)
    assert miss_causes(record, "range_sigma") == ["unattainable", "solution"]
    assert "oracle 1.00 × best and 0.70 × median (30° × 3)" in miss_text(record, "range_sigma")
    # the predicted sigmas rank the legs 30, 0, 60; flying them 0, 30, 60
    assert prediction_rank_correlation(record) == pytest.approx(0.5)
