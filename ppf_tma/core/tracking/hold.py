"""Bearings that arrive before the odometry of their stamp (another topic, another queue):
held in stamp order until odometry at or after their stamp comes, or ``odom_wait_s`` of the
caller's clock has passed (then they are processed with the odometry extrapolated)."""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from ppf_tma.core.tracking.inputs import BearingInput


@dataclass(frozen=True)
class _Held:
    bearing: BearingInput
    since: float


class OdometryHold:
    """The held bearings, in stamp order."""

    def __init__(self) -> None:
        self._held: list[_Held] = []

    def __len__(self) -> int:
        return len(self._held)

    def clear(self) -> None:
        """Forget every held bearing."""
        self._held.clear()

    def hold(self, bearing: BearingInput, since: float, max_bearings: int) -> BearingInput | None:
        """Hold a bearing; return the oldest one when more than *max_bearings* would be held
        (to be processed now).

        :param bearing: the bearing.
        :param since: the caller's clock when it was held.
        :param max_bearings: ``max_held_bearings``.
        """
        oldest = self._held.pop(0).bearing if len(self._held) >= max_bearings else None
        bisect.insort(self._held, _Held(bearing, since), key=lambda h: h.bearing.time_s)
        return oldest

    def ready(self, odometry_s: float) -> list[BearingInput]:
        """Remove and return the bearings stamped at or before *odometry_s* (odometry came
        for them), in stamp order.

        :param odometry_s: the stamp of the newest odometry.
        """
        ready = [h.bearing for h in self._held if h.bearing.time_s <= odometry_s]
        if ready:
            self._held = [h for h in self._held if h.bearing.time_s > odometry_s]
        return ready

    def due(self, now: float | None, wait_s: float) -> list[BearingInput]:
        """Remove and return the bearings held *wait_s* or more by *now* (all when *now* is
        None), in stamp order.

        :param now: the caller's clock.
        :param wait_s: ``odom_wait_s``.
        """
        if now is None:
            due, self._held = self._held, []
        else:
            limit = now - wait_s
            due = [h for h in self._held if h.since <= limit]
            self._held = [h for h in self._held if h.since > limit]
        return [h.bearing for h in due]

    def take(self, newer_than: float = -math.inf) -> list[tuple[BearingInput, float]]:
        """Remove the bearings stamped after *newer_than*; return them with the time they
        were held at (in stamp order).

        :param newer_than: a stamp, s (default: every held bearing).
        """
        taken = [(h.bearing, h.since) for h in self._held if h.bearing.time_s > newer_than]
        self._held = [h for h in self._held if h.bearing.time_s <= newer_than]
        return taken
