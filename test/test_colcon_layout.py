"""``colcon build`` of both packages (``ppf_tma_msgs`` from ``msg_defs/``, then ``ppf_tma``) in
a fresh workspace gives the layout ``ros2 run`` needs, and nodes started from that install use
the ``ppf_tma_msgs`` it built, over real DDS.

colcon does not look for packages inside a package's directory, so ``msg_defs/`` (inside the
``ppf_tma`` package) is named with ``--base-paths`` (docs/ros.md, "Packaging").  The environment is
what ``source install/setup.bash`` gives on top of the venv; see :func:`_overlay_env` for the
one thing the ROS wheels' bootstrapper gets wrong about it.
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ppf_tma.launch.ament import find_share_file
from ppf_tma.launch.interpreter import describe
from ppf_tma.launch.procs import (
    BOOTSTRAP_GUARD,
    NodeProcess,
    python_cmd,
    ros_env,
    start_node,
    stop_all,
)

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
MSGS_LIBS = "libppf_tma_msgs__"

pytestmark = [
    pytest.mark.ros,
    pytest.mark.skipif(
        not COLCON.exists() or importlib.util.find_spec("rclpy") is None,
        reason="colcon / ROS 2 wheels not installed (run `make setup`)",
    ),
]


def _copy_package(dest: Path) -> None:
    dest.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "*.pyc", "COLCON_IGNORE")
    for name in PACKAGE_FILES:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=ignore)
        else:
            shutil.copy2(src, dest / name)


def _venv_lib_dirs() -> list[str]:
    """The directories the ROS wheels' bootstrapper adds to ``LD_LIBRARY_PATH``."""
    site = Path(sys.prefix) / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}"
    libs = sorted(str(p.resolve()) for p in (site / "site-packages").glob("ros_*.libs"))
    return [str(Path(sys.prefix) / "lib"), *libs]


def _build_env(ros_domain: int, tmp: Path) -> dict[str, str]:
    """The environment of ``colcon build`` (what ``tools/build_msgs.sh`` sets for cmake)."""
    env = ros_env(ros_domain, log_dir=tmp / "ros_log")
    env["PATH"] = f"{Path(sys.prefix) / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env["AMENT_PREFIX_PATH"] = env["CMAKE_PREFIX_PATH"] = sys.prefix
    env["LD_LIBRARY_PATH"] = os.pathsep.join(_venv_lib_dirs())
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def _overlay_env(base: dict[str, str], install: Path) -> dict[str, str]:
    """*base* after ``source install/setup.bash``, with the overlay's libraries first.

    The wheels' bootstrapper (``ros_wheels_bootstrapper`` 0.1.2) rebuilds ``LD_LIBRARY_PATH``
    from a Python ``set``, in an order that changes from run to run (string hashing is
    randomised), so the venv's own ``libppf_tma_msgs__*.so`` (``make setup`` built them too)
    would shadow the overlay's about half the time.  The order a sourced overlay means is
    overlay first: it is set here, with the bootstrapper's guard, which makes it keep it.
    """
    proc = subprocess.run(
        ["bash", "-c", f"source {install / 'setup.bash'} && env -0"],
        env=base,
        capture_output=True,
        timeout=60,
        check=True,
    )
    env = dict(item.split("=", 1) for item in proc.stdout.decode().split("\0") if "=" in item)
    overlay = [p for p in env.get("LD_LIBRARY_PATH", "").split(os.pathsep) if p]
    env["LD_LIBRARY_PATH"] = os.pathsep.join([*overlay, *_venv_lib_dirs()])
    env[BOOTSTRAP_GUARD] = "1"
    return env


def _mapped_msgs_files(pid: int) -> set[str]:
    """The ppf_tma_msgs shared objects (libraries and Python extensions) a process mapped."""
    paths = set()
    for line in Path(f"/proc/{pid}/maps").read_text().splitlines():
        path = line.split(maxsplit=5)[-1] if len(line.split()) >= 6 else ""
        if "ppf_tma_msgs" in path and path.endswith(".so"):
            paths.add(path)
    return paths


@pytest.mark.timeout(420)
def test_colcon_builds_both_packages_and_nodes_use_the_built_messages(
    tmp_path: Path, ros_domain: int
) -> None:
    ws = tmp_path / "ws"
    src = ws / "src" / "ppf_tma"
    _copy_package(src)
    assert not list(src.rglob("COLCON_IGNORE"))
    build_env = _build_env(ros_domain, tmp_path)
    started = time.monotonic()
    proc = subprocess.run(
        [
            str(COLCON),
            "build",
            "--base-paths",
            "src/ppf_tma",
            "src/ppf_tma/msg_defs",
            "--cmake-args",
            f"-DPython3_EXECUTABLE={sys.executable}",
            "-DPython3_FIND_VIRTUALENV=ONLY",
            "-DBUILD_TESTING=OFF",
        ],
        cwd=ws,
        env=build_env,
        capture_output=True,
        text=True,
        timeout=360,
    )
    build_s = time.monotonic() - started
    assert proc.returncode == 0, proc.stdout + proc.stderr
    print(f"colcon build of ppf_tma_msgs + ppf_tma: {build_s:.1f} s")
    assert "Summary: 2 packages finished" in proc.stdout, proc.stdout
    order = [line for line in proc.stdout.splitlines() if line.startswith("Starting >>>")]
    assert order == ["Starting >>> ppf_tma_msgs", "Starting >>> ppf_tma"], order

    install = ws / "install"
    pkg = install / "ppf_tma"
    for exe in ("tracker", "sim", "ppf-tma"):
        path = pkg / "lib" / "ppf_tma" / exe
        assert path.is_file() and os.access(path, os.X_OK), path
    assert (pkg / "share/ament_index/resource_index/packages/ppf_tma").is_file()
    for name in ("package.xml", "config/tracker.yaml", "config/sim.yaml"):
        assert (pkg / "share/ppf_tma" / name).is_file(), name
    assert (pkg / "share/ppf_tma/dds/fastdds_loopback.xml").is_file()
    for launch_file in (
        "tracking.launch.xml",
        "tracker.launch.xml",
        "tracker_managed.launch.xml",
        "sim.launch.xml",
    ):
        assert (pkg / "share/ppf_tma/launch" / launch_file).is_file(), launch_file
    for exe in ("sim", "tracker", "tracker_managed"):  # what ros2 run ppf_tma EXE runs
        assert (pkg / "lib/ppf_tma" / exe).is_file(), exe
    # ros2 launch ppf_tma tracking.launch.xml finds the install's own files and executables.
    ament = {"AMENT_PREFIX_PATH": f"{pkg}{os.pathsep}{sys.prefix}"}
    plan = describe(
        find_share_file("ppf_tma", "tracking.launch.xml", ament["AMENT_PREFIX_PATH"]), {}, ament
    )
    assert [n.executable for n in plan.nodes] == [
        pkg / "lib/ppf_tma/sim",
        pkg / "lib/ppf_tma/tracker",
    ]
    assert {p for n in plan.nodes for p in n.params if isinstance(p, Path)} == {
        pkg / "share/ppf_tma/config/sim.yaml",
        pkg / "share/ppf_tma/config/tracker.yaml",
    }
    shebang = (pkg / "lib/ppf_tma/tracker").read_text().splitlines()[0]
    assert shebang.startswith("#!") and "python" in shebang
    msgs = install / "ppf_tma_msgs"
    assert (msgs / "share/ament_index/resource_index/packages/ppf_tma_msgs").is_file()
    assert (msgs / "share/ppf_tma_msgs/msg/TrackEstimate.msg").is_file()
    assert list((msgs / "lib").glob(f"{MSGS_LIBS}rosidl_typesupport_fastrtps_c.so"))

    env = _overlay_env(ros_env(ros_domain, log_dir=tmp_path / "ros_log"), install)
    where = subprocess.run(
        python_cmd(
            "-c",
            "import json, ppf_tma, ppf_tma_msgs; from ament_index_python.packages import "
            "get_package_share_directory as share; print(json.dumps([ppf_tma.__file__, "
            "ppf_tma_msgs.__file__, share('ppf_tma'), share('ppf_tma_msgs')]))",
        ),
        env=env,
        cwd=ws,  # not the source tree: python -c puts the working directory on sys.path
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    files = [Path(p) for p in json.loads(where.stdout)]
    assert files[0].is_relative_to(pkg) and files[2].is_relative_to(pkg), files
    assert files[1].is_relative_to(msgs) and files[3].is_relative_to(msgs), files

    _run_installed_nodes(pkg, msgs, env, ws)


def _run_installed_nodes(pkg: Path, msgs: Path, env: dict[str, str], cwd: Path) -> None:
    """sim -> tracker -> probe, the nodes from the install: estimates arrive, and every
    ppf_tma_msgs library and extension the tracker and the probe mapped is the install's."""
    config = pkg / "share" / "ppf_tma" / "config"
    exe = pkg / "lib" / "ppf_tma"
    tracker_cmd = [
        str(exe / "tracker"),
        "--ros-args",
        "--params-file",
        str(config / "tracker.yaml"),
    ]
    sim_cmd = [str(exe / "sim"), "--ros-args", "--params-file", str(config / "sim.yaml")]
    sim_cmd += ["-p", "time_scale:=200.0", "-p", "wait_for_subscribers:=2"]
    nodes: list[NodeProcess] = []
    try:
        tracker = start_node([*tracker_cmd, "-p", "particles:=500"], env, name="tracker", cwd=cwd)
        probe = start_node(python_cmd("-m", "ppf_tma.ros.probe"), env, name="probe", cwd=cwd)
        nodes += [tracker, probe]
        assert tracker.wait_for("tracking with", 60.0), tracker.output()[-3000:]
        assert probe.wait_for("^READY$", 60.0), probe.output()[-3000:]
        sim = start_node(sim_cmd, env, name="sim", cwd=cwd)
        nodes.append(sim)
        assert sim.wait(120.0) == 0, sim.output()[-3000:]
        assert probe.wait_for(lambda line: line.startswith("EST "), 10.0), probe.output()
        time.sleep(1.0)
        mapped = {n.name: _mapped_msgs_files(n.pid) for n in (tracker, probe)}
    finally:
        codes = stop_all(nodes)
    assert set(codes.values()) == {0}, codes
    estimates = [line for line in probe.lines() if line.startswith("EST ")]
    assert len(estimates) >= 40, probe.output()[-3000:]  # 49 bearings of one contact
    for name, paths in mapped.items():
        libs = {p for p in paths if Path(p).name.startswith(MSGS_LIBS)}
        assert libs and all(Path(p).is_relative_to(msgs / "lib") for p in libs), (name, paths)
        extensions = paths - libs
        assert extensions, (name, paths)
        assert all(Path(p).is_relative_to(msgs) for p in extensions), (name, paths)
