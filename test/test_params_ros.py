"""The shipped parameter files reach renamed and namespaced nodes (they are keyed ``/**``).

Real tracker processes load a copy of ``config/tracker.yaml`` with non-default values; a helper
process reads every parameter back with ``rcl_interfaces/srv/GetParameters``.  A file keyed by
the node's name (``tracker:``, as the files were before) is shown not to reach them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml
from helpers.result_lines import result_line

from ppf_tma.interface.params import SIM_SCHEMA, TRACKER_SCHEMA, load_params_file
from ppf_tma.launch.nodes import config_file, node_command
from ppf_tma.launch.procs import NodeProcess, python_cmd, ros_env, start_node, stop_all

HELPER = Path(__file__).parent / "helpers" / "ros_get_params.py"
pytestmark = pytest.mark.ros

CHANGED = {"particles": 1234, "bearing_sigma_deg": 2.5, "filter": "pf"}
"""Non-default values written into the copy of the shipped file."""


def _copy_with(path: Path, source: Path, changes: dict[str, Any], key: str = "/**") -> Path:
    """*source* with *changes* applied to its only section, written under *key*."""
    data = yaml.safe_load(source.read_text())
    (section,) = data.values()
    section["ros__parameters"].update(changes)
    path.write_text(yaml.safe_dump({key: section}, sort_keys=False))
    return path


def _read_back(nodes: list[NodeProcess], env: dict[str, str], names: list[str]) -> Any:
    helper = start_node(python_cmd(str(HELPER), *names), env, name="get_params")
    nodes.append(helper)
    line = helper.wait_for(r"^RESULT ", 120.0)
    assert line is not None, helper.output()[-3000:]
    assert helper.wait(30.0) == 0, helper.output()[-3000:]
    return result_line(line)


@pytest.mark.timeout(240)
def test_renamed_and_namespaced_trackers_get_the_file_values(
    tmp_path: Path, ros_domain: int
) -> None:
    shipped = config_file("tracker.yaml")
    assert next(iter(yaml.safe_load(shipped.read_text()))) == "/**"
    new_style = _copy_with(tmp_path / "tracker.yaml", shipped, CHANGED)
    old_style = _copy_with(tmp_path / "by_name.yaml", shipped, CHANGED, key="tracker")
    env = ros_env(ros_domain, log_dir=tmp_path / "ros_log")
    launches = {  # fully qualified name -> (params file, node name, namespace)
        "/a/tracker": (new_style, None, "a"),  # namespaced
        "/a/other": (new_style, "other", "a"),  # renamed and namespaced
        "/b/other": (old_style, "other", "b"),  # a file keyed by name does not reach it
    }
    nodes: list[NodeProcess] = []
    try:
        for fqn, (path, name, namespace) in launches.items():
            cmd = node_command("tracker", path, node_name=name, namespace=namespace)
            nodes.append(start_node(cmd, env, name=fqn))
        for node in list(nodes):
            assert node.wait_for("tracking with", 90.0), node.output()[-3000:]
        got = _read_back(nodes, env, list(launches))
    finally:
        codes = stop_all(nodes)
    for fqn in ("/a/tracker", "/a/other"):
        values = got[fqn]
        assert values is not None, f"{fqn} did not answer GetParameters"
        expected = load_params_file(new_style, fqn)  # every parameter, as the file says
        assert set(expected) == set(TRACKER_SCHEMA.names)
        wrong = {n: (values.get(n), v) for n, v in expected.items() if values.get(n) != v}
        assert not wrong, f"{fqn}: node value != file value: {wrong}"
        assert {n: values[n] for n in CHANGED} == CHANGED
    defaults = TRACKER_SCHEMA.defaults()
    assert got["/b/other"] is not None
    assert {n: got["/b/other"][n] for n in CHANGED} == {n: defaults[n] for n in CHANGED}
    assert set(codes.values()) == {0}, codes


def test_shipped_files_reach_any_node_name(tmp_path: Path) -> None:
    """What ``bag track --params`` / ``record-sim --params`` read: the same sections."""
    for schema in (TRACKER_SCHEMA, SIM_SCHEMA):
        path = config_file(f"{schema.node}.yaml")
        for fqn in (schema.node, "/x/" + schema.node, "/x/y/renamed"):
            assert load_params_file(path, fqn) == schema.defaults(), (schema.node, fqn)
