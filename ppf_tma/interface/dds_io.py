"""What the DDS player and recorder take and return (ROS-free): topics, options, counts.

The rclpy side (:mod:`ppf_tma.ros.bag_player`, :mod:`ppf_tma.ros.bag_recorder`) publishes and
receives raw CDR bytes; the bag tools build these options and read these counts without
importing rclpy.
"""

from __future__ import annotations

import importlib.metadata
import os
from collections.abc import Callable, Mapping, MutableMapping
from dataclasses import dataclass, field
from pathlib import Path

PROFILE_VARIABLE = "FASTDDS_DEFAULT_PROFILES_FILE"
"""Where Fast DDS 3.x (Kilted's rmw_fastrtps 9) reads its default profile file."""
LEGACY_PROFILE_VARIABLE = "FASTRTPS_DEFAULT_PROFILES_FILE"
"""Where Fast DDS 2.x (Jazzy's rmw_fastrtps 8, ``libfastrtps.so.2.14``) reads it: 3.x renamed
the variable, 2.14 ignores the new name (a Jazzy node given only that one bound every socket to
0.0.0.0: ``test/test_ros_loopback.py``), and Kilted's rmw warns at every start that the old one
is deprecated.  So each environment sets the one its Fast DDS reads."""
PROFILE_VARIABLES = (PROFILE_VARIABLE, LEGACY_PROFILE_VARIABLE)
"""Both names (a user's profile may be in either)."""
FAST_DDS_2_DISTROS = frozenset({"humble", "iron", "jazzy"})
"""ROS 2 distributions whose Fast DDS is 2.x (a ROS install from apt says which in
``ROS_DISTRO``)."""


def profile_variable(env: Mapping[str, str] | None = None) -> str:
    """The profile variable of the Fast DDS installed here: :data:`LEGACY_PROFILE_VARIABLE`
    with Fast DDS 2.x (the ``ros-fastrtps`` wheel of Jazzy, or ``ROS_DISTRO`` humble, iron or
    jazzy without wheels), else :data:`PROFILE_VARIABLE`.

    :param env: the environment whose ``ROS_DISTRO`` counts without wheels (default
        ``os.environ``).
    """
    try:
        importlib.metadata.version("ros-fastrtps")
    except importlib.metadata.PackageNotFoundError:
        try:
            importlib.metadata.version("ros-fastdds")
        except importlib.metadata.PackageNotFoundError:
            distro = (os.environ if env is None else env).get("ROS_DISTRO", "")
            return LEGACY_PROFILE_VARIABLE if distro in FAST_DDS_2_DISTROS else PROFILE_VARIABLE
        return PROFILE_VARIABLE
    return LEGACY_PROFILE_VARIABLE


#: The Fast DDS profile that keeps DDS on loopback (UDPv4 on 127.0.0.1 and shared memory); also
#: installed as ``share/ppf_tma/dds/fastdds_loopback.xml``.
LOOPBACK_PROFILE = Path(__file__).with_name("fastdds_loopback.xml")
#: A message to publish or a received one: topic, timestamp (ns), serialised CDR.
RawMessage = tuple[str, int, bytes]
Log = Callable[[str], None]


class RosIoError(Exception):
    """A problem that stops play or record (printed as one line)."""


@dataclass(frozen=True)
class TopicSpec:
    """A topic to publish or record, with the QoS of its publishers.

    :param name: absolute topic name.
    :param msgtype: type name, ``pkg/msg/Name``.
    :param reliable: reliable (True) or best effort.
    :param transient_local: transient-local (True) or volatile durability.
    :param depth: history depth.
    :param type_hash: RIHS01 hash reported by the publishers ('' if unknown).
    """

    name: str
    msgtype: str
    reliable: bool = True
    transient_local: bool = False
    depth: int = 100
    type_hash: str = ""


@dataclass(frozen=True)
class PlayOptions:
    """How :func:`play` paces and publishes.

    :param rate: playback speed factor (2 = twice as fast as recorded).
    :param loop: start again at the end, until interrupted.
    :param clock_hz: publish ``/clock`` (bag time) at this rate; None = no clock.
    :param wait_subscribers_s: before playing, wait up to this long for subscribers: until one
        topic has one and every topic with subscribers in the graph is matched (0 = no wait).
    :param delay_s: sleep this long after creating the publishers (discovery).
    :param ack_timeout_s: at the end, wait up to this long for reliable subscribers to
        acknowledge everything.
    :param linger_s: then keep the node up this long: best-effort subscribers (the tracker's
        sensor-data QoS) send no acknowledgement, and a writer destroyed right after its last
        ``publish`` can lose the last samples still queued for sending.
    :param node_name: name of the player node.
    """

    rate: float = 1.0
    loop: bool = False
    clock_hz: float | None = None
    wait_subscribers_s: float = 0.0
    delay_s: float = 0.0
    ack_timeout_s: float = 5.0
    linger_s: float = 0.5
    node_name: str = "ppf_tma_bag_player"


@dataclass(frozen=True)
class RecordOptions:
    """What :func:`record` subscribes to and when it stops.

    :param topics: absolute topic names to record; None = every topic with a publisher.
    :param duration_s: stop after this many seconds (None = until SIGINT / SIGTERM).
    :param use_sim_time: stamp messages with ``/clock`` time instead of the system time.
    :param discovery_period_s: how often to look for new topics.
    :param depth: history depth of the subscriptions.
    :param node_name: name of the recorder node.
    """

    topics: tuple[str, ...] | None = None
    duration_s: float | None = None
    use_sim_time: bool = False
    discovery_period_s: float = 0.2
    depth: int = 1000
    node_name: str = "ppf_tma_bag_recorder"


@dataclass
class IoStats:
    """Counts of :func:`play` (published) or :func:`record` (received) per topic."""

    counts: dict[str, int] = field(default_factory=dict)
    skipped: list[str] = field(default_factory=list)

    def add(self, topic: str) -> None:
        """Count one message on *topic*."""
        self.counts[topic] = self.counts.get(topic, 0) + 1

    @property
    def total(self) -> int:
        """All messages."""
        return sum(self.counts.values())


def require_loopback() -> None:
    """Refuse to use DDS unless discovery is limited to this machine.

    :raises RosIoError: when ``ROS_AUTOMATIC_DISCOVERY_RANGE`` is not ``LOCALHOST``.
    """
    value = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "")
    if value != "LOCALHOST":
        raise RosIoError(
            f"ROS_AUTOMATIC_DISCOVERY_RANGE is {value or 'unset'!r}, must be LOCALHOST "
            "(DDS must stay on loopback): export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST"
        )


def use_loopback_profile(env: MutableMapping[str, str] | None = None) -> Path:
    """Make Fast DDS load :data:`LOOPBACK_PROFILE` unless a profile file is already chosen.

    Fast DDS reads its profile variable (:func:`profile_variable`) when the first participant
    is created, so this runs before ``rclpy.init`` (``bag play`` and ``bag record`` use rclpy
    in-process).  A file the user chose in either variable (another profile, e.g. one that
    opens DDS to a network) is kept, and moved to the one this Fast DDS reads.

    :param env: the environment to change (default: ``os.environ``).
    :returns: the profile file in use.
    :raises RosIoError: when the chosen file does not exist (Fast DDS would ignore it), or the
        two variables name different files.
    """
    env = os.environ if env is None else env
    chosen = {name: env[name].strip() for name in PROFILE_VARIABLES if env.get(name, "").strip()}
    if len(set(chosen.values())) > 1:
        raise RosIoError(
            "the Fast DDS profile variables name different files: "
            + ", ".join(f"{name}={value!r}" for name, value in chosen.items())
        )
    wanted = profile_variable(env)
    if not chosen:
        env[wanted] = str(LOOPBACK_PROFILE)
        return LOOPBACK_PROFILE
    name, value = next(iter(chosen.items()))
    if not Path(value).is_file():
        raise RosIoError(f"{name}: no such file {value!r}")
    for other in PROFILE_VARIABLES:
        env.pop(other, None)
    env[wanted] = value
    return Path(value)
