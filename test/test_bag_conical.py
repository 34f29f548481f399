"""A towed array's bag: record-sim writes cone angles (Bearing.CONICAL) and bag track resolves
them as the tracker does, writing the ambiguity into the estimates, the CSV and the markers
(no ROS)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import pytest

from ppf_tma.bag.build import message_to_dict
from ppf_tma.bag.reader import BagReader
from ppf_tma.cli import main
from ppf_tma.core.models import CONICAL
from ppf_tma.interface.markers import MIRROR_NAMESPACES

TURN_START_S = 1e9 + 720.0
"""The paper preset's ownship turn begins here (stamps start at 1e9 s)."""


def run(*argv: str) -> int:
    return main(["bag", *argv])


def messages(bag: Path, topic: str) -> list[Any]:
    with BagReader(bag) as reader:
        return [message_to_dict(m) for _, _, m in reader.messages([topic])]


def stamp(msg: dict[str, Any]) -> float:
    return float(msg["header"]["stamp"]["sec"]) + float(msg["header"]["stamp"]["nanosec"]) * 1e-9


def test_a_conical_bag_is_tracked_and_resolved_after_the_turn(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag, out, csv_path, json_path = (tmp_path / n for n in ("in", "out", "t.csv", "t.json"))
    assert (
        run("record-sim", "--out", str(bag), "--bearing-reference", "conical", "--seed", "2") == 0
    )
    bearings = messages(bag, "/bearing")
    assert len(bearings) == 49
    assert all(b["reference"] == CONICAL and 0.0 <= b["bearing"] <= math.pi for b in bearings)
    assert (
        run("track", str(bag), "--out", str(out), "--csv", str(csv_path), "--json", str(json_path))
        == 0
    )
    text = capsys.readouterr().out
    assert "49 estimates from 49 bearings" in text
    estimates = messages(out, "/track/estimate")
    assert len(estimates) == 49
    before = [e for e in estimates if stamp(e) < TURN_START_S]
    assert before and not any(e["ambiguity_resolved"] for e in before)
    assert all(all(math.isfinite(v) for v in e["mirror_state"]) for e in before)
    assert all("left/right ambiguous" in e["status"] for e in before)
    resolved = [e for e in estimates if e["ambiguity_resolved"]]
    assert resolved and stamp(resolved[0]) > TURN_START_S
    assert "ambiguity resolved" in resolved[0]["status"]
    assert all(all(math.isnan(v) for v in e["mirror_state"]) for e in resolved)
    rows = list(csv.DictReader(csv_path.open()))
    assert [r["ambiguity_resolved"] for r in rows] == [
        str(e["ambiguity_resolved"]) for e in estimates
    ]
    assert rows[0]["mirror_x_m"] and not rows[-1]["mirror_x_m"]
    summary = json.loads(json_path.read_text())["summary"]
    assert summary["final_error_m"]["target"] < 1000.0
    markers = [m for arr in messages(out, "/track/markers") for m in arr["markers"]]
    added = {m["ns"] for m in markers if m["action"] == 0}
    deleted = {m["ns"] for m in markers if m["action"] == 2}
    assert set(MIRROR_NAMESPACES) <= added and set(MIRROR_NAMESPACES) <= deleted
