"""The bag tools' typestore (msg_defs + standard types) and the generic message builder."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers.fields import nan_safe

from ppf_tma.bag.build import build_message, message_to_dict
from ppf_tma.bag.typestore import (
    add_types_from_definition,
    add_types_from_share,
    definition,
    empty_store,
    find_msg_defs,
    is_complete,
    standard_store,
    typestore,
)
from ppf_tma.bag.writer import serialize
from ppf_tma.core.tracking import TrackOutput
from ppf_tma.interface import messages

REPO = Path(__file__).resolve().parents[1]
SHARE = Path(sys.prefix) / "share"
OUR_TYPES = ("ppf_tma_msgs/msg/Bearing", "ppf_tma_msgs/msg/TrackEstimate")


def test_msg_defs_come_from_the_checkout_or_the_env(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert find_msg_defs() == REPO / "msg_defs" / "msg"
    (tmp_path / "Bearing.msg").write_text((REPO / "msg_defs/msg/Bearing.msg").read_text())
    monkeypatch.setenv("PPF_TMA_MSG_DEFS", str(tmp_path))
    assert find_msg_defs() == tmp_path


def test_standard_store_is_kilted() -> None:
    assert standard_store().name == "ROS2_KILTED"
    store = typestore()
    for name in (*OUR_TYPES, "nav_msgs/msg/Odometry", "rosgraph_msgs/msg/Clock"):
        assert is_complete(store, name), name


@pytest.mark.parametrize(
    "msgtype", [*OUR_TYPES, "nav_msgs/msg/Odometry", "rosgraph_msgs/msg/Clock"]
)
def test_type_hash_matches_rosidl(msgtype: str) -> None:
    """The RIHS01 hash we write equals the one rosidl generated for the built interfaces."""
    pkg, _, name = msgtype.split("/")
    desc = SHARE / pkg / "msg" / f"{name}.json"
    if not desc.is_file():
        pytest.skip(f"{desc} not installed (run make setup)")
    hashes = json.loads(desc.read_text())["type_hashes"]
    want = next(h["hash_string"] for h in hashes if h["type_name"] == msgtype)
    assert definition(msgtype)[1] == want


def test_definition_embeds_every_nested_type() -> None:
    text, _ = definition("ppf_tma_msgs/msg/TrackEstimate")
    assert "\nstd_msgs/Header header\n" in text.split("\n===")[0]
    assert "float64[16] covariance" in text
    assert "\nMSG: std_msgs/Header\n" in text and "\nMSG: builtin_interfaces/Time\n" in text
    text, _ = definition("ppf_tma_msgs/msg/Bearing")
    assert "uint8 TRUE_NORTH=0" in text and "uint8 RELATIVE=1" in text


def test_types_load_from_an_ament_share(monkeypatch: pytest.MonkeyPatch) -> None:
    """A type missing from the store is read from share/<pkg>/msg (as ros2 bag does)."""
    if not (SHARE / "nav_msgs" / "msg" / "Odometry.msg").is_file():
        pytest.skip("nav_msgs .msg files not installed")
    monkeypatch.setenv("AMENT_PREFIX_PATH", sys.prefix)
    empty = empty_store()
    assert not is_complete(empty, "nav_msgs/msg/Odometry")
    assert add_types_from_share(["nav_msgs/msg/Odometry", "nope_msgs/msg/Nope"], empty) == {
        "nav_msgs/msg/Odometry"
    }
    assert empty.hash_rihs01("nav_msgs/msg/Odometry") == definition("nav_msgs/msg/Odometry")[1]


def test_types_load_from_an_embedded_definition() -> None:
    sep = "=" * 80
    text = f"int32 x\nppf_demo_msgs/Inner inner\n{sep}\nMSG: ppf_demo_msgs/Inner\nfloat64 y\n"
    assert not add_types_from_definition("ppf_demo_msgs/msg/Other", "")
    assert add_types_from_definition("ppf_demo_msgs/msg/Outer", text)
    msg = build_message("ppf_demo_msgs/msg/Outer", {"x": 3, "inner": {"y": 0.5}})
    raw = serialize(msg, "ppf_demo_msgs/msg/Outer")
    back = typestore().deserialize_cdr(raw, "ppf_demo_msgs/msg/Outer")
    assert message_to_dict(back) == {"x": 3, "inner": {"y": 0.5}}


def _output() -> TrackOutput:
    cov = np.arange(16, dtype=float).reshape(4, 4) * 0.1
    return TrackOutput(
        time_s=1_000_000_040.25,
        contact_id="c1",
        filter="ppf",
        state=np.array([9000.5, -1.25, 1200.0, -2.0]),
        covariance=cov,
        range_m=9079.6,
        bearing_rad=1.43,
        course_rad=3.7,
        speed_mps=2.36,
        particles=np.zeros((0, 4)),
        particle_count=5000,
        scans=2,
        valid=True,
        status="tracking",
        quality=1,  # converging (the solution quality's fields: issue 22 item 1)
        range_sigma_m=812.5,
        course_sigma_rad=0.31,
        speed_sigma_mps=0.42,
        bearing_rate_residual_rad_s=-2.5e-5,
    )


def test_built_messages_round_trip_the_conversion_dicts() -> None:
    fields = messages.track_estimate_fields(_output(), "map")
    msg = build_message("ppf_tma_msgs/msg/TrackEstimate", fields)
    raw = serialize(msg, "ppf_tma_msgs/msg/TrackEstimate")
    assert len(raw) % 4 == 0
    back = message_to_dict(typestore().deserialize_cdr(raw, "ppf_tma_msgs/msg/TrackEstimate"))
    assert nan_safe(back) == nan_safe(fields)  # every field, floats bit for bit
    assert (back["quality"], back["range_sigma"], back["bearing_rate_residual"]) == (
        1,
        812.5,
        -2.5e-5,
    )
    odom = messages.track_odometry_fields(_output(), "map")
    back = message_to_dict(
        typestore().deserialize_cdr(
            serialize(build_message("nav_msgs/msg/Odometry", odom), "nav_msgs/msg/Odometry"),
            "nav_msgs/msg/Odometry",
        )
    )
    assert back == odom


def test_builder_defaults_and_errors() -> None:
    msg = message_to_dict(build_message("ppf_tma_msgs/msg/Bearing", {"contact_id": "x"}))
    assert msg == {
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
        "contact_id": "x",
        "bearing": 0.0,
        "sigma": 0.0,
        "reference": 0,
    }
    with pytest.raises(ValueError, match="no field"):
        build_message("ppf_tma_msgs/msg/Bearing", {"bearings": 1.0})
    with pytest.raises(ValueError, match="expected 4 values"):
        build_message("ppf_tma_msgs/msg/TrackEstimate", {"state": [1.0, 2.0]})
    cov = message_to_dict(build_message("ppf_tma_msgs/msg/TrackEstimate", {}))["covariance"]
    assert cov == [0.0] * 16 and not any(math.isnan(v) for v in cov)
