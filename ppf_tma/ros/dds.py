"""The rclpy pieces the bag player and recorder share: a private context, types, QoS."""

from __future__ import annotations

import importlib
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from ppf_tma.interface import topics
from ppf_tma.interface.dds_io import (
    RosIoError,
    TopicSpec,
    require_loopback,
    use_loopback_profile,
)


def message_class(msgtype: str) -> Any:
    """The rclpy (rosidl-generated) class of a type name, from its Python package.

    :param msgtype: ``pkg/msg/Name``.
    :returns: the class.
    :raises RosIoError: when its Python package is not installed.
    """
    try:
        pkg, kind, name = msgtype.split("/")
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ValueError, ImportError, AttributeError) as exc:
        raise RosIoError(f"message type {msgtype} is not installed ({exc})") from None


def qos_of(spec: TopicSpec) -> QoSProfile:
    """The rclpy QoS profile of a topic spec (keep-last ``depth``).

    :param spec: the topic.
    """
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(1, spec.depth),
        reliability=ReliabilityPolicy.RELIABLE if spec.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=(
            DurabilityPolicy.TRANSIENT_LOCAL if spec.transient_local else DurabilityPolicy.VOLATILE
        ),
    )


def clock_publisher_qos() -> QoSProfile:
    """The QoS of our ``/clock`` publishers: reliable, keep last 1, volatile
    (:data:`~ppf_tma.interface.topics.CLOCK_DEPTH`, :data:`~ppf_tma.interface.topics.
    CLOCK_PUBLISHER_RELIABLE`)."""
    return qos_of(
        TopicSpec(
            topics.CLOCK_TOPIC,
            topics.CLOCK_TYPE,
            reliable=topics.CLOCK_PUBLISHER_RELIABLE,
            depth=topics.CLOCK_DEPTH,
        )
    )


def clock_subscription_qos(depth: int = topics.CLOCK_DEPTH) -> QoSProfile:
    """The QoS of our ``/clock`` subscriptions: best effort (it hears publishers of both
    kinds), keep last *depth* (a ``TimeSource``'s 1; a probe that counts every clock keeps more,
    so that a busy spell does not overwrite the ones it has not taken yet).

    :param depth: history depth.
    """
    return qos_of(
        TopicSpec(
            topics.CLOCK_TOPIC,
            topics.CLOCK_TYPE,
            reliable=topics.CLOCK_SUBSCRIBER_RELIABLE,
            depth=depth,
        )
    )


@contextmanager
def ros_node(name: str, *, use_sim_time: bool = False) -> Iterator[Node]:
    """An initialised rclpy context with one node, shut down on exit (also on Ctrl-C).

    rclpy installs no signal handlers here: Ctrl-C stays a Python ``KeyboardInterrupt`` (play) or
    the callers' own handler (record), so the caller can always close its bag.  Discovery must
    be limited to this machine, and Fast DDS loads the loopback profile unless the user chose
    another (:func:`~ppf_tma.interface.dds_io.use_loopback_profile`).

    :param name: node name.
    :param use_sim_time: the node's clock follows ``/clock``.
    """
    require_loopback()
    use_loopback_profile()
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        overrides = [Parameter("use_sim_time", Parameter.Type.BOOL, True)] if use_sim_time else []
        node = rclpy.create_node(name, context=context, parameter_overrides=overrides)
        yield node
    finally:
        if node is not None:
            node.destroy_node()
        if context.ok():
            rclpy.shutdown(context=context)
