"""record-sim, info and track without ROS; the bags read back with independent readers.

Independent readers: the ``mcap`` + ``mcap-ros2-support`` packages (mcap bags, decoding CDR
with the embedded schemas) and Python's ``sqlite3`` module (sqlite3 bags), plus PyYAML for
``metadata.yaml``.  None of them is rosbags.
"""

from __future__ import annotations

import csv
import json
import math
import sqlite3
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from helpers.fields import NAN, nan_safe

from ppf_tma.bag.build import message_to_dict
from ppf_tma.bag.reader import BagReader, read_raw
from ppf_tma.bag.simbag import sim_messages, stamp_ns
from ppf_tma.cli import main
from ppf_tma.core.quality import QUALITY_NAMES
from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import Simulation
from ppf_tma.interface.default_tracker import default_tracker_config
from ppf_tma.interface.simulated_advice import advised_simulation

SIM_TOPICS = {
    "/ownship/odom": "nav_msgs/msg/Odometry",
    "/bearing": "ppf_tma_msgs/msg/Bearing",
    "/target/truth": "nav_msgs/msg/Odometry",
    "/clock": "rosgraph_msgs/msg/Clock",
}


def run(*argv: str) -> int:
    return main(["bag", *argv])


@pytest.fixture(scope="module")
def sim_bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The paper scenario, seed 5, in both storages."""
    root = tmp_path_factory.mktemp("sim")
    bags = {}
    for storage in ("mcap", "sqlite3"):
        bags[storage] = root / storage
        assert (
            run("record-sim", "--out", str(bags[storage]), "--seed", "5", "--storage", storage)
            == 0
        )
    return bags


def _metadata(bag: Path) -> dict[str, Any]:
    info: dict[str, Any] = yaml.safe_load((bag / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"
    ]
    return info


def test_record_sim_writes_rosbag2_metadata(sim_bags: dict[str, Path]) -> None:
    for storage, bag in sim_bags.items():
        meta = _metadata(bag)
        assert meta["version"] == 9 and meta["storage_identifier"] == storage
        topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
        assert {n: t["topic_metadata"]["type"] for n, t in topics.items()} == SIM_TOPICS
        counts = {n: t["message_count"] for n, t in topics.items()}
        assert counts == {
            "/ownship/odom": 1921,
            "/bearing": 49,
            "/target/truth": 49,
            "/clock": 1921,
        }
        assert meta["message_count"] == sum(counts.values())
        assert meta["starting_time"]["nanoseconds_since_epoch"] == 10**18  # stamp 1e9 s
        assert meta["duration"]["nanoseconds"] == 1920 * 10**9
        for t in topics.values():
            assert t["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
            assert t["topic_metadata"]["offered_qos_profiles"][0]["reliability"] == "reliable"
        files = meta["relative_file_paths"]
        assert files == [f"{bag.name}.{'mcap' if storage == 'mcap' else 'db3'}"]


def test_record_sim_is_the_sim_stream_stamped_in_scenario_time(sim_bags: dict[str, Path]) -> None:
    """Same bytes in both storages; each message is the conversion of the sim's event."""
    mcap, sql = read_raw(sim_bags["mcap"]), read_raw(sim_bags["sqlite3"])
    assert mcap == sql
    config = SimConfig(seed=5, start_time_s=1.0e9, publish_clock=True)
    want = list(sim_messages(config, clock=True))
    with BagReader(sim_bags["mcap"]) as bag:
        got = list(bag.messages())
    assert len(got) == len(want)
    for (topic, stamp, msg), (wtopic, _, wtime, fields) in zip(got, want, strict=True):
        assert topic == wtopic
        assert stamp == stamp_ns(fields) == round(wtime * 1e9)
        assert message_to_dict(msg) == fields


def test_same_seed_same_bag_other_seed_other_bearings(
    tmp_path: Path, sim_bags: dict[str, Path]
) -> None:
    assert run("record-sim", "--out", str(tmp_path / "again"), "--seed", "5") == 0
    assert read_raw(tmp_path / "again") == read_raw(sim_bags["mcap"])
    assert (
        run(
            "record-sim",
            "--out",
            str(tmp_path / "t3"),
            "--seed",
            "5",
            "--noise",
            "student-t",
            "--nu",
            "3",
        )
        == 0
    )
    a, b = read_raw(tmp_path / "t3"), read_raw(sim_bags["mcap"])
    assert a["/ownship/odom"] == b["/ownship/odom"] and a["/target/truth"] == b["/target/truth"]
    assert all(x != y for x, y in zip(a["/bearing"], b["/bearing"], strict=True))


def test_mcap_bag_decodes_with_mcap_ros2(sim_bags: dict[str, Path]) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path = sim_bags["mcap"] / "mcap.mcap"
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == set(SIM_TOPICS.values())
        assert all(s.encoding == "ros2msg" for s in schemas.values())
        assert "MSG: std_msgs/Header" in schemas["ppf_tma_msgs/msg/Bearing"].data.decode()
        assert {c.topic for c in summary.channels.values()} == set(SIM_TOPICS)
        assert all(c.message_encoding == "cdr" for c in summary.channels.values())
        decoded = list(reader.iter_decoded_messages())
    assert len(decoded) == 3940
    config = SimConfig(seed=5, start_time_s=1.0e9, publish_clock=True)
    want = list(sim_messages(config, clock=True))
    bearings = [(m, d) for _, c, m, d in decoded if c.topic == "/bearing"]
    want_bearings = [f for t, _, _, f in want if t == "/bearing"]
    for (message, msg), fields in zip(bearings, want_bearings, strict=True):
        assert message.log_time == stamp_ns(fields)
        assert msg.bearing == fields["bearing"] and msg.contact_id == fields["contact_id"]
        assert msg.header.stamp.sec == fields["header"]["stamp"]["sec"]
    odoms = [d for _, c, _, d in decoded if c.topic == "/ownship/odom"]
    want_odoms = [f for t, _, _, f in want if t == "/ownship/odom"]
    for msg, fields in zip(odoms, want_odoms, strict=True):
        assert msg.pose.pose.position.x == fields["pose"]["pose"]["position"]["x"]
        assert msg.twist.twist.linear.y == fields["twist"]["twist"]["linear"]["y"]


def test_sqlite3_bag_reads_with_the_sqlite3_module(sim_bags: dict[str, Path]) -> None:
    bag = sim_bags["sqlite3"]
    db = sqlite3.connect(bag / "sqlite3.db3")
    try:
        topics = {
            row[1]: row
            for row in db.execute(
                "SELECT id, name, type, serialization_format, type_description_hash FROM topics"
            )
        }
        assert {n: r[2] for n, r in topics.items()} == SIM_TOPICS
        assert all(r[3] == "cdr" and r[4].startswith("RIHS01_") for r in topics.values())
        defs = {
            row[0]: row
            for row in db.execute(
                "SELECT topic_type, encoding, encoded_message_definition FROM message_definitions"
            )
        }
        assert set(defs) == set(SIM_TOPICS.values())
        assert all(r[1] == "ros2msg" for r in defs.values())
        by_topic: dict[str, list[tuple[int, bytes]]] = {n: [] for n in topics}
        names = {r[0]: n for n, r in topics.items()}
        for topic_id, stamp, data in db.execute(
            "SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id"
        ):
            by_topic[names[topic_id]].append((stamp, bytes(data)))
    finally:
        db.close()
    # the same bytes as the mcap bag, which mcap-ros2 decodes (test above)
    assert by_topic == read_raw(sim_bags["mcap"])
    with (sim_bags["mcap"] / "mcap.mcap").open("rb") as f:
        from mcap.reader import make_reader

        summary = make_reader(f).get_summary()
        assert summary is not None
        schemas = {s.name: s.data.decode() for s in summary.schemas.values()}
    assert {t: r[2] for t, r in defs.items()} == schemas


def test_info_reports_topics_counts_duration(
    sim_bags: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    for storage, bag in sim_bags.items():
        assert run("info", str(bag)) == 0
        out = capsys.readouterr().out
        assert f"Storage id:        {storage}" in out
        assert "Duration:          1920.000000000s" in out
        assert "Messages:          3940" in out
        assert "(1000000000.000000000)" in out
        for topic, msgtype in SIM_TOPICS.items():
            line = next(ln for ln in out.splitlines() if f"Topic: {topic} " in ln)
            assert f"Type: {msgtype} " in line
        assert "| Count: 49 |" in out and "| Count: 1921 |" in out


def _estimates(bag: Path) -> list[dict[str, Any]]:
    with BagReader(bag) as b:
        return [nan_safe(message_to_dict(m)) for _, _, m in b.messages(["/track/estimate"])]


def _assert_quality_columns(
    estimates: list[dict[str, Any]], rows: list[dict[str, str]], entries: list[dict[str, Any]]
) -> None:
    """The solution quality (issue 22 item 1) in ``bag track``'s CSV and JSON: the state's
    name, the sigmas (the course's in degrees) and the bearing-rate residual, the numbers of
    the estimate messages written beside them (a residual not known yet, the first
    estimate's, is empty in the CSV and null in the JSON)."""
    names = {code: name for code, name in enumerate(QUALITY_NAMES)}
    for est, row, entry in zip(estimates, rows, entries, strict=True):
        assert row["quality"] == entry["quality"] == names[est["quality"]]
        assert float(row["range_sigma_m"]) == entry["range_sigma_m"] == est["range_sigma"]
        assert float(row["course_sigma_deg"]) == entry["course_sigma_deg"]
        assert entry["course_sigma_deg"] == pytest.approx(math.degrees(est["course_sigma"]))
        assert float(row["speed_sigma_mps"]) == entry["speed_sigma_mps"] == est["speed_sigma"]
        residual = est["bearing_rate_residual"]
        if residual == NAN:  # nan_safe's NaN: not known yet
            assert row["bearing_rate_residual_rad_s"] == "" and (
                entry["bearing_rate_residual_rad_s"] is None
            )
        else:
            assert float(row["bearing_rate_residual_rad_s"]) == residual
            assert entry["bearing_rate_residual_rad_s"] == residual
    assert entries[0]["quality"] == "unobservable"  # the first bearing's prior
    assert entries[0]["bearing_rate_residual_rad_s"] is None  # one bearing: no rate
    assert entries[-1]["quality"] in {"converging", "solid"}
    sigmas = [e["range_sigma_m"] for e in entries]
    assert sigmas[-1] < sigmas[0] / 3.0  # the ownship's turn brought the range


def test_track_offline_outputs(
    sim_bags: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, csv_path, json_path, png = (tmp_path / n for n in ("out", "t.csv", "t.json", "t.png"))
    assert (
        run(
            "track",
            str(sim_bags["sqlite3"]),
            "--filter",
            "ppf+gaussian",
            "--particles",
            "500",
            "--seed",
            "3",
            "--out",
            str(out),
            "--csv",
            str(csv_path),
            "--json",
            str(json_path),
            "--plot",
            str(png),
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "49 estimates from 49 bearings and 1921 odometry messages" in text
    assert "contact target: final position error" in text
    assert _metadata(out)["storage_identifier"] == "sqlite3"  # the input's storage
    estimates = _estimates(out)
    rows = list(csv.DictReader(csv_path.open()))
    data = json.loads(json_path.read_text())
    assert len(estimates) == len(rows) == len(data["estimates"]) == 49
    assert data["config"]["particles"] == 500 and data["config"]["seed"] == 3
    for est, row, entry in zip(estimates, rows, data["estimates"], strict=True):
        assert est["state"][0] == float(row["x_m"]) == entry["x_m"]
        assert est["header"]["stamp"]["sec"] + est["header"]["stamp"]["nanosec"] * 1e-9 == (
            pytest.approx(entry["time_s"], abs=1e-9)
        )
        assert entry["error_m"] is not None and float(row["error_m"]) == entry["error_m"]
        assert est["particles"] == 500 and est["filter"] == "ppf" and est["valid"]
    assert [e["scans"] for e in estimates] == list(range(1, 50))
    _assert_quality_columns(estimates, rows, data["estimates"])
    final = data["summary"]["final_error_m"]["target"]
    assert final == data["estimates"][-1]["error_m"] and final < 1000.0
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    with BagReader(out) as b:
        odom = [message_to_dict(m) for _, _, m in b.messages(["/track/odom"])]
    assert [o["pose"]["pose"]["position"]["x"] for o in odom] == [e["state"][0] for e in estimates]
    assert {o["child_frame_id"] for o in odom} == {"target"}


def test_track_is_deterministic_and_reads_params(
    sim_bags: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    params = tmp_path / "tracker.yaml"
    params.write_text(
        "tracker:\n  ros__parameters:\n    filter: pf\n    particles: 300\n"
        "    seed: 11\n    process_noise: 5.0e-5\n"
    )
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    assert (
        run("track", str(sim_bags["mcap"]), "--params", str(params), "--out", str(a), "--quiet")
        == 0
    )
    assert (
        run(
            "track",
            str(sim_bags["sqlite3"]),
            "--params",
            str(params),
            "--out",
            str(b),
            "--storage",
            "mcap",
            "--quiet",
        )
        == 0
    )
    assert (
        run(
            "track",
            str(sim_bags["mcap"]),
            "--params",
            str(params),
            "--particles",
            "301",
            "--out",
            str(c),
            "--quiet",
        )
        == 0
    )
    capsys.readouterr()
    ea, eb, ec = _estimates(a), _estimates(b), _estimates(c)
    assert ea == eb  # same input, same seed: the same numbers, whatever the storage
    assert {e["filter"] for e in ea} == {"pf"} and {e["particles"] for e in ea} == {300}
    assert {e["particles"] for e in ec} == {301}  # the option overrides the file
    assert read_raw(a) == read_raw(b)


def test_track_several_contacts(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / "three"
    assert (
        run(
            "record-sim",
            "--out",
            str(bag),
            "--contacts",
            "a",
            "b",
            "c",
            "--seed",
            "2",
            "--no-clock",
        )
        == 0
    )
    assert "/clock" not in read_raw(bag)
    assert (
        run("track", str(bag), "--particles", "300", "--json", str(tmp_path / "t.json"), "--quiet")
        == 0
    )
    capsys.readouterr()
    data = json.loads((tmp_path / "t.json").read_text())
    assert data["summary"]["contacts"] == ["a", "b", "c"]
    assert set(data["summary"]["final_error_m"]) == {"a", "b", "c"}
    per_contact = [sum(e["contact_id"] == c for e in data["estimates"]) for c in "abc"]
    assert per_contact == [49, 49, 49]
    truths = {
        c: np.array(
            [[e["true_x_m"], e["true_y_m"]] for e in data["estimates"] if e["contact_id"] == c]
        )
        for c in "abc"
    }
    assert not np.allclose(truths["a"], truths["b"])  # distinct targets, matched by child frame


def test_the_commands_import_neither_rosbags_nor_rclpy() -> None:
    import subprocess
    import sys

    code = (
        "import sys; from ppf_tma.cli import build_parser; build_parser(); "
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('rosbags', 'rclpy')))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True
    ).stdout
    assert out.strip() == "[]"


def _rewrite(src: Path, dst: Path, shift: Any) -> None:
    """Copy a bag, moving each message's bag time by ``shift(topic, stamp_ns)`` ns (or
    dropping it when that returns None): a bag recorded in another order."""
    from ppf_tma.bag.writer import BagWriter

    raw = read_raw(src)
    items = sorted(
        (
            (s2, t, d)
            for t, msgs in raw.items()
            for s, d in msgs
            if (s2 := shift(t, s)) is not None
        ),
        key=lambda x: x[0],
    )
    with BagWriter(dst, "mcap") as writer:
        for topic, msgtype in SIM_TOPICS.items():
            writer.add_topic(topic, msgtype)
        for stamp, topic, data in items:
            writer.write(topic, stamp, data)


def test_track_holds_a_bearing_until_its_odometry(
    sim_bags: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """In a live recording a bearing may come before the odometry of its stamp (another
    topic); track holds it, like the node, until that odometry or odom_wait_s of bag time."""
    early = tmp_path / "early"
    _rewrite(
        sim_bags["mcap"], early, lambda t, s: s - 1_000_000 if t == "/bearing" else s
    )  # 1 ms before its odometry
    args = ["--particles", "200", "--quiet"]
    assert run("track", str(sim_bags["mcap"]), *args, "--out", str(tmp_path / "a")) == 0
    assert run("track", str(early), *args, "--out", str(tmp_path / "b")) == 0
    assert "dropped: none" in capsys.readouterr().out
    assert (
        read_raw(tmp_path / "a")["/track/estimate"] == read_raw(tmp_path / "b")["/track/estimate"]
    )
    # no odometry from 996 s to 1004 s: the bearing at 1000 s waits (odom_wait_s of bag
    # time) and is then dropped: the newest odometry then is 5 s (> max_odom_age) old
    gap = tmp_path / "gap"
    lo, hi = 10**18 + 995 * 10**9, 10**18 + 1005 * 10**9
    _rewrite(
        sim_bags["mcap"],
        gap,
        lambda t, s: (
            None
            if t == "/ownship/odom" and lo < s < hi
            else s - 1_000_000
            if t == "/bearing"
            else s
        ),
    )
    assert run("track", str(gap), *args) == 0
    cap = capsys.readouterr()
    assert "48 estimates from 49 bearings" in cap.out and "no_odometry 1" in cap.out
    assert "is 5.000 s newer than the newest odometry (> max_odom_age 2 s)" in cap.err, cap.err


def test_record_sim_advised_flies_the_leg_the_sim_advises(tmp_path: Path) -> None:
    out = tmp_path / "advised"
    args = ["record-sim", "--out", str(out), "--ownship-mode", "advised", "--advise-at-s", "600"]
    assert run(*args) == 0
    config = SimConfig(ownship_mode="advised", advise_at_s=600.0)
    simulation, advice = advised_simulation(Simulation(config), default_tracker_config())
    assert advice is not None
    with BagReader(out) as bag:
        odometry = [m for t, _, m in bag.messages(["/ownship/odom"])]
    preset = Simulation(SimConfig())
    times = np.array([0.0, 600.0, 1200.0, 1920.0])
    for t in times:
        msg = odometry[int(t)]  # 1 Hz from 0 s
        want = simulation.ownship.state(np.array([t]))[0]
        assert msg.pose.pose.position.x == pytest.approx(want[0], abs=1e-6)
        assert msg.pose.pose.position.y == pytest.approx(want[2], abs=1e-6)
    # the preset's ownship until 600 s, the advised leg's course at the end
    before = preset.ownship.state(np.array([600.0]))[0]
    assert odometry[600].pose.pose.position.x == pytest.approx(before[0], abs=1e-6)
    end = simulation.ownship.state(np.array([1920.0]))[0]
    course = np.degrees(np.arctan2(end[1], end[3])) % 360.0
    assert course == pytest.approx(advice.best.leg.course_deg, abs=1e-6)
