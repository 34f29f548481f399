"""The sim's ``target_turns`` (a ``double[]`` parameter) without ROS: the settings and schema
support for arrays of doubles, its validation with the field named, and what the simulation
does with it (the live node is in test_ros_sim_turns.py)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from ppf_tma.core.settings import check_settings, setting
from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import Simulation
from ppf_tma.interface.params import SIM_SCHEMA, ConfigError
from ppf_tma.interface.params.files import params_markdown, params_yaml


@dataclass(frozen=True)
class _Floats:
    values: tuple[float, ...] = setting((), "Some numbers.", low=0.0, high=10.0, items=float)

    def __post_init__(self) -> None:
        check_settings(self)


def test_a_float_array_setting_checks_every_element() -> None:
    assert _Floats((1, 2.5)).values == (1.0, 2.5)
    assert _Floats([3.0]).values == (3.0,)
    with pytest.raises(ValueError, match=r"values\[1\] must be in \[0, 10\], got 11.0"):
        _Floats((1.0, 11.0))
    with pytest.raises(ValueError, match="values must be a tuple \\(or list\\) of numbers"):
        _Floats(("a",))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="of numbers"):
        _Floats((True,))
    with pytest.raises(TypeError, match="items must be str or float"):
        setting((), "x", items=int)


def test_the_schema_declares_target_turns_as_a_double_array() -> None:
    spec = SIM_SCHEMA.spec("target_turns")
    assert spec.type_name == "double[]" and spec.is_double_array and spec.default == []
    assert spec.read_only
    assert spec.check([600, 720.0, 0.5]) == [600.0, 720.0, 0.5]
    with pytest.raises(ConfigError, match="expected a list of doubles, got str"):
        spec.check("600")
    with pytest.raises(ConfigError, match=r"target_turns\[0\]: nan is outside"):
        spec.check([math.nan])
    assert "    target_turns: []\n" in params_yaml(SIM_SCHEMA)
    assert "| `target_turns` | double[] | `[]` |" in params_markdown(SIM_SCHEMA)


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ([600.0, 720.0], "2 values is not a multiple of 3"),
        ([600.0, 500.0, 0.5], "target_turns triple 0, end_s: must be > start_s, got 500.0"),
        (
            [0.0, 100.0, 1.0, 50.0, 60.0, 1.0],
            "target_turns triple 1, start_s: must be >= 0 and after the previous turn's end",
        ),
        ([-5.0, 10.0, 1.0], "target_turns triple 0, start_s: must be >= 0"),
    ],
)
def test_bad_target_turns_name_the_triple(value: list[float], message: str) -> None:
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        SIM_SCHEMA.build({"target_turns": value})


def test_every_contact_turns_as_target_turns_say() -> None:
    config = SimConfig(contacts=("a", "b:manoeuvre60"), target_turns=(600.0, 720.0, 0.5))
    sim = Simulation(config)
    t = np.array([500.0, 1000.0])
    for cid, course0 in (("a", 220.0), ("b", 110.0 + 40.0)):  # b: its preset, rotated 40 deg
        states = sim.targets[cid].state(t)
        courses = np.degrees(np.arctan2(states[:, 1], states[:, 3])) % 360.0
        np.testing.assert_allclose(courses, [course0, course0 + 60.0])
    # without target_turns each contact keeps its preset's turns
    plain = Simulation(SimConfig(contacts=("a", "b:manoeuvre60")))
    assert plain.targets["a"].turns == ()
    assert plain.targets["b"].turns == plain.scenarios["b"].target.turns
