"""Bad input to ``ppf-tma bag``: one clear line on stderr and a non-zero exit, no traceback.

Covered: a missing bag, a folder that is no bag, truncated and corrupt storage files (mcap and
sqlite3), unreadable metadata, a missing storage file, an unknown storage format (in the bag
and as an option), a bag without the needed topics, a needed topic of an unknown type, an
existing output, DDS not limited to loopback; and unknown topics, which are skipped with a
warning.
"""

from __future__ import annotations

import os
import shutil
import sqlite3
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml

from ppf_tma.cli import main


@pytest.fixture(scope="module")
def good(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("good")
    bags = {}
    for storage in ("mcap", "sqlite3"):
        bags[storage] = root / storage
        assert (
            main(
                [
                    "bag",
                    "record-sim",
                    "--out",
                    str(bags[storage]),
                    "--storage",
                    storage,
                    "--no-clock",
                ]
            )
            == 0
        )
    return bags


def _storage_file(bag: Path) -> Path:
    return next(p for p in bag.iterdir() if p.suffix in (".mcap", ".db3"))


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def _edit(path: Path, change: Callable[[bytearray], bytearray]) -> None:
    path.write_bytes(bytes(change(bytearray(path.read_bytes()))))


def _flip(data: bytearray, start: int, count: int = 400) -> bytearray:
    for i in range(start, min(start + count, len(data))):
        data[i] ^= 0x5A
    return data


def expect_error(capsys: pytest.CaptureFixture[str], argv: list[str], *needles: str) -> str:
    """Run ``ppf-tma bag …``: non-zero exit, exactly one stderr line containing *needles*."""
    code = main(["bag", *argv])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code != 0, err
    assert len(lines) == 1, err
    assert lines[0].startswith(f"ppf-tma bag {argv[0]}: error: "), err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


BAG_COMMANDS = [["info"], ["track", "--particles", "50", "--quiet"]]


@pytest.mark.parametrize("command", BAG_COMMANDS, ids=["info", "track"])
def test_missing_and_non_bags(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: list[str], good: dict[str, Path]
) -> None:
    expect_error(capsys, [command[0], str(tmp_path / "nope"), *command[1:]], "no such bag")
    folder = tmp_path / "folder"
    folder.mkdir()
    shutil.copy(_storage_file(good["mcap"]), folder)
    expect_error(capsys, [command[0], str(folder), *command[1:]], "no metadata.yaml")
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    expect_error(capsys, [command[0], str(text), *command[1:]], "unknown storage format '.txt'")


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_truncated_and_corrupt_storage(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], storage: str, good: dict[str, Path]
) -> None:
    cases: dict[str, Callable[[bytearray], bytearray]] = {
        "truncated": lambda d: d[: len(d) // 2],
        "garbage": lambda d: bytearray(os.urandom(len(d))),
        "empty": lambda d: bytearray(),
        "flipped-head": lambda d: _flip(d, 100),
        "flipped-first-chunk": lambda d: _flip(d, 5000),
    }
    # Our mcap files carry CRCs, which `info --verify` and `track` check; plain `info` reads the
    # summary only.  sqlite3 keeps no checksum of its pages' contents, so a flipped byte there
    # may go unnoticed; the rest must be detected:
    commands = [*BAG_COMMANDS, ["info", "--verify"]]
    for name, change in cases.items():
        bag = _copy(good[storage], tmp_path / name)
        _edit(_storage_file(bag), change)
        for command in commands:
            must_fail = name in {"truncated", "garbage", "empty"} or (
                storage == "mcap" and command != ["info"]
            )
            code = main(["bag", command[0], str(bag), *command[1:]])
            err = capsys.readouterr().err.strip().splitlines()
            if code == 0:  # damage in a part this command does not read, or not detectable
                assert not must_fail, (name, command, err)
                continue
            assert code == 2, (name, command, err)
            assert len(err) == 1 and "corrupt bag" in err[0], (name, err)
            assert str(bag) in err[0]


def test_metadata_problems(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], good: dict[str, Path]
) -> None:
    bag = _copy(good["mcap"], tmp_path / "yaml")
    (bag / "metadata.yaml").write_text("::: [ not yaml")
    expect_error(capsys, ["info", str(bag)], "metadata")
    bag = _copy(good["mcap"], tmp_path / "keys")
    (bag / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n"
    )
    expect_error(capsys, ["info", str(bag)], "truncated or corrupt bag", "missing")
    bag = _copy(good["sqlite3"], tmp_path / "nofile")
    _storage_file(bag).unlink()
    expect_error(capsys, ["track", str(bag)], "missing")


def test_unknown_storage(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    good: dict[str, Path],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    bag = _copy(good["mcap"], tmp_path / "foo")
    meta = bag / "metadata.yaml"
    meta.write_text(
        meta.read_text().replace("storage_identifier: mcap", "storage_identifier: rosbag_v2")
    )
    expect_error(capsys, ["info", str(bag)], "unknown storage format 'rosbag_v2'")
    expect_error(capsys, ["track", str(bag)], "unknown storage format 'rosbag_v2'")
    expect_error(
        capsys,
        ["record-sim", "--out", str(tmp_path / "x"), "--storage", "bag"],
        "unknown storage format 'bag'",
    )
    expect_error(
        capsys,
        ["track", str(good["mcap"]), "--out", str(tmp_path / "y"), "--storage", "zip"],
        "unknown storage format 'zip'",
    )
    expect_error(
        capsys,
        ["record", "--out", str(tmp_path / "z"), "--all", "--storage", "db"],
        "unknown storage format 'db'",
    )
    assert not any((tmp_path / n).exists() for n in "xyz")


def test_bag_without_the_needed_topics(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    good: dict[str, Path],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")  # play checks the bag
    out = tmp_path / "estimates"
    assert (
        main(
            ["bag", "track", str(good["mcap"]), "--particles", "50", "--quiet", "--out", str(out)]
        )
        == 0
    )
    capsys.readouterr()
    expect_error(
        capsys, ["track", str(out)], "no ownship in the bag: no /ownship/odom", "/track/estimate"
    )
    expect_error(
        capsys,
        ["track", str(good["mcap"]), "--bearing-topic", "/sonar/bearing"],
        "no /sonar/bearing topic",
    )
    expect_error(capsys, ["play", str(good["mcap"]), "--topics", "/nothing"], "no topic /nothing")


def _add_topic(bag: Path, name: str, msgtype: str, count: int) -> None:
    """Add a topic of a type nobody knows (no definition) to a sqlite3 bag, and to its
    metadata, the way an old or foreign recorder would have written it."""
    db = sqlite3.connect(_storage_file(bag))
    with db:
        (topic_id,) = db.execute("SELECT MAX(id) + 1 FROM topics").fetchone()
        db.execute("INSERT INTO topics VALUES (?, ?, ?, 'cdr', '', '')", (topic_id, name, msgtype))
        for k in range(count):
            db.execute(
                "INSERT INTO messages (topic_id, timestamp, data) VALUES (?, ?, ?)",
                (topic_id, 10**18 + k * 10**9, b"\x00\x01\x00\x00\x07\x00\x00\x00"),
            )
    db.close()
    meta_path = bag / "metadata.yaml"
    meta = yaml.safe_load(meta_path.read_text())
    info = meta["rosbag2_bagfile_information"]
    info["topics_with_message_count"].append(
        {
            "message_count": count,
            "topic_metadata": {
                "name": name,
                "type": msgtype,
                "serialization_format": "cdr",
                "offered_qos_profiles": [],
                "type_description_hash": "",
            },
        }
    )
    info["message_count"] += count
    info["files"][0]["message_count"] += count
    meta_path.write_text(yaml.safe_dump(meta))


def test_unknown_topics_are_skipped_with_a_warning(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], good: dict[str, Path]
) -> None:
    bag = _copy(good["sqlite3"], tmp_path / "extra")
    _add_topic(bag, "/sonar/raw", "acme_msgs/msg/Ping", 3)
    assert main(["bag", "info", str(bag)]) == 0
    assert "Topic: /sonar/raw" in capsys.readouterr().out
    assert main(["bag", "track", str(bag), "--particles", "50", "--quiet"]) == 0
    cap = capsys.readouterr()
    assert "49 estimates from 49 bearings" in cap.out
    assert cap.err.strip().splitlines() == [
        "warning: skipping topic /sonar/raw (acme_msgs/msg/Ping): not used by track"
    ]


def test_needed_topic_of_an_unknown_type(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], good: dict[str, Path]
) -> None:
    bag = _copy(good["sqlite3"], tmp_path / "othertype")
    _add_topic(bag, "/sonar/bearing", "acme_msgs/msg/Bearing", 2)
    expect_error(
        capsys,
        ["track", str(bag), "--bearing-topic", "/sonar/bearing"],
        "/sonar/bearing has type acme_msgs/msg/Bearing",
        "expected ppf_tma_msgs/msg/Bearing",
    )


def test_existing_outputs_are_not_overwritten(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], good: dict[str, Path]
) -> None:
    expect_error(capsys, ["record-sim", "--out", str(good["mcap"])], "already exists")
    expect_error(
        capsys, ["track", str(good["mcap"]), "--out", str(good["sqlite3"])], "already exists"
    )


def test_bad_simulation_and_tracker_values(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], good: dict[str, Path]
) -> None:
    expect_error(
        capsys, ["record-sim", "--out", str(tmp_path / "a"), "--noise", "cauchy"], "noise"
    )
    expect_error(
        capsys, ["record-sim", "--out", str(tmp_path / "b"), "--preset", "atlantis"], "atlantis"
    )
    expect_error(capsys, ["track", str(good["mcap"]), "--filter", "kalman"], "filter")
    expect_error(capsys, ["track", str(good["mcap"]), "--particles", "0"], "particles")
    params = tmp_path / "p.yaml"
    params.write_text("tracker:\n  ros__parameters:\n    particle: 10\n")
    expect_error(capsys, ["track", str(good["mcap"]), "--params", str(params)], "particle")
    expect_error(
        capsys, ["track", str(good["mcap"]), "--params", str(tmp_path / "none.yaml")], "none.yaml"
    )
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


@pytest.mark.parametrize("value", [None, "SUBNET", "SYSTEM_DEFAULT"])
def test_dds_must_stay_on_loopback(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    value: str | None,
    good: dict[str, Path],
) -> None:
    if value is None:
        monkeypatch.delenv("ROS_AUTOMATIC_DISCOVERY_RANGE", raising=False)
    else:
        monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", value)
    expect_error(capsys, ["play", str(good["mcap"])], "ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    expect_error(
        capsys, ["record", "--out", str(tmp_path / "r"), "--all"], "ROS_AUTOMATIC_DISCOVERY_RANGE"
    )
    assert not (tmp_path / "r").exists()


def test_the_real_command_prints_no_traceback(tmp_path: Path, good: dict[str, Path]) -> None:
    bag = _copy(good["mcap"], tmp_path / "cut")
    _edit(_storage_file(bag), lambda d: d[: len(d) // 3])
    proc = subprocess.run(
        [sys.executable, "-m", "ppf_tma.cli", "bag", "track", str(bag)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == [
        f"ppf-tma bag track: error: {_storage_file(bag)}: corrupt bag: truncated mcap file "
        "(no trailing magic)"
    ]
