"""Sharding contacts over tracker processes: the stable hash, and real sharded trackers."""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

import pytest
from helpers.best_effort import consecutive_scans, enough, same_history, stamp_key

from ppf_tma.interface.params import TrackerNodeOptions, tracker_settings
from ppf_tma.interface.params.schema import ConfigError
from ppf_tma.interface.shards import Shard, contact_hash
from ppf_tma.launch.nodes import RunRecords, run_scenario
from ppf_tma.launch.procs import ros_env


def test_the_hash_is_stable_and_the_shards_split_the_contacts() -> None:
    assert contact_hash("target") == 7935535765503647796  # SHA-256: any process, any machine
    ids = [f"c{i}" for i in range(2000)]
    for n in (1, 2, 3):
        shards = [Shard(i, n) for i in range(n)]
        owners = Counter(sum(s.owns(cid) for s in shards) for cid in ids)
        assert owners == {1: len(ids)}  # every contact in exactly one shard
        counts = [sum(s.owns(cid) for cid in ids) for s in shards]
        assert all(abs(c - len(ids) / n) < 4 * math.sqrt(len(ids)) for c in counts), counts


@pytest.mark.parametrize("text", ["2/2", "1", "a/b", "-1/2", "0/0", " 1/2 extra"])
def test_bad_shards_are_refused(text: str) -> None:
    with pytest.raises(ValueError, match="shard must be 'i/n'"):
        Shard.parse(text)
    with pytest.raises(ConfigError, match="shard must be"):
        tracker_settings({"shard": text})
    assert str(Shard.parse(" 1 / 3 ")) == "1/3"
    assert TrackerNodeOptions(shard="1/3").contact_shard == Shard(1, 3)


CONTACTS = ["a", "b", "c", "d", "e", "f"]
SIM = {"time_scale": 200.0, "contacts": CONTACTS, "seed": 3, "start_time_s": 1.7e9}


@pytest.fixture(scope="module")
def sharded(tmp_path_factory: pytest.TempPathFactory, ros_domain: int) -> RunRecords:
    """Two shard trackers on the root topics, and an unsharded one in namespace /single."""
    env = ros_env(ros_domain, log_dir=tmp_path_factory.mktemp("ros_log"))
    trackers = {
        # the probe hears the estimates reliably: the writers' history holds them all
        "shard0": {"shard": "0/2", "particles": 1000, "publish_queue_depth": 1000},
        "shard1": {"shard": "1/2", "particles": 1000, "publish_queue_depth": 1000},
        "single": {"particles": 1000, "publish_queue_depth": 1000},
    }
    return run_scenario(env, SIM, trackers, timeout_s=90.0, namespaces={"single": "single"})


@pytest.mark.ros
@pytest.mark.timeout(200)
def test_every_contact_is_tracked_by_exactly_one_shard_as_by_one_tracker(
    sharded: RunRecords,
) -> None:
    failed = {name: code for name, code in sharded.codes.items() if code != 0}
    # each failed node's last output whole (the dict's repr is cut short): the one CI failure
    # seen here (a tracker's exit 1 at load 8+, 53b32d6) could not be told from its repr
    assert not failed, "\n".join(
        f"{name} exited {code}:\n{sharded.outputs.get(name, '')[-4000:]}"
        for name, code in failed.items()
    )
    by_topic: dict[str, dict[str, list[dict[str, Any]]]] = {}
    for est in sharded.estimates:
        by_topic.setdefault(est["topic"], {}).setdefault(est["contact_id"], []).append(est)
    shared, single = by_topic["track/estimate"], by_topic["/single/track/estimate"]
    owners = {cid: next(i for i in (0, 1) if Shard(i, 2).owns(cid)) for cid in CONTACTS}
    assert set(owners.values()) == {0, 1}  # both shards have work
    compared = 0
    for cid in CONTACTS:
        # tracked once (one estimate per bearing: not by both shards), not never; bearings
        # travel best effort, so a tracker may miss one (helpers.best_effort)
        stamps = [stamp_key(e["time_s"]) for e in shared[cid]]
        assert len(set(stamps)) == len(stamps) and enough(len(stamps), 49), (cid, stamps)
        assert consecutive_scans(shared[cid]) and consecutive_scans(single[cid]), cid
        # the shard and the single tracker agree exactly wherever they saw the same bearings
        pairs = same_history(shared[cid], single[cid])
        for a, b in pairs:
            assert a["scans"] == b["scans"], cid
            assert a["state"] == b["state"] and a["covariance"] == b["covariance"], cid
        compared += len(pairs)
    outputs = sharded.outputs.items()
    drops = {name: [ln for ln in out.splitlines() if "dropped" in ln] for name, out in outputs}
    assert compared >= 0.5 * 49 * len(CONTACTS), (compared, drops)
    for name, shard in (("shard0", 0), ("shard1", 1)):
        assert f"shard {shard}/2" in sharded.outputs[name]
