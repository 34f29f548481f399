"""The shipped tracker core's CPU per bearing by second of the leg test's period, with every
contact initiated in the same second as ``ppf-tma ros-bench``'s are (docs/benchmarks.md,
"Each contact's phase").

``python benchmarks/bench_schedule_phase.py --contacts 100 --warmup-s 600 --timed-s 120
[--phases zero,id] [--node-ms 0.8] [--model-contacts 500] [--model-mean-ms X]`` feeds a
:class:`~ppf_tma.core.tracking.Tracker` (``TrackerConfig()``, ``max_contacts`` room for all) the
bench probe's geometry and noise-free bearings (:mod:`ppf_tma.ros.bench_probe`: the paper
preset, contact ``i``'s target rotated by ``i * 360 / C`` degrees) at 1 Hz, every contact in
lock step from the same first second, odometry at every bearing.  After *warmup-s* seconds
(the 600-s window full), each of the *timed-s* seconds' bearings is timed
(``time.thread_time``) and classed by what its filter's step was due to run: the leg test
(:meth:`~ppf_tma.core.manoeuvre.LegRecord.due`), ``mle``'s restarts, both or neither.

``--phases zero,id`` runs the core twice: every contact's
:attr:`~ppf_tma.core.filters.base.BearingFilter.schedule_phase` 0 (the tree before the phase),
then the tracker's own (:func:`~ppf_tma.core.tracking.contacts.contact_phase`).  For each it
prints the mean CPU of each class of bearing, the CPU of each wall second summed over the
contacts (its median and largest: the burst), and a queue model of the node: one server, the
bearings of each second arriving evenly spread over it in contact order (as the probe sends
them), each taking its measured CPU plus *node-ms* (the node's own share: on the quiet
machine the process took 1.63-1.69 ms a bearing and the core 0.81-0.85, docs/benchmarks.md),
first come first served: the latency's median, p99 and
max.  ``--model-contacts M`` repeats the model for ``M`` contacts whose bearings cost their
class's mean and whose schedules are those of the phases (``zero``: all the same second);
``--model-mean-ms X`` scales every cost of that model by one factor so that a bearing costs
``X`` on average with the node's share (1.58: the tracker process's CPU a bearing in the
lead's quiet 500-contact ros-bench, docs/benchmarks.md), the classes' ratios as measured: on
a loaded machine CPU times are inflated and the model's load would be the machine's.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from ppf_tma.core.filters.mle import MaximumLikelihoodFilter
from ppf_tma.core.models import bearing_of
from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import Simulation
from ppf_tma.core.tracking import BearingInput, OdometrySample, Tracker, TrackerConfig
from ppf_tma.core.tracking import tracker as tracker_module
from ppf_tma.core.tracking.contacts import contact_phase

STAMP0 = 1.0e9
"""The probe's stamp of scenario time 0 (:data:`ppf_tma.ros.bench_probe.STAMP0`)."""
CLASSES = ("plain", "test", "restart", "test+restart")
PHASES: dict[str, Callable[[str], float]] = {"zero": lambda _cid: 0.0, "id": contact_phase}


def _due(flt: Any, t: float) -> str:
    """The class of the step *flt* is about to run at *t* (:data:`CLASSES`).

    :param flt: a contact's filter (``None`` before its first bearing: ``plain``).
    :param t: the bearing's stamp.
    """
    if not isinstance(flt, MaximumLikelihoodFilter) or not flt.initialised:
        return "plain"
    test = flt.leg_record.due(t)
    restart = bool(flt._restarts_due(t)[0])
    return CLASSES[int(test) + 2 * int(restart)]


def run_core(contacts: int, warmup_s: int, timed_s: int, phase: str) -> dict[str, Any]:
    """Feed the tracker core, its contacts' phases *phase*'s (:data:`PHASES`, in place of
    the tracker's :func:`~ppf_tma.core.tracking.contacts.contact_phase`); the timed bearings'
    CPU (ms), classes, seconds and contacts.

    :param contacts: contacts, ``c0`` to ``c{contacts-1}``, every one from the first second.
    :param warmup_s: seconds fed untimed first (600: the ``mle`` window full).
    :param timed_s: seconds then timed.
    :param phase: a key of :data:`PHASES`.
    """
    with mock.patch.object(tracker_module, "contact_phase", PHASES[phase]):
        return _feed(contacts, warmup_s, timed_s)


def _feed(contacts: int, warmup_s: int, timed_s: int) -> dict[str, Any]:
    """:func:`run_core`'s feed (its parameters).

    :param contacts: contacts.
    :param warmup_s: seconds untimed.
    :param timed_s: seconds timed.
    """
    tracker = Tracker(TrackerConfig(max_contacts=max(contacts, 64)))
    ids = tuple(f"c{i}" for i in range(contacts))
    sim = Simulation(SimConfig(contacts=ids, contact_spread_deg=360.0 / contacts))
    own_motion, targets = sim.scenario.ownship, [sim.targets[c] for c in ids]
    cpu_ms: list[float] = []
    classes: list[str] = []
    seconds: list[int] = []
    contact_of: list[int] = []
    for k in range(warmup_s + timed_s):
        t = float(k)
        own = own_motion.state(t)
        stamp = STAMP0 + t
        heading = math.atan2(own[1], own[3])
        tracker.add_odometry(OdometrySample(stamp, (own[0], own[1], own[2], own[3]), heading))
        timed = k >= warmup_s
        for i, cid in enumerate(ids):
            z = float(bearing_of(targets[i].state(t) - own))
            bearing = BearingInput(stamp, cid, z)
            if not timed:
                tracker.process_bearing(bearing)
                continue
            kind = _due(tracker.filter_of(cid), stamp)
            start = time.thread_time()
            tracker.process_bearing(bearing)
            cpu_ms.append(1e3 * (time.thread_time() - start))
            classes.append(kind)
            seconds.append(k)
            contact_of.append(i)
    return {
        "cpu_ms": np.asarray(cpu_ms),
        "classes": np.asarray(classes),
        "seconds": np.asarray(seconds),
        "contacts": np.asarray(contact_of),
    }


def queue_latency_ms(
    seconds: np.ndarray, order: np.ndarray, contacts: int, service_ms: np.ndarray
) -> np.ndarray:
    """Latencies (ms) of one first-come-first-served server: bearing ``j`` arrives at
    ``seconds[j] + order[j] / contacts`` s and takes ``service_ms[j]``.

    :param seconds: each bearing's second.
    :param order: each bearing's place in its second (its contact's index).
    :param contacts: bearings a second.
    :param service_ms: each bearing's service time, ms.
    """
    arrival = 1e3 * (seconds + order / contacts)
    sort = np.argsort(arrival, kind="stable")
    done = -math.inf
    latency = np.empty(arrival.size)
    for j in sort:
        done = max(done, arrival[j]) + service_ms[j]
        latency[j] = done - arrival[j]
    return latency


def _latency_summary(latency: np.ndarray) -> dict[str, float]:
    return {
        "median_ms": float(np.median(latency)),
        "p99_ms": float(np.percentile(latency, 99)),
        "max_ms": float(latency.max()),
    }


def modelled(
    means: dict[str, float], contacts: int, timed_s: int, phase: str, node_ms: float
) -> dict[str, float]:
    """The queue model for *contacts* contacts initiated together, each bearing its class's
    mean CPU: a contact's tests and restarts due every ``leg_test_s`` (30 s) from the second
    ``ceil(leg_test_s * (1 - phase))`` (:meth:`~ppf_tma.core.manoeuvre.LegRecord.start`; the
    restarts' ``mle_restart_s`` schedule of a run not yet converged, the one that coincides
    with the tests: the upper bound of the burst).

    :param means: the class means, ms (:func:`summary`'s ``class_mean_ms``).
    :param contacts: the modelled contacts.
    :param timed_s: seconds modelled.
    :param phase: a key of :data:`PHASES`.
    :param node_ms: the node's share added to each bearing, ms.
    """
    phases = np.array([PHASES[phase](f"c{i}") for i in range(contacts)])
    config = TrackerConfig()
    if config.leg_test_s != config.mle_restart_s or not config.leg_test_s.is_integer():
        raise ValueError("the model assumes the tests' and restarts' one whole-second period")
    period = int(config.leg_test_s)
    due_second = np.ceil(period * (1.0 - phases)).astype(int) % period
    seconds = np.repeat(np.arange(timed_s), contacts)
    order = np.tile(np.arange(contacts), timed_s)
    busy = (seconds % period) == due_second[order]
    service = np.where(busy, means.get("test+restart", means["plain"]), means["plain"])
    return _latency_summary(queue_latency_ms(seconds, order, contacts, service + node_ms))


def summary(result: dict[str, Any], contacts: int, node_ms: float) -> dict[str, Any]:
    """Per-class means, per-second sums and the queue model of one :func:`run_core`.

    :param result: :func:`run_core`'s.
    :param contacts: its contacts.
    :param node_ms: the node's share added to each bearing, ms.
    """
    cpu, classes, seconds = result["cpu_ms"], result["classes"], result["seconds"]
    means = {c: float(cpu[classes == c].mean()) for c in CLASSES if np.any(classes == c)}
    counts = {c: int(np.sum(classes == c)) for c in CLASSES}
    per_second = np.bincount(seconds - seconds.min(), weights=cpu)
    latency = queue_latency_ms(seconds, result["contacts"], contacts, cpu + node_ms)
    return {
        "bearings": int(cpu.size),
        "mean_ms": float(cpu.mean()),
        "class_mean_ms": means,
        "class_counts": counts,
        "second_cpu_ms_median": float(np.median(per_second)),
        "second_cpu_ms_max": float(per_second.max()),
        "second_cpu_ms_top3": sorted(per_second.tolist())[-3:],
        "model": _latency_summary(latency),
    }


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point (see the module doc).

    :param argv: arguments (default ``sys.argv[1:]``).
    """
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--contacts", type=int, default=100)
    parser.add_argument("--warmup-s", type=int, default=600)
    parser.add_argument("--timed-s", type=int, default=120)
    parser.add_argument("--phases", default="zero,id", help="comma list of zero, id")
    parser.add_argument("--node-ms", type=float, default=0.8)
    parser.add_argument("--model-contacts", type=int, default=500)
    parser.add_argument(
        "--model-mean-ms",
        type=float,
        default=0.0,
        help="scale the model's costs to this mean a bearing, node share included (0: as "
        "measured)",
    )
    args = parser.parse_args(argv)
    for phase in args.phases.split(","):
        wall = time.monotonic()
        result = run_core(args.contacts, args.warmup_s, args.timed_s, phase)
        out = summary(result, args.contacts, args.node_ms)
        out["model_contacts"] = args.model_contacts
        scale = 1.0
        if args.model_mean_ms > 0.0:
            scale = args.model_mean_ms / (out["mean_ms"] + args.node_ms)
        means = {c: scale * m for c, m in out["class_mean_ms"].items()}
        out["model_scale"] = scale
        out["model_at_model_contacts"] = modelled(
            means, args.model_contacts, args.timed_s, phase, scale * args.node_ms
        )
        out.update(phase=phase, contacts=args.contacts, wall_s=time.monotonic() - wall)
        print(json.dumps(out), flush=True)
        print(
            f"{phase}: {out['bearings']} bearings, mean {out['mean_ms']:.3f} ms CPU; classes "
            + ", ".join(
                f"{c} {out['class_counts'][c]} x {m:.2f} ms"
                for c, m in out["class_mean_ms"].items()
            )
            + f"; a second's CPU median {out['second_cpu_ms_median']:.0f} ms, "
            f"max {out['second_cpu_ms_max']:.0f} ms; model p99 {out['model']['p99_ms']:.0f} ms"
            f" (at {args.model_contacts}: {out['model_at_model_contacts']['p99_ms']:.0f} ms)",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
