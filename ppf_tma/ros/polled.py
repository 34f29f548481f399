"""A subscription the node polls instead of waking the executor for every message, when its
messages come fast.

rclpy's executor rebuilds its wait set and runs one callback per message: at 1 kHz of
odometry that overhead (about 0.4 ms a message on a busy 2-core machine), not the tracker's
work, was most of the node's CPU.  A subscription of a :class:`PolledGroup` that is
*polling* is not waited on (its callback group says it cannot execute): the node takes its
messages itself with :func:`~ppf_tma.ros.take.take_pending` on a timer, a batch per wake-up.
Polling costs a wake-up per period even when nothing comes, so :class:`RateSwitch` polls only
while the messages come faster than ``poll_above_hz`` and wakes on each message again below
``wake_below_hz``.

While polling, the subscription's event handlers (``message_lost`` ...) are waited on only
when :attr:`PolledGroup.serve_events` is set: they share the subscription's listener in the
middleware, so waiting on them would wake the executor at every message too.  The middleware
keeps an event's status until it is taken, so a loss is still reported (the node serves them
one poll period a second).
"""

from __future__ import annotations

from typing import Any

from rclpy.callback_groups import CallbackGroup
from rclpy.subscription import Subscription
from rclpy.timer import Timer


class PolledGroup(CallbackGroup):
    """The callback group of a subscription that may be polled (module doc)."""

    def __init__(self) -> None:
        super().__init__()
        self.polling = False
        """Whether the node takes the subscription's messages itself (not the executor)."""
        self.serve_events = False
        """While polling, whether the executor waits on the group's event handlers now."""

    def can_execute(self, entity: Any) -> bool:
        """Whether the executor may wait on *entity* now.

        :param entity: the executor's entity (the subscription or an event handler).
        """
        if isinstance(entity, Subscription):
            return not self.polling
        return self.serve_events or not self.polling

    def beginning_execution(self, entity: Any) -> bool:
        """Always granted (as in a reentrant group).

        :param entity: the executor's entity.
        """
        return True

    def ending_execution(self, entity: Any) -> None:
        """Nothing to release.

        :param entity: the executor's entity.
        """


class RateSwitch:
    """Polls a :class:`PolledGroup`'s subscription (with *timer*) while its rate is high.

    :param group: the subscription's group.
    :param timer: the poll timer (canceled while not polling).
    :param poll_above_hz: poll from this rate (messages per second over *window_s*).
    :param wake_below_hz: wake on each message again below this rate.
    :param window_s: the window of the rate, s.
    :param event_polls: while polling, serve the events one poll in this many.
    """

    def __init__(
        self,
        group: PolledGroup,
        timer: Timer,
        poll_above_hz: float = 200.0,
        wake_below_hz: float = 100.0,
        window_s: float = 1.0,
        event_polls: int = 100,
    ) -> None:
        self.group = group
        self.timer = timer
        self.poll_above_hz = poll_above_hz
        self.wake_below_hz = wake_below_hz
        self.window_s = window_s
        self.event_polls = event_polls
        self._count = 0
        self._since: float | None = None
        self._polls = 0
        timer.cancel()

    def count(self, messages: int, now_s: float) -> None:
        """Count messages taken; switch at the end of a window.

        :param messages: how many were taken now.
        :param now_s: a monotonic clock, s.
        """
        self._count += messages
        if self._since is None:
            self._since = now_s
        elapsed = now_s - self._since
        if elapsed < self.window_s:
            return
        rate = self._count / elapsed
        self._count, self._since = 0, now_s
        if not self.group.polling and rate >= self.poll_above_hz:
            self.group.polling = True
            self.timer.reset()
        elif self.group.polling and rate < self.wake_below_hz:
            self.group.polling = False
            self.group.serve_events = False
            self.timer.cancel()

    def polled(self, messages: int, now_s: float) -> None:
        """After a poll of the timer: count, and serve the events one poll in
        ``event_polls``.

        :param messages: how many the poll took.
        :param now_s: a monotonic clock, s.
        """
        self._polls += 1
        self.group.serve_events = self._polls % self.event_polls == 0
        self.count(messages, now_s)
