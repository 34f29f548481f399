"""Which timeline the odometry stamps are on: one stray stamp is not a restart.

A sample stamped more than ``time_jump_threshold_s`` before the newest odometry, or more
than ``max(time_jump_threshold_s, max_odom_age)`` after it, leaves the current timeline.  It
is a *candidate*: held, not buffered, until ``time_jump_confirm`` consecutive candidates
agree on the new timeline (each after the previous by at most that same gap).  Then the
jump is confirmed: back (a looping replay, a restarted simulation: the caller resets) or
forward (an outage: the samples are buffered).  A sample on the current timeline before
that refutes the candidates, which are dropped as strays: a single odometry sample stamped
100 s in the past, or in the future, is dropped and counted, and the track goes on.

A jump of the caller's ROS clock needs no agreement (the clock is the agreement, see
:meth:`ppf_tma.interface.feed.TrackerFeed.clock_jumped`).
"""

from __future__ import annotations

from dataclasses import dataclass

from ppf_tma.core.tracking.inputs import OdometrySample

CONTINUE, HELD, BACK, FORWARD = "continue", "held", "back", "forward"


@dataclass(frozen=True)
class TimelineVerdict:
    """What to do with one odometry sample.

    :param action: :data:`CONTINUE` (buffer it as usual), :data:`HELD` (a candidate,
        waiting for agreement), :data:`BACK` (a confirmed jump back: reset, then buffer
        ``samples``) or :data:`FORWARD` (a confirmed jump ahead: buffer ``samples``).
    :param samples: the confirmed candidates, this one last (empty unless confirmed).
    :param strays: earlier candidates this sample refuted (to drop and count).
    :param back_s: how far the confirmed timeline is behind the newest odometry, s.
    """

    action: str
    samples: tuple[OdometrySample, ...] = ()
    strays: tuple[OdometrySample, ...] = ()
    back_s: float = 0.0


class TimelineGuard:
    """The candidates of a new timeline (see the module doc).

    :param confirm: ``time_jump_confirm``.
    :param back_s: ``time_jump_threshold_s``: a larger step back leaves the timeline.
    :param gap_s: a larger step ahead leaves it, and candidates agree within it.
    """

    def __init__(self, confirm: int, back_s: float, gap_s: float) -> None:
        self.confirm = confirm
        self.back_s = back_s
        self.gap_s = gap_s
        self.candidates: list[OdometrySample] = []
        self._back = False  # the candidates are behind the buffered odometry

    def clear(self) -> None:
        """Forget the candidates."""
        self.candidates.clear()
        self._back = False

    def pending_back(self) -> float | None:
        """The newest candidate's stamp while candidates of a jump back wait, else None."""
        return self.candidates[-1].time_s if self.candidates and self._back else None

    def observe(self, sample: OdometrySample, newest: float | None) -> TimelineVerdict:
        """Place a (valid) sample relative to the newest buffered odometry.

        :param sample: the odometry sample.
        :param newest: the newest buffered stamp (None: nothing buffered, any stamp goes).
        """
        t = float(sample.time_s)
        if newest is None or -self.back_s <= t - newest <= self.gap_s:
            strays = tuple(self.candidates)
            self.clear()
            return TimelineVerdict(CONTINUE, strays=strays)
        strays = ()
        if self.candidates and not 0.0 < t - self.candidates[-1].time_s <= self.gap_s:
            strays = tuple(self.candidates)  # a candidate of yet another timeline
            self.clear()
        self.candidates.append(sample)
        self._back = self.candidates[0].time_s < newest
        if len(self.candidates) < self.confirm:
            return TimelineVerdict(HELD, strays=strays)
        samples, back = tuple(self.candidates), self._back
        self.clear()
        return TimelineVerdict(
            BACK if back else FORWARD, samples, strays, newest - samples[0].time_s
        )
