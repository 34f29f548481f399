"""``ppf-tma`` commands that start nodes stop them when they are stopped themselves.

``ros-bench`` and ``demo`` start their trackers, sims and probes in process groups of their
own (so that a Ctrl-C in the terminal reaches the command alone, which then stops them in
order).  A SIGTERM to the command (a supervisor, ``timeout``, ``kill``) must stop them too:
before the fix, the command died at once and left its nodes running, orphaned.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import psutil  # type: ignore[import-untyped]
import pytest

from ppf_tma.launch.procs import pick_domain_id, release_domain_id, ros_env

pytestmark = pytest.mark.ros

COMMANDS = {
    "ros-bench": ["ros-bench", "--filters", "ekf", "--contacts", "50", "--warmup-s", "30"],
    "demo": ["demo", "--time-scale", "20"],
}
CHILDREN_WITHIN_S = 60.0
GONE_WITHIN_S = 20.0


def _children(pid: int) -> list[psutil.Process]:
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_stopped_command_stops_every_node_it_started(
    command: str, sig: signal.Signals, tmp_path: object
) -> None:
    domain = pick_domain_id()
    env = ros_env(domain)
    argv = [sys.executable, "-m", "ppf_tma.cli", *COMMANDS[command]]
    if command == "demo":
        argv += ["--out", str(tmp_path)]
    cli = subprocess.Popen(
        argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    children: list[psutil.Process] = []
    try:
        deadline = time.monotonic() + CHILDREN_WITHIN_S
        while time.monotonic() < deadline and cli.poll() is None:
            children = _children(cli.pid)
            names = " ".join(" ".join(c.cmdline()) for c in children if c.is_running())
            if "tracker" in names and ("bench_probe" in names or "sim" in names):
                break
            time.sleep(0.2)
        assert cli.poll() is None, f"{command} ended before its nodes were up"
        assert children, f"{command} started no node in {CHILDREN_WITHIN_S} s"
        time.sleep(1.0)
        cli.send_signal(sig)
        rc = cli.wait(GONE_WITHIN_S)
        _gone, alive = psutil.wait_procs(children, timeout=GONE_WITHIN_S)
        left = [" ".join(p.cmdline()[:4]) for p in alive]
        assert not left, f"{command} stopped by {sig.name} (status {rc}) left nodes: {left}"
        assert rc != 0, f"{command} stopped by {sig.name} said success"
        assert "Traceback" not in (cli.stderr.read() if cli.stderr else "")
    finally:
        for p in [*children, *(_children(cli.pid))]:
            try:
                p.kill()
            except psutil.NoSuchProcess:
                pass
        if cli.poll() is None:
            cli.kill()
            cli.wait(5)
        release_domain_id(domain)


@pytest.mark.parametrize("interrupt", [KeyboardInterrupt, SystemExit])
def test_an_interrupted_run_gives_its_nodes_the_short_stop(
    monkeypatch: pytest.MonkeyPatch, interrupt: type[BaseException]
) -> None:
    """A run interrupted while its nodes start (Ctrl-C; SIGTERM unwinds as SystemExit) stops
    them with the short SIGINT timeout, not the 20 s a finished run gives them for their exit
    codes: with 20 s, one node hanging in its DDS shutdown alone used up the 20 s the test
    above allows (Kilted CI, ``demo`` under SIGINT)."""
    from ppf_tma.launch import nodes

    timeouts: list[float] = []

    class Probe:
        name = "probe"

        def lines(self) -> list[str]:
            return []

        def output(self) -> str:
            return ""

    class Session:
        def __init__(self) -> None:
            self.env: dict[str, str] = {}
            self.launched: list[object] = []

        def start(self, plan: object) -> None:
            raise interrupt()

        def stop(self) -> None:
            pass

    class Plan:
        def __init__(self) -> None:
            self.nodes: list[object] = []

    def stop_all(procs: list[Probe], sigint_timeout: float) -> dict[str, int]:
        timeouts.append(sigint_timeout)
        return {p.name: 0 for p in procs}

    monkeypatch.setattr(nodes, "start_node", lambda *args, **kwargs: Probe())
    monkeypatch.setattr(nodes, "stop_all", stop_all)
    with pytest.raises(interrupt):
        nodes._run(Session(), [Plan()], ["/track/estimate"], False, 1.0, 0.0, None, False)  # type: ignore[arg-type]
    assert timeouts == [nodes.INTERRUPTED_SIGINT_TIMEOUT_S]
    assert nodes.INTERRUPTED_SIGINT_TIMEOUT_S < nodes.RUN_SIGINT_TIMEOUT_S
