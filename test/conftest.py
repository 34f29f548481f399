"""Shared test set-up: tests marked ``ros`` need the ROS 2 wheels and our interfaces.

``make test`` always has them (``make setup`` installs them); a bare checkout without the
venv skips those tests with the reason instead of failing on an import.
"""

from __future__ import annotations

import importlib.util

import pytest

ROS_MISSING = (
    importlib.util.find_spec("ppf_tma_msgs") is None or importlib.util.find_spec("rclpy") is None
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Skip the ``ros`` tests when ROS 2 or ``ppf_tma_msgs`` is not installed."""
    if not ROS_MISSING:
        return
    skip = pytest.mark.skip(reason="ROS 2 wheels / ppf_tma_msgs not installed (run `make setup`)")
    for item in items:
        if "ros" in item.keywords:
            item.add_marker(skip)
