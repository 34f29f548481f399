"""Take every message waiting in a subscription's DDS queue at once.

The executor takes one message per subscription per wait; a node that is busy (the
tracker's filters) or that receives fast (the bench probe) empties its DDS queues with
:func:`take_pending` between two pieces of work instead, so messages reach its own (counted)
queues instead of being overwritten in the DDS history.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.subscription import Subscription


def take_pending(sub: Subscription, handle: Callable[[Any], object]) -> int:
    """Take every message waiting in *sub*'s DDS queue and hand each to *handle*.

    This is the executor's own call (``take_message`` on the subscription's handle).

    :param sub: the subscription.
    :param handle: called with each message.
    :returns: the number taken.
    """
    taken = 0
    with sub.handle:
        while (info := sub.handle.take_message(sub.msg_type, sub.raw)) is not None:
            handle(info[0])
            taken += 1
    return taken
