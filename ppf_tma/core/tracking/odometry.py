"""The ownship odometry buffer: interpolation and bounded extrapolation in time.

Samples live in preallocated numpy arrays used as a sliding window ``[head, tail)``: adding
writes one row at ``tail`` and forgetting old samples only moves ``head``, so an add costs
amortised O(1) (plus an O(log n) search for the cut) however long the buffer is.  When
``tail`` reaches the end the live window is moved to the front (or the arrays doubled when it
fills more than half of them), which happens at most once per ``capacity / 2`` adds.
"""

from __future__ import annotations

import math

import numpy as np

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.models import wrap_angle
from ppf_tma.core.tracking.inputs import OdometrySample

_INITIAL_CAPACITY = 256


class OdometryBuffer:
    """Time-ordered ownship samples with interpolation and bounded extrapolation.

    :param max_age_s: largest distance from a query to the nearest sample, s.
    :param keep_s: samples older than the newest minus this are forgotten (the two newest
        are always kept), except those bearings still waiting need (:attr:`keep_from_s`).
    :param max_samples: most samples kept (the oldest forgotten beyond it), which bounds the
        memory whatever the odometry's rate and however long bearings wait; at least 2.
    :ivar keep_from_s: the oldest stamp of the bearings that wait to be processed (queued
        behind a slow filter, in a reorder window; ``inf``: none): the samples a query at or
        after it uses are kept however old (within ``max_samples``), so a bearing that waited
        while newer odometry came is aligned as if it had been processed on arrival.
    """

    def __init__(self, max_age_s: float, keep_s: float, max_samples: int = 1 << 62) -> None:
        self.max_age_s = max_age_s
        self.keep_s = keep_s
        self.max_samples = max(2, int(max_samples))
        self.keep_from_s = math.inf
        self._times: FloatArray = np.empty(_INITIAL_CAPACITY)
        self._states: FloatArray = np.empty((_INITIAL_CAPACITY, 4))
        self._headings: FloatArray = np.empty(_INITIAL_CAPACITY)
        self._head = 0
        self._tail = 0

    def __len__(self) -> int:
        return self._tail - self._head

    @property
    def newest_time(self) -> float | None:
        """Stamp of the newest sample, or None when empty."""
        return float(self._times[self._tail - 1]) if self._tail > self._head else None

    def clear(self) -> None:
        """Forget every sample."""
        self._head = self._tail = 0

    def _make_room(self) -> None:
        """Move the live window to the front of the arrays, doubling them when needed."""
        live = self._tail - self._head
        capacity = self._times.shape[0]
        if live > capacity // 2:
            capacity *= 2
        times, states, headings = np.empty(capacity), np.empty((capacity, 4)), np.empty(capacity)
        window = slice(self._head, self._tail)
        times[:live], states[:live], headings[:live] = (
            self._times[window],
            self._states[window],
            self._headings[window],
        )
        self._times, self._states, self._headings = times, states, headings
        self._head, self._tail = 0, live

    def add(self, sample: OdometrySample) -> str | None:
        """Add a sample (must be newer than the newest); return a reason if it is dropped.

        :param sample: a validated sample.
        """
        newest = self.newest_time
        if newest is not None and sample.time_s <= newest:
            return (
                f"odometry stamp {sample.time_s:.9f} s is not after the newest "
                f"{newest:.9f} s (out of order or duplicate)"
            )
        if self._tail == self._times.shape[0]:
            self._make_room()
        t = float(sample.time_s)
        i = self._tail
        self._times[i] = t
        self._states[i] = sample.ownship
        self._headings[i] = sample.heading_rad
        self._tail = i + 1
        live = self._times[self._head : self._tail]
        cut = int(np.searchsorted(live, t - self.keep_s))
        if self.keep_from_s < t - self.keep_s:  # keep the last sample at or before it
            cut = min(cut, max(0, int(np.searchsorted(live, self.keep_from_s, "right")) - 1))
        cut += self._head
        self._head = max(self._head, min(cut, self._tail - 2), self._tail - self.max_samples)
        return None

    def count_after(self, time_s: float) -> int:
        """Samples stamped after *time_s*.

        :param time_s: a stamp, s.
        """
        times = self._times[self._head : self._tail]
        return int(times.shape[0] - np.searchsorted(times, time_s, side="right"))

    def drop_after(self, time_s: float) -> list[OdometrySample]:
        """Remove the samples stamped after *time_s*; return them, oldest first.

        :param time_s: a stamp, s.
        """
        cut = self._tail - self.count_after(time_s)
        dropped = [
            OdometrySample(
                float(self._times[i]),
                tuple(float(v) for v in self._states[i]),  # type: ignore[arg-type]
                float(self._headings[i]),
            )
            for i in range(cut, self._tail)
        ]
        self._tail = cut
        return dropped

    def heading_rate(self, time_s: float) -> float:
        """The rate of turn at *time_s* that :meth:`at`'s interpolation implies, rad/s
        (clockwise positive): the heading change over the samples around it; 0 outside them
        (:meth:`at` extrapolates the heading as constant) or with fewer than two samples.

        :param time_s: the query stamp.
        """
        times = self._times[self._head : self._tail]
        n = times.shape[0]
        i = int(np.searchsorted(times, time_s, side="right"))
        if n < 2 or i == 0 or (i == n and time_s > times[-1]):
            return 0.0
        i = min(i, n - 1)
        k = self._head + i
        dt = float(self._times[k] - self._times[k - 1])
        return float(wrap_angle(self._headings[k] - self._headings[k - 1])) / dt

    def at(self, time_s: float) -> tuple[FloatArray, float] | str:
        """Ownship state ``[x, vx, y, vy]`` and heading at *time_s*, or why not.

        :param time_s: the query stamp.
        :returns: ``(state, heading_rad)``, or a reason string.
        """
        if self._tail == self._head:
            return "no odometry received yet"
        times = self._times[self._head : self._tail]
        n = times.shape[0]
        i = int(np.searchsorted(times, time_s))
        if i < n and times[i] == time_s:
            return self._states[self._head + i].copy(), float(self._headings[self._head + i])
        if 0 < i < n:
            t0, t1 = float(times[i - 1]), float(times[i])
            nearest = min(time_s - t0, t1 - time_s)
            if nearest > self.max_age_s:
                return (
                    f"odometry around {time_s:.3f} s is {nearest:.3f} s away "
                    f"(> max_odom_age {self.max_age_s:g} s)"
                )
            a = (time_s - t0) / (t1 - t0)
            k = self._head + i
            state = (1.0 - a) * self._states[k - 1] + a * self._states[k]
            h0, h1 = float(self._headings[k - 1]), float(self._headings[k])
            heading = float(wrap_angle(h0 + a * float(wrap_angle(h1 - h0))))
            return state, heading
        j = 0 if i == 0 else n - 1
        dt = time_s - float(times[j])
        if abs(dt) > self.max_age_s:
            side = "older than the oldest" if dt < 0 else "newer than the newest"
            return (
                f"bearing stamp {time_s:.3f} s is {abs(dt):.3f} s {side} odometry "
                f"(> max_odom_age {self.max_age_s:g} s)"
            )
        s = self._states[self._head + j]
        state = np.array([s[0] + dt * s[1], s[1], s[2] + dt * s[3], s[3]])
        return state, float(self._headings[self._head + j])
