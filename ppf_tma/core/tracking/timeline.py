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

from dataclasses import dataclass, replace

from ppf_tma.core.tracking.config import TrackerConfig
from ppf_tma.core.tracking.inputs import OdometrySample, odometry_problem
from ppf_tma.core.tracking.odometry import OdometryBuffer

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


def jump_back_s(
    sample: OdometrySample, odometry: OdometryBuffer, config: TrackerConfig
) -> float | None:
    """How far a (valid) odometry sample is behind the newest odometry, s, when that is a
    time jump.

    :param sample: an odometry sample (an invalid one is never a jump).
    :param odometry: the buffered odometry.
    :param config: the tracker's configuration.
    :returns: the backward jump when ``reset_on_time_jump`` is on and it exceeds
        ``time_jump_threshold_s``, else None.
    """
    newest = odometry.newest_time
    if not config.reset_on_time_jump or newest is None:
        return None
    if odometry_problem(sample, config.max_odom_position_m, config.max_odom_speed_mps):
        return None
    back = newest - float(sample.time_s)
    return back if back > config.time_jump_threshold_s else None


def place(
    sample: OdometrySample,
    guard: TimelineGuard,
    odometry: OdometryBuffer,
    config: TrackerConfig,
) -> TimelineVerdict:
    """Which timeline a sample is on: continue, wait for agreement, a confirmed jump back, or
    a timeline that outvotes the newest buffered samples (fewer than ``time_jump_confirm`` of
    them, dropped from *odometry* as strays).  An invalid sample continues (the tracker drops
    it); without ``reset_on_time_jump`` a step back continues too (and is dropped as out of
    order).

    :param sample: an odometry sample.
    :param guard: the tracker's candidates.
    :param odometry: the buffered odometry.
    :param config: the tracker's configuration.
    """
    newest = odometry.newest_time
    if odometry_problem(sample, config.max_odom_position_m, config.max_odom_speed_mps):
        return TimelineVerdict(CONTINUE)
    if not config.reset_on_time_jump and newest is not None and sample.time_s < newest:
        strays = tuple(guard.candidates)
        guard.clear()
        return TimelineVerdict(CONTINUE, strays=strays, checked=True)
    verdict = guard.observe(sample, newest)
    if verdict.action != BACK:
        return verdict
    first = verdict.samples[0].time_s
    ahead = odometry.count_after(first)
    if ahead >= config.time_jump_confirm or ahead == len(odometry):
        return verdict  # a real jump back: the caller resets
    strays = verdict.strays + tuple(odometry.drop_after(first))
    return replace(verdict, action=RESUMED, strays=strays)
