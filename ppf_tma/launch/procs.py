"""Start and stop ROS 2 node processes cleanly (tests, demos, integration runs).

Nothing here imports rclpy: the parent only builds environments and manages processes.

Two things make child processes of this venv special (see ``tools/ROS_NOTES.md``):

* The ROS 2 PyPI wheels install ``ros_wheels_bootstrapper.pth``.  At interpreter start it
  computes an ``LD_LIBRARY_PATH`` holding ``sys.prefix/lib`` and every
  ``site-packages/ros_*.libs`` dir, sets ``_ROS_WHEELS_BOOTSTRAP_COMPLETE=1`` and re-execs
  the interpreter once (``os.execve``, same PID).  A child inherits both variables.  That is
  harmless for a child of the same venv, but a child of *another* interpreter or venv then
  skips its own bootstrap and loads the wrong (or no) ROS libraries.  :func:`ros_env` drops
  the guard and the bootstrapper-added ``LD_LIBRARY_PATH`` entries, so every child
  bootstraps itself from its own ``sys.prefix``.
  No public tracker of these wheels was found (their metadata names no project URL); the
  bootstrapper also rebuilds ``LD_LIBRARY_PATH`` from a ``set``, in a random order, so a
  sourced colcon overlay's libraries may lose to the venv's (``test/test_colcon_layout.py``).
* Fast DDS can hang in shutdown (which hang this project met was not traced; known ones:
  https://github.com/eProsima/Fast-DDS/issues/6193, a deadlock destroying readers and writers
  that only SIGKILL ends; a node that does not stop on SIGINT under ``ros2 launch``:
  https://github.com/ros2/launch_ros/issues/199).  :meth:`NodeProcess.stop` waits, then sends
  SIGINT, then SIGKILL, always to the child's own process group.

Every environment built here has ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (discovery
stays on this machine; Kilted ignores ``ROS_LOCALHOST_ONLY``), an explicit domain id and, by
default, the Fast DDS profile variable (``FASTDDS_DEFAULT_PROFILES_FILE``; Jazzy's Fast DDS 2.x
reads ``FASTRTPS_DEFAULT_PROFILES_FILE``) = the loopback profile
(:data:`~ppf_tma.interface.dds_io.LOOPBACK_PROFILE`: the transports are bound to 127.0.0.1,
not to every interface, which the discovery range alone does not do).
"""

from __future__ import annotations

import fcntl
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
import weakref
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

from ppf_tma.core.closing import ClosesOnExit
from ppf_tma.interface.dds_io import LOOPBACK_PROFILE, profile_variable

BOOTSTRAP_GUARD = "_ROS_WHEELS_BOOTSTRAP_COMPLETE"
DEFAULT_RMW = "rmw_fastrtps_cpp"
#: Variables that must not leak from the parent's shell into an isolated ROS child.
_DROPPED = (
    BOOTSTRAP_GUARD,
    # deprecated since Iron for ROS_AUTOMATIC_DISCOVERY_RANGE (only warns in Kilted):
    # https://github.com/ros2/ros2_documentation/pull/3519, https://github.com/ros2/rcl/pull/1069
    "ROS_LOCALHOST_ONLY",
    "ROS_STATIC_PEERS",  # would add non-loopback peers
    "FASTRTPS_DEFAULT_PROFILES_FILE",
    "FASTDDS_DEFAULT_PROFILES_FILE",
    "ROS_DISCOVERY_SERVER",
    "ROS_SECURITY_ENABLE",
    "ROS_SECURITY_KEYSTORE",
)
_ROS_LIBS_RE = re.compile(r"^(?P<prefix>.+)/lib/python3\.\d+t?/site-packages/ros_[^/]+\.libs/?$")


def strip_bootstrap_ld_path(ld_path: str) -> str:
    """Remove the entries that a ros_wheels_bootstrapper added to *ld_path*.

    Those are ``<prefix>/lib/python3.X/site-packages/ros_*.libs`` and, for each such
    prefix, ``<prefix>/lib``.  Other entries keep their order.
    """
    parts = [p for p in ld_path.split(os.pathsep) if p]
    prefixes = set()
    for part in parts:
        m = _ROS_LIBS_RE.match(part)
        if m:
            prefixes.add(m.group("prefix").rstrip("/"))
    prefix_libs = {f"{p}/lib" for p in prefixes}
    kept = [p for p in parts if not _ROS_LIBS_RE.match(p) and p.rstrip("/") not in prefix_libs]
    return os.pathsep.join(kept)


MAX_DOMAIN_ID = 232
"""Largest ROS domain id Fast DDS can map to ports on Linux."""
DOMAIN_LOCK_DIR = Path(tempfile.gettempdir()) / "ppf_tma_ros_domains"
_reserved: dict[int, int] = {}  # domain id -> file descriptor holding its lock
_released: set[int] = set()  # ids this process held and gave back


def pick_domain_id(avoid: Iterable[int] = ()) -> int:
    """Reserve a ROS domain id for an isolated run (held until :func:`release_domain_id` or
    the end of this process).

    Every reservation holds an exclusive ``flock`` on ``DOMAIN_LOCK_DIR/<id>.lock``, so two
    reservations never share an id: not in one process (each test module gets its own) and not
    across processes (a demo and test runs on the same machine).  The search starts at
    ``PPF_TMA_TEST_DOMAIN_ID`` when set, else at an id derived from the PID, and skips the
    ids in *avoid* and the shell's ``ROS_DOMAIN_ID``.

    :param avoid: ids not to use.
    :raises RuntimeError: when every id in 1..232 is taken.
    """
    taken = set(avoid) | set(_reserved)
    shell = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if shell.isdigit():
        taken.add(int(shell))
    forced = os.environ.get("PPF_TMA_TEST_DOMAIN_ID", "").strip()
    start = int(forced) - 1 if forced else os.getpid() % 100
    DOMAIN_LOCK_DIR.mkdir(parents=True, exist_ok=True)
    # An id this process gave back is taken again only when no fresh one is free: a node of
    # the module that held it may still be shutting down (Fast DDS can take seconds), and
    # its /diagnostics would reach the next module's probes.
    for skip in (taken | _released, taken):
        for k in range(MAX_DOMAIN_ID):
            candidate = 1 + (start + k) % MAX_DOMAIN_ID
            if candidate not in skip and _try_lock(candidate):
                return candidate
    raise RuntimeError(f"no free ROS domain id in 1..{MAX_DOMAIN_ID}")


def _try_lock(domain_id: int) -> bool:
    fd = os.open(DOMAIN_LOCK_DIR / f"{domain_id}.lock", os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return False
    _reserved[domain_id] = fd
    return True


def release_domain_id(domain_id: int) -> None:
    """Give a reserved domain id back (no-op for an id this process does not hold).

    :param domain_id: an id from :func:`pick_domain_id`.
    """
    fd = _reserved.pop(domain_id, None)
    if fd is not None:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)
        _released.add(domain_id)


def ros_env(
    domain_id: int,
    *,
    base: Mapping[str, str] | None = None,
    prefix: str | os.PathLike[str] | None = None,
    log_dir: str | os.PathLike[str] | None = None,
    rmw: str = DEFAULT_RMW,
    extra: Mapping[str, str] | None = None,
    dds_profile: str | os.PathLike[str] | None = LOOPBACK_PROFILE,
) -> dict[str, str]:
    """Build the environment of a ROS child process on loopback-only DDS.

    *base* defaults to ``os.environ``; *prefix* (the venv whose ``ament_index`` the child
    should see first) defaults to ``sys.prefix``.  *log_dir* sets ``ROS_LOG_DIR`` (rcl
    needs ``HOME`` or ``ROS_LOG_DIR`` to start: ``rcutils_expand_user failed``,
    https://github.com/ros2/rcl_logging/issues/72, https://github.com/ros2/rcutils/issues/358).
    *dds_profile* becomes
    the profile variable of the installed Fast DDS (``FASTDDS_DEFAULT_PROFILES_FILE``, or
    ``FASTRTPS_DEFAULT_PROFILES_FILE`` for Jazzy's 2.x: :func:`~ppf_tma.interface.dds_io.
    profile_variable`; None: no profile, Fast DDS's defaults); a profile in
    *base* is not inherited, so a shell's profile never reaches a test's nodes.  *extra* is
    applied last, but cannot widen the discovery range.
    """
    env = dict(os.environ if base is None else base)
    for name in _DROPPED:
        env.pop(name, None)
    ld = strip_bootstrap_ld_path(env.get("LD_LIBRARY_PATH", ""))
    if ld:
        env["LD_LIBRARY_PATH"] = ld
    else:
        env.pop("LD_LIBRARY_PATH", None)
    pfx = str(Path(prefix if prefix is not None else sys.prefix))
    ament = [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p and p != pfx]
    env["AMENT_PREFIX_PATH"] = os.pathsep.join([pfx, *ament])
    env["ROS_DOMAIN_ID"] = str(int(domain_id))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["RMW_IMPLEMENTATION"] = rmw
    env["PYTHONUNBUFFERED"] = "1"
    if dds_profile is not None:
        env[profile_variable(env)] = str(Path(dds_profile).resolve())
    if log_dir is not None:
        Path(log_dir).mkdir(parents=True, exist_ok=True)
        env["ROS_LOG_DIR"] = str(log_dir)
    if extra:
        env.update(extra)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop(BOOTSTRAP_GUARD, None)
    return env


def python_cmd(*args: str, python: str | None = None) -> list[str]:
    """Command line running this venv's interpreter (or *python*) with *args*."""
    return [python or sys.executable, *args]


def venv_exe(name: str, prefix: str | os.PathLike[str] | None = None) -> str:
    """Path of a console script: ``<prefix>/lib/ppf_tma/<name>`` if present, else bin/."""
    pfx = Path(prefix if prefix is not None else sys.prefix)
    ros_run = pfx / "lib" / "ppf_tma" / name
    return str(ros_run if ros_run.exists() else pfx / "bin" / name)


class NodeProcess(ClosesOnExit):
    """A child process whose combined stdout/stderr is collected line by line.

    Use as a context manager, or call :meth:`stop` yourself.  Output is read by a
    daemon thread, so a chatty child never blocks on a full pipe.  *on_line* is called with
    every line (from that thread); ``keep_lines=False`` keeps none in memory (a long run),
    so that :meth:`lines` and :meth:`wait_for` see nothing.
    """

    def __init__(
        self,
        cmd: Sequence[str],
        env: Mapping[str, str],
        *,
        name: str | None = None,
        cwd: str | os.PathLike[str] | None = None,
        echo: bool = False,
        on_line: Callable[[str], None] | None = None,
        keep_lines: bool = True,
    ) -> None:
        self.cmd = list(cmd)
        self.name = name or Path(self.cmd[0]).name
        self._echo = echo
        self._on_line = on_line
        self._keep = keep_lines
        self._lines: list[str] = []
        self._cond = threading.Condition()
        self.proc = subprocess.Popen(
            self.cmd,
            env=dict(env),
            cwd=cwd,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            start_new_session=True,  # own process group: signals reach only this node
        )
        self._reader = threading.Thread(target=self._read, name=f"{self.name}-out", daemon=True)
        self._reader.start()
        _STARTED.add(self)

    @property
    def pid(self) -> int:
        """PID of the child (the bootstrapper's re-exec keeps it)."""
        return self.proc.pid

    @property
    def returncode(self) -> int | None:
        """Exit status, or None while running (negative: killed by that signal)."""
        return self.proc.poll()

    def _read(self) -> None:
        stream = self.proc.stdout
        if stream is None:
            return
        for line in stream:
            line = line.rstrip("\n")
            if self._echo:
                print(f"[{self.name}] {line}", file=sys.stderr)
            if self._on_line is not None:
                self._on_line(line)
            with self._cond:
                if self._keep:
                    self._lines.append(line)
                self._cond.notify_all()
        with self._cond:
            self._cond.notify_all()

    def lines(self) -> list[str]:
        """A copy of every output line so far."""
        with self._cond:
            return list(self._lines)

    def output(self) -> str:
        """All output so far, as one string."""
        return "\n".join(self.lines())

    def wait_for(self, match: str | Callable[[str], bool], timeout: float) -> str | None:
        """Wait until an output line matches (regex search or predicate); return it.

        Returns None on timeout or when the child exits without printing a match.
        """
        pred: Callable[[str], bool]
        if isinstance(match, str):
            rx = re.compile(match)

            def pred(line: str) -> bool:
                return rx.search(line) is not None

        else:
            pred = match
        deadline = time.monotonic() + timeout
        seen = 0
        with self._cond:
            while True:
                for line in self._lines[seen:]:
                    if pred(line):
                        return line
                seen = len(self._lines)
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                if self.proc.poll() is not None and not self._reader.is_alive():
                    return None
                self._cond.wait(min(left, 0.2))

    def wait(self, timeout: float) -> int | None:
        """Wait up to *timeout* s for the child to exit; its status, or None."""
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def _signal(self, sig: signal.Signals) -> None:
        try:
            os.killpg(self.proc.pid, sig)
        except ProcessLookupError:
            pass
        except PermissionError:
            self.proc.send_signal(sig)

    def stop(
        self,
        wait: float = 0.0,
        sigint_timeout: float = 5.0,
        kill_timeout: float = 5.0,
        *,
        sigint_sent: bool = False,
    ) -> int:
        """Stop the child: wait *wait* s, then SIGINT, then SIGKILL; return its status.

        Signals go to the child's process group.  Never raises on an already dead child.

        :param sigint_sent: the caller has sent SIGINT already: only wait for it.  A second
            SIGINT would reach a Python node in its finalisation, where the default handler
            is back, and kill it (status -2) instead of letting it exit cleanly.
        """
        rc = self.wait(wait) if wait > 0 else self.proc.poll()
        if rc is None:
            if not sigint_sent:
                self._signal(signal.SIGINT)
            rc = self.wait(sigint_timeout)
        if rc is None:
            self._signal(signal.SIGKILL)
            rc = self.wait(kill_timeout)
        if rc is None:  # pragma: no cover - a process that survives SIGKILL (D state)
            raise RuntimeError(f"{self.name} (pid {self.pid}) survived SIGKILL")
        self._reader.join(timeout=2.0)
        return rc

    def close(self) -> None:
        """Leaving a ``with`` block: :meth:`stop` with its default waits."""
        self.stop()


_STARTED: weakref.WeakSet[NodeProcess] = weakref.WeakSet()
"""Every :class:`NodeProcess` of this process not yet garbage-collected (for
:func:`stop_started`)."""


def running_started() -> set[NodeProcess]:
    """The nodes this process started that are still running."""
    return {n for n in list(_STARTED) if n.returncode is None}


def stop_started(keep: set[NodeProcess] | frozenset[NodeProcess] = frozenset()) -> dict[str, int]:
    """Stop every node this process started that is still running, but those in *keep*;
    name -> status.

    The safety net of a command that ends by an exception or a signal: its own ``finally``
    blocks stop their nodes in order, this catches one that none of them held.

    :param keep: nodes that were running before the command (:func:`running_started`): a
        caller's in the same process, such as a test's, are not the command's to stop.
    """
    return stop_all(n for n in running_started() if n not in keep)


start_node = NodeProcess
"""Start a command (e.g. ``python_cmd("-m", "ppf_tma.ros.sim_node")``) with an environment:
:class:`NodeProcess` under the name its callers read (the same arguments)."""


def stop_all(
    nodes: Iterable[NodeProcess], wait: float = 0.0, sigint_timeout: float = 5.0
) -> dict[str, int]:
    """Stop several nodes (SIGINT to all first, then SIGKILL stragglers); name -> status.

    :param nodes: the nodes.
    :param wait: seconds to let them exit on their own first.
    :param sigint_timeout: seconds each is given after the SIGINT before SIGKILL.
    """
    nodes = list(nodes)
    if wait > 0:
        deadline = time.monotonic() + wait
        for n in nodes:
            n.wait(max(0.0, deadline - time.monotonic()))
    signalled = set()
    for n in nodes:
        if n.returncode is None:
            n._signal(signal.SIGINT)
            signalled.add(id(n))
    return {
        n.name: n.stop(sigint_timeout=sigint_timeout, sigint_sent=id(n) in signalled)
        for n in nodes
    }
