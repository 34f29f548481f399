#!/usr/bin/env bash
# Build and install the ROS 2 interface package msg_defs/ (ppf_tma_msgs) into a venv that
# holds the ROS 2 PyPI wheels of one distribution (Jazzy or Kilted), with plain cmake (no
# colcon, no /opt/ros).  The build directory is the venv's own (VENV/build/ppf_tma_msgs): a
# CMake cache names one prefix and one distribution's packages, and two venvs side by side
# (.venv, .venv-kilted) must not share one.
#
# Usage: tools/build_msgs.sh [VENV]      (VENV defaults to $VIRTUAL_ENV, then ./.venv)
# Needs: tools/fix_ros_cmake_exports.py already run on VENV (the Makefile does it).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
venv="${1:-${VIRTUAL_ENV:-$root/.venv}}"
venv="$(cd "$venv" && pwd)"
py="$venv/bin/python"
build="$venv/build/ppf_tma_msgs"

# The venv's cmake wheel if present (a fresh machine may have none), else the system one.
cmake="$venv/bin/cmake"
[ -x "$cmake" ] || cmake="$(command -v cmake)"

# The ROS wheels' shared libraries (rosidl generators run python; the build links them).
# LD_LIBRARY_PATH is set here because cmake itself is not started through the wheels'
# bootstrapper; the generator scripts that cmake runs are python and bootstrap themselves.
site="$("$py" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
ldp="$venv/lib"
for d in "$site"/ros_*.libs; do [ -d "$d" ] && ldp="$ldp:$d"; done
export LD_LIBRARY_PATH="$ldp${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export AMENT_PREFIX_PATH="$venv"
export CMAKE_PREFIX_PATH="$venv"
export PATH="$venv/bin:$PATH"
unset _ROS_WHEELS_BOOTSTRAP_COMPLETE

jobs="$(nproc 2>/dev/null || echo 2)"
"$cmake" -S "$root/msg_defs" -B "$build" \
  -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$venv" \
  -DCMAKE_INSTALL_PREFIX="$venv" \
  -DPython3_EXECUTABLE="$py" \
  -DPython3_FIND_VIRTUALENV=ONLY \
  -DBUILD_TESTING=OFF \
  --no-warn-unused-cli
"$cmake" --build "$build" -j "$jobs"
"$cmake" --install "$build"
