"""Parameter files and tables generated from a :class:`NodeSchema`, and params-file reading.

``config/tracker.yaml`` and ``config/sim.yaml`` are :func:`params_yaml` of the schemas and the
parameter tables of :data:`PARAMS_DOC` (``docs/ros.md``) are :func:`params_markdown`, between
the marker comments ``<!-- params:NODE -->`` and ``<!-- /params:NODE -->``.  ``ppf-tma params
--write`` rewrites them; a test fails when a shipped file differs from what the schema
generates.

The shipped files are keyed ``/**:`` (any node that loads the file, whatever its name and
namespace), as ROS 2 parameter files meant for one kind of node are: a tracker started as
``/a/other`` gets the file's values.  :func:`load_params_file` picks a node's sections the way
rclpy does (:func:`section_matches`).
"""

from __future__ import annotations

import re
import textwrap
from pathlib import Path
from typing import Any

import yaml  # type: ignore[import-untyped]

from ppf_tma.interface.params.schema import ConfigError, NodeSchema, ParamSpec, ParamValue

LINE = 99
ANY_NODE = "/**"
"""The key of a params file's section for every node that loads the file."""
PARAMS_DOC = "docs/ros.md"
"""The document (relative to the repository root) that holds the generated parameter tables."""


def yaml_scalar(value: ParamValue) -> str:
    """A value in YAML that both PyYAML and the ROS params parser read back with its type.

    Floats always have a decimal point and a signed exponent when they need one
    (``5.0e-05``); strings are quoted when YAML would read them as something else.

    :param value: a parameter value.
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return _yaml_float(value)
    if isinstance(value, list):
        return "[" + ", ".join(yaml_scalar(v) for v in value) + "]"
    return _yaml_string(value)


def _yaml_float(value: float) -> str:
    text = repr(value)
    if "e" in text:
        mantissa, exponent = text.split("e")
        if "." not in mantissa:
            mantissa += ".0"
        sign = "-" if exponent.startswith("-") else "+"
        return f"{mantissa}e{sign}{exponent.lstrip('+-').zfill(2)}"
    return text if "." in text else text + ".0"


_PLAIN = re.compile(r"^[A-Za-z_][A-Za-z0-9_./-]*$")
_YAML_WORDS = {"true", "false", "yes", "no", "on", "off", "null", "~", "y", "n"}


def _yaml_string(text: str) -> str:
    if _PLAIN.match(text) and text.lower() not in _YAML_WORDS:
        return text
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _describe(spec: ParamSpec) -> list[str]:
    """Comment lines: the description, then the range and whether it is read-only."""
    lines = textwrap.wrap(spec.full_description, LINE - 6, break_on_hyphens=False)
    rules = []
    if spec.low is not None or spec.high is not None:
        rules.append(f"Range [{_bound(spec.low)}, {_bound(spec.high)}].")
    if spec.read_only:
        rules.append("Read-only.")
    return lines + ([" ".join(rules)] if rules else [])


def _bound(value: float | None) -> str:
    if value is None:
        return "-inf"
    return f"{value:g}" if isinstance(value, float) else str(value)


def params_yaml(schema: NodeSchema) -> str:
    """The shipped params file of a node: every parameter at its default, described.

    :param schema: the node's schema.
    """
    lines = [
        f"# Parameters of the {schema.title}.",
        "# Generated from the node's parameter schema by `ppf-tma params --write`: edit the",
        "# schema (ppf_tma/core, ppf_tma/interface/params), not this file.",
        f"# Keyed {ANY_NODE}: every node that loads this file gets these values, whatever its",
        f"# name and namespace (load it into {schema.node} nodes only).",
        f"{ANY_NODE}:",
        "  ros__parameters:",
    ]
    for spec in schema.specs:
        lines += [f"    # {line}" for line in _describe(spec)]
        lines.append(f"    {spec.name}: {yaml_scalar(spec.default)}")
    return "\n".join(lines) + "\n"


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def params_markdown(schema: NodeSchema) -> str:
    """The parameter table of a node for :data:`PARAMS_DOC`.

    :param schema: the node's schema.
    """
    lines = [
        "| parameter | type | default | range / choices | description |",
        "|---|---|---|---|---|",
    ]
    for spec in schema.specs:
        if spec.choices:
            allowed = " \\| ".join(f"`{c}`" for c in spec.choices)
        elif spec.low is not None or spec.high is not None:
            allowed = f"[{_bound(spec.low)}, {_bound(spec.high)}]"
        else:
            allowed = ""
        flags = [
            f for f, on in (("read-only", spec.read_only), ("node only", spec.node_only)) if on
        ]
        note = f" ({', '.join(flags)})" if flags else ""
        default = f"`{yaml_scalar(spec.default)}`"
        lines.append(
            f"| `{spec.name}` | {spec.type_name} | {_cell(default)} | {allowed} | "
            f"{_cell(spec.description)}{note} |"
        )
    return "\n".join(lines)


def markers(schema: NodeSchema) -> tuple[str, str]:
    """The marker comments around a node's generated table."""
    return f"<!-- params:{schema.node} -->", f"<!-- /params:{schema.node} -->"


def replace_table(text: str, schema: NodeSchema) -> str:
    """*text* (:data:`PARAMS_DOC`) with the node's table between its markers regenerated.

    :param text: the document.
    :param schema: the node's schema.
    :raises ValueError: when the markers are missing.
    """
    begin, end = markers(schema)
    pattern = re.compile(re.escape(begin) + r"\n.*?" + re.escape(end), re.S)
    if not pattern.search(text):
        raise ValueError(f"no {begin} ... {end} block in the document")
    return pattern.sub(lambda _: f"{begin}\n{params_markdown(schema)}\n{end}", text)


def section_matches(key: str, node_fqn: str) -> bool:
    """Whether a params file's section *key* applies to the node *node_fqn*.

    rclpy's rule (``_populate_node_parameters_from_rcl_params`` in ``rclpy/src/rclpy/node.cpp``):
    the key gets a leading ``/``, each ``/*`` becomes the regular expression ``(/\\w+)`` (so
    ``/**`` is ``(/\\w+)*``: any namespace), and it must match the whole fully qualified name.

    :param key: e.g. ``/**``, ``tracker``, ``/a/tracker``, ``/**/tracker``.
    :param node_fqn: e.g. ``/a/other``.
    """
    name = key if key.startswith("/") else "/" + key
    try:
        return re.fullmatch(name.replace("/*", r"(/\w+)"), node_fqn, re.ASCII) is not None
    except re.error:
        return False


def load_params_file(path: str | Path, node_name: str) -> dict[str, Any]:
    """The ``ros__parameters`` a node gets from a ROS 2 YAML params file.

    Every section whose key matches the node (:func:`section_matches`: ``/**``, the node's
    name, ``/**/name``, its fully qualified name, ...) contributes, later sections overriding
    earlier ones, as in rclpy.

    :param path: the YAML file.
    :param node_name: the node's name or fully qualified name (``tracker``, ``/a/other``).
    :raises ConfigError: for an unreadable file or no section for the node.
    """
    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"cannot read params file {path}: {exc}") from None
    fqn = node_name if node_name.startswith("/") else "/" + node_name
    values: dict[str, Any] = {}
    found = False
    for key, section in data.items() if isinstance(data, dict) else ():
        if not (isinstance(key, str) and section_matches(key, fqn)):
            continue
        if isinstance(section, dict) and isinstance(section.get("ros__parameters"), dict):
            values.update(section["ros__parameters"])
            found = True
    if not found:
        raise ConfigError(
            f"params file {path}: no section for node {fqn} (a '{ANY_NODE}:' or "
            f"'{fqn.rsplit('/', 1)[-1]}:' key with ros__parameters:)"
        )
    return values
