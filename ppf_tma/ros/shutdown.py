"""Clean exits of node processes under the SIGINT -> SIGKILL escalation of the launchers.

A launcher may send SIGINT twice (``stop_all`` signals every node, then each ``stop``
signals again).  The first one ends the spin; a second one arriving while the node is
being destroyed would raise ``KeyboardInterrupt`` in the middle of the clean-up and kill the
process with status -2.  :func:`ignore_further_sigint` is called once the spin has ended;
a clean-up that hangs is still ended by the launcher's SIGKILL.
"""

from __future__ import annotations

import signal


def ignore_further_sigint() -> None:
    """Ignore SIGINT from now on (the process is already shutting down)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
