"""A towed array's left/right ambiguity: two mirror hypotheses per contact, weighted by their
likelihoods, resolved by the ownship's turns.

A conical bearing ``theta`` (:mod:`ppf_tma.core.conical`) allows two true bearings,
``psi + theta`` and ``psi - theta`` about the array axis ``psi``.  :class:`MirrorPair` runs one
filter per hypothesis (any filter of :data:`~ppf_tma.core.filters.FILTERS`, the tracker's
configured one): hypothesis 0 is born to starboard, 1 to port.  A hypothesis is a contact,
not a side: at each scan it takes the side its own prediction is on, so a contact that
crosses the axis (through endfire, or the axis turning past it) keeps its hypothesis; at its
first bearing and through an initiation window it keeps its birth side.

**Likelihoods.**  Before its update each hypothesis reads the cone angle from its own
prediction (:mod:`ppf_tma.core.cone_reading`: the two true bearings the cone angle allows,
scored with the filter's likelihood model, and the bearing and endfire-widened sigma its
filter is given); the sum of a hypothesis's predictive log-likelihoods over the scans is
its log-likelihood, and :attr:`MirrorPair.log_ratio` the difference of the two sums, the
log likelihood ratio of the starboard-born hypothesis against the port-born one.

**Resolution.**  Only a turn of the array axis tells the mirrors apart; the pair resolves
by the rule of :mod:`ppf_tma.core.ambiguity_rule` (the axis has turned ``min_turn_rad``,
and the ratio has reached ``threshold_nats`` or the pair has merged).  The more likely side
is then kept and the other dropped (its filter and memory freed); a wrong resolution cannot
be undone, which is what the threshold is for
(:data:`~ppf_tma.core.ambiguity_rule.DEFAULT_THRESHOLD_NATS`, measured by
``ppf-tma towed-study``: docs/towed/report.md).  Until then the published estimate is one
side with the other as its mirror (:attr:`MirrorPair.leader`): the starboard-born one until
the axis has turned (by convention: the data cannot prefer either), then the more likely.  A
hypothesis whose filter refuses a bearing (``ValueError``) is eliminated: its likelihood is
0, the ratio infinite, and the pair still waits for the turn to call itself resolved.
:func:`~ppf_tma.core.ambiguity_rule.replay` applies the same rule to a recorded pair.

**Endfire crossings.**  After the turn a hypothesis can lose the side again: a contact that
crosses the axis (through endfire, astern or ahead) while the hypothesis's range is poor is
predicted short of the axis, so the hypothesis reads the mirror side (a bounce back off the
axis, which its filter then fits, with a leg change if need be) while the contact went across.
A side-known filter given the same cone angles follows it; the pair did not (the held-out
towed study, ``--seed 2024``: geometry 6 at 60 deg, 5 of 40 runs diverged, 0 of 40 with the
side known; docs/towed/holdout.md).  So when a hypothesis's reading is a *crossing*
(:func:`~ppf_tma.core.cone_reading.is_crossing`: both candidates plausible and apart) once the
axis has turned, it opens a **crossing branch**: a copy of its filter sent to the other side
(it reads that side's candidate until its own prediction is there).  The two continuations
are scored as the hypotheses are, by the cone angles' predictive likelihoods; the more likely
is the hypothesis (they change places when the other leads by
:data:`~ppf_tma.core.ambiguity_rule.LEADER_HYSTERESIS_NATS`, the leader's hysteresis), and the
other is dropped when it trails by ``threshold_nats`` or after :data:`BRANCH_SCANS` scans; a
branch that trails is opened again from the hypothesis at its next crossing reading (the
first may come scans before the contact crosses).  A branch is the hypothesis's own business:
it does not depend on the mirror, so a recording still replays to what the pair does.  It is
a third (or fourth) filter while it lives, which the tracker's memory budget does not count
(it counts a pair's two).

One contact: the filters have one run (the tracker's; the Monte Carlo runner makes a pair per
run, :mod:`ppf_tma.core.conical_runs`), because the widened sigma is per bearing and a
filter takes one sigma per scan.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from ppf_tma.core.ambiguity_rule import (
    LEADER_HYSTERESIS_NATS,
    AmbiguityConfig,
    next_leader,
    resolves,
    same_contact,
)
from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.cone_reading import (
    ConeReading,
    bearing_prediction,
    predicted_sigma,
    read_cone,
)
from ppf_tma.core.conical import PORT, STARBOARD, endfire_sigma, side_of, true_bearing
from ppf_tma.core.filters import BearingFilter, Estimate
from ppf_tma.core.initiation import InitiationDecision, initiate
from ppf_tma.core.models import check_interval, wrap_angle

BIRTH_SIDES = (STARBOARD, PORT)
"""The side each hypothesis is born on."""
SIDE_NAMES = {STARBOARD: "starboard", PORT: "port"}
"""Names of the sides."""


@dataclass(frozen=True)
class ConeBearing:
    """One conical bearing as a pair takes it.

    :param cone_rad: the cone angle in ``[0, pi]``.
    :param axis_rad: the array axis's true heading at its stamp.
    :param ownship: the observer's state ``(4,)`` at its stamp.
    :param time_s: its stamp.
    :param sigma_rad: its broadside sigma (the pair widens it: :func:`endfire_sigma`,
        :func:`~ppf_tma.core.cone_reading.read_cone`).
    """

    cone_rad: float
    axis_rad: float
    ownship: FloatArray
    time_s: float
    sigma_rad: float


@dataclass(frozen=True)
class PairEstimate:
    """A pair's output after one scan.

    :param leader: the published hypothesis (0 born starboard, 1 born port).
    :param estimate: its estimate (one run).
    :param bearing_rad: the true bearing it used (NaN on a missed scan).
    :param sigma_rad: the sigma it used (NaN on a missed scan).
    :param side: the side it took, ``+1`` starboard or ``-1`` port of the axis.
    :param mirror: the other hypothesis's estimate (None once dropped).
    :param resolved: whether the ambiguity is resolved.
    :param log_ratio: the log likelihood ratio, hypothesis 0 against 1, nats.
    :param turn_rad: the axis's heading span so far, radians.
    :param just_resolved: this scan resolved it.
    :param merged: the two hypotheses are one contact
        (:func:`~ppf_tma.core.ambiguity_rule.same_contact`; False once one is dropped).
    """

    leader: int
    estimate: Estimate
    bearing_rad: float
    sigma_rad: float
    side: int
    mirror: Estimate | None
    resolved: bool
    log_ratio: float
    turn_rad: float
    just_resolved: bool = False
    merged: bool = False


BRANCH_SCANS = 20
"""Scans a crossing branch lives at most before its hypothesis keeps the more likely of the
two (module doc, *Endfire crossings*)."""


@dataclass
class _Branch:
    """A hypothesis's crossing branch (module doc, *Endfire crossings*).

    :param flt: its filter (a copy of the hypothesis's at the crossing).
    :param estimate: its last estimate.
    :param side: the side it was sent to.
    :param sent: it still reads its side's candidate whatever its prediction says.
    :param lead: its log-likelihood minus the hypothesis's since the crossing, nats.
    :param scans: the bearings it has taken.
    :param bearing_rad: the true bearing it was last given.
    :param sigma_rad: the sigma it was last given.
    """

    flt: BearingFilter
    estimate: Estimate
    side: int
    sent: bool = True
    lead: float = 0.0
    scans: int = 0
    bearing_rad: float = math.nan
    sigma_rad: float = math.nan


class MirrorPair:
    """Two hypotheses of one contact seen by a towed array (see the module doc).

    :param filters: the two new filters (one run each): born starboard, born port.
    :param config: when the pair resolves.
    """

    def __init__(
        self, filters: tuple[BearingFilter, BearingFilter], config: AmbiguityConfig
    ) -> None:
        if len(filters) != 2 or any(f.runs != 1 for f in filters):
            raise ValueError("a MirrorPair takes two filters of one run each")
        self.config = config
        self.filters: list[BearingFilter | None] = list(filters)
        self.sides: list[int] = list(BIRTH_SIDES)
        """The side each hypothesis took at its last bearing."""
        self.bearings_used: list[float] = [math.nan, math.nan]
        """The true bearing each hypothesis's filter was given at its last bearing."""
        self.sigmas_used: list[float] = [math.nan, math.nan]
        """The sigma it was given with it."""
        self.log_likelihoods = [0.0, 0.0]
        self.resolved = False
        self.winner: int | None = None
        self.resolved_after: int | None = None
        """Bearings the pair had taken when it resolved (None while unresolved)."""
        self.bearings = 0
        self.branches: list[_Branch | None] = [None, None]
        """Each hypothesis's crossing branch, while it has one (module doc)."""
        self.crossings = [0, 0]
        """Crossing branches each hypothesis has opened."""
        self.switches = [0, 0]
        """Crossing branches that took their hypothesis over."""
        self._estimates: list[Estimate | None] = [None, None]
        self._leader = 0
        self._axis_last = math.nan
        self._axis_unwrapped = 0.0
        self._axis_low = 0.0
        self._axis_high = 0.0

    # -- state ----------------------------------------------------------------------------

    @property
    def alive(self) -> list[int]:
        """The hypotheses still run."""
        return [h for h in (0, 1) if self.filters[h] is not None]

    @property
    def log_ratio(self) -> float:
        """``log L_0 - log L_1``, nats (infinite once a filter refused a bearing; frozen
        when the pair resolved)."""
        return self.log_likelihoods[0] - self.log_likelihoods[1]

    @property
    def leader(self) -> int:
        """The published hypothesis: the winner; before a resolution the starboard-born one
        until the axis has turned, then the more likely, changed only when the other leads
        by :data:`~ppf_tma.core.ambiguity_rule.LEADER_HYSTERESIS_NATS` (so that the published
        side does not flip on rounding, nor from scan to scan on a ratio near 0); a lone
        survivor."""
        if self.winner is not None:
            return self.winner
        alive = self.alive
        return alive[0] if len(alive) == 1 else self._leader

    @property
    def turn_rad(self) -> float:
        """The span of the axis's (unwrapped) heading over the bearings so far, radians."""
        return self._axis_high - self._axis_low

    @property
    def _straight(self) -> bool:
        """The axis has not turned ``min_turn_rad`` yet (:mod:`ppf_tma.core.cone_reading`,
        *Endfire*)."""
        return self.turn_rad < self.config.min_turn_rad

    @property
    def merged(self) -> bool:
        """Whether the two hypotheses are one contact
        (:func:`~ppf_tma.core.ambiguity_rule.same_contact`)."""
        return same_contact(self.sides, self._estimates)

    @property
    def leading_filter(self) -> BearingFilter:
        """The leader's filter."""
        flt = self.filters[self.leader]
        assert flt is not None
        return flt

    # -- steps ----------------------------------------------------------------------------

    def initialise(self, bearing: ConeBearing) -> PairEstimate:
        """Start both hypotheses from the first conical bearing, each on its birth side (the
        filters' prior bearing sigma is their configuration's: the caller widens it,
        :func:`ppf_tma.core.tracking.scans.contact_filter_config`).

        :param bearing: the bearing (its sigma is recorded widened, for the outputs).
        :raises ValueError: when both filters refuse it.
        """
        cone_rad, axis_rad = bearing.cone_rad, bearing.axis_rad
        sigma = float(endfire_sigma(cone_rad, bearing.sigma_rad))
        for h in self.alive:
            z = float(true_bearing(cone_rad, axis_rad, self.sides[h]))
            flt = self.filters[h]
            assert flt is not None
            try:
                self._estimates[h] = flt.initialise(
                    z, bearing.ownship, bearing.time_s, with_covariance=True
                )
            except ValueError:
                self._eliminate(h, failed=True)
                if not self.alive:
                    raise
            self.bearings_used[h], self.sigmas_used[h] = z, sigma
        self._turn(axis_rad)
        self.bearings = 1
        return self._output(False)

    def step(self, bearing: ConeBearing) -> PairEstimate:
        """Score, then update, each hypothesis with one conical bearing; resolve when the
        resolution rule's two conditions hold
        (:func:`~ppf_tma.core.ambiguity_rule.resolves`) (the loser is dropped at once).

        :param bearing: the bearing, stamped after the previous one (its sigma is widened
            here: :func:`~ppf_tma.core.cone_reading.read_cone`, with the sigma at each
            hypothesis's predicted cone angle until the axis has turned).
        :raises ValueError: when every live hypothesis's filter refuses it (the pair is then
            unchanged).
        """
        own = np.asarray(bearing.ownship, dtype=np.float64)
        time_s = bearing.time_s
        readings = {h: self._read(h, bearing) for h in self.alive}
        branch_readings = self._branch(readings, bearing)
        updated: dict[int, Estimate] = {}
        error: ValueError | None = None
        for h, reading in readings.items():
            flt = self.filters[h]
            assert flt is not None
            try:
                updated[h] = flt.step(
                    reading.bearing_rad,
                    own,
                    time_s,
                    sigma_rad=reading.sigma_rad,
                    with_covariance=True,
                )
            except ValueError as exc:
                error = error or exc
        if not updated:
            assert error is not None
            raise error
        for h, reading in readings.items():
            if h not in updated:
                self._eliminate(h, failed=True)
                continue
            self._estimates[h] = updated[h]
            self.sides[h], self.bearings_used[h] = reading.side, reading.bearing_rad
            self.sigmas_used[h] = reading.sigma_rad
            self.log_likelihoods[h] += reading.log_likelihood
        for h, branch_reading in branch_readings.items():
            self._step_branch(h, branch_reading, readings[h], bearing)
        self._turn(bearing.axis_rad)
        self.bearings += 1
        return self._output(self._maybe_resolve())

    def miss(self, ownship: FloatArray, time_s: float) -> PairEstimate:
        """A scan without a bearing: each hypothesis is predicted across it.

        :param ownship: the observer's state ``(4,)`` at the scan.
        :param time_s: the scan's time.
        """
        for h in self.alive:
            flt = self.filters[h]
            assert flt is not None
            self._estimates[h] = flt.step(
                0.0, ownship, time_s, with_covariance=True, detected=np.zeros(1, dtype=bool)
            )
            self.bearings_used[h] = self.sigmas_used[h] = math.nan
            branch = self.branches[h]
            if branch is not None:
                branch.estimate = branch.flt.step(
                    0.0, ownship, time_s, with_covariance=True, detected=np.zeros(1, dtype=bool)
                )
        return self._output(False)

    def initiate(
        self,
        cones_rad: Sequence[float],
        axes_rad: Sequence[float],
        times_s: Sequence[float],
        ownships: Sequence[FloatArray],
        sigmas_rad: Sequence[float],
        init_scans: int,
        detected: Sequence[bool] | None = None,
    ) -> Iterator[tuple[int, PairEstimate, bool]]:
        """Initiate both hypotheses from a window of conical bearings
        (:func:`ppf_tma.core.initiation.initiate`, each on its birth side's true bearings,
        with the widened sigmas): yields ``(w, estimate, rejected)`` after each scan ``w`` of
        the window, ``rejected`` when the leader's consensus rejected the bearing.  A bearing
        a window's step uses (not rejected, nor the one the prior was built on) is scored as
        in :meth:`step`.

        :param cones_rad: the window's cone angles.
        :param axes_rad: the axis's heading at each.
        :param times_s: their stamps, increasing.
        :param ownships: the observer's state at each ``(4,)``.
        :param sigmas_rad: their broadside sigmas.
        :param init_scans: ``init_scans``.
        :param detected: whether each scan has a bearing (None: all; a missed scan's cone
            angle is ignored, the hypotheses are predicted across it).
        :raises ValueError: when both hypotheses' filters refuse a bearing (the ones before
            were yielded).
        """
        seen = [True] * len(cones_rad) if detected is None else [bool(d) for d in detected]
        widened = [
            float(endfire_sigma(c, s)) if d else math.nan
            for c, s, d in zip(cones_rad, sigmas_rad, seen, strict=True)
        ]
        own = [np.asarray(o, dtype=np.float64) for o in ownships]
        windows: dict[int, Iterator[tuple[int, Estimate, InitiationDecision]]] = {}
        for h in self.alive:
            flt = self.filters[h]
            assert flt is not None
            bearings = true_bearing(np.asarray(cones_rad), np.asarray(axes_rad), self.sides[h])
            windows[h] = initiate(
                flt,
                np.where(seen, bearings, np.nan),
                list(times_s),
                own,
                init_scans,
                None if all(seen) else np.array(seen),
                sigmas_rad=[s if d else None for s, d in zip(widened, seen, strict=True)],
                with_covariance=True,
            )
        for w, (cone, axis) in enumerate(zip(cones_rad, axes_rad, strict=True)):
            rejected: dict[int, bool] = {}
            for h in list(windows):
                previous = self._estimates[h]
                flt = self.filters[h]
                assert flt is not None
                prior_own, prior_time = flt.ownship[0].copy(), flt.time_s
                try:
                    _, est, decision = next(windows[h])
                except ValueError:
                    del windows[h]
                    self._eliminate(h, failed=True)
                    if not windows:
                        raise
                    continue
                rejected[h] = bool(decision.rejected[0, w])
                used = seen[w] and not bool(decision.predicted_across[0, w])
                self.bearings_used[h] = (
                    float(true_bearing(cone, axis, self.sides[h])) if seen[w] else math.nan
                )
                self.sigmas_used[h] = widened[w]
                if w > 0 and previous is not None and used:
                    dt = float(times_s[w]) - prior_time
                    self.log_likelihoods[h] += self._cone_log_likelihood(
                        h, previous, prior_own, own[w], dt, cone, axis, widened[w]
                    )
                self._estimates[h] = est
            if seen[w]:
                self._turn(axis)
                self.bearings += 1
            out = self._output(self._maybe_resolve())
            yield w, out, rejected.get(out.leader, False)

    # -- the parts ------------------------------------------------------------------------

    def _read(self, h: int, bearing: ConeBearing) -> ConeReading:
        """Hypothesis *h*'s :func:`~ppf_tma.core.cone_reading.read_cone` of a cone angle: the
        broadside sigma widened at the measured cone angle for the candidates' likelihoods,
        and until the axis has turned at its predicted one for its filter's update
        (:func:`~ppf_tma.core.cone_reading.predicted_sigma`;
        :mod:`ppf_tma.core.cone_reading`, *Endfire*)."""
        flt, previous = self.filters[h], self._estimates[h]
        assert flt is not None and previous is not None
        return self._read_with(flt, previous, bearing)

    def _read_with(
        self, flt: BearingFilter, previous: Estimate, bearing: ConeBearing, side: int | None = None
    ) -> ConeReading:
        """:meth:`_read` by the filter *flt* from its estimate *previous* (*side*: the
        candidate on that side, :func:`~ppf_tma.core.cone_reading.read_cone`)."""
        cone_rad, axis_rad, sigma_rad = bearing.cone_rad, bearing.axis_rad, bearing.sigma_rad
        dt = check_interval(bearing.time_s - flt.time_s)
        predicted, variance = bearing_prediction(
            previous.state[0],
            self._covariance(previous),
            flt.ownship[0],
            np.asarray(bearing.ownship, dtype=np.float64),
            dt,
            flt.config.process_noise,
        )
        return read_cone(
            cone_rad,
            axis_rad,
            float(predicted),
            float(variance),
            float(endfire_sigma(cone_rad, sigma_rad)),
            flt.config.likelihood_model,
            predicted_sigma(float(predicted), axis_rad, sigma_rad) if self._straight else None,
            side,
        )

    def _branch(
        self, readings: dict[int, ConeReading], bearing: ConeBearing
    ) -> dict[int, ConeReading]:
        """Before the hypotheses' updates: open a crossing branch for each hypothesis whose
        reading is a crossing once the axis has turned (or open it again when the branch it
        has trails), and read the cone angle for every branch (module doc, *Endfire
        crossings*): a branch sent to a side reads that side's candidate until its own
        prediction is on that side and no crossing, then reads freely."""
        out: dict[int, ConeReading] = {}
        for h, reading in readings.items():
            branch = self.branches[h]
            if not self._straight and reading.crossing and (branch is None or branch.lead < 0.0):
                flt, previous = self.filters[h], self._estimates[h]
                assert flt is not None and previous is not None
                branch = _Branch(copy.deepcopy(flt), previous, -reading.side)
                self.branches[h] = branch
                self.crossings[h] += 1
            if branch is None:
                continue
            free = self._read_with(branch.flt, branch.estimate, bearing)
            if branch.sent and free.side == branch.side and not free.crossing:
                branch.sent = False
            out[h] = (
                self._read_with(branch.flt, branch.estimate, bearing, branch.side)
                if branch.sent
                else free
            )
        return out

    def _step_branch(
        self, h: int, reading: ConeReading, main: ConeReading, bearing: ConeBearing
    ) -> None:
        """Update hypothesis *h*'s branch with its *reading* (*main*: the hypothesis's own)
        and settle it (module doc, *Endfire crossings*): when it leads by
        :data:`~ppf_tma.core.ambiguity_rule.LEADER_HYSTERESIS_NATS` the two change places
        (the hypothesis's log-likelihood becomes the branch's history's); the one that
        trails is dropped when it trails by ``threshold_nats`` or the branch has lived
        :data:`BRANCH_SCANS` scans."""
        branch = self.branches[h]
        if branch is None or self.filters[h] is None:
            self.branches[h] = None
            return
        try:
            branch.estimate = branch.flt.step(
                reading.bearing_rad,
                np.asarray(bearing.ownship, dtype=np.float64),
                bearing.time_s,
                sigma_rad=reading.sigma_rad,
                with_covariance=True,
            )
        except ValueError:
            self.branches[h] = None
            return
        branch.lead += reading.log_likelihood - main.log_likelihood
        branch.scans += 1
        branch.bearing_rad, branch.sigma_rad = reading.bearing_rad, reading.sigma_rad
        estimate = self._estimates[h]
        assert estimate is not None
        side = int(side_of(reading.bearing_rad, bearing.axis_rad))
        if branch.lead >= LEADER_HYSTERESIS_NATS:
            flt = self.filters[h]
            assert flt is not None
            self.filters[h], branch.flt = branch.flt, flt
            self._estimates[h], branch.estimate = branch.estimate, estimate
            self.sides[h], branch.side = side, self.sides[h]
            self.bearings_used[h], branch.bearing_rad = branch.bearing_rad, main.bearing_rad
            self.sigmas_used[h], branch.sigma_rad = branch.sigma_rad, main.sigma_rad
            self.log_likelihoods[h] += branch.lead
            branch.lead, branch.sent = -branch.lead, False
            self.switches[h] += 1
        if branch.scans >= BRANCH_SCANS or branch.lead <= -self.config.threshold_nats:
            self.branches[h] = None

    def _cone_log_likelihood(
        self,
        h: int,
        previous: Estimate,
        ownship_prev: FloatArray,
        ownship_now: FloatArray,
        dt_s: float,
        cone_rad: float,
        axis_rad: float,
        sigma_rad: float,
    ) -> float:
        """The predictive log-likelihood of a cone angle under hypothesis *h* from its
        estimate *previous* (the initiation window's scoring; *sigma_rad* the widened sigma,
        as in :meth:`_read`)."""
        flt = self.filters[h]
        assert flt is not None
        predicted, variance = bearing_prediction(
            previous.state[0],
            self._covariance(previous),
            ownship_prev,
            ownship_now,
            check_interval(dt_s),
            flt.config.process_noise,
        )
        reading = read_cone(
            cone_rad,
            axis_rad,
            float(predicted),
            float(variance),
            sigma_rad,
            flt.config.likelihood_model,
        )
        return reading.log_likelihood

    @staticmethod
    def _covariance(estimate: Estimate) -> FloatArray:
        assert estimate.covariance is not None, "the pair's filters give covariances"
        return np.asarray(estimate.covariance[0], dtype=np.float64)

    def _turn(self, axis_rad: float) -> None:
        """Follow the axis's unwrapped heading and its span."""
        if math.isfinite(self._axis_last):
            self._axis_unwrapped += float(wrap_angle(axis_rad - self._axis_last))
            self._axis_low = min(self._axis_low, self._axis_unwrapped)
            self._axis_high = max(self._axis_high, self._axis_unwrapped)
        self._axis_last = float(axis_rad)

    def _eliminate(self, h: int, failed: bool = False) -> None:
        """Drop hypothesis *h* (and free its filter); one whose filter *failed* has no
        likelihood left."""
        self.filters[h] = None
        self._estimates[h] = None
        self.branches[h] = None
        if failed:
            self.log_likelihoods[h] = -math.inf

    def _maybe_resolve(self) -> bool:
        """Resolve when :func:`~ppf_tma.core.ambiguity_rule.resolves` says so, and drop the
        loser; else follow the more likely side
        (:func:`~ppf_tma.core.ambiguity_rule.next_leader`).  Whether it resolved."""
        if self.resolved:
            return False
        turned = self.turn_rad >= self.config.min_turn_rad
        ratio = self.log_ratio
        self._leader = next_leader(self._leader, ratio, turned)
        if not resolves(ratio, self.turn_rad, self.config, self.merged):
            return False
        self.winner = 0 if ratio > 0.0 else 1
        self.resolved, self.resolved_after = True, self.bearings
        loser = 1 - self.winner
        if self.filters[loser] is not None:
            self._eliminate(loser)
        return True

    def _output(self, just_resolved: bool) -> PairEstimate:
        leader = self.leader
        estimate = self._estimates[leader]
        assert estimate is not None
        return PairEstimate(
            leader=leader,
            estimate=estimate,
            bearing_rad=self.bearings_used[leader],
            sigma_rad=self.sigmas_used[leader],
            side=self.sides[leader],
            mirror=self._estimates[1 - leader],
            resolved=self.resolved,
            log_ratio=self.log_ratio,
            turn_rad=self.turn_rad,
            just_resolved=just_resolved,
            merged=self.merged,
        )
