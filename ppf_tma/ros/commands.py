"""``ppf-tma demo`` and ``ppf-tma ros-bench``: the ROS 2 nodes in action (no rclpy here).

``demo`` starts ``sim`` and ``tracker`` as separate processes with their params files (as a
launch file would), listens with the probe, prints a line per scan and a summary, and plots
the tracks.  ``ros-bench`` measures bearing-in -> estimate-out latency over DDS and how many
contacts one tracker sustains.  Both run on loopback-only DDS with their own domain id.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from ppf_tma.argtypes import positive_float
from ppf_tma.core.models import KNOT_MPS
from ppf_tma.core.scenario import load_scenario
from ppf_tma.ros.launch import RunRecords, config_file, node_command, run_scenario
from ppf_tma.ros.procs import pick_domain_id, python_cmd, ros_env, start_node, stop_all


def _int_list(text: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected integers like 5000,20000, got {text!r}"
        ) from None
    if not values or min(values) < 1:
        raise argparse.ArgumentTypeError(f"expected integers >= 1, got {text!r}")
    return values


def register(subparsers: Any) -> None:
    """Add ``demo`` and ``ros-bench`` to the ``ppf-tma`` parser.

    :param subparsers: the ``add_subparsers()`` object of ``ppf-tma``.
    """
    demo = subparsers.add_parser(
        "demo",
        help="live ROS 2 demo: sim + tracker nodes, a line per scan, a plot",
        description=__doc__,
    )
    demo.add_argument("--filter", choices=["ppf", "pf"], default="ppf")
    demo.add_argument("--noise", choices=["gaussian", "student-t"], default="gaussian")
    demo.add_argument("--nu", type=positive_float, default=3.0, help="Student-t dof")
    demo.add_argument("--time-scale", type=positive_float, default=100.0)
    demo.add_argument("--particles", type=int, default=5000)
    demo.add_argument("--seed", type=int, default=1, help="sim seed (the tracker's is 0)")
    demo.add_argument(
        "--contacts", default="target", help="comma-separated contacts ('id' or 'id:preset')"
    )
    demo.add_argument("--out", type=Path, default=Path("out/demo"), help="output directory")
    demo.add_argument("--domain-id", type=int, default=None, help="ROS domain (default: free)")
    demo.add_argument("--echo", action="store_true", help="show the nodes' own output")
    demo.set_defaults(handler=run_demo)

    bench = subparsers.add_parser(
        "ros-bench",
        help="tracker latency over DDS and contact capacity",
        description=__doc__,
    )
    bench.add_argument("--particles", type=_int_list, default=[5000, 20000])
    bench.add_argument("--samples", type=int, default=300, help="timed bearings per N")
    bench.add_argument("--rate", type=positive_float, default=10.0, help="bearings/s")
    bench.add_argument("--capacity-particles", type=int, default=2000)
    bench.add_argument(
        "--contacts",
        type=_int_list,
        default=[25, 50, 100, 150, 200, 300, 400, 800],
        help="contact counts tried, in order, until one is not sustained",
    )
    bench.add_argument("--duration", type=positive_float, default=10.0, help="s per count")
    bench.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="extra tracker parameter for every run (e.g. max_published_particles=0)",
    )
    bench.add_argument("--json", type=Path, default=None, help="write the results here")
    bench.add_argument("--domain-id", type=int, default=None)
    bench.set_defaults(handler=run_ros_bench)


# -- demo ------------------------------------------------------------------------------------


def _deg(angle_rad: float) -> float:
    return math.degrees(angle_rad) % 360.0


def _course_speed(state: list[float]) -> tuple[float, float]:
    return math.atan2(state[1], state[3]), math.hypot(state[1], state[3])


class ScanPrinter:
    """Prints one line per estimate once the truth at its stamp is known.

    :param origin_s: stamp of scenario time 0 (set from the first record when None).
    """

    def __init__(self) -> None:
        self.truth: dict[tuple[str, int], list[float]] = {}
        self.pending: list[dict[str, Any]] = []
        self.origin_s: float | None = None
        self.rows: list[dict[str, Any]] = []

    @staticmethod
    def _key(contact_id: str, time_s: float) -> tuple[str, int]:
        return contact_id, round(time_s * 1000)

    def __call__(self, kind: str, record: dict[str, Any]) -> None:
        """Take one probe record."""
        if self.origin_s is None and kind in ("TRUTH", "EST", "BRG"):
            self.origin_s = record["time_s"]
        if kind == "TRUTH":
            self.truth[self._key(record["contact_id"], record["time_s"])] = record["state"]
        elif kind == "EST":
            self.pending.append(record)
        still = []
        for est in self.pending:
            truth = self.truth.get(self._key(est["contact_id"], est["time_s"]))
            if truth is None:
                still.append(est)
            else:
                self._print(est, truth)
        self.pending = still

    def _print(self, est: dict[str, Any], truth: list[float]) -> None:
        own_range = est["range"]
        state = est["state"]
        rel_x = truth[0] - (state[0] - own_range * math.sin(est["bearing"]))
        rel_y = truth[2] - (state[2] - own_range * math.cos(est["bearing"]))
        true_range = math.hypot(rel_x, rel_y)
        true_course, true_speed = _course_speed(truth)
        error = math.hypot(state[0] - truth[0], state[2] - truth[2])
        t = est["time_s"] - (self.origin_s or est["time_s"])
        row = {
            "contact_id": est["contact_id"],
            "scan": est["scans"],
            "t_s": t,
            "error_m": error,
            "state": state,
            "truth": truth,
        }
        self.rows.append(row)
        print(
            f"[{est['filter']}] {est['contact_id']:>8} scan {est['scans']:3d} t={t:6.0f} s  "
            f"range {own_range / 1e3:6.2f} km (true {true_range / 1e3:6.2f})  "
            f"course {_deg(est['course']):5.1f} deg ({_deg(true_course):5.1f})  "
            f"speed {est['speed'] / KNOT_MPS:5.2f} kn ({true_speed / KNOT_MPS:5.2f})  "
            f"error {error:7.0f} m",
            flush=True,
        )


def _summary(printer: ScanPrinter, records: RunRecords, threshold_m: float) -> dict[str, Any]:
    per_contact: dict[str, Any] = {}
    for row in printer.rows:
        per_contact[row["contact_id"]] = row
    bearings: dict[str, int] = {}
    for b in records.bearings:
        bearings[b["contact_id"]] = bearings.get(b["contact_id"], 0) + 1
    out = {}
    for cid, row in per_contact.items():
        out[cid] = {
            "final_error_m": row["error_m"],
            "diverged": row["error_m"] > threshold_m,
            "estimates": sum(1 for r in printer.rows if r["contact_id"] == cid),
            "bearings": bearings.get(cid, 0),
        }
    return out


def _plot(printer: ScanPrinter, preset: str, origin_s: float, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenario = load_scenario(preset)
    times = np.linspace(0.0, float(scenario.scan_times[-1]), 400)
    own = scenario.ownship.state(times)
    fig, ax = plt.subplots(figsize=(7, 7))
    ax.plot(own[:, 0] / 1e3, own[:, 2] / 1e3, "k-", label="ownship")
    contacts = sorted({r["contact_id"] for r in printer.rows})
    for i, cid in enumerate(contacts):
        rows = [r for r in printer.rows if r["contact_id"] == cid]
        truth = np.array([r["truth"] for r in rows])
        est = np.array([r["state"] for r in rows])
        color = f"C{i}"
        ax.plot(truth[:, 0] / 1e3, truth[:, 2] / 1e3, "-", color=color, label=f"{cid} truth")
        ax.plot(
            est[:, 0] / 1e3, est[:, 2] / 1e3, ".--", color=color, ms=4, label=f"{cid} estimate"
        )
    ax.set_xlabel("east (km)")
    ax.set_ylabel("north (km)")
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("ppf_tma live demo (ROS 2): tracks")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_demo(args: argparse.Namespace) -> int:
    """``ppf-tma demo``: see :func:`register`.

    :param args: parsed arguments.
    :returns: 0 when every contact ends within the divergence threshold, else 1.
    """
    contacts = [c.strip() for c in args.contacts.split(",") if c.strip()]
    scenario = load_scenario("paper")
    domain = args.domain_id if args.domain_id is not None else pick_domain_id()
    args.out.mkdir(parents=True, exist_ok=True)
    env = ros_env(domain, log_dir=args.out / "ros_log")
    sim_params = {
        "time_scale": float(args.time_scale),
        "noise": args.noise,
        "nu": float(args.nu),
        "seed": int(args.seed),
        "contacts": contacts,
    }
    tracker_params = {"filter": args.filter, "particles": int(args.particles)}
    duration = float(scenario.scan_times[-1]) / args.time_scale
    print(
        f"demo: ROS domain {domain} (loopback only); sim {sim_params}, tracker "
        f"{tracker_params}; about {duration:.0f} s",
        flush=True,
    )
    printer = ScanPrinter()
    started = time.monotonic()
    records = run_scenario(
        env,
        sim_params,
        {"tracker": tracker_params},
        timeout_s=duration + 60.0,
        on_record=printer,
        echo=args.echo,
    )
    wall = time.monotonic() - started
    summary = _summary(printer, records, scenario.divergence_threshold_m)
    print(f"\nsummary ({wall:.1f} s wall, node exit codes {records.codes}):")
    for cid, item in summary.items():
        verdict = "DIVERGED" if item["diverged"] else "converged"
        print(
            f"  {cid}: final error {item['final_error_m']:.0f} m ({verdict}, threshold "
            f"{scenario.divergence_threshold_m:.0f} m); {item['estimates']} estimates for "
            f"{item['bearings']} bearings"
        )
    plot = args.out / "tracks.png"
    if printer.rows:
        _plot(printer, "paper", printer.origin_s or 0.0, plot)
        print(f"plot: {plot}")
    (args.out / "demo.json").write_text(
        json.dumps({"summary": summary, "rows": printer.rows, "codes": records.codes}, indent=1)
    )
    if not summary:
        print("demo: no estimate received; node output:\n" + "\n".join(records.outputs.values()))
        return 1
    return 1 if any(item["diverged"] for item in summary.values()) else 0


# -- ros-bench -------------------------------------------------------------------------------


def _bench_run(
    env: dict[str, str], tracker_params: dict[str, Any], probe_args: list[str], timeout_s: float
) -> dict[str, Any]:
    """Start a tracker and the bench probe; return the probe's RESULT."""
    tracker = start_node(
        node_command("tracker", config_file("tracker.yaml"), tracker_params),
        env,
        name="tracker",
    )
    probe = None
    try:
        if tracker.wait_for("tracking with", 30.0) is None:
            raise RuntimeError("tracker did not start:\n" + tracker.output())
        probe = start_node(
            python_cmd("-m", "ppf_tma.ros.bench_probe", *probe_args), env, name="bench_probe"
        )
        line = probe.wait_for("^RESULT ", timeout_s)
        if line is None:
            raise RuntimeError("bench probe gave no result:\n" + probe.output())
        result: dict[str, Any] = json.loads(line[len("RESULT ") :])
        return result
    finally:
        stop_all([n for n in (probe, tracker) if n is not None])


def _extra_params(items: list[str]) -> dict[str, str]:
    """``NAME=VALUE`` strings -> ``-p`` overrides (values passed through as text)."""
    extra = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ValueError(f"--set expects NAME=VALUE, got {item!r}")
        extra[name.strip()] = value.strip()
    return extra


def run_ros_bench(args: argparse.Namespace) -> int:
    """``ppf-tma ros-bench``: latency per N, then contacts sustained at N = 2000.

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
        }
        print(f"ros-bench on ROS domain {domain} (loopback only)")
        for n in args.particles:
            res = _bench_run(
                env,
                {"particles": n, **extra},
                ["latency", "--count", str(args.samples), "--rate", str(args.rate)],
                timeout_s=60.0 + args.samples / args.rate,
            )
            res["particles"] = n
            results["latency"].append(res)
            print(
                f"latency N={n}: median {res.get('median_ms', float('nan')):.2f} ms, "
                f"p99 {res.get('p99_ms', float('nan')):.2f} ms, max "
                f"{res.get('max_ms', float('nan')):.2f} ms "
                f"({res.get('received')}/{res.get('sent')} answered)",
                flush=True,
            )
        best = 0
        for count in args.contacts:
            res = _bench_run(
                env,
                {
                    "particles": args.capacity_particles,
                    "max_contacts": max(count, 64),
                    "bearing_queue_depth": max(1000, 2 * count),
                    **extra,
                },
                ["capacity", "--contacts", str(count), "--duration", str(args.duration)],
                timeout_s=60.0 + 2 * args.duration,
            )
            sent, got = res.get("sent", 0), res.get("received", 0)
            p99 = res.get("p99_ms") or math.inf
            res["sustained"] = bool(sent and got >= 0.99 * sent and p99 < 1000.0)
            results["capacity"].append(res)
            print(
                f"capacity N={args.capacity_particles}, {count} contacts at 1 Hz: "
                f"{got}/{sent} answered, median {res.get('median_ms') or math.nan:.1f} ms, "
                f"p99 {p99:.1f} ms -> {'sustained' if res['sustained'] else 'NOT sustained'}",
                flush=True,
            )
            if not res["sustained"]:
                break
            best = count
        results["sustained_contacts"] = best
        print(f"sustained: {best} contacts at N = {args.capacity_particles}, 1 bearing/s each")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=1))
    return 0
