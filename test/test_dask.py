"""Studies on a real Dask cluster (a scheduler and two workers on 127.0.0.1) against the
local pool, byte for byte (:mod:`ppf_tma.studies.compare`; one machine, so one CPU kind), and
with a worker killed."""

from __future__ import annotations

import json
import re
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import dask.config
import pytest
from helpers.dask_cluster import LocalCluster, child_env, kill_now, stop_process
from helpers.small_study import PPF_TMA, SMALL_STUDY, SMALL_STUDY_RUNS

from ppf_tma.cli import main
from ppf_tma.core.presets import load_scenario
from ppf_tma.launch.procs import start_node
from ppf_tma.studies.compare import compare_outputs, numbers_json

pytestmark = pytest.mark.cluster

STUDY = SMALL_STUDY
TOTAL_RUNS = SMALL_STUDY_RUNS
MONTECARLO = [
    "montecarlo",
    "--filters",
    "ekf,ppf",
    "--particles",
    "100",
    "--nu",
    "3,inf",
    "--runs",
    "4",
    "--chunk-runs",
    "1",
]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LocalCluster]:
    with LocalCluster(tmp_path_factory.mktemp("dask")) as running:
        yield running
    assert not running.alive()


@pytest.fixture(scope="module")
def local_study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("local") / "study"
    assert main([*STUDY, "--workers", "1", "--out", str(out)]) == 0
    return out


def _load(path: Path) -> Any:
    return json.loads(path.read_text())


@pytest.mark.timeout(120)
def test_a_study_on_dask_is_the_local_study_byte_for_byte(
    cluster: LocalCluster, local_study: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "study"
    assert main([*STUDY, "--scheduler", cluster.address, "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"Dask scheduler {cluster.address}, 2 worker thread(s), dashboard " in err
    assert f"dashboard {cluster.dashboard}" in err
    assert cluster.dashboard is not None
    with urllib.request.urlopen(cluster.dashboard, timeout=30) as page:  # 127.0.0.1 only
        assert page.status == 200
    assert f"{TOTAL_RUNS}/{TOTAL_RUNS} runs" in err  # the progress bar followed the futures
    assert compare_outputs(local_study, out) == []
    assert numbers_json(_load(local_study / "results.json")) == numbers_json(
        _load(out / "results.json")
    )
    assert _load(out / "results.json")["workers"] == 2
    assert main(["compare", str(local_study), str(out)]) == 0


@pytest.mark.timeout(120)
def test_montecarlo_on_dask_is_the_local_run_byte_for_byte(
    cluster: LocalCluster, tmp_path: Path
) -> None:
    local, remote = tmp_path / "local.json", tmp_path / "dask.json"
    assert main([*MONTECARLO, "--workers", "2", "--json", str(local)]) == 0
    assert main([*MONTECARLO, "--scheduler", cluster.address, "--json", str(remote)]) == 0
    assert numbers_json(_load(local)) == numbers_json(_load(remote))
    assert compare_outputs(local, remote) == []


@pytest.mark.timeout(120)
def test_the_paper_reproduction_on_dask_is_the_local_one(
    cluster: LocalCluster, tmp_path: Path
) -> None:
    paper = ["paper", "--runs", "1", "--no-ablation", "--no-baselines"]
    local, remote = tmp_path / "local", tmp_path / "dask"
    assert main([*paper, "--workers", "1", "--out", str(local)]) == 0
    assert main([*paper, "--scheduler", cluster.address, "--out", str(remote)]) == 0
    assert compare_outputs(local, remote, load_scenario("paper")) == []


@pytest.mark.timeout(120)
def test_a_worker_killed_mid_study_changes_nothing(
    cluster: LocalCluster, local_study: Path, tmp_path: Path
) -> None:
    out = tmp_path / "study"
    cmd = [PPF_TMA, *STUDY, "--scheduler", cluster.address, "--out", str(out)]
    study = start_node(cmd, child_env(), name="ppf-tma-study")
    try:
        line = study.wait_for(r"study \[.*\] [1-9]\d*/\d+ runs", 90.0)
        assert line is not None, study.output()
        victim = cluster.workers[0]
        kill_now(victim)
        done = int(re.search(r"(\d+)/\d+ runs", line).group(1))  # type: ignore[union-attr]
        assert done < TOTAL_RUNS and study.returncode is None, "the study ended before the kill"
        assert victim.returncode is not None
        assert study.wait(90.0) == 0, study.output()
    finally:
        stop_process(study)
    removed = cluster.scheduler.wait_for(r"Remove worker", 10.0)
    assert removed is not None, cluster.scheduler.output()
    assert f"{TOTAL_RUNS}/{TOTAL_RUNS} runs" in study.output()
    assert compare_outputs(local_study, out) == []
    cluster.add_worker()  # leave the cluster as the other tests expect it
    time.sleep(0.5)


def test_an_unreachable_scheduler_is_one_clear_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    address = "tcp://127.0.0.1:9"  # discard: nothing listens there
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        rc = main([*STUDY, "--scheduler", address, "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert err == [
        f"ppf-tma study: error: cannot reach the Dask scheduler at {address}: "
        f"Timed out trying to connect to {address} after 1 s"
    ]
    assert not (tmp_path / "results.json").exists()
