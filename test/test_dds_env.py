"""The DDS environment of every process we start: discovery range, domain, Fast DDS profile."""

from __future__ import annotations

from pathlib import Path

import pytest

from ppf_tma.interface.dds_io import (
    LOOPBACK_PROFILE,
    PROFILE_VARIABLE,
    RosIoError,
    use_loopback_profile,
)
from ppf_tma.launch.procs import pick_domain_id, release_domain_id, ros_env

REPO = Path(__file__).resolve().parents[1]


def test_ros_env_sets_the_loopback_profile_and_drops_the_shells(tmp_path: Path) -> None:
    shell = {
        "PATH": "/usr/bin",
        PROFILE_VARIABLE: "/somewhere/open_to_the_lan.xml",
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
    }
    env = ros_env(7, base=shell)
    assert env[PROFILE_VARIABLE] == str(LOOPBACK_PROFILE.resolve())
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and env["ROS_DOMAIN_ID"] == "7"
    mine = tmp_path / "mine.xml"
    assert ros_env(7, base=shell, dds_profile=mine)[PROFILE_VARIABLE] == str(mine)
    assert PROFILE_VARIABLE not in ros_env(7, base=shell, dds_profile=None)


def test_the_profile_is_shipped_and_installed() -> None:
    assert LOOPBACK_PROFILE.is_file()
    text = LOOPBACK_PROFILE.read_text()
    assert "<useBuiltinTransports>false</useBuiltinTransports>" in text
    assert '<interface name="127.0.0.1"/>' in text
    assert (
        f"FASTDDS_DEFAULT_PROFILES_FILE := $(abspath {LOOPBACK_PROFILE.relative_to(REPO)})"
        in (REPO / "Makefile").read_text()
    )


def test_in_process_rclpy_gets_the_profile_unless_one_is_chosen(tmp_path: Path) -> None:
    env: dict[str, str] = {}
    assert use_loopback_profile(env) == LOOPBACK_PROFILE
    assert env[PROFILE_VARIABLE] == str(LOOPBACK_PROFILE)
    other = tmp_path / "lan.xml"
    other.write_text("<dds/>")
    env = {PROFILE_VARIABLE: str(other)}
    assert use_loopback_profile(env) == other and env[PROFILE_VARIABLE] == str(other)
    with pytest.raises(RosIoError, match="FASTDDS_DEFAULT_PROFILES_FILE: no such file"):
        use_loopback_profile({PROFILE_VARIABLE: str(tmp_path / "missing.xml")})


@pytest.mark.ros
@pytest.mark.timeout(90)
def test_sros2_is_not_available_with_the_fastdds_wheel(tmp_path: Path, ros_domain: int) -> None:
    """docs/dds.md says SROS2 cannot be used with these wheels; this keeps it honest.

    A keystore with (dummy) files for the enclave gets past rcl's checks; participant creation
    then fails because the ``ros-fastdds`` wheel is built without ``-DSECURITY=ON``.  When a
    wheel with security arrives, this fails: update the SROS2 section of docs/dds.md.
    """
    from ppf_tma.launch.nodes import node_command
    from ppf_tma.launch.procs import start_node

    enclave = tmp_path / "keystore" / "enclaves" / "ppf_tma" / "sim"
    enclave.mkdir(parents=True)
    for name in (
        "identity_ca.cert.pem",
        "cert.pem",
        "key.pem",
        "permissions_ca.cert.pem",
        "governance.p7s",
        "permissions.p7s",
    ):
        (enclave / name).write_text("not a real certificate\n")
    env = ros_env(
        ros_domain,
        log_dir=tmp_path / "ros_log",
        extra={
            "ROS_SECURITY_ENABLE": "true",
            "ROS_SECURITY_STRATEGY": "Enforce",
            "ROS_SECURITY_KEYSTORE": str(tmp_path / "keystore"),
        },
    )
    cmd = [*node_command("sim"), "--enclave", "/ppf_tma/sim"]
    with start_node(cmd, env, name="sim") as sim:
        assert sim.wait(timeout=60) == 1, sim.output()
    assert "This Fast DDS version doesn't have the security libraries" in sim.output()


def test_a_domain_id_given_back_is_not_the_next_one_reserved() -> None:
    """A module's nodes may still be shutting down when it gives its id back: the next module
    of the same process gets another id (before, the same one: its probes heard the last
    module's tracker's /diagnostics)."""
    first = pick_domain_id()
    release_domain_id(first)
    second = pick_domain_id()
    try:
        assert second != first
    finally:
        release_domain_id(second)
