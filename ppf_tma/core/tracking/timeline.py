"""Which timeline the odometry stamps are on: one stray stamp is not a restart.

A sample stamped more than ``time_jump_threshold_s`` before the newest buffered odometry
leaves the current timeline.  It is a *candidate*: held, not buffered, until
``time_jump_confirm`` consecutive candidates agree on the new timeline (each after the
previous by at most ``max(time_jump_threshold_s, max_odom_age)``).  A sample on the current
timeline before that refutes the candidates, which are dropped as strays: a single odometry
sample stamped 100 s in the past is dropped and counted, and the track goes on.

When the candidates agree, the timeline with fewer samples loses: if fewer than
``time_jump_confirm`` buffered samples are newer than the candidates, those were the strays
(one sample stamped in the future: every later sample looked like a jump back) and are
dropped, and the candidates continue the older samples (:data:`RESUMED`); otherwise the jump
back is real (a looping replay, a restarted simulation: :data:`BACK`, the caller resets).

A jump of the caller's ROS clock needs no agreement (the clock is the agreement, see
:meth:`ppf_tma.interface.feed.TrackerFeed.clock_jumped`).  Forward steps are taken as they
come (an odometry outage, or odometry only at the bearings' stamps, is not a jump).
"""

from __future__ import annotations

from dataclasses import dataclass

from ppf_tma.core.tracking.inputs import OdometrySample

CONTINUE, HELD, BACK, RESUMED = "continue", "held", "back", "resumed"


@dataclass(frozen=True)
class TimelineVerdict:
    """What to do with one odometry sample.

    :param action: :data:`CONTINUE` (buffer it as usual), :data:`HELD` (a candidate,
        waiting for agreement), :data:`BACK` (a confirmed jump back: reset, then buffer
        ``samples``) or :data:`RESUMED` (the newest buffered samples were strays and are
        dropped: buffer ``samples``).
    :param samples: the confirmed candidates, this one last (empty unless confirmed).
    :param strays: samples dropped as strays: earlier candidates this sample refuted, or the
        buffered samples a :data:`RESUMED` timeline outvoted.
    :param back_s: how far the confirmed timeline is behind the newest odometry, s.
    :param checked: whether the samples passed the odometry checks already.
    """

    action: str
    samples: tuple[OdometrySample, ...] = ()
    strays: tuple[OdometrySample, ...] = ()
    back_s: float = 0.0
    checked: bool = False


class TimelineGuard:
    """The candidates of a new timeline (see the module doc).

    :param confirm: ``time_jump_confirm``.
    :param back_s: ``time_jump_threshold_s``: a larger step back leaves the timeline.
    :param gap_s: consecutive candidates agree when each is at most this after the previous.
    """

    def __init__(self, confirm: int, back_s: float, gap_s: float) -> None:
        self.confirm = confirm
        self.back_s = back_s
        self.gap_s = gap_s
        self.candidates: list[OdometrySample] = []

    def clear(self) -> None:
        """Forget the candidates."""
        self.candidates.clear()

    def pending(self) -> float | None:
        """The newest candidate's stamp while candidates wait for agreement, else None."""
        return self.candidates[-1].time_s if self.candidates else None

    def observe(self, sample: OdometrySample, newest: float | None) -> TimelineVerdict:
        """Place a valid sample (one that passed the odometry checks) relative to the newest
        buffered odometry.  A confirmed jump is :data:`BACK`; the caller decides whether the
        buffered samples outvote it (:data:`RESUMED`).

        :param sample: the odometry sample.
        :param newest: the newest buffered stamp (None: nothing buffered, any stamp goes).
        """
        t = float(sample.time_s)
        refuted = tuple(self.candidates)
        if newest is None or t - newest >= -self.back_s:
            self.clear()
            return TimelineVerdict(CONTINUE, strays=refuted, checked=True)
        strays: tuple[OdometrySample, ...] = ()
        if self.candidates and not 0.0 < t - self.candidates[-1].time_s <= self.gap_s:
            strays = refuted  # candidates of yet another timeline
            self.clear()
        self.candidates.append(sample)
        if len(self.candidates) < self.confirm:
            return TimelineVerdict(HELD, strays=strays, checked=True)
        samples = tuple(self.candidates)
        self.clear()
        return TimelineVerdict(BACK, samples, strays, newest - samples[0].time_s, True)
