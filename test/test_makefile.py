"""``make setup`` chooses the venv's ROS 2 distribution: ``ROS_DISTRO`` when given, else the one
the venv records, else the default; another distribution rebuilds the venv, an unknown one is
refused.  Read from ``make -n`` (what make would run), on venvs made up in a temp dir."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

from ppf_tma.dependencies import ROS_DISTROS

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ROS_DISTROS[0]

pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="no make")


def _make(*args: str, ros_distro: str | None = None) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("MAKE", "ROS_DISTRO"))}
    if ros_distro is not None:
        env["ROS_DISTRO"] = ros_distro
    return subprocess.run(
        ["make", "--no-print-directory", "-n", "-C", str(ROOT), *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )


def _venv(tmp_path: Path, distro: str | None) -> Path:
    """A made-up venv: ``pyvenv.cfg`` and, unless None, the distribution it records."""
    venv = tmp_path / "venv"
    venv.mkdir()
    (venv / "pyvenv.cfg").write_text("home = /usr/bin\n")
    if distro is not None:
        (venv / "ros-distro").write_text(distro + "\n")
    return venv


def test_a_new_venv_gets_the_default_distribution(tmp_path: Path) -> None:
    out = _make("setup", f"VENV={tmp_path / 'none'}").stdout
    assert f"-r requirements-{DEFAULT}.txt" in out
    assert f"echo {DEFAULT} > {tmp_path / 'none'}/ros-distro" in out


@pytest.mark.parametrize("distro", ROS_DISTROS)
def test_the_venv_keeps_its_distribution_without_ros_distro(tmp_path: Path, distro: str) -> None:
    venv = _venv(tmp_path, distro)
    (venv / ".setup-stamp").touch()
    (venv / ".layout-stamp").touch()
    result = _make("setup", f"VENV={venv}")
    assert result.returncode == 0, result.stderr
    assert "pip install" not in result.stdout  # up to date: nothing rebuilt, nothing switched
    assert "rm -rf" not in result.stdout


def test_another_distribution_rebuilds_the_venv_from_its_wheels(tmp_path: Path) -> None:
    other = next(d for d in ROS_DISTROS if d != DEFAULT)
    venv = _venv(tmp_path, other)
    (venv / ".setup-stamp").touch()  # up to date for its own distribution
    out = _make("setup", f"VENV={venv}", f"ROS_DISTRO={DEFAULT}").stdout
    assert f"not {DEFAULT}: removing it" in out and f"rm -rf {venv}" in out
    assert f"-r requirements-{DEFAULT}.txt" in out and f"requirements-{other}" not in out


def test_the_environments_ros_distro_chooses_too(tmp_path: Path) -> None:
    other = next(d for d in ROS_DISTROS if d != DEFAULT)
    out = _make("setup", f"VENV={tmp_path / 'none'}", ros_distro=other).stdout
    assert f"-r requirements-{other}.txt" in out


def test_an_unsupported_distribution_is_refused_with_the_choices(tmp_path: Path) -> None:
    for result in (
        _make("setup", f"VENV={tmp_path / 'none'}", "ROS_DISTRO=humble"),
        _make("test", f"VENV={tmp_path / 'none'}", ros_distro="humble"),  # a sourced ROS
    ):
        assert result.returncode != 0
        assert "ROS_DISTRO=humble" in result.stderr and "not supported" in result.stderr
        assert " ".join(ROS_DISTROS) in result.stderr


def test_ci_tests_every_other_distribution_in_a_venv_of_its_own() -> None:
    out = _make("test-other-distros").stdout
    assert f"for d in {' '.join(ROS_DISTROS[1:])}; do" in out
    assert "test-ros ROS_DISTRO=$d VENV=.venv-$d" in out
    for distro in ROS_DISTROS[1:]:  # the sub-make's commands, in that distribution's venv
        (pytest_line,) = [line for line in out.splitlines() if "-m pytest" in line]
        assert pytest_line.startswith(f".venv-{distro}/bin/python -m pytest")
        assert pytest_line.endswith('-m "ros or distro" test')
        assert f".venv-{distro}/bin/mypy ppf_tma" in out
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert "\nmake test || status=$?\n" in ci and "\nmake test-other-distros || " in ci
    assert ci.rstrip().endswith('exit "$status"')  # both halves run; a failure still fails
