"""The shipped tracker node's CPU per bearing on full windows, over DDS (docs/benchmarks.md,
"The node's share of a bearing").

``python benchmarks/bench_node_cpu.py --contacts 20 --warmup-s 600 --timed-s 300
[--repeats 3] [--tracker-pythonpath TREE] [--parts] [--profile OUT]`` starts a ``tracker`` with the
parameters ``ppf-tma ros-bench``'s capacity rungs give it (no filter set: the default) and the
bench probe's ``steady`` mode (:func:`ppf_tma.ros.bench_probe.steady`): every contact is fed
*warmup-s* scenario seconds of bearings in lock step, then *timed-s* more; the tracker
process's CPU (``utime + stime``) between the probe's ``WARMED`` line and its ``RESULT`` over
the bearings answered is the figure, every window full.  The probe subscribes
``track/estimate`` and ``track/odom`` like ros-bench's.  ``--tracker-pythonpath`` runs the
tracker from another source tree (the probe stays this one's), to compare two trees on one
machine state; ``--parts`` runs the tracker as ``tracker_parts.py`` and prints its executor
thread's CPU by part over the timed bearings; ``--profile OUT`` samples the timed part with
``py-spy record`` (if installed) into OUT (raw collapsed stacks; py-spy counts a thread that
waits to run as busy, so on a loaded machine its shares are wall time, not CPU).  One line per
repeat, then the median and the range.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import tracker_parts

from ppf_tma.interface.probe_lines import parse_line
from ppf_tma.launch.launch_files import node_launch_command
from ppf_tma.launch.procs import pick_domain_id, python_cmd, ros_env, start_node, stop_all
from ppf_tma.launch.rosbench import process_cpu_s

PARTS_SCRIPT = Path(__file__).with_name("tracker_parts.py")


def _tracker_params(contacts: int) -> dict[str, Any]:
    """What ros-bench's capacity rung with a warm-up sets (``rosbench._capacity``)."""
    return {
        "max_contacts": max(contacts, 64),
        "bearing_queue_depth": max(1000, 2 * contacts),
        "new_contact_queue_depth": max(100, 2 * contacts),
        "max_bearing_rate_hz": 0.0,
    }


def _line(node: Any, tracker: Any, prefix: str, timeout_s: float) -> dict[str, Any]:
    """The probe's ``PREFIX {json}`` line (waited for while the tracker runs)."""
    end = time.monotonic() + timeout_s
    line = None
    while line is None and time.monotonic() < end and tracker.returncode is None:
        line = node.wait_for(f"^{prefix} ", min(5.0, end - time.monotonic()))
    if line is None:
        raise RuntimeError(
            f"bench probe gave no {prefix} line:\n{node.output()}\ntracker:\n{tracker.output()}"
        )
    parsed = parse_line(line)
    if parsed is None or parsed[0] != prefix:
        raise RuntimeError(f"bench probe's line is not a {prefix} record: {line!r}")
    return parsed[1]


def one_run(
    args: argparse.Namespace, domain: int, profile: Path | None, parts: Path | None
) -> dict[str, Any]:
    """One tracker and one probe: the tracker's CPU per full-window bearing (*profile*: the
    py-spy output; *parts*: the tracker is ``tracker_parts.py``, its snapshots there)."""
    with tempfile.TemporaryDirectory(prefix="ppf_tma_node_cpu_") as tmp:
        env = ros_env(domain, log_dir=Path(tmp) / "ros_log")
        tracker_env = (
            {**env, "PYTHONPATH": args.tracker_pythonpath} if args.tracker_pythonpath else env
        )
        command = node_launch_command(
            tracker_env, "tracker", _tracker_params(args.contacts), Path(tmp) / "launch"
        )
        if parts is not None:  # tracker_parts.py in the executable's place, same arguments
            at = next(i for i, part in enumerate(command) if part.endswith("/tracker"))
            command = [sys.executable, str(PARTS_SCRIPT), *command[at + 1 :]]
            tracker_env = {**tracker_env, "TRACKER_PARTS_OUT": str(parts)}
        tracker = start_node(command, tracker_env, name="tracker")
        probe = spy = None
        try:
            if tracker.wait_for("tracking with", 60.0) is None:
                raise RuntimeError("tracker did not start:\n" + tracker.output())
            probe_args = ["steady", "--contacts", str(args.contacts)]
            probe_args += ["--warmup-s", str(args.warmup_s), "--timed-s", str(args.timed_s)]
            probe = start_node(
                python_cmd("-m", "ppf_tma.ros.bench_probe", *probe_args), env, name="probe"
            )
            budget = 120.0 + 0.05 * args.contacts * (args.warmup_s + args.timed_s)
            warmed = _line(probe, tracker, "WARMED", budget)
            cpu0 = process_cpu_s(tracker.pid)
            if parts is not None:
                os.kill(tracker.pid, signal.SIGUSR1)
            if profile is not None:
                record = ["record", "--pid", str(tracker.pid), "--format", "raw", "--rate", "200"]
                spy = subprocess.Popen(
                    [args.py_spy, *record, "--output", str(profile), "--nonblocking"],
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            result = _line(probe, tracker, "RESULT", budget)
            cpu1 = process_cpu_s(tracker.pid)
            if parts is not None:
                os.kill(tracker.pid, signal.SIGUSR1)
                time.sleep(1.0)  # the snapshot written
        finally:
            if spy is not None:
                spy.send_signal(signal.SIGINT)
                try:
                    spy.wait(60)
                except subprocess.TimeoutExpired:
                    spy.kill()
            stop_all([n for n in (probe, tracker) if n is not None])
    if cpu0 is None or cpu1 is None:
        raise RuntimeError("no /proc: the tracker's CPU time is unknown")
    answered = int(result["received"])
    return {
        **warmed,
        **result,
        "tracker_cpu_s": cpu1 - cpu0,
        "cpu_ms_per_bearing": 1e3 * (cpu1 - cpu0) / answered if answered else float("nan"),
    }


def main(argv: list[str] | None = None) -> int:
    """Entry point (the module doc)."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--contacts", type=int, default=20)
    parser.add_argument("--warmup-s", type=int, default=600, help="the window at 1 Hz")
    parser.add_argument("--timed-s", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--domain-id", type=int, default=None)
    parser.add_argument("--tracker-pythonpath", default=None)
    parser.add_argument("--profile", type=Path, default=None, help="py-spy raw output")
    parser.add_argument("--py-spy", default=shutil.which("py-spy") or "py-spy")
    parser.add_argument(
        "--parts", action="store_true", help="the tracker's CPU by part (tracker_parts.py)"
    )
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    domain = args.domain_id if args.domain_id is not None else pick_domain_id()
    runs = []
    for k in range(args.repeats):
        profile = None
        if args.profile is not None:
            profile = args.profile.with_suffix(f".{k}.txt") if args.repeats > 1 else args.profile
        parts = None
        if args.parts:
            parts = Path(tempfile.gettempdir()) / f"tracker_parts_{os.getpid()}_{k}.json"
        run = one_run(args, domain, profile, parts)
        runs.append(run)
        print(
            f"run {k + 1}: {run['received']}/{run['sent']} answered in {run['wall_s']:.1f} s, "
            f"tracker CPU {run['tracker_cpu_s']:.2f} s = {run['cpu_ms_per_bearing']:.3f} ms "
            f"a bearing (warm-up {run['warmup_wall_s']:.0f} s)",
            flush=True,
        )
        if parts is not None:
            first, last = json.loads(parts.read_text())[:2]
            print("\n".join(tracker_parts.table(first, last)), flush=True)
    per = [run["cpu_ms_per_bearing"] for run in runs]
    print(
        f"tracker CPU per full-window bearing: median {statistics.median(per):.3f} ms, "
        f"range {min(per):.3f}-{max(per):.3f} ms over {len(per)} run(s), "
        f"{args.contacts} contacts",
        flush=True,
    )
    if args.json is not None:
        args.json.write_text(json.dumps(runs, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
