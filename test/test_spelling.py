"""Filter spellings (``ukf+student-t:gate=4:init=5``): one parser for every command, clear
errors naming the bad part, labels and spellings as inverses, options that win over the
command's lists, and cells that repeat another computed once."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ppf_tma.bag.offline import tracker_settings_from
from ppf_tma.cli import main
from ppf_tma.command_options import cell_spec, filter_choices
from ppf_tma.core.cell_results import CellResult
from ppf_tma.core.cells import CellSpec
from ppf_tma.core.filters import FILTERS
from ppf_tma.core.filters.config import GATE_GUARDS, LIKELIHOODS
from ppf_tma.core.montecarlo import StudyCell, run_study, twin_cells
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.spelling import SPELLING_KEYS, label_of, parse_spelling, spelling_of
from ppf_tma.core.tracking import TrackerConfig
from ppf_tma.interface.default_tracker import default_cell, tracker_label
from ppf_tma.studies.robust_grid import NOISES, filter_spelling, parse_filter, specs_for

PAPER = load_scenario("paper")


@pytest.mark.parametrize(
    ("text", "label", "fields"),
    [
        ("ekf", "ekf", {}),
        ("ppf+student-t", "ppf+student-t", {}),
        (
            "ukf+student-t:gate=4:init=5",
            "ukf+student-t gate=4 init=5",
            {"gate_sigma": 4.0, "init_scans": 5},
        ),
        (
            "rpekf:gate=3:guard=inflate:5",
            "rpekf gate=3 guard=inflate:5",
            {"gate_sigma": 3.0, "gate_guard": "inflate", "gate_max_consecutive": 5},
        ),
        ("ekf:gate=2.5:guard=off", "ekf gate=2.5 guard=off", {"gate_max_consecutive": 0}),
        ("ekf:init=3:gate=4", "ekf gate=4 init=3", {"gate_sigma": 4.0, "init_scans": 3}),
        ("ppf[alg1]:init=2", "ppf[alg1] init=2", {"ppf_variant": "alg1", "init_scans": 2}),
        ("mle+huber:init=3", "mle+huber init=3", {"init_scans": 3}),
        ("ukf+huber gate=4 init=5", "ukf+huber gate=4 init=5", {"init_scans": 5}),
        (
            "mle+student-t:window=3600:legs=16",
            "mle+student-t legs=16 window=3600",
            {"leg_threshold": 16.0, "mle_window_s": 3600.0},
        ),
        ("mle:legs=0", "mle", {"leg_threshold": 0.0}),
    ],
)
def test_spellings_parse_into_cells_with_their_labels(
    text: str, label: str, fields: dict[str, object]
) -> None:
    spelling = parse_spelling(text)
    cell = spelling.cell(5000)
    assert cell.label == label == label_of(text)
    for name, value in fields.items():
        assert getattr(cell, name) == value, name
    canonical = spelling_of(cell)
    assert parse_spelling(canonical).cell(5000) == cell  # spelling -> cell -> spelling
    assert parse_spelling(label).cell(5000) == cell  # a label reads as its spelling
    assert spelling_of(parse_spelling(canonical).cell(5000)) == canonical


def test_every_filter_likelihood_and_option_round_trips() -> None:
    count = 0
    for name in FILTERS:
        for likelihood in LIKELIHOODS:
            gates = (0.0, 3.0, 4.5) if name in ("ekf", "mpekf", "rpekf", "ukf") else (0.0,)
            for gate in gates:
                for guard, k in [(g, k) for g in GATE_GUARDS for k in (0, 2, 3)]:
                    for init in (1, 5):
                        cell = CellSpec(
                            name,
                            7 if name in ("pf", "ppf") else 0,
                            likelihood=likelihood,
                            gate_sigma=gate,
                            gate_guard=guard,
                            gate_max_consecutive=k,
                            init_scans=init,
                        )
                        back = parse_spelling(spelling_of(cell)).cell(cell.particles)
                        assert back.label == cell.label, cell
                        if cell.gates and k > 0:  # else the guard's settings are inert
                            assert back.filter_config(PAPER) == cell.filter_config(PAPER)
                        count += 1
    assert count > 100


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "kalman",
            "filter must be one of ppf, pf, ekf, mpekf, rpekf, ukf, imm, mle, got 'kalman'",
        ),
        ("ekf+cauchy", "likelihood must be one of gaussian, student-t, huber, got 'cauchy'"),
        ("ekf+", "name a likelihood after '+'"),
        ("ekf:gate", "option 'gate' has no value"),
        ("ekf::gate=4", "an empty option"),
        ("ekf:gates=4", "unknown option 'gates'; options are gate=, guard=, init=, lr="),
        ("mle:legs=-1", "legs must be a finite number >= 0 (threshold; 0: off), got '-1'"),
        ("ekf:window=60", "window= applies to mle, not ekf"),
        ("ekf:gate=x", "gate must be a finite number >= 0 (sigmas; 0: off), got 'x'"),
        ("ekf:gate=-1", "gate must be a finite number >= 0"),
        ("ekf:gate=inf", "gate must be a finite number >= 0"),
        ("ekf:gate=4:gate=3", "option 'gate' given twice"),
        ("pf+student-t:gate=4", "gate= applies to the gated Kalman filters"),
        ("mle:guard=off", "guard= applies to the gated Kalman filters"),
        ("ekf:init=0", "init must be an integer in [1, 10], got '0'"),
        ("ekf:init=2.5", "init must be an integer in [1, 10], got '2.5'"),
        ("ekf:guard=reset", "guard must be off, HOW or HOW:K with HOW one of inflate, restart"),
        ("ekf:guard=inflate:0", "K >= 1 gated bearings in a row"),
        ("ekf:guard=inflate:5:7", "option '7' has no value"),
        ("pf[alg1]", "only ppf has variants"),
        ("ppf[fast]", "PPF variant must be one of default, map"),
    ],
)
def test_bad_spellings_name_the_bad_part(text: str, message: str) -> None:
    with pytest.raises(ValueError) as err:
        parse_spelling(text)
    assert str(err.value).startswith(f"filter {text!r}: ")
    assert message in str(err.value)


def test_default_takes_no_options_and_the_old_parser_reads_spellings() -> None:
    assert filter_spelling("default") is None
    for text in ("default:gate=4", "default+huber"):
        with pytest.raises(ValueError, match="shipped configuration"):
            filter_spelling(text)
    assert parse_filter("ukf+student-t:gate=4:init=5") == ("ukf", "student-t")
    assert parse_filter("default") == (default_cell().filter, default_cell().likelihood)
    assert SPELLING_KEYS == (
        "gate",
        "guard",
        "init",
        "lr",
        "turn",
        "legs",
        "legrate",
        "legnu",
        "window",
        "reg",
    )


def test_spelled_options_win_over_the_command_lists() -> None:
    specs = specs_for(
        ["ukf+student-t:gate=4", "ekf", "ppf:init=5", "rpekf:init=2"],
        [100, 200],
        NOISES["t3"],
        0,
        gate_sigmas=(0.0, 3.0),
        init_scans=(1, 3),
    )
    labels = [s.label for s in specs]
    assert labels == [
        "ukf+student-t gate=4",
        "ukf+student-t gate=4 init=3",
        "ekf",
        "ekf init=3",
        "ekf gate=3",
        "ekf gate=3 init=3",
        "ppf init=5",
        "ppf init=5",
        "rpekf init=2",
        "rpekf gate=3 init=2",
    ]
    assert [s.particles for s in specs if s.filter == "ppf"] == [100, 200]
    guarded = specs_for(
        ["ekf:gate=4:guard=inflate:5"],
        [1],
        NOISES["gaussian"],
        0,
        gate_max_consecutive=2,
        gate_guard="restart",
    )
    assert (guarded[0].gate_guard, guarded[0].gate_max_consecutive) == ("inflate", 5)
    cell = cell_spec("ppf[alg1]:init=3", 50, 3.0, "map", init_scans=1)
    assert (cell.ppf_variant, cell.init_scans, cell.particles) == ("alg1", 3, 50)


def test_help_names_the_options() -> None:
    text = filter_choices()
    for part in (":gate=G", ":guard=off|restart|inflate[:K]", ":init=M", "default"):
        assert part in text, part


def test_bag_track_reads_a_spelling() -> None:
    config, _ = tracker_settings_from(None, "ukf+student-t:gate=4:init=5", gate_sigma=2.0)
    assert (config.filter, config.likelihood, config.gate_sigma, config.init_scans) == (
        "ukf",
        "student-t",
        4.0,  # the spelling wins over --gate-sigma
        5,
    )
    config, _ = tracker_settings_from(None, "ekf", gate_sigma=2.0, init_scans=3)
    # ekf is the textbook EKF in every command: Gaussian; the options fill what it leaves
    assert (config.likelihood, config.gate_sigma, config.init_scans) == ("gaussian", 2.0, 3)
    config, _ = tracker_settings_from(None, "ekf")  # not the tracker's student-t and gate 4
    assert (config.likelihood, config.gate_sigma, config.init_scans) == ("gaussian", 0.0, 1)
    assert tracker_label(config) == "ekf" != tracker_label(TrackerConfig(filter="ekf"))
    # the tracker's shipped parameters make filter: ekf the robust, gated EKF, legs tested
    assert tracker_label(TrackerConfig(filter="ekf")) == "ekf+student-t gate=4 legs=16"
    config, _ = tracker_settings_from(None, "mle+student-t")  # no leg detection: legs=0
    assert config.leg_threshold == 0.0 and TrackerConfig().leg_threshold > 0.0
    config, _ = tracker_settings_from(None, "ppf+student-t:init=5:reg=on", particles=300)
    assert (config.regularise, config.init_scans, config.particles) == (True, 5, 300)
    assert tracker_label(config) == "ppf+student-t init=5 reg=on"
    with pytest.raises(ValueError, match="PPF variant is set by the tracker's PPF"):
        tracker_settings_from(None, "ppf[alg1]")
    with pytest.raises(ValueError, match="gate= applies to the gated Kalman"):
        tracker_settings_from(None, "pf:gate=4")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "--filter", "ekf:gate=x"], "gate must be a finite number >= 0"),
        (["montecarlo", "--filters", "ekf,pf:init=99"], "init must be an integer in [1, 10]"),
        (["study", "--filters", "ukf:gaet=4"], "unknown option 'gaet'"),
    ],
)
def test_the_commands_refuse_a_bad_spelling_in_one_line(args: list[str], message: str) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "ppf_tma.cli", *args], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2
    assert message in proc.stderr and "Traceback" not in proc.stderr, proc.stderr


def test_montecarlo_runs_a_spelled_cell_once(tmp_path: Path) -> None:
    path = tmp_path / "mc.json"
    args = ["montecarlo", "--filters", "ekf+huber:gate=4:init=5,ekf", "--gate-sigma", "0,3"]
    args += ["--init-scans", "1,2", "--nu", "inf", "--runs", "3", "--workers", "1"]
    assert main([*args, "--json", str(path)]) == 0
    labels = [c["filter"] for c in json.loads(path.read_text())["cells"]]
    assert labels == [
        "ekf+huber gate=4 init=5",
        "ekf",
        "ekf init=2",
        "ekf gate=3",
        "ekf gate=3 init=2",
    ]


def test_a_cell_that_repeats_another_is_computed_once_and_equals_its_run() -> None:
    plain = CellSpec("ukf", 0, 3.0, likelihood="student-t", gate_sigma=4.0)
    alias = dataclasses.replace(plain, alias="default")
    cells = [
        StudyCell(PAPER, plain),
        StudyCell(PAPER, CellSpec("ekf", 0)),
        StudyCell(PAPER, alias),
    ]
    assert twin_cells(cells) == [0, 1, 0]
    done: list[int] = []
    both = run_study(PAPER, [plain, alias], 6, 4, workers=1, progress=done.append)
    alone = run_study(PAPER, [alias], 6, 4, workers=1)[0]
    assert sum(done) == 12  # every cell's runs are counted
    np.testing.assert_array_equal(both[1].errors_m, alone.errors_m)
    timings = {"seconds", "filter_seconds", "ms_per_step", "seconds_per_500_runs"}

    def numbers(result: CellResult) -> dict[str, object]:
        return {k: v for k, v in result.summary(detail=True).items() if k not in timings}

    assert numbers(both[1]) == numbers(alone)  # the alias's own bootstrap draws included
    assert both[1].summary()["filter"] == "default"


def test_a_gate_the_filter_does_not_have_does_not_keep_twins_apart() -> None:
    """The tracker's default gate is 4 sigma and its particle filters are regularised;
    ``mle`` has neither, so ``default`` (mle with gate_sigma 4 and regularise on) computes
    what ``mle+student-t`` does, and is computed once."""
    mle = CellSpec("mle", 0, likelihood="student-t")
    shipped = dataclasses.replace(
        mle, gate_sigma=4.0, gate_guard="inflate", regularise=True, alias="default"
    )
    ekf = CellSpec("ekf", 0)
    cells = [
        StudyCell(PAPER, mle),
        StudyCell(PAPER, shipped),
        StudyCell(PAPER, ekf),
        StudyCell(PAPER, dataclasses.replace(ekf, gate_guard="inflate")),  # no gate: no guard
        StudyCell(PAPER, dataclasses.replace(ekf, gate_sigma=4.0)),  # a gate the ekf has
    ]
    assert twin_cells(cells) == [0, 0, 2, 2, 4]
    assert shipped.computed() == mle and ekf.computed() == ekf
    pf = CellSpec("pf", 100, regularise=True)
    assert pf.computed() == pf  # a particle filter has the kernel
    alone = run_study(PAPER, [shipped], 4, 4, workers=1)[0]
    np.testing.assert_array_equal(
        alone.errors_m, run_study(PAPER, [mle], 4, 4, workers=1)[0].errors_m
    )
