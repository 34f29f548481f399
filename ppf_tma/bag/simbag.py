"""``bag record-sim``: what the ``sim`` node publishes, written into a bag without ROS.

It iterates the same event stream as the node (:meth:`ppf_tma.core.simulation.Simulation.events`)
and converts every event with the same functions (:mod:`ppf_tma.interface.messages`), so for
one configuration the bag holds the messages the live node would publish, each stamped (in the
bag) with its header stamp, i.e. scenario time plus ``start_time_s`` (0: the fixed epoch
:data:`ppf_tma.core.sim_config.DEFAULT_EPOCH_S`, so a bag does not depend on when it was
made).
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

from rosbags.interfaces import Qos

from ppf_tma.bag.build import build_message
from ppf_tma.bag.writer import BagWriter, check_storage, qos_profile
from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import Simulation
from ppf_tma.interface import messages, topics
from ppf_tma.interface.default_tracker import default_tracker_config
from ppf_tma.interface.geodesy import LocalFrame
from ppf_tma.interface.params import SIM_SCHEMA, SimNodeOptions, load_params_file
from ppf_tma.interface.simulated_advice import advised_simulation

SIM_TOPICS = {topics.absolute(topic): msgtype for topic, msgtype in topics.SIM_TOPIC_TYPES.items()}
#: The sim node's publishers: reliable, volatile, ``queue_depth`` deep.
SIM_QUEUE_DEPTH = SimNodeOptions().queue_depth

Message = tuple[str, str, float, dict[str, Any]]


def offered_qos(topic: str) -> Qos:
    """The QoS the sim node offers on *topic* (``/clock``: its own, keep last 1)."""
    if topic == topics.CLOCK_TOPIC:
        return qos_profile(reliable=topics.CLOCK_PUBLISHER_RELIABLE, depth=topics.CLOCK_DEPTH)
    return qos_profile(depth=SIM_QUEUE_DEPTH)


def sim_messages(config: SimConfig, clock: bool) -> Iterator[Message]:
    """The sim node's publications: ``(topic, type, stamp_s, fields)`` in publishing order.

    The node in the root namespace: its relative topics become absolute.  With
    ``ownship_mode: advised`` the ownship flies the best leg of the sim's own advice (the
    shipped tracker on its bearings up to ``advise_at_s``: what the node does without an
    ``advice_service``).

    :param config: the simulation.
    :param clock: include ``/clock`` (the node's ``publish_clock``).
    """
    datum = config.datum_point
    fixes = LocalFrame(datum) if datum is not None else None
    simulation, _ = advised_simulation(Simulation(config), default_tracker_config())
    for event in simulation.events():
        for topic, msgtype, fields in messages.sim_publications(
            event,
            config.world_frame,
            config.ownship_frame,
            clock,
            fixes=fixes,
            odometry=config.publish_odometry,
        ):
            yield topics.absolute(topic), msgtype, event.time_s, fields


def stamp_ns(fields: dict[str, Any]) -> int:
    """The bag timestamp of a message: its header stamp (``/clock``: its clock), ns."""
    stamp = fields["header"]["stamp"] if "header" in fields else fields["clock"]
    return int(stamp["sec"]) * 1_000_000_000 + int(stamp["nanosec"])


def record_sim(
    config: SimConfig, out: str | Path, storage: str = "mcap", clock: bool = True
) -> str:
    """Write the simulation into a new bag.

    :param config: the simulation (``start_time_s`` gives the stamps).
    :param out: bag directory to create.
    :param storage: ``mcap`` or ``sqlite3``.
    :param clock: also write ``/clock``.
    :returns: a one-line summary.
    """
    check_storage(storage)
    Simulation(config)  # validates the presets before the bag is created
    custom = {
        "ppf_tma.sim_config": repr(config),
        "ppf_tma.generator": "ppf-tma bag record-sim",
    }
    wanted = dict(SIM_TOPICS)
    if not config.publish_odometry:
        del wanted[topics.absolute(topics.OWNSHIP_ODOM_TOPIC)]
    if config.datum_point is not None:
        wanted[topics.absolute(topics.OWNSHIP_FIX_TOPIC)] = topics.NAVSAT_FIX_TYPE
    if clock:
        wanted[topics.CLOCK_TOPIC] = topics.CLOCK_TYPE
    counts = dict.fromkeys(wanted, 0)
    with BagWriter(out, storage, custom, discard_on_error=True) as writer:
        for topic, msgtype in wanted.items():
            writer.add_topic(topic, msgtype, [offered_qos(topic)])
        for topic, msgtype, _, fields in sim_messages(config, clock):
            writer.write_message(topic, stamp_ns(fields), build_message(msgtype, fields))
            counts[topic] += 1
    parts = ", ".join(f"{t} {n}" for t, n in counts.items())
    return f"wrote {sum(counts.values())} messages to {out} ({storage}: {parts})"


_ARG_PARAMS = {
    "preset": "preset",
    "noise": "noise",
    "nu": "nu",
    "sigma_deg": "sigma_deg",
    "seed": "seed",
    "contacts": "contacts",
    "odom_rate_hz": "odom_rate_hz",
    "bearing_reference": "bearing_reference",
    "start_time_s": "start_time_s",
    "presets_file": "presets_file",
    "target_turns": "target_turns",
    "ownship_mode": "ownship_mode",
    "advise_at_s": "advise_at_s",
}


def sim_config_from_args(args: argparse.Namespace) -> SimConfig:
    """The simulation of ``record-sim``: the params file (if any), then the options given.

    :param args: the parsed ``record-sim`` options (None = not given).
    :raises ValueError: for an invalid value, naming it.
    """
    values: dict[str, Any] = {}
    if args.params is not None:
        values.update(load_params_file(args.params, "sim"))
    for arg, param in _ARG_PARAMS.items():
        value = getattr(args, arg, None)
        if value is not None:
            values[param] = list(value) if isinstance(value, list) else value
    config, _ = SIM_SCHEMA.build(values)
    return replace(config, publish_clock=not args.no_clock, start_time_s=config.stamp_origin_s)
