"""CPU a real ``tracker`` node spends per odometry message, at 1 kHz over loopback DDS.

``.venv/bin/python tools/odom_cpu.py [--rate 1000] [--seconds 20] [--contacts 1]`` starts a
tracker (its defaults) and a publisher process (``tools/odom_cpu_publisher.py``): odometry
at ``--rate`` Hz for ``--seconds`` (and ``--contacts`` contacts with one bearing a second, so
the odometry path also releases held bearings and expires contacts as it does in use).
The tracker's CPU time (``/proc/<pid>/stat`` user + system) is read over an idle window of
the same length first, then over the publishing window; the difference divided by the
odometry sent is the CPU per message.  Prints one JSON line.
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

TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) * TICK_S


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rate", type=float, default=1000.0)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--contacts", type=int, default=1)
    parser.add_argument(
        "--pythonpath", help="run the tracker from this source tree (e.g. an older commit's)"
    )
    args = parser.parse_args()
    domain = pick_domain_id()
    env = ros_env(domain, log_dir=Path("/tmp") / f"odom_cpu_{os.getpid()}")
    tracker_env = {**env, "PYTHONPATH": args.pythonpath} if args.pythonpath else env
    tracker = start_node(
        node_command("tracker", config_file("tracker.yaml"), {"filter": args.filter}), tracker_env
    )
    nodes = [tracker]
    try:
        if tracker.wait_for("tracking with", 60.0) is None:
            raise SystemExit("tracker did not start:\n" + tracker.output())
        time.sleep(2.0)
        idle0, t_idle = cpu_s(tracker.pid), time.monotonic()
        time.sleep(args.seconds)
        idle_rate = (cpu_s(tracker.pid) - idle0) / (time.monotonic() - t_idle)
        pub = start_node(
            python_cmd(
                str(Path(__file__).with_name("odom_cpu_publisher.py")),
                "--rate",
                str(args.rate),
                "--seconds",
                str(args.seconds),
                "--contacts",
                str(args.contacts),
            ),
            env,
            name="publisher",
        )
        nodes.append(pub)
        if pub.wait_for("^START$", 60.0) is None:
            raise SystemExit("publisher did not start:\n" + pub.output())
        busy0, t_busy = cpu_s(tracker.pid), time.monotonic()
        line = pub.wait_for("^SENT ", args.seconds + 60.0)
        busy_s = cpu_s(tracker.pid) - busy0
        window = time.monotonic() - t_busy
        if line is None:
            raise SystemExit("publisher did not finish:\n" + pub.output())
        sent = int(line.split()[1])
    finally:
        stop_all(nodes)
        release_domain_id(domain)
    per_msg_ms = 1e3 * (busy_s - idle_rate * window) / max(sent, 1)
    print(
        json.dumps(
            {
                "rate_hz": args.rate,
                "seconds": args.seconds,
                "contacts": args.contacts,
                "odometry_sent": sent,
                "tracker_cpu_s": round(busy_s, 3),
                "idle_cpu_per_s": round(idle_rate, 4),
                "cpu_ms_per_odometry": round(per_msg_ms, 4),
                "load_avg": os.getloadavg()[0],
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
