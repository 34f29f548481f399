"""The ``sim`` node's parameters: the core's :class:`SimConfig` and the node options."""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

from ppf_tma.core.settings import check_settings, setting
from ppf_tma.core.sim_config import SimConfig
from ppf_tma.interface.params.schema import NodeSchema
from ppf_tma.interface.topics import ADVISE_LEG_CLIENT


@dataclass(frozen=True)
class SimNodeOptions:
    """Settings that shape the live ``sim`` node only (not the simulated content)."""

    queue_depth: int = setting(
        100, "Queue depth of the publications.", low=1, high=100_000, read_only=True
    )
    start_delay_s: float = setting(
        2.0,
        "Wall seconds to wait before the first message (after wait_for_subscribers: a "
        "best-effort subscriber drops what comes before it has matched the sim's writers).",
        low=0.0,
        high=3600.0,
        read_only=True,
    )
    wait_for_subscribers: int = setting(
        0,
        "Wait (up to wait_timeout_s) until the bearing topic has this many subscribers.",
        low=0,
        high=1000,
        read_only=True,
    )
    wait_timeout_s: float = setting(
        30.0, "Longest wait for subscribers, wall s.", low=0.0, high=3600.0, read_only=True
    )
    linger_s: float = setting(
        1.0,
        "Wall seconds to keep running after the last message.",
        low=0.0,
        high=3600.0,
        read_only=True,
    )
    advice_service: str = setting(
        ADVISE_LEG_CLIENT,
        "ownship_mode advised: the tracker's leg-advice service to ask "
        "(ppf_tma_msgs/srv/AdviseLeg; relative names are in the sim's namespace); empty: the "
        "sim advises itself (the shipped tracker on its own bearings).",
        read_only=True,
    )
    advice_wait_s: float = setting(
        0.5,
        "ownship_mode advised: wall seconds between publishing advise_at_s's bearings and "
        "asking the service (the tracker takes them first).",
        low=0.0,
        high=60.0,
        read_only=True,
    )
    advice_timeout_s: float = setting(
        10.0,
        "ownship_mode advised: longest wait for the service's answer, wall s; without one the "
        "sim advises itself (with a warning).",
        low=0.1,
        high=3600.0,
        read_only=True,
    )

    def __post_init__(self) -> None:
        check_settings(self)


SIM_SCHEMA = NodeSchema(
    node="sim",
    core=SimConfig,
    node_options=SimNodeOptions,
    title="ppf_tma sim node (ros2 run ppf_tma sim --ros-args --params-file ...)",
)
"""The sim's parameters: :class:`SimConfig`'s fields, then the node options."""


def sim_settings(
    values: Mapping[str, Any], now_s: float | None = None
) -> tuple[SimConfig, SimNodeOptions]:
    """The simulator's configuration and node options from parameter values.

    ``start_time_s`` 0 means *now_s* (default: the wall clock), floored to whole seconds: the
    live node's stamps are current.  Offline tools pass the values unchanged to
    :class:`SimConfig`, whose 0 means the fixed epoch.

    :param values: parameter name -> value (missing ones: defaults).
    :param now_s: the time used for ``start_time_s = 0``.
    :raises ConfigError: naming the parameter, its value and the reason.
    """
    config, node = SIM_SCHEMA.build(values)
    if config.start_time_s == 0.0:
        now = time.time() if now_s is None else now_s
        config = replace(config, start_time_s=float(math.floor(now)))
    return config, node
