"""The memory bomb of issue 16 against a real ``tracker``: a run-time ``particles`` set, then
new contacts, while the tracker's resident size is sampled.

``.venv/bin/python tools/memory_bomb.py [--particles 10000000] [--contacts 4] [--seconds 27]
[--pythonpath OLD_TREE]`` starts a tracker (its defaults), sets ``particles`` at run time
(``test/helpers/ros_reliab.py set``), then starts ``--contacts`` new contacts (4 bearings
each) and samples ``VmRSS`` every 0.2 s for ``--seconds``; prints one JSON line: whether the
set was accepted (and the reason if not), the peak and last RSS, the contacts answered.
``--pythonpath`` runs the tracker from another source tree (an older commit's), to compare.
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
    pick_domain_id,
    python_cmd,
    release_domain_id,
    ros_env,
    start_node,
    stop_all,
)

HELPER = Path(__file__).resolve().parents[1] / "test" / "helpers" / "ros_reliab.py"


def rss_mb(pid: int) -> float:
    """Resident size of a process, MB."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def result_of(lines: list[str]) -> dict[str, object]:
    """The ``RESULT`` line of the helper."""
    for line in reversed(lines):
        if line.startswith("RESULT "):
            data: dict[str, object] = json.loads(line[len("RESULT ") :])
            return data
    return {}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--particles", type=int, default=10_000_000)
    parser.add_argument("--contacts", type=int, default=4)
    parser.add_argument("--seconds", type=float, default=27.0)
    parser.add_argument(
        "--filter",
        default="ppf",
        help="the tracker's filter (ppf: docs/benchmarks.md)",
    )
    parser.add_argument("--pythonpath", help="run the tracker from this source tree")
    args = parser.parse_args()
    domain = pick_domain_id()
    env = ros_env(domain, log_dir=Path("/tmp") / f"memory_bomb_{os.getpid()}")
    tracker_env = {**env, "PYTHONPATH": args.pythonpath} if args.pythonpath else env
    tracker = start_node(
        node_command("tracker", config_file("tracker.yaml"), {"filter": args.filter}), tracker_env
    )
    nodes = [tracker]
    try:
        if tracker.wait_for("tracking with", 60.0) is None:
            raise SystemExit("tracker did not start:\n" + tracker.output())
        idle = rss_mb(tracker.pid)
        setter = start_node(
            python_cmd(str(HELPER), "set", f"particles={args.particles}"), env, name="set"
        )
        setter.wait(60.0)
        accepted, reason = result_of(setter.lines()).get("results", [[None, ""]])[0]  # type: ignore[index]
        feeder = start_node(
            python_cmd(str(HELPER), "contacts", "--count", str(args.contacts)), env, name="feed"
        )
        nodes.append(feeder)
        peak, end = idle, time.monotonic() + args.seconds
        while time.monotonic() < end and tracker.returncode is None:
            peak = max(peak, rss_mb(tracker.pid))
            time.sleep(0.2)
        last = rss_mb(tracker.pid)
        answered = tracker.returncode is None
    finally:
        stop_all(nodes)
        release_domain_id(domain)
    print(
        json.dumps(
            {
                "particles": args.particles,
                "set_accepted": accepted,
                "reason": reason,
                "idle_rss_mb": round(idle, 1),
                "peak_rss_mb": round(peak, 1),
                "last_rss_mb": round(last, 1),
                "tracker_alive": answered,
                "contacts_answered": result_of(feeder.lines()).get("estimates"),
                "seconds": args.seconds,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
