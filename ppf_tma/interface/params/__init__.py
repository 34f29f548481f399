"""The one parameter schema per node, and the files and tables generated from it."""

from __future__ import annotations

from ppf_tma.interface.params.files import (
    PARAMS_DOC,
    load_params_file,
    params_markdown,
    params_yaml,
    replace_table,
)
from ppf_tma.interface.params.schema import ConfigError, NodeSchema, ParamSpec, ParamValue
from ppf_tma.interface.params.sim import SIM_SCHEMA, SimNodeOptions, sim_settings
from ppf_tma.interface.params.tracker import TRACKER_SCHEMA, TrackerNodeOptions, tracker_settings

SCHEMAS: dict[str, NodeSchema] = {"tracker": TRACKER_SCHEMA, "sim": SIM_SCHEMA}
"""Every node's schema, by node name."""

__all__ = [
    "PARAMS_DOC",
    "SCHEMAS",
    "SIM_SCHEMA",
    "TRACKER_SCHEMA",
    "ConfigError",
    "NodeSchema",
    "ParamSpec",
    "ParamValue",
    "SimNodeOptions",
    "TrackerNodeOptions",
    "load_params_file",
    "params_markdown",
    "params_yaml",
    "replace_table",
    "sim_settings",
    "tracker_settings",
]
