"""The contact's legs: when a filter tests for a leg change, which changes it accepts, and the
record every filter reports (:attr:`~ppf_tma.core.filters.base.BearingFilter.legs`,
:attr:`~ppf_tma.core.filters.base.BearingFilter.leg_start_s`).

A leg is a stretch of the track the contact steers at constant velocity; a leg change is a
manoeuvre (a change of course or speed).  Each filter computes a test statistic of its own
(``mle``: the score statistic of a velocity change maximised over the change time,
:mod:`~ppf_tma.core.filters.mle_legs`) and this module decides: a test is due when
:attr:`LegOptions.test_s` has passed since the last, a change is accepted when the statistic
exceeds :attr:`LegOptions.threshold`, and an accepted change adds one to the run's leg index
and moves its leg start to the estimated change time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import BoolArray, FloatArray, IntArray
from ppf_tma.core.settings import require_integer, require_non_negative, setting

LEG_THRESHOLD = 0.0
"""Leg-change threshold of :class:`LegOptions` (0: no detection)."""
LEG_THRESHOLD_TRACKER = 16.0
"""The tracker's leg-change threshold (``leg_threshold``; cells spell theirs, ``legs=H``): on
issue 19's encounter no false leg change in 400 h of constant-velocity track, median delay of
a +60 deg turn 12-13 scans (docs/filters.md, *the threshold and the detectors compared*;
with :data:`LEG_TEST_NU` 10 and 14, 10-12 scans, but the study's +111 deg geometry under
Student-t bearings lost 3 of 50 runs: not shipped)."""
LEG_MIN_SCANS = 3
"""Bearings each side of a leg change at least (:class:`LegOptions`)."""
LEG_SEARCH_S = 1800.0
"""How far back a leg change is looked for (:class:`LegOptions`)."""
LEG_TEST_S = 30.0
"""Seconds between two leg-change tests at least (:class:`LegOptions`; every scan of a
40-s sonar, every 30 s of a 1 Hz one)."""
LEG_TURN_RATE_DEG_S = 0.5
"""The turn rate, deg/s, a two-leg model assumes for the manoeuvre between two legs
(:class:`LegOptions`; :func:`~ppf_tma.core.filters.mle_two_leg.turn_offset`): a 111-degree turn
at 0.5 deg/s lasts 222 s, and its arc cuts the corner of a change in no time by 150 m at
2.4 m/s, more than the bound of issue 19's study geometries there (187 m).  It is the rate of
every turn of the presets and the study (``presets.toml``), a ship's standard turn; a contact
turning faster is fitted with a larger offset than its own (docs/filters.md, *the turn
between the legs*, measures what 0, 0.5 and 2 deg/s cost at either true rate)."""
LEG_TEST_NU = 0.0
"""Degrees of freedom of a Student-t loss the leg-change test's score statistic and ratio are
computed with instead of the filter's own (:class:`LegOptions`;
:func:`~ppf_tma.core.filters.mle_legs.leg_test`; 0, the default: the filter's loss).  A
contact's turn shows as residuals that grow for scans, 1-3 sigma before the test fires: the
filter's nu = 3 loss weighs a residual of 2 sigma by 4/7 and one of 3 by 1/3, so its score grew
a third slower than the Gaussian one (issue 19's +60 deg turn: median detection 12 scans); at
nu = 10 the weights are 11/14 and 11/19, a spurious bearing far off still nearly 0, and the
test, self-normalised by the window's ``E[psi^2]``, detected the turn 1-2 scans sooner at the
same false-alarm rate on Gaussian and contaminated bearings; not under Student-t ones, where
the study's +111 deg geometry lost runs (docs/filters.md, *the threshold and the detectors
compared*)."""
MAX_LEG_TEST_NU = 1e6
"""The largest :data:`LEG_TEST_NU` :class:`LegOptions` takes."""
MAX_LEG_TURN_RATE_DEG_S = 10.0
"""The largest assumed turn rate :class:`LegOptions` takes, deg/s (the offset falls as
``1 / omega``: at 10 deg/s it is a twentieth of the default's, near the corner's 0)."""


@dataclass(frozen=True)
class LegOptions:
    """Detection of the contact's leg changes (manoeuvres: a change of course or speed), and
    what a filter does on one (this module).

    Each field is declared with :func:`~ppf_tma.core.settings.setting`: its default, range and
    the description of the tracker's ``leg_*`` parameter that spells it
    (:func:`~ppf_tma.core.settings.option_setting`); the checks below are the core's own
    bounds (some wider than the parameter's).

    :param threshold: a leg change is accepted when the filter's test statistic (for ``mle``
        the score statistic of a velocity change maximised over the change time,
        chi-square with 2 degrees of freedom at each candidate time on a constant-velocity
        track) exceeds it, >= 0 (0: no detection, the contact keeps leg 0).
    :param min_scans: bearings each leg has at least before a change between them is tested,
        2 to 1000 (:data:`LEG_MIN_SCANS`).
    :param test_s: seconds between two tests at least, >= 0 (:data:`LEG_TEST_S`; 0: every
        scan): on a fast sonar the test runs at a rate of its own, so that a false alarm
        rate per hour does not grow with the scan rate.
    :param search_s: how far back from the newest bearing a change is looked for, s, > 0
        (:data:`LEG_SEARCH_S`): a change that old would have raised an earlier test (a
        search over the whole leg put some small turns' changes at the ownship's first
        manoeuvre, measured), and the test's cost and false alarms grow with its span.
    :param turn_rate_deg_s: the turn rate, deg/s, the two-leg model assumes between two legs,
        0 to :data:`MAX_LEG_TURN_RATE_DEG_S` (:data:`LEG_TURN_RATE_DEG_S`; 0: a change in no
        time, the corner of the two legs' lines; ``mle`` only).  A contact's real rate is
        unknown: set it to the rate the contacts expected turn at.
    :param test_nu: degrees of freedom of a Student-t loss the test's score and ratio are
        computed with, 0 to :data:`MAX_LEG_TEST_NU` (:data:`LEG_TEST_NU`; 0, the default: the
        filter's own loss; ``mle`` only).
    """

    threshold: float = setting(
        LEG_THRESHOLD,
        "Leg changes (manoeuvres): threshold of the filter's test (mle: the score statistic of "
        "a velocity change over the change time, chi-square 2 at each time on a straight "
        "track, and the two-leg likelihood ratio); a change above it is accepted, the "
        "estimate's leg grows by 1 (0: no detection).",
        low=0.0,
        high=1e6,
    )
    min_scans: int = setting(
        LEG_MIN_SCANS,
        "Leg changes: bearings each leg has at least before a change between them is tested.",
        low=2,
        high=1000,
    )
    test_s: float = setting(
        LEG_TEST_S,
        "Leg changes: seconds between two tests at least (0: every bearing).",
        low=0.0,
        high=1e7,
    )
    search_s: float = setting(
        LEG_SEARCH_S,
        "Leg changes: how far back from the newest bearing a change is looked for, s (a "
        "change that old would have raised an earlier test).",
        low=1.0,
        high=1e7,
    )
    turn_rate_deg_s: float = setting(
        LEG_TURN_RATE_DEG_S,
        "Leg changes (mle): the turn rate, deg/s, the two-leg model assumes between two legs "
        "(its arc cuts the corner of the legs' lines by about |v| theta^3 / (12 rate)); 0: a "
        "change in no time, the corner. Set the contacts' expected rate: 0.5 a ship's standard "
        "turn (and when unknown), 2 a contact known to turn fast (docs/filters.md).",
        low=0.0,
        high=MAX_LEG_TURN_RATE_DEG_S,
    )
    test_nu: float = setting(
        LEG_TEST_NU,
        "Leg changes (mle): > 0: degrees of freedom of a Student-t loss the test's score and "
        "ratio are computed with (self-normalised; 10 detected a turn 1-2 scans sooner on "
        "Gaussian and contaminated bearings, not on heavy-tailed ones; docs/filters.md); 0: "
        "the filter's own loss.",
        low=0.0,
        high=MAX_LEG_TEST_NU,
    )

    def __post_init__(self) -> None:
        require_non_negative("legs threshold", self.threshold)
        require_integer("legs min_scans", self.min_scans, 2, 1000)
        require_non_negative("legs test_s", self.test_s)
        require_non_negative("legs search_s", self.search_s)
        if self.search_s <= 0.0:
            raise ValueError(f"legs search_s must be > 0, got {self.search_s!r}")
        require_non_negative("legs turn_rate_deg_s", self.turn_rate_deg_s)
        if self.turn_rate_deg_s > MAX_LEG_TURN_RATE_DEG_S:
            raise ValueError(
                f"legs turn_rate_deg_s must be <= {MAX_LEG_TURN_RATE_DEG_S:g}, "
                f"got {self.turn_rate_deg_s!r}"
            )
        require_non_negative("legs test_nu", self.test_nu)
        if self.test_nu > MAX_LEG_TEST_NU:
            raise ValueError(f"legs test_nu must be <= {MAX_LEG_TEST_NU:g}, got {self.test_nu!r}")

    @property
    def enabled(self) -> bool:
        """Whether leg changes are detected."""
        return self.threshold > 0.0


class LegRecord:
    """The legs of ``R`` runs and the detector's schedule.

    :param options: the detection options.
    :param runs: ``R``.
    :ivar legs: ``(R,)`` accepted leg changes so far (the current leg's index).
    :ivar leg_start_s: ``(R,)`` the time the current leg began (the first scan's on leg 0).
    :ivar last_test_s: time of the last test (NaN before the first).
    :ivar accepted_s: ``(R,)`` the time of the scan whose step accepted the run's last leg
        change (NaN: none yet).
    :ivar revised_s: ``(R,)`` the time of the scan whose step last revised the current leg's
        start (NaN: none).
    :ivar withdrawn: ``(R,)`` leg changes accepted and later withdrawn (:meth:`withdraw`).
    :ivar withdrawn_s: ``(R,)`` the time of the scan whose step last withdrew a change (NaN:
        none).
    """

    def __init__(self, options: LegOptions, runs: int) -> None:
        self.options = options
        self.legs: IntArray = np.zeros(runs, dtype=np.int64)
        self.leg_start_s: FloatArray = np.full(runs, math.nan)
        self.last_test_s = math.nan
        self.accepted_s: FloatArray = np.full(runs, math.nan)
        self.revised_s: FloatArray = np.full(runs, math.nan)
        self.withdrawn: IntArray = np.zeros(runs, dtype=np.int64)
        self.withdrawn_s: FloatArray = np.full(runs, math.nan)

    def start(self, time_s: float, phase: float = 0.0) -> None:
        """Every run on leg 0 from ``time_s`` (the first scan).

        :param time_s: the first scan's time.
        :param phase: the fraction of ``test_s`` the first test comes sooner, in ``[0, 1)``
            (:attr:`~ppf_tma.core.filters.base.BearingFilter.schedule_phase`; 0: ``test_s``
            after the first scan): the tests then run every ``test_s`` from there.
        """
        self.legs[:] = 0
        self.leg_start_s[:] = time_s
        self.last_test_s = time_s - phase * self.options.test_s
        self.accepted_s[:] = math.nan
        self.revised_s[:] = math.nan
        self.withdrawn[:] = 0
        self.withdrawn_s[:] = math.nan

    def due(self, time_s: float) -> bool:
        """Whether a test is due at ``time_s`` (detection on, and ``test_s`` since the last);
        the caller then tests and calls :meth:`tested`."""
        if not self.options.enabled:
            return False
        return not time_s - self.last_test_s < self.options.test_s

    def tested(self, time_s: float) -> None:
        """A test ran at ``time_s``."""
        self.last_test_s = time_s

    def alarms(self, statistic: FloatArray) -> BoolArray:
        """Runs whose statistic ``(R,)`` exceeds the threshold."""
        return np.asarray(np.isfinite(statistic) & (statistic > self.options.threshold))

    def accept(self, runs: npt.NDArray[np.intp], change_s: FloatArray, time_s: float) -> None:
        """Record leg changes accepted at the scan of ``time_s``.

        :param runs: the runs.
        :param change_s: their estimated change times.
        :param time_s: the scan's time.
        """
        self.legs[runs] += 1
        self.leg_start_s[runs] = change_s
        self.accepted_s[runs] = time_s

    def revise(self, runs: npt.NDArray[np.intp], change_s: FloatArray, time_s: float) -> None:
        """Move the current legs' starts of ``runs`` to re-estimated change times.

        :param runs: the runs.
        :param change_s: their change times.
        :param time_s: the scan's time.
        """
        self.leg_start_s[runs] = change_s
        self.revised_s[runs] = time_s

    def withdraw(self, runs: npt.NDArray[np.intp], start_s: FloatArray, time_s: float) -> None:
        """Withdraw the last leg change of ``runs`` at the scan of ``time_s``: they are back on
        their previous leg (the index one less), which began at ``start_s``.

        :param runs: the runs.
        :param start_s: their previous legs' starts.
        :param time_s: the scan's time.
        """
        self.legs[runs] -= 1
        self.withdrawn[runs] += 1
        self.withdrawn_s[runs] = time_s
        self.leg_start_s[runs] = start_s
        self.revised_s[runs] = time_s

    def status(self, run: int, time_s: float) -> str | None:
        """What the estimate of ``run`` at ``time_s`` says about its legs: ``leg change: leg N
        from T s`` at the scan that accepted a change, ``leg change withdrawn: leg N from T s``
        at the scan that withdrew one (:meth:`withdraw`: the leg index one less, back on the
        previous leg), ``tracking: leg N from T s`` on a later leg, None on the first leg
        otherwise (the caller's own status).

        :param run: the run.
        :param time_s: the estimate's scan time.
        """
        legs = int(self.legs[run])
        if self.withdrawn_s[run] == time_s:
            head = "leg change withdrawn"
        elif legs == 0:
            return None
        else:
            head = "leg change" if self.accepted_s[run] == time_s else "tracking"
        return f"{head}: leg {legs} from {self.leg_start_s[run]:.1f} s"
