"""The clean-up watchdog of a node process (:class:`ppf_tma.ros.shutdown.CleanupWatchdog`).

A node whose spin has returned but whose clean-up hangs (Fast DDS's teardown on a loaded
machine: a tracker of the clean-clone CI was still alive 20 s after SIGINT and was killed,
exit -9) ends by itself: status 0 with a message when the hang lets Python threads run, status
1 with every thread's stack from faulthandler when it holds the GIL.  The processes here run
:func:`~ppf_tma.ros.shutdown.run_node` with a real ``rclpy.init`` on the test's domain and a
node object whose ``destroy_node`` hangs for 60 s, in a sleep that releases the GIL or in
libc's ``sleep`` called through ``ctypes.PyDLL`` (which holds it).
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from ppf_tma.launch.procs import ros_env

pytestmark = pytest.mark.ros

TIMEOUT_S = 1.0
HANG_S = 60

SCRIPT = f"""
import ctypes, sys, time
from ppf_tma.ros.shutdown import run_node

class HungNode:
    def destroy_node(self) -> None:
        print("CLEANUP", flush=True)
        if sys.argv[1] == "holds-gil":
            ctypes.PyDLL(None).sleep({HANG_S})
        else:
            time.sleep({HANG_S})

sys.exit(run_node("hung", ["hung"], HungNode, lambda node, stop: None,
                  cleanup_timeout_s={TIMEOUT_S}))
"""


def _run(hang: str, ros_domain: int, tmp_path: Path) -> tuple[int, str, str, float]:
    env = ros_env(ros_domain, log_dir=tmp_path / "ros_log")
    start = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT, hang],
        env=env,
        capture_output=True,
        text=True,
        timeout=HANG_S / 2,  # without the watchdog the process lives HANG_S: this raises
    )
    return done.returncode, done.stdout, done.stderr, time.monotonic() - start


def test_a_hung_clean_up_ends_with_status_0_and_says_so(ros_domain: int, tmp_path: Path) -> None:
    code, out, err, took = _run("releases-gil", ros_domain, tmp_path)
    assert code == 0, (out, err)
    assert "CLEANUP" in out
    assert "did not finish in 1 s (the DDS teardown hangs); exiting without it" in err, err
    assert took < 15.0


def test_a_clean_up_that_holds_the_gil_is_ended_by_faulthandler(
    ros_domain: int, tmp_path: Path
) -> None:
    code, out, err, took = _run("holds-gil", ros_domain, tmp_path)
    assert code == 1, (out, err)
    assert "CLEANUP" in out
    assert "Timeout" in err and "destroy_node" in err, err  # the stacks, for the diagnosis
    assert took < 20.0
