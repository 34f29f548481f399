"""DDS stays on loopback: the sockets of real nodes, listed with ``ss``.

``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` only limits discovery: without a profile, Fast DDS
receives discovery and data on every interface (``0.0.0.0``).  With the loopback profile
(``ppf_tma/interface/fastdds_loopback.xml``, which ``ros_env`` sets by default) every socket
that receives is bound to 127.0.0.1.  What is left outside loopback is rmw_fastrtps's own doing:
for ``LOCALHOST`` it appends an unrestricted UDPv4 transport to the profile's, whose send-only
sockets sit on ``0.0.0.0`` and on each external address, on ephemeral ports (docs/dds.md, "What is
left off loopback"); the test pins exactly that, so any other socket off loopback fails it.
"""

from __future__ import annotations

import ipaddress
import re
import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from ppf_tma.launch.launch_files import node_launch_command
from ppf_tma.launch.procs import NodeProcess, python_cmd, ros_env, start_node, stop_all

REPO = Path(__file__).resolve().parents[1]
TRACK_BAG = REPO / "bags" / "paper_gaussian_track"
pytestmark = [
    pytest.mark.ros,
    pytest.mark.skipif(shutil.which("ss") is None, reason="ss (iproute2) not installed"),
]


@dataclass(frozen=True)
class Socket:
    """One socket of ``ss``: protocol, local address and port, owning PIDs, the line."""

    proto: str
    address: str
    port: int
    pids: frozenset[int]
    line: str

    @property
    def loopback(self) -> bool:
        """Bound to 127.0.0.0/8 or ::1."""
        return (
            self.address not in ("*", "0.0.0.0", "::")
            and ipaddress.ip_address(self.address).is_loopback
        )


def sockets(pids: set[int]) -> list[Socket]:
    """Every UDP and TCP socket (any state) owned by one of *pids*, from ``ss -Huatnp``."""
    out = subprocess.run(
        ["ss", "-Huatnp"], capture_output=True, text=True, check=True, timeout=30
    ).stdout
    found = []
    for line in out.splitlines():
        fields = line.split()
        owners = frozenset(int(p) for p in re.findall(r"pid=(\d+)", line))
        if len(fields) < 5 or not owners & pids:
            continue
        address, _, port = fields[4].rpartition(":")
        found.append(
            Socket(
                fields[0],
                address.strip("[]").split("%")[0],
                int(port),
                owners,
                " ".join(fields[:6]),
            )
        )
    return found


def rtps_ports(domain: int, participants: int = 32) -> set[int]:
    """The well-known RTPS ports of *domain* (RTPS 9.6.1.1: PB 7400, DG 250, PG 2)."""
    base = 7400 + 250 * domain
    unicast = {base + off + 2 * p for p in range(participants) for off in (10, 11)}
    return {base, base + 1, *unicast}


def ephemeral_ports() -> range:
    """The kernel's ephemeral port range."""
    low, high = Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()
    return range(int(low), int(high) + 1)


def external_ipv4() -> set[str]:
    """This machine's IPv4 addresses other than loopback (``ip -4 -o addr``)."""
    out = subprocess.run(
        ["ip", "-4", "-o", "addr"], capture_output=True, text=True, check=False, timeout=30
    ).stdout
    return {a for a in re.findall(r"inet (\S+)/", out) if not a.startswith("127.")}


def listing(found: list[Socket]) -> str:
    return "\n".join(s.line for s in found)


def wait_for_estimates(probe: NodeProcess, timeout: float) -> tuple[bool, bool]:
    """Whether the probe heard the live tracker (stamps now) and the bag player (2001)."""
    deadline = time.monotonic() + timeout
    live = played = False
    while time.monotonic() < deadline and not (live and played):
        for line in probe.lines():
            m = re.match(r'EST \{"time_s": ([0-9.e+]+)', line)
            if m:
                stamp = float(m.group(1))
                live, played = live or stamp > 1.5e9, played or stamp < 1.1e9
        time.sleep(0.5)
    return live, played


@pytest.fixture(scope="module")
def profile_run(
    tmp_path_factory: pytest.TempPathFactory, ros_domain: int
) -> tuple[list[Socket], tuple[bool, bool]]:
    """tracker, sim, probe and ``bag play`` on the loopback profile: their sockets while the
    probe hears both the tracker and the player."""
    tmp = tmp_path_factory.mktemp("loopback")
    env = ros_env(ros_domain, log_dir=tmp / "ros_log")
    nodes = [
        start_node(python_cmd("-m", "ppf_tma.ros.probe"), env, name="probe"),
        start_node(
            node_launch_command(env, "tracker", {"particles": 500}, tmp), env, name="tracker"
        ),
        start_node(
            node_launch_command(env, "sim", {"time_scale": 50.0, "loop": True}, tmp),
            env,
            name="sim",
        ),
        start_node(
            python_cmd(
                "-m", "ppf_tma.cli", "bag", "play", str(TRACK_BAG), "--loop", "--rate", "200"
            ),
            env,
            name="player",
        ),
    ]
    try:
        assert nodes[0].wait_for("^READY$", timeout=60), nodes[0].output()
        heard = wait_for_estimates(nodes[0], timeout=90)
        found = sockets({n.pid for n in nodes})
        assert all(n.returncode is None for n in nodes), {n.name: n.output() for n in nodes}
    finally:
        stop_all(nodes)
    for n in nodes:  # a profile Fast DDS cannot parse is ignored, with this on the output
        assert "XMLPARSER" not in n.output(), n.output()
    print(
        f"\nsockets of tracker, sim, probe and bag play (domain {ros_domain}):\n" + listing(found)
    )
    return found, heard


@pytest.mark.timeout(240)
def test_discovery_works_on_the_loopback_profile(
    profile_run: tuple[list[Socket], tuple[bool, bool]],
) -> None:
    _, (live, played) = profile_run
    assert live, "the probe heard no estimate of the live tracker"
    assert played, "the probe heard no estimate played from the bag"


@pytest.mark.timeout(240)
def test_every_receiving_socket_is_on_loopback(
    profile_run: tuple[list[Socket], tuple[bool, bool]], ros_domain: int
) -> None:
    found, _ = profile_run
    assert found, "ss listed no socket of the nodes"
    assert not [s for s in found if s.proto == "tcp"], listing(found)
    outside = [s for s in found if not s.loopback]
    # Only rmw_fastrtps's own LOCALHOST transport: per process, one send socket on 0.0.0.0
    # and one per external address, on ephemeral ports, never on an RTPS port.
    allowed = {"0.0.0.0", *external_ipv4()}
    ephemeral, rtps = ephemeral_ports(), rtps_ports(ros_domain)
    for s in outside:
        assert s.address in allowed and s.port in ephemeral and s.port not in rtps, (
            f"socket off loopback: {s.line}\n{listing(found)}"
        )
    per_process: dict[tuple[frozenset[int], str], int] = {}
    for s in outside:
        per_process[(s.pids, s.address)] = per_process.get((s.pids, s.address), 0) + 1
    assert all(n == 1 for n in per_process.values()), listing(found)
    receiving = [s for s in found if s.port in rtps or s.port not in ephemeral]
    assert receiving and all(s.loopback for s in receiving), listing(found)


@pytest.mark.timeout(120)
def test_without_the_profile_rtps_ports_listen_on_every_interface(
    tmp_path: Path, ros_domain: int
) -> None:
    env = ros_env(ros_domain, log_dir=tmp_path / "ros_log", dds_profile=None)
    assert not {"FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE"} & set(env)
    cmd = node_launch_command(env, "sim", {"time_scale": 50.0}, tmp_path)
    sim = start_node(cmd, env, name="sim")
    try:
        assert sim.wait_for(r"\[sim\]: preset", timeout=60), sim.output()
        time.sleep(2.0)
        found = sockets({sim.pid})
    finally:
        stop_all([sim])
    print("\nsockets of a sim node without the profile:\n" + listing(found))
    rtps = rtps_ports(ros_domain)
    assert [s for s in found if s.port in rtps and s.address == "0.0.0.0"], listing(found)
