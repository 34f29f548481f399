"""``bag play`` / ``bag record`` against the real nodes on real (loopback-only) DDS.

* record-sim -> track offline gives the estimates of record-sim -> play -> live tracker node
  -> record (same seed and parameters), for both storages;
* record-sim writes what the live sim node publishes (recorded live, compared byte for byte);
* play's options (--clock, --start-offset, --topics, --loop), unknown topic types skipped with
  a warning, record --use-sim-time / --duration, a recorder stopped by SIGINT leaves a bag.

Every process runs with ``ros_env`` (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, one domain id
for this module) and is stopped with timeout -> SIGINT -> SIGKILL.
"""

from __future__ import annotations

import sqlite3
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from helpers.best_effort import enough
from helpers.fields import nan_safe

from ppf_tma.bag.build import message_to_dict
from ppf_tma.bag.reader import BagReader, read_raw
from ppf_tma.bag.writer import BagWriter
from ppf_tma.cli import main
from ppf_tma.launch.launch_files import node_launch_command
from ppf_tma.launch.procs import NodeProcess, python_cmd, ros_env, start_node

pytestmark = pytest.mark.ros

START_S = 1.0e9
PARTICLES = 300
SEED = 7


@pytest.fixture(scope="module")
def env(tmp_path_factory: pytest.TempPathFactory, ros_domain: int) -> dict[str, str]:
    return ros_env(ros_domain, log_dir=tmp_path_factory.mktemp("ros_log"))


@pytest.fixture
def procs() -> Iterator[list[NodeProcess]]:
    """Processes started by a test; all stopped (timeout -> SIGINT -> SIGKILL) at its end."""
    started: list[NodeProcess] = []
    yield started
    for p in reversed(started):
        p.stop(sigint_timeout=5.0)


def bag_cmd(*argv: str) -> list[str]:
    return python_cmd("-m", "ppf_tma.cli", "bag", *argv)


def start(
    procs: list[NodeProcess], cmd: list[str], env: Mapping[str, str], name: str
) -> NodeProcess:
    node = start_node(cmd, env, name=name)
    procs.append(node)
    return node


def start_recorder(
    procs: list[NodeProcess],
    env: Mapping[str, str],
    out: Path,
    *options: str,
    ready: tuple[str, ...] = (),
) -> NodeProcess:
    rec = start(procs, bag_cmd("record", "--out", str(out), *options), env, "record")
    for topic in ready:
        assert rec.wait_for(f"^recording {topic} ", 30), rec.output()
    return rec


def stop_ok(node: NodeProcess, wait: float = 0.0) -> None:
    """Stop a node by SIGINT (after *wait* s) and check it exited cleanly."""
    code = node.stop(wait=wait)
    assert code == 0, f"{node.name} exited {code}:\n{node.output()}"


def estimates(bag: Path) -> list[dict[str, Any]]:
    with BagReader(bag) as b:
        return [nan_safe(message_to_dict(m)) for _, _, m in b.messages(["/track/estimate"])]


def _numbers(est: dict[str, Any]) -> np.ndarray:
    return np.array(
        [
            *est["state"],
            *est["covariance"],
            est["range"],
            est["bearing"],
            est["course"],
            est["speed"],
        ]
    )


def _track(sim: Path, out: Path, init_scans: int = 1) -> None:
    args = ["--particles", str(PARTICLES), "--seed", str(SEED), "--out", str(out), "--quiet"]
    args += ["--init-scans", str(init_scans)]
    assert main(["bag", "track", str(sim), *args]) == 0


def _stamp_ns(est: dict[str, Any]) -> int:
    stamp = est["header"]["stamp"]
    return int(stamp["sec"]) * 10**9 + int(stamp["nanosec"])


def _without_bearings(src: Path, dst: Path, stamps_ns: set[int]) -> Path:
    """A copy of the bag *src* without the bearings stamped *stamps_ns* (same storage)."""
    with BagReader(src) as bag:
        types = {name: info.msgtype for name, info in bag.topics().items()}
        storage = bag.storage
        messages = list(bag.raw_messages())
    with BagWriter(dst, storage) as writer:
        for topic, msgtype in types.items():
            writer.add_topic(topic, msgtype)
        for topic, _, stamp, data in messages:
            if not (topic == "/bearing" and stamp in stamps_ns):
                writer.write(topic, stamp, data)
    return dst


@pytest.mark.timeout(150)
@pytest.mark.parametrize(("storage", "init_scans"), [("mcap", 1), ("sqlite3", 1), ("mcap", 3)])
def test_offline_track_equals_live_tracker(
    tmp_path: Path,
    env: dict[str, str],
    procs: list[NodeProcess],
    storage: str,
    init_scans: int,
    capsys: pytest.CaptureFixture[str],
) -> None:
    sim, offline, live = tmp_path / "sim", tmp_path / "offline", tmp_path / "live"
    assert main(["bag", "record-sim", "--out", str(sim), "--storage", storage, "--seed", "3"]) == 0
    _track(sim, offline, init_scans)
    capsys.readouterr()

    tracker = start(
        procs,
        node_launch_command(
            env,
            "tracker",
            {"particles": PARTICLES, "seed": SEED, "init_scans": init_scans},
            tmp_path,
        ),
        env,
        "tracker",
    )
    assert tracker.wait_for("tracking with mle", 30), tracker.output()  # the default
    rec = start_recorder(
        procs,
        env,
        live,
        "--storage",
        storage,
        "--topics",
        "/track/estimate",
        "/track/odom",
        ready=("/track/estimate", "/track/odom"),
    )
    player = start(
        procs,
        bag_cmd("play", str(sim), "--rate", "400", "--wait-for-subscribers", "20"),
        env,
        "play",
    )
    assert player.wait(60) == 0, player.output() + "\n--- tracker ---\n" + tracker.output()
    assert "played 3940 messages" in player.output()
    time.sleep(1.0)  # the last bearing's estimate is on its way to the recorder
    stop_ok(rec)
    stop_ok(tracker)

    got, want = estimates(live), estimates(offline)
    assert len(want) == 49 and enough(len(got), 49), (len(got), rec.output() + tracker.output())
    if len(got) < 49:  # DDS dropped a best-effort bearing: track what the live tracker got
        answered = {_stamp_ns(g) for g in got}
        missed = {_stamp_ns(w) for w in want} - answered
        print(f"the live tracker missed {len(missed)} bearing(s): {sorted(missed)}")
        offline = tmp_path / "offline_received"
        _track(_without_bearings(sim, tmp_path / "sim_received", missed), offline, init_scans)
        want = estimates(offline)
    assert len(got) == len(want)
    worst = max(
        float(np.max(np.abs(_numbers(g) - _numbers(w)))) for g, w in zip(got, want, strict=True)
    )
    assert worst <= 1e-6
    for g, w in zip(got, want, strict=True):
        assert {k: v for k, v in g.items() if k not in ("state", "covariance")} == {
            k: v for k, v in w.items() if k not in ("state", "covariance")
        }
    # the same code on the same bytes: not just within 1e-6 m but the same CDR, bit for bit
    live_raw, off_raw = read_raw(live), read_raw(offline)
    for topic in ("/track/estimate", "/track/odom"):
        assert [d for _, d in live_raw[topic]] == [d for _, d in off_raw[topic]], topic
    with BagReader(live) as b:
        assert b.storage == storage  # the recorder's output is a closed, readable bag


@pytest.mark.timeout(90)
def test_record_sim_equals_the_live_sim(
    tmp_path: Path,
    env: dict[str, str],
    procs: list[NodeProcess],
    capsys: pytest.CaptureFixture[str],
) -> None:
    offline, live = tmp_path / "offline", tmp_path / "live"
    assert (
        main(
            [
                "bag",
                "record-sim",
                "--out",
                str(offline),
                "--seed",
                "4",
                "--noise",
                "student-t",
                "--nu",
                "3",
                "--contacts",
                "a",
                "b",
            ]
        )
        == 0
    )
    capsys.readouterr()
    topics = ("/ownship/odom", "/bearing", "/target/truth", "/clock")
    rec = start_recorder(procs, env, live, "--topics", *topics)
    sim = start(
        procs,
        node_launch_command(
            env,
            "sim",
            {
                "seed": 4,
                "noise": "student-t",
                "nu": 3.0,
                "contacts": ["a", "b"],
                "publish_clock": True,
                "start_time_s": START_S,
                "time_scale": 400.0,
                "wait_for_subscribers": 1,
                "start_delay_s": 1.0,
                "linger_s": 0.5,
                # reliable to the recorder even when it is starved for a while: the
                # writers' history holds the whole run (1921 odometry and clock messages)
                "queue_depth": 4000,
            },
            tmp_path,
        ),
        env,
        "sim",
    )
    for topic in topics:
        assert rec.wait_for(f"^recording {topic} ", 30), rec.output() + sim.output()
    assert sim.wait(60) == 0, sim.output()
    time.sleep(0.5)
    stop_ok(rec)
    got, want = read_raw(live), read_raw(offline)
    assert {t: len(m) for t, m in got.items()} == {
        "/ownship/odom": 1921,
        "/bearing": 98,
        "/target/truth": 98,
        "/clock": 1921,
    }
    for topic in topics:  # the very bytes the node published, in its order
        assert [d for _, d in got[topic]] == [d for _, d in want[topic]], topic
    assert [s for s, _ in want["/bearing"]][:2] == [10**18, 10**18]  # stamped in scenario time


def _add_unknown_topic(bag: Path) -> None:
    """Add a topic of a type that is not installed (no definition) to a sqlite3 bag."""
    db = sqlite3.connect(next(bag.glob("*.db3")))
    with db:
        db.execute(
            "INSERT INTO topics VALUES (99, '/sonar/raw', 'acme_msgs/msg/Ping', 'cdr', '', '')"
        )
        db.execute(
            "INSERT INTO messages (topic_id, timestamp, data) VALUES (99, ?, ?)",
            (10**18 + 1900 * 10**9, b"\x00\x01\x00\x00\x07\x00\x00\x00"),
        )
    db.close()
    meta_path = bag / "metadata.yaml"
    meta = yaml.safe_load(meta_path.read_text())
    info = meta["rosbag2_bagfile_information"]
    info["topics_with_message_count"].append(
        {
            "message_count": 1,
            "topic_metadata": {
                "name": "/sonar/raw",
                "type": "acme_msgs/msg/Ping",
                "serialization_format": "cdr",
                "offered_qos_profiles": [],
                "type_description_hash": "",
            },
        }
    )
    info["message_count"] += 1
    info["files"][0]["message_count"] += 1
    meta_path.write_text(yaml.safe_dump(meta))


@pytest.mark.timeout(90)
def test_play_clock_offset_and_unknown_types(
    tmp_path: Path,
    env: dict[str, str],
    procs: list[NodeProcess],
    capsys: pytest.CaptureFixture[str],
) -> None:
    sim, live = tmp_path / "sim", tmp_path / "live"
    assert main(["bag", "record-sim", "--out", str(sim), "--storage", "sqlite3"]) == 0
    capsys.readouterr()
    _add_unknown_topic(sim)
    rec = start_recorder(procs, env, live, "--all", "--use-sim-time")
    player = start(
        procs,
        bag_cmd(
            "play",
            str(sim),
            "--clock",
            "100",
            "--start-offset",
            "1800",
            "--rate",
            "100",
            # the recorder (--all) subscribes only once it sees the player's topics: wait
            # for it, then give the other topics' matches time (CI once lost a /bearing)
            "--wait-for-subscribers",
            "30",
            "--delay",
            "1.5",
        ),
        env,
        "play",
    )
    assert player.wait(60) == 0, player.output()
    out = player.output()
    assert "warning: skipping topic /sonar/raw: message type acme_msgs/msg/Ping" in out
    assert "warning: not playing the recorded /clock: --clock publishes it" in out
    time.sleep(0.5)
    stop_ok(rec)
    got = read_raw(live)
    start_ns = int((START_S + 1800) * 1e9)
    with BagReader(sim) as b:
        want = {
            t: [(s, d) for tt, _, s, d in b.raw_messages([t], start_ns)]
            for t in ("/bearing", "/ownship/odom", "/target/truth")
        }
    for topic, messages in want.items():
        assert [d for _, d in got[topic]] == [d for _, d in messages], topic
    assert len(want["/bearing"]) == 4 and len(want["/ownship/odom"]) == 121
    clock = [message_to_dict(m)["clock"] for m in _decoded(live, "/clock")]
    clock_s = [c["sec"] + c["nanosec"] * 1e-9 for c in clock]
    assert clock_s == sorted(clock_s) and len(clock_s) > 121
    assert START_S + 1800 <= clock_s[0] and clock_s[-1] <= START_S + 1920 + 1e-6
    # --use-sim-time: the recorder stamped the messages with the played /clock
    stamps = [s * 1e-9 for s, _ in got["/bearing"]]
    assert all(START_S + 1800 - 1.0 <= s <= START_S + 1920 + 1e-6 for s in stamps), stamps
    assert "/sonar/raw" not in got


def _decoded(bag: Path, topic: str) -> list[Any]:
    with BagReader(bag) as b:
        return [m for _, _, m in b.messages([topic])]


@pytest.mark.timeout(90)
def test_play_loop_and_topics(
    tmp_path: Path,
    env: dict[str, str],
    procs: list[NodeProcess],
    capsys: pytest.CaptureFixture[str],
) -> None:
    sim, live = tmp_path / "sim", tmp_path / "live"
    assert main(["bag", "record-sim", "--out", str(sim)]) == 0
    capsys.readouterr()
    rec = start_recorder(procs, env, live, "--topics", "/bearing", "/ownship/odom")
    player = start(
        procs,
        bag_cmd(
            "play",
            str(sim),
            "--topics",
            "bearing",
            "--loop",
            "--start-offset",
            "1880",
            "--rate",
            "200",
            "--delay",
            "1.5",
        ),
        env,
        "play",
    )
    assert rec.wait_for("^recording /bearing ", 30), rec.output()
    time.sleep(3.0)
    # Ctrl-C ends a loop: "interrupted" (a loaded machine may take seconds to shut DDS down)
    assert player.stop(sigint_timeout=20.0) == 130, player.output()
    assert "ppf-tma bag play: interrupted" in player.output()
    time.sleep(0.3)
    stop_ok(rec)
    got = read_raw(live)
    stamps = [message_to_dict(m)["header"]["stamp"]["sec"] for m in _decoded(live, "/bearing")]
    assert len(stamps) >= 6, stamps  # 2 bearings per pass (1880 s, 1920 s), several passes
    assert set(stamps) == {int(START_S) + 1880, int(START_S) + 1920}
    assert "/ownship/odom" not in got  # --topics: only the bearings were played


@pytest.mark.timeout(60)
def test_record_duration_leaves_a_bag_even_without_messages(
    tmp_path: Path, env: dict[str, str], procs: list[NodeProcess]
) -> None:
    out = tmp_path / "empty"
    rec = start(
        procs,
        bag_cmd(
            "record",
            "--out",
            str(out),
            "--topics",
            "/nothing",
            "--duration",
            "1.0",
            "--storage",
            "sqlite3",
        ),
        env,
        "record",
    )
    assert rec.wait(30) == 0, rec.output()
    assert "warning: nothing recorded on /nothing" in rec.output()
    with BagReader(out) as b:
        assert b.message_count == 0 and b.storage == "sqlite3"
