"""What ``~/reset`` gives back after a flood of new contact ids, on a real ``tracker``.

``.venv/bin/python tools/reset_rss.py [--count 5000] [--pythonpath OLD_TREE]`` starts a
tracker (its defaults), warms it (50 ids, then ``~/reset``), floods it with ``--count`` new
ids (``test/helpers/ros_flood.py ids``: each a new contact, 64 at a time, the stalest
unconfirmed one evicted for the next) and calls ``~/reset``; prints one JSON line with the
resident size idle, after the flood and after the reset (each 2 s after the step).
``--pythonpath`` runs the tracker from another source tree (an older commit's).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from ppf_tma.launch.nodes import config_file, node_command
from ppf_tma.launch.procs import (
    NodeProcess,
    pick_domain_id,
    python_cmd,
    release_domain_id,
    ros_env,
    start_node,
    stop_all,
)

HELPERS = Path(__file__).resolve().parents[1] / "test" / "helpers"


def rss_mb(pid: int) -> float:
    """Resident size of a process, MB."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def run(env: dict[str, str], script: str, *args: str) -> NodeProcess:
    """Run a helper of ``test/helpers`` to its end."""
    node = start_node(python_cmd(str(HELPERS / script), *args), env, name=script)
    if node.wait(300.0) is None:
        stop_all([node])
    return node


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--count", type=int, default=5000)
    parser.add_argument(
        "--filter",
        default="ppf",
        help="the tracker's filter (ppf: docs/benchmarks.md)",
    )
    parser.add_argument("--pythonpath", help="run the tracker from this source tree")
    args = parser.parse_args()
    domain = pick_domain_id()
    env = ros_env(domain, log_dir=Path("/tmp") / f"reset_rss_{os.getpid()}")
    tracker_env = {**env, "PYTHONPATH": args.pythonpath} if args.pythonpath else env
    tracker = start_node(
        node_command("tracker", config_file("tracker.yaml"), {"filter": args.filter}), tracker_env
    )
    try:
        if tracker.wait_for("tracking with", 60.0) is None:
            raise SystemExit("tracker did not start:\n" + tracker.output())
        run(env, "ros_flood.py", "ids", "--count", "50", "--size", "20")
        run(env, "ros_reliab.py", "reset")
        time.sleep(2.0)
        idle = rss_mb(tracker.pid)
        run(env, "ros_flood.py", "ids", "--count", str(args.count), "--size", "20")
        time.sleep(2.0)
        flood = rss_mb(tracker.pid)
        run(env, "ros_reliab.py", "reset")
        time.sleep(2.0)
        after = rss_mb(tracker.pid)
    finally:
        stop_all([tracker])
        release_domain_id(domain)
    print(
        json.dumps(
            {
                "ids": args.count,
                "idle_rss_mb": round(idle, 1),
                "after_flood_mb": round(flood, 1),
                "after_reset_mb": round(after, 1),
                "kept_after_reset_mb": round(after - idle, 1),
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
