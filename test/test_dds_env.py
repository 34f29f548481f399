"""The DDS environment of every process we start: discovery range, domain, Fast DDS profile."""

from __future__ import annotations

import importlib.metadata
import importlib.util
import sys
from pathlib import Path

import pytest

from ppf_tma.interface.dds_io import (
    FAST_DDS_2_DISTROS,
    LEGACY_PROFILE_VARIABLE,
    LOOPBACK_PROFILE,
    PROFILE_VARIABLE,
    PROFILE_VARIABLES,
    RosIoError,
    profile_variable,
    use_loopback_profile,
)
from ppf_tma.launch.procs import pick_domain_id, release_domain_id, ros_env

REPO = Path(__file__).resolve().parents[1]


def test_ros_env_sets_the_loopback_profile_and_drops_the_shells(tmp_path: Path) -> None:
    shell = {
        "PATH": "/usr/bin",
        PROFILE_VARIABLE: "/somewhere/open_to_the_lan.xml",
        LEGACY_PROFILE_VARIABLE: "/somewhere/open_to_the_lan.xml",
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
    }
    env = ros_env(7, base=shell)
    wanted = profile_variable()  # the one this Fast DDS reads, the other one dropped
    assert env[wanted] == str(LOOPBACK_PROFILE.resolve())
    assert set(PROFILE_VARIABLES) & set(env) == {wanted}
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and env["ROS_DOMAIN_ID"] == "7"
    mine = tmp_path / "mine.xml"
    assert ros_env(7, base=shell, dds_profile=mine)[wanted] == str(mine)
    assert not set(PROFILE_VARIABLES) & set(ros_env(7, base=shell, dds_profile=None))


@pytest.mark.distro
def test_the_profile_variable_is_the_one_the_installed_fast_dds_reads() -> None:
    """Fast DDS 2.x (Jazzy) reads only the old name, 3.x (Kilted) the new one: the name in
    the installed library, and the one the Makefile exports for the venv's distribution."""
    if importlib.util.find_spec("rclpy") is None:
        pytest.skip("no ROS 2 wheels in this interpreter")
    wanted = profile_variable()
    libs = sorted(Path(sys.prefix, "lib").glob("libfast[dr]*.so.*"))  # libfastdds, libfastrtps
    text = b"".join(p.read_bytes() for p in libs)
    assert wanted.encode() in text, (wanted, libs)
    if wanted == LEGACY_PROFILE_VARIABLE:  # 2.x does not know the new name at all
        assert PROFILE_VARIABLE.encode() not in text, libs
    distro = (Path(sys.prefix) / "ros-distro").read_text().strip()
    assert (wanted == LEGACY_PROFILE_VARIABLE) == (distro in FAST_DDS_2_DISTROS)
    makefile = (REPO / "Makefile").read_text()
    assert f"PROFILE_VARIABLE_{distro} := {wanted}" in makefile


def test_without_wheels_a_sourced_ros_distro_says_which(monkeypatch: pytest.MonkeyPatch) -> None:
    def no_wheel(name: str) -> str:
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "version", no_wheel)
    assert profile_variable({"ROS_DISTRO": "jazzy"}) == LEGACY_PROFILE_VARIABLE
    assert profile_variable({"ROS_DISTRO": "kilted"}) == PROFILE_VARIABLE
    assert profile_variable({}) == PROFILE_VARIABLE


def test_the_profile_is_shipped_and_installed() -> None:
    assert LOOPBACK_PROFILE.is_file()
    text = LOOPBACK_PROFILE.read_text()
    assert "<useBuiltinTransports>false</useBuiltinTransports>" in text
    assert '<interface name="127.0.0.1"/>' in text
    makefile = (REPO / "Makefile").read_text()
    assert f"LOOPBACK_PROFILE := $(abspath {LOOPBACK_PROFILE.relative_to(REPO)})" in makefile
    assert "$(PROFILE_VARIABLE_$(ROS_DISTRO)) := $(LOOPBACK_PROFILE)" in makefile
    assert "export $(PROFILE_VARIABLE_$(ROS_DISTRO))" in makefile


def test_in_process_rclpy_gets_the_profile_unless_one_is_chosen(tmp_path: Path) -> None:
    wanted = profile_variable()
    env: dict[str, str] = {}
    assert use_loopback_profile(env) == LOOPBACK_PROFILE
    assert env == {wanted: str(LOOPBACK_PROFILE)}
    other = tmp_path / "lan.xml"
    other.write_text("<dds/>")
    for name in PROFILE_VARIABLES:  # chosen in either: kept, in the variable Fast DDS reads
        env = {name: str(other)}
        assert use_loopback_profile(env) == other and env == {wanted: str(other)}
    with pytest.raises(RosIoError, match="FASTDDS_DEFAULT_PROFILES_FILE: no such file"):
        use_loopback_profile({PROFILE_VARIABLE: str(tmp_path / "missing.xml")})
    with pytest.raises(RosIoError, match="name different files"):
        use_loopback_profile({PROFILE_VARIABLE: str(other), LEGACY_PROFILE_VARIABLE: "/x.xml"})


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
