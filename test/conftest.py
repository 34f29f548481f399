"""Shared test set-up: tests marked ``ros`` need the ROS 2 wheels and our interfaces.

``make test`` always has them (``make setup`` installs them); a bare checkout without the
venv skips those tests with the reason instead of failing on an import.

``make test`` runs the modules on several processes (``pytest -n N --dist loadfile``), each
module in one process, in the order collected: the modules that start nodes come first (the
longest of them, :data:`LONGEST_FIRST`, before the others), so that their waiting overlaps the
CPU-bound tests instead of ending the run.
"""

from __future__ import annotations

import importlib.util
import os
from collections.abc import Iterator

import pytest
from hypothesis import settings

from ppf_tma.launch.procs import pick_domain_id, release_domain_id

# The property tests draw the same examples on every run (HYPOTHESIS_PROFILE=explore: new
# ones each run, and the example database), so that CI's verdict does not depend on the
# draw.  What a random draw finds becomes an @example (test_core_kalman_properties'
# CLOSING_DEAD_AHEAD).
settings.register_profile("ci", derandomize=True, database=None)
settings.register_profile("explore")
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

LONGEST_FIRST = (
    "test/test_ros_hardening.py",
    "test/test_ros_signals.py",
    "test/test_bag_ros.py",
    "test/test_ros_nodes.py",
    "test/test_demo.py",
)
"""The modules that take longest (``pytest --durations``: 60 to 170 s each on two loaded
cores), longest first."""

ROS_MISSING = (
    importlib.util.find_spec("ppf_tma_msgs") is None or importlib.util.find_spec("rclpy") is None
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The modules with ``ros`` tests first (module doc); skip the ``ros`` tests when ROS 2 or
    ``ppf_tma_msgs`` is not installed."""
    ros_modules = {item.nodeid.split("::")[0] for item in items if "ros" in item.keywords}

    def rank(item: pytest.Item) -> int:
        module = item.nodeid.split("::")[0]
        if module in LONGEST_FIRST:
            return LONGEST_FIRST.index(module)
        return len(LONGEST_FIRST) + (module not in ros_modules)

    items.sort(key=rank)  # stable: each module's tests keep their order
    if not ROS_MISSING:
        return
    skip = pytest.mark.skip(reason="ROS 2 wheels / ppf_tma_msgs not installed (run `make setup`)")
    for item in items:
        if "ros" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="module")
def ros_domain() -> Iterator[int]:
    """A ROS domain id of this test module's own, reserved for the module's lifetime.

    :func:`ppf_tma.launch.procs.pick_domain_id` holds a file lock per id, so no other module of
    this run, and no other run on this machine, gets the same id while this module runs.
    """
    domain = pick_domain_id()
    try:
        yield domain
    finally:
        release_domain_id(domain)
