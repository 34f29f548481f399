"""``ppf-tma ros-bench``: tracker latency over DDS and how many contacts one tracker sustains.

Both run on loopback-only DDS with their own domain id; the load comes from
:mod:`ppf_tma.ros.bench_probe` in a separate process.  Each filter of ``--filters`` is
measured in turn: latency at each ``--particles`` (once for a Kalman filter, which has no
particles), then the capacity ladder ``--contacts`` at ``--capacity-particles`` with one
bearing per contact per second, each count after every contact has been fed ``--warmup-s``
seconds of bearings untimed (default: the ``mle`` window, :func:`warmup_seconds`, so that the
timed bearings work on full windows), until a count is not sustained (fewer than 99 % of the
estimates back, or a p99 latency of 1 s or more).  The tracker runs with its defaults (the
particles published as a ``PointCloud2`` of at most ``max_published_particles``) unless
``--set`` says otherwise.  ``--shards 1,2`` repeats the ladder with that many tracker
processes sharing the contacts (shard ``i/n`` each, :mod:`ppf_tma.interface.shards`), all
publishing on the one ``track/estimate``.  ``default`` (the default of ``--filters``) is the
tracker as shipped: no ``filter`` parameter set, the particles only when its filter has them.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import yaml  # type: ignore[import-untyped]

from ppf_tma.core.cells import PARTICLE_FILTERS
from ppf_tma.interface.default_tracker import DEFAULT_FILTER, default_tracker_config
from ppf_tma.interface.probe_lines import parse_line
from ppf_tma.launch.launch_files import node_launch_command
from ppf_tma.launch.procs import pick_domain_id, python_cmd, ros_env, start_node, stop_all

SUSTAINED_SHARE = 0.99
SUSTAINED_P99_MS = 1000.0


def process_cpu_s(pid: int) -> float | None:
    """User plus system CPU seconds of process *pid* and its threads so far (``utime`` and
    ``stime`` of ``/proc/PID/stat``); None where there is no ``/proc`` or no such process.

    :param pid: the process.
    """
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2 :].split()  # after the command's name
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def cpu_ms_per_bearing(result: dict[str, Any]) -> float:
    """The trackers' CPU per answered bearing, warm-up and timed part together, ms (NaN
    when not measured): what one bearing costs the process whatever the machine's load.

    :param result: a capacity rung's result (``tracker_cpu_s``, ``warmup_answered``,
        ``received``).
    """
    cpu = result.get("tracker_cpu_s")
    answered = result.get("warmup_answered", 0) + result.get("received", 0)
    if cpu is None or not answered:
        return math.nan
    return 1e3 * float(cpu) / answered


def _bench_run(
    env: dict[str, str],
    tracker_params: dict[str, Any],
    probe_args: list[str],
    timeout_s: float,
    shards: int = 1,
) -> dict[str, Any]:
    """Start *shards* trackers (shards ``i/shards``) and the bench probe; return its RESULT."""
    work_dir = Path(env["ROS_LOG_DIR"]).parent / "launch"
    trackers = [
        start_node(
            node_launch_command(  # the command line tracker.launch.xml gives it
                env,
                "tracker",
                {**tracker_params, "shard": f"{i}/{shards}"},
                work_dir,
                node_name=f"tracker_{i}" if shards > 1 else None,
            ),
            env,
            name=f"tracker_{i}",
        )
        for i in range(shards)
    ]
    probe = None
    try:
        for tracker in trackers:
            if tracker.wait_for("tracking with", 30.0) is None:
                raise RuntimeError("tracker did not start:\n" + tracker.output())
        started = [process_cpu_s(tracker.pid) for tracker in trackers]
        probe = start_node(
            python_cmd("-m", "ppf_tma.ros.bench_probe", *probe_args), env, name="bench_probe"
        )
        line = probe.wait_for("^RESULT ", timeout_s)
        if line is None:
            raise RuntimeError("bench probe gave no result:\n" + probe.output())
        parsed = parse_line(line)
        if parsed is None or parsed[0] != "RESULT":
            raise RuntimeError(f"bench probe's result line is not a RESULT record: {line!r}")
        result: dict[str, Any] = parsed[1]
        ended = [process_cpu_s(tracker.pid) for tracker in trackers]
        spent = [
            e - s for e, s in zip(ended, started, strict=True) if e is not None and s is not None
        ]
        if len(spent) == len(trackers):  # the bench's CPU, not the start-up's
            result["tracker_cpu_s"] = sum(spent)
        return result
    finally:
        stop_all([n for n in (probe, *trackers) if n is not None])


def _extra_params(items: list[str]) -> dict[str, Any]:
    """``NAME=VALUE`` strings -> parameters, the values typed by YAML as ``-p`` types them."""
    extra = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ValueError(f"--set expects NAME=VALUE, got {item!r}")
        try:
            extra[name.strip()] = yaml.safe_load(value.strip())
        except yaml.YAMLError:
            extra[name.strip()] = value.strip()
    return extra


def _filter_of(name: str) -> str:
    """The filter a ``--filters`` entry runs (``default``: the shipped tracker's)."""
    return default_tracker_config().filter if name == DEFAULT_FILTER else name


def _is_particle_filter(name: str) -> bool:
    return _filter_of(name) in PARTICLE_FILTERS


def _tracker_params(name: str, particles: int) -> dict[str, Any]:
    """The parameters a run sets: the filter (none for ``default``), the particles (only for a
    particle filter: the others have none, and ``default`` keeps the shipped count else)."""
    params: dict[str, Any] = {} if name == DEFAULT_FILTER else {"filter": name}
    if _is_particle_filter(name):
        params["particles"] = particles
    return params


def _label(name: str) -> str:
    """``ppf``, or ``default (mle+student-t)``: what the shipped tracker runs."""
    if name != DEFAULT_FILTER:
        return name
    config = default_tracker_config()
    return f"{DEFAULT_FILTER} ({config.filter}+{config.likelihood})"


def warmup_seconds(name: str, extra: dict[str, Any], requested: int | None) -> int:
    """Scenario seconds of bearings to feed every contact before the timing: *requested*, or
    the window of the tracker's ``mle`` at one bearing a second (``mle_window_s`` capped at
    ``mle_window_scans``, the tracker's defaults unless *extra* sets them; 0 for the other
    filters, whose cost does not grow with the track).

    :param name: the filter (``default``: the shipped tracker's, with its parameters).
    :param extra: the ``--set`` parameters.
    :param requested: ``--warmup-s`` (None: the default above).
    """
    if requested is not None:
        return max(int(requested), 0)
    if _filter_of(name) != "mle":
        return 0
    config = default_tracker_config()
    window_s = float(extra.get("mle_window_s", config.mle_window_s)) or math.inf
    scans = int(extra.get("mle_window_scans", config.mle_window_scans))
    return int(min(window_s, scans))


def _latency(
    env: dict[str, str], args: argparse.Namespace, name: str, extra: dict[str, Any]
) -> list[dict[str, Any]]:
    results = []
    warmup = max(10, warmup_seconds(name, extra, getattr(args, "warmup_s", None)))
    for n in args.particles if _is_particle_filter(name) else args.particles[:1]:
        res = _bench_run(
            env,
            {**_tracker_params(name, n), **extra},
            [
                "latency",
                "--count",
                str(args.samples),
                "--rate",
                str(args.rate),
                "--warmup",
                str(warmup),
            ],
            timeout_s=60.0 + (args.samples + warmup) / args.rate,
        )
        res.update(filter=_label(name), particles=n if _is_particle_filter(name) else 0)
        results.append(res)
        label = f"N={n}" if _is_particle_filter(name) else "(no particles)"
        print(
            f"latency {_label(name)} {label}: median {res.get('median_ms') or math.nan:.2f} ms, "
            f"p99 {res.get('p99_ms') or math.nan:.2f} ms, max "
            f"{res.get('max_ms') or math.nan:.2f} ms "
            f"({res.get('received')}/{res.get('sent')} answered)",
            flush=True,
        )
    return results


def _lost_text(lost: int) -> str:
    """``, 12 unanswered`` when warm-up bearings went unanswered (none: empty)."""
    return f", {lost} unanswered" if lost else ""


def _capacity(
    env: dict[str, str],
    args: argparse.Namespace,
    name: str,
    extra: dict[str, Any],
    shards: int = 1,
) -> tuple[list[dict[str, Any]], int]:
    results = []
    best = 0
    warmup = warmup_seconds(name, extra, getattr(args, "warmup_s", None))
    for count in args.contacts:
        res = _bench_run(
            env,
            {
                **_tracker_params(name, args.capacity_particles),
                "max_contacts": max(count, 64),
                "bearing_queue_depth": max(1000, 2 * count),
                "new_contact_queue_depth": max(100, 2 * count),
                **({"max_bearing_rate_hz": 0.0} if warmup else {}),  # the warm-up's pace
                **extra,
            },
            [
                "capacity",
                "--contacts",
                str(count),
                "--duration",
                str(args.duration),
                "--warmup-s",
                str(warmup),
            ],
            timeout_s=120.0 + 2 * args.duration + 0.05 * count * warmup,
            shards=shards,
        )
        sent, got = res.get("sent", 0), res.get("received", 0)
        p99 = res.get("p99_ms") or math.inf
        res["sustained"] = bool(sent and got >= SUSTAINED_SHARE * sent and p99 < SUSTAINED_P99_MS)
        res["filter"], res["shards"] = _label(name), shards
        results.append(res)
        particles = f" N={args.capacity_particles}" if _is_particle_filter(name) else ""
        print(
            f"capacity {_label(name)}{particles}, {shards} shard(s), {count} contacts "
            f"at 1 Hz ({warmup} s of bearings each first, in {res.get('warmup_wall_s', 0):.0f} "
            f"s{_lost_text(res.get('warmup_lost', 0))}): "
            f"{got}/{sent} answered, median {res.get('median_ms') or math.nan:.1f} ms, "
            f"p99 {p99:.1f} ms, tracker CPU {cpu_ms_per_bearing(res):.2f} ms a bearing -> "
            f"{'sustained' if res['sustained'] else 'NOT sustained'}",
            flush=True,
        )
        if not res["sustained"]:
            break
        best = count
    return results, best


def run_ros_bench(args: argparse.Namespace) -> int:
    """``ppf-tma ros-bench``: per filter, latency per N, then contacts sustained at 1 Hz.

    :param args: parsed arguments.
    """
    domain = args.domain_id if args.domain_id is not None else pick_domain_id()
    extra = _extra_params(args.set)
    with tempfile.TemporaryDirectory(prefix="ppf_tma_bench_") as tmp:
        env = ros_env(domain, log_dir=Path(tmp) / "ros_log")
        results: dict[str, Any] = {
            "domain_id": domain,
            "tracker_params": extra,
            "latency": [],
            "capacity": [],
            "sustained_contacts": {},
        }
        print(f"ros-bench on ROS domain {domain} (loopback only)")
        for name in args.filters:
            if not args.no_latency:
                results["latency"] += _latency(env, args, name, extra)
            for shards in args.shards:
                runs, best = _capacity(env, args, name, extra, shards)
                results["capacity"] += runs
                key = _label(name) if shards == 1 else f"{_label(name)} x{shards} shards"
                results["sustained_contacts"][key] = best
                particles = (
                    f" at N = {args.capacity_particles}" if _is_particle_filter(name) else ""
                )
                print(
                    f"sustained: {_label(name)}, {shards} tracker process(es): {best} contacts"
                    f"{particles}, 1 bearing/s each",
                    flush=True,
                )
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=1))
    return 0
