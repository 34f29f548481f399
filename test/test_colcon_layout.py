"""``colcon build`` of this package in a fresh workspace gives the layout ``ros2 run`` needs."""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from ppf_tma.launch.ament import find_share_file
from ppf_tma.launch.interpreter import describe
from ppf_tma.launch.procs import ros_env

ROOT = Path(__file__).parents[1]
COLCON = Path(sys.prefix) / "bin" / "colcon"
PACKAGE_FILES = (
    "setup.py",
    "setup.cfg",
    "package.xml",
    "resource",
    "ppf_tma",
    "config",
    "launch",
    "msg_defs",
)

pytestmark = [
    pytest.mark.ros,
    pytest.mark.skipif(
        not COLCON.exists() or importlib.util.find_spec("rclpy") is None,
        reason="colcon / ROS 2 wheels not installed (run `make setup`)",
    ),
]


def _copy_package(dest: Path) -> None:
    dest.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "*.pyc")
    for name in PACKAGE_FILES:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=ignore)
        else:
            shutil.copy2(src, dest / name)
    (dest / "msg_defs" / "COLCON_IGNORE").write_text("")  # ppf_tma_msgs is built by make setup


@pytest.mark.timeout(240)
def test_colcon_build_installs_ament_layout(tmp_path: Path, ros_domain: int) -> None:
    ws = tmp_path / "ws"
    _copy_package(ws / "src" / "ppf_tma")
    env = ros_env(ros_domain, log_dir=tmp_path / "ros_log")
    env["PATH"] = f"{Path(sys.prefix) / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env["AMENT_PREFIX_PATH"] = sys.prefix
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    proc = subprocess.run(
        [str(COLCON), "build", "--packages-select", "ppf_tma"],
        cwd=ws,
        env=env,
        capture_output=True,
        text=True,
        timeout=220,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    install = ws / "install" / "ppf_tma"
    for exe in ("tracker", "sim", "ppf-tma"):
        path = install / "lib" / "ppf_tma" / exe
        assert path.is_file() and os.access(path, os.X_OK), path
    assert (install / "share/ament_index/resource_index/packages/ppf_tma").is_file()
    assert (install / "share/ppf_tma/package.xml").is_file()
    assert (install / "share/ppf_tma/config/tracker.yaml").is_file()
    assert (install / "share/ppf_tma/config/sim.yaml").is_file()
    assert (install / "share/ppf_tma/dds/fastdds_loopback.xml").is_file()
    for launch_file in ("tracking.launch.xml", "tracker.launch.xml", "sim.launch.xml"):
        assert (install / "share/ppf_tma/launch" / launch_file).is_file(), launch_file
    # ros2 launch ppf_tma tracking.launch.xml finds the install's own files and executables.
    ament = {"AMENT_PREFIX_PATH": f"{install}{os.pathsep}{sys.prefix}"}
    plan = describe(
        find_share_file("ppf_tma", "tracking.launch.xml", ament["AMENT_PREFIX_PATH"]), {}, ament
    )
    assert [n.executable for n in plan.nodes] == [
        install / "lib/ppf_tma/sim",
        install / "lib/ppf_tma/tracker",
    ]
    assert {p for n in plan.nodes for p in n.params if isinstance(p, Path)} == {
        install / "share/ppf_tma/config/sim.yaml",
        install / "share/ppf_tma/config/tracker.yaml",
    }
    shebang = (install / "lib/ppf_tma/tracker").read_text().splitlines()[0]
    assert shebang.startswith("#!") and "python" in shebang
