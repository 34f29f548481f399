"""Clean shutdown, always: 100 SIGINT/SIGTERM to busy nodes, each exits 0 within 5 s.

Busy trackers (a load helper feeds 20 contacts at 5 Hz each) and sims mid-run (looping at
time_scale 500, in a namespace of their own) are started in parallel slots; each gets one
signal at a random moment after it reported it is running.  Seeded, so a failure can be
replayed.
"""

from __future__ import annotations

import random
import signal
import threading
import time
from pathlib import Path

import pytest

from ppf_tma.launch.launch_files import node_launch_command
from ppf_tma.launch.procs import NodeProcess, python_cmd, ros_env, start_node, stop_all

HELPERS = Path(__file__).parent / "helpers"
pytestmark = pytest.mark.ros

SIGNALS = 100
SLOTS = 5
EXIT_WITHIN_S = 5.0


def _node(kind: str, name: str, env: dict[str, str]) -> tuple[NodeProcess, str]:
    work_dir = Path(env["ROS_LOG_DIR"]).parent / "launch"  # command lines of the launch files
    if kind == "tracker":
        cmd = node_launch_command(env, "tracker", {"particles": 2000}, work_dir, node_name=name)
        return start_node(cmd, env, name=name), "tracking with"
    params = {"time_scale": 500.0, "loop": True, "loop_gap_s": 10.0, "start_delay_s": 0.0}
    cmd = node_launch_command(
        env, "sim", params, work_dir, node_name=name, namespace="/signal_sims"
    )
    return start_node(cmd, env, name=name), "cycle 0: published|preset"


def _slot(
    slot: int, count: int, env: dict[str, str], rng: random.Random, out: list[dict[str, object]]
) -> None:
    for i in range(count):
        kind = "tracker" if (slot + i) % 2 == 0 else "sim"
        sig = signal.SIGTERM if rng.random() < 0.5 else signal.SIGINT
        node, ready = _node(kind, f"{kind}_{slot}_{i}", env)
        try:
            started = node.wait_for(ready, 60.0) is not None
            time.sleep(rng.uniform(0.2, 1.2))
            sent = time.monotonic()
            node._signal(sig)
            rc = node.wait(EXIT_WITHIN_S)
            took = time.monotonic() - sent
        finally:
            final = node.stop()
        out.append(
            {
                "node": node.name,
                "signal": sig.name,
                "started": started,
                "rc": rc,
                "final": final,
                "seconds": round(took, 2),
                "tail": node.output()[-1500:] if rc != 0 else "",
            }
        )


@pytest.mark.timeout(400)
def test_every_signal_to_a_busy_node_exits_0_within_5_s(tmp_path: Path, ros_domain: int) -> None:
    env = ros_env(ros_domain, log_dir=tmp_path / "ros_log")
    load = start_node(
        python_cmd(str(HELPERS / "ros_flood.py"), "load", "--contacts", "20", "--rate", "5"),
        env,
        name="load",
    )
    results: list[dict[str, object]] = []
    try:
        rng = random.Random(9)
        per_slot = SIGNALS // SLOTS
        threads = [
            threading.Thread(
                target=_slot, args=(s, per_slot, env, random.Random(rng.random()), results)
            )
            for s in range(SLOTS)
        ]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        stop_all([load])
    assert len(results) == SIGNALS
    bad = [r for r in results if r["rc"] != 0 or not r["started"]]
    summary = {sig: sum(1 for r in results if r["signal"] == sig) for sig in ("SIGINT", "SIGTERM")}
    slowest = max(float(r["seconds"]) for r in results)  # type: ignore[arg-type]
    print(f"signals {summary}; slowest exit {slowest:.2f} s; failures {len(bad)}")
    assert not bad, "\n\n".join(
        f"{r['node']} {r['signal']}: rc {r['rc']} (final {r['final']}) after {r['seconds']} s"
        f"\n{r['tail']}"
        for r in bad
    )
