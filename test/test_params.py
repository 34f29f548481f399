"""The parameter schemas: one source for the configs, the ROS parameters and the shipped files."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import pytest
import yaml

from ppf_tma.cli import main
from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.tracking import TrackerConfig
from ppf_tma.interface import params
from ppf_tma.interface.params import SIM_SCHEMA, TRACKER_SCHEMA, SimNodeOptions, TrackerNodeOptions

ROOT = Path(__file__).parents[1]


def test_tracker_specs_match_the_config() -> None:
    core = {f.name: f.default for f in dataclasses.fields(TrackerConfig)}
    node = {f.name: f.default for f in dataclasses.fields(TrackerNodeOptions)}
    assert TRACKER_SCHEMA.names == (*core, *node)
    for spec in TRACKER_SCHEMA.specs:
        default = {**core, **node}[spec.name]
        assert spec.default == (list(default) if isinstance(default, tuple) else default)
        assert spec.description and spec.node_only == (spec.name in node)
        if spec.low is not None and spec.high is not None:
            # The config accepts the range; the memory budget may refuse the combination.
            room: dict[str, Any] = {"memory_budget_mb": 1_000_000_000}
            if spec.name == "memory_budget_mb":
                room = {"filter": "ppf", "particles": 100, "odom_buffer_s": 10.0}
                room.update(max_contacts=4, odom_queue_depth=50)
            for bound in (spec.low, spec.high):
                value = type(spec.default)(bound)
                params.tracker_settings({**room, spec.name: value})


def test_sim_specs_match_the_config() -> None:
    core = {f.name for f in dataclasses.fields(SimConfig)}
    node = {f.name for f in dataclasses.fields(SimNodeOptions)}
    assert {s.name for s in SIM_SCHEMA.specs if not s.node_only} == core
    assert {s.name for s in SIM_SCHEMA.specs if s.node_only} == node
    cfg, _ = params.sim_settings({}, now_s=1234.7)
    assert cfg.start_time_s == 1234.0 and cfg.sigma_deg == 0.0 and cfg.presets_file == ""
    assert params.sim_settings({"contacts": ["a", "b:paper"], "sigma_deg": 2.0}, now_s=1.0)[
        0
    ].contacts == ("a", "b:paper")


def test_shipped_params_files_hold_every_parameter() -> None:
    tracker = params.load_params_file(ROOT / "config" / "tracker.yaml", "tracker")
    assert set(tracker) == set(TRACKER_SCHEMA.names)
    assert params.tracker_settings(tracker) == (TrackerConfig(), TrackerNodeOptions())
    sim = params.load_params_file(ROOT / "config" / "sim.yaml", "/sim")
    assert set(sim) == set(SIM_SCHEMA.names)
    assert params.sim_settings(sim, now_s=5.0) == (SimConfig(start_time_s=5.0), SimNodeOptions())


@pytest.mark.parametrize("schema", [TRACKER_SCHEMA, SIM_SCHEMA], ids=lambda s: s.node)
def test_shipped_files_are_what_the_schema_generates(schema: params.NodeSchema) -> None:
    shipped = (ROOT / "config" / f"{schema.node}.yaml").read_text()
    assert shipped == params.params_yaml(schema), "run `ppf-tma params --write`"
    doc = (ROOT / params.PARAMS_DOC).read_text()
    assert params.replace_table(doc, schema) == doc, "run `ppf-tma params --write`"
    assert list(yaml.safe_load(shipped)) == ["/**"]  # any node that loads the file
    values = yaml.safe_load(shipped)["/**"]["ros__parameters"]
    assert values == schema.defaults()  # every value reads back with its type
    for name in (schema.node, "/a/other", "/a/b/" + schema.node):  # renamed, namespaced
        assert params.load_params_file(ROOT / "config" / f"{schema.node}.yaml", name) == values


def test_generated_yaml_keeps_types() -> None:
    assert params.params_yaml(TRACKER_SCHEMA).count("process_noise: 5.0e-05") == 1
    for value in (5e-05, 1e300, 3.0, 10000.0, "", "yes", "a b", ["target", "b:paper"], 0, True):
        text = f"v: {params.files.yaml_scalar(value)}"
        assert yaml.safe_load(text)["v"] == value, text


def test_params_command_prints_the_tables(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["params", "sim", "--format", "markdown"]) == 0
    out = capsys.readouterr().out
    assert "| `time_scale` | double | `1.0` | [0.001, 10000] |" in out
    assert main(["params", "tracker"]) == 0
    assert capsys.readouterr().out.startswith("# Parameters of the ppf_tma tracker node")


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"particles": 0}, "parameter particles: 0 is outside"),
        ({"particles": "many"}, "parameter particles: expected int"),
        ({"filter": "kalman"}, "filter must be one of"),
        ({"colour": "red"}, "unknown parameter"),
        ({"max_odom_age": math.nan}, "max_odom_age"),
        ({"shard": ""}, "shard must be a non-empty string"),
        ({"sensor_mounts": ["sonar:1:0"]}, "sensor_mounts entry 'sonar:1:0' is not FRAME:X"),
        ({"sensor_mounts": ["sonar:1:0:nan"]}, "YAW_DEG must be a finite number"),
        ({"sensor_mounts": ["a:1:0:0", "a:0:0:0"]}, "frame 'a' is given twice"),
    ],
)
def test_invalid_tracker_values(values: dict[str, Any], message: str) -> None:
    with pytest.raises(params.ConfigError, match=message):
        params.tracker_settings(values)


def test_invalid_sim_values_and_missing_section(tmp_path: Path) -> None:
    with pytest.raises(params.ConfigError, match="noise must be one of"):
        params.sim_settings({"noise": "cauchy"})
    path = tmp_path / "p.yaml"
    path.write_text("other:\n  ros__parameters: {a: 1}\n")
    with pytest.raises(params.ConfigError, match="no section for node /tracker"):
        params.load_params_file(path, "tracker")


@pytest.mark.parametrize(
    ("key", "fqn", "matches"),
    [
        ("/**", "/tracker", True),
        ("/**", "/a/b/other", True),
        ("tracker", "/tracker", True),
        ("tracker", "/a/tracker", False),  # a plain name is the root namespace's node only
        ("/a/tracker", "/a/tracker", True),
        ("/*/tracker", "/a/tracker", True),
        ("/*/tracker", "/a/b/tracker", False),
        ("/**/tracker", "/a/b/tracker", True),
        ("/**/tracker", "/tracker", True),
        ("/**/tracker", "/a/other", False),
        ("/a/*", "/a/other", True),
        ("/a/*", "/b/other", False),
        ("track", "/tracker", False),  # no partial matches
    ],
)
def test_section_keys_match_nodes_as_rclpy_does(key: str, fqn: str, matches: bool) -> None:
    assert params.files.section_matches(key, fqn) is matches


def test_later_matching_sections_override_earlier_ones(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(
        "/**:\n  ros__parameters: {particles: 10, filter: pf}\n"
        "/a/other:\n  ros__parameters: {particles: 20}\n"
        "tracker:\n  ros__parameters: {particles: 30}\n"
    )
    assert params.load_params_file(path, "/a/other") == {"particles": 20, "filter": "pf"}
    assert params.load_params_file(path, "tracker") == {"particles": 30, "filter": "pf"}
    assert params.load_params_file(path, "/b/tracker") == {"particles": 10, "filter": "pf"}


def test_changes_outside_the_schema_are_left_to_rclpy() -> None:
    current = TRACKER_SCHEMA.defaults()
    changed = params.schema.changed_values(
        current, [("use_sim_time", True), ("particles", 10)], TRACKER_SCHEMA
    )
    assert "use_sim_time" not in changed and changed["particles"] == 10
    assert params.tracker_settings(changed)[0].particles == 10
