"""The batch maximum-likelihood TMA estimator ``mle`` (Nardone, Lindgren and Gong, IEEE Trans.
AC 29(9), 1984), made steppable: after every scan, Levenberg-Marquardt over the bearing
history (:mod:`~ppf_tma.core.filters.mle_solver` over the cost of
:mod:`~ppf_tma.core.filters.mle_cost`) gives the state of a constant-velocity target that
best explains every bearing so far.

* **Unknown.** The absolute target state ``[X, VX, Y, VY]`` at the latest scan (the filter
  receives the absolute ownship state at every scan; it reports the relative state
  ``target - ownship`` like every other filter).
* **Cost.** The robust loss of every bearing in the window (``config.likelihood``:
  ``gaussian``, ``student-t`` with ``likelihood_nu``, ``huber`` with ``huber_c``) plus the
  prior of eq. (13) split into a range prior at the first scan, a velocity prior and the first
  bearing as an ordinary bearing: a MAP estimate, the one the CRLB recursion (which starts from
  ``P_1``) bounds.
* **Starts.** The previous solution moved to the new scan (a warm start, up to
  ``mle.iterations`` Levenberg-Marquardt iterations) and ``mle.restarts`` fresh starts along
  the new bearing across the prior's range interval
  (:func:`~ppf_tma.core.filters.rpekf.range_interval`), target at rest, with half the
  iterations (they only have to show that their basin is lower: a winner that has not converged
  is polished at the next scan as the warm start); a restart that comes within 3 standard
  deviations of the warm start (:data:`~ppf_tma.core.filters.mle_solver.MERGE_DISTANCE`) is in
  its basin and stops.  The lowest cost wins.
* **Window.** At most ``mle.window_scans`` scans ``W`` and ``mle.window_s`` seconds stay in
  the problem; when it overflows, the oldest are folded at once, in a block
  (:func:`~ppf_tma.core.filters.mle_history.fold_count`: ``W // 16`` scans, or the scans
  that leave room for ``window_s / 16`` seconds).  A scan is folded into a Gaussian
  prior on the state (marginalisation, linearised at the current estimate, its IRLS weight at
  that estimate): the prior's information is the dropped terms' Gauss-Newton Hessian, its mean
  the current estimate minus that Hessian's inverse times their gradient.  Inside the window
  the target moves at exactly constant velocity on each leg; ``mle.fold_noise`` ``q`` (1e-9;
  0: ``process_noise``) only ages what was folded: when the window's start moves by ``T``, the
  folded Gaussian at the start is predicted with ``Q(T)`` as a Kalman prediction would (the
  leg changes handle manoeuvres: with the filters' 5e-5 a 1 Hz track forgot its folded
  scans within the hour).  With fewer scans than the window (the paper's 49) it plays no
  role.  The fold's Fisher side takes the sandwich's information, as the window's does.  The
  history's arrays grow by doubling (amortised O(1) appends,
  :class:`~ppf_tma.core.filters.mle_history.HistoryBuffer`).
* **Restarts** run on a run's scan when ``mle.restart_s`` has passed since its last scan that
  had them (every scan at 40 s; every 30 s of a 1 Hz sonar) until it has converged, and when
  ``mle.restart_converged_s`` has passed once it has: its range standard deviation (the
  covariance along the line of sight) below :data:`RESTART_RANGE_RATIO` of the range, and no
  step in the last :data:`RESTART_SETTLE_S` that left its basin (a solution more than
  :data:`~ppf_tma.core.filters.mle_solver.MERGE_DISTANCE` standard deviations from its warm
  start: a restart that won, a leg change, a spurious bearing that moved a young track near
  the ownship, whose small range looks resolved).  Restarts look for a lower basin of the
  cost while the bearings leave the range open; once they fix it the warm start sits in the
  basin the restarts would find (docs/benchmarks.md: issue 19's study and
  ``benchmarks/mle_legs.py``, lost, RMS and NEES the same within their intervals; at a fifth
  of the range a paper cell's RMS rose from 0.98 to 1.25 times its bound).  Each run keeps its
  own schedule, so its numbers do not depend on its batch.  The first restarts come
  ``schedule_phase * mle.restart_s`` sooner than ``mle.restart_s`` after the first scan, as
  the first leg test does (:attr:`~ppf_tma.core.filters.base.BearingFilter.schedule_phase`;
  0 unless a tracker sets it: the contacts it initiates together then spread that work).
* **Legs** (``config.legs``, :mod:`~ppf_tma.core.filters.mle_legs`; the steps in
  :mod:`~ppf_tma.core.filters.mle_leg_steps`): after the solve, when a test is due
  (:class:`~ppf_tma.core.manoeuvre.LegRecord`), the score statistic of a velocity change at every
  candidate scan of the current leg, under the test's own loss (``legs.test_nu``,
  :func:`~ppf_tma.core.filters.mle_legs.leg_test`); when its largest exceeds ``legs.threshold`` the
  two-leg model is fitted over the leg (an alarm the ratio did not confirm at the last test, which
  repeats at this one with a bearing more, climbs from that search's best change instead of the
  coarse grid: :func:`~ppf_tma.core.filters.mle_leg_search.best_two_leg`'s ``hint``), and when its
  likelihood ratio exceeds the threshold too the change is accepted: the run's state is the two-leg
  fit's (under the filter's loss), the old leg is folded into the new leg's prior (the position
  where the old leg ended, the velocity prior of a new track), the range prior no longer applies,
  and the leg index grows by one.  The change is fitted again, the fold re-linearised, when the new
  leg has doubled its bearings (three times, while the change is in the window; a fold meanwhile
  folds the previous leg's dropped scans into its own priors:
  :meth:`MaximumLikelihoodFilter._fold_previous`, :mod:`~ppf_tma.core.filters.mle_segments`); at a
  refit whose two legs no longer beat one leg over both by the threshold
  (:func:`~ppf_tma.core.filters.mle_legs.revisit_ratio`) the change is withdrawn instead: the run
  is back on its previous leg (its start, range prior and priors, the one-leg fit's state) and the
  leg index falls by one (:meth:`~ppf_tma.core.manoeuvre.LegRecord.withdraw`).  A change
  the test finds while the last one may still be fitted again (its refits left, the change in the
  window) fits that one again instead, over both legs at every candidate
  (:meth:`~ppf_tma.core.filters.mle_leg_steps.LegSteps._moves`): it moves to the lowest cost, its
  old leg is folded again there, and no leg is added at that scan; a leg is added when the test
  still fires once the last change can no longer be fitted again (issue 19's study, the -85 deg
  geometry: changes accepted after the ownship's next turn began were put 10-15 scans before the
  target's, and the test then added a second, wrong, leg in half the runs).
* **Covariance.** ``mle.covariance`` ``sandwich`` (default): the Fisher information at the
  solution with one bearing's information ``E[psi']^2 / E[psi^2]``, the loss's score moments
  over the window's residuals (:func:`~ppf_tma.core.filters.mle_cost.score_moments`: the
  M-estimate's sandwich covariance, honest when the noise is not the loss's likelihood);
  ``fisher``: each present bearing ``I H H^T`` with ``I = 1 / sigma^2`` (Gaussian),
  ``(nu + 1) / ((nu + 3) sigma^2)`` (Student-t) or ``P(|u| <= c) / sigma^2`` under Huber's
  density.  Plus the prior's and the folded scans' (the latter with the model's ``I``).  After
  a leg change the old leg's share is that of the two-leg model with the change time a
  nuisance parameter (:func:`~ppf_tma.core.filters.mle_two_leg.junction_information`, eq. (J)
  of :mod:`~ppf_tma.core.filters.mle_legs`): the estimates condition on the fitted change
  time, the covariance does not.
* **Missed scans** add no term; a run without a bearing keeps its solution, moved to the scan
  (the constant-velocity prediction).  A step that fails (no start with a finite cost, a
  non-finite estimate, a covariance that is not positive definite) raises ``ValueError`` naming
  the runs and leaves the filter unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import BoolArray, FloatArray
from ppf_tma.core.filters.base import BearingFilter, Scan
from ppf_tma.core.filters.config import FilterConfig
from ppf_tma.core.filters.kalman_common import require
from ppf_tma.core.filters.mle_cost import (
    GaussianPrior,
    Window,
    covariance_information,
    evaluate,
)
from ppf_tma.core.filters.mle_history import (
    History,
    age_information,
    fold_count,
    leg_fit_rows,
    move_prior,
    transition,
    window_bytes,
)
from ppf_tma.core.filters.mle_leg_search import FitSettings
from ppf_tma.core.filters.mle_leg_steps import LegFit, LegSteps
from ppf_tma.core.filters.mle_segments import Legs
from ppf_tma.core.filters.mle_solver import (
    MERGE_DISTANCE,
    WARM_STEP_SIGMAS,
    levenberg_marquardt,
    spd_inverse,
    spd_solve,
)
from ppf_tma.core.filters.mle_window import restart_starts, solver_window
from ppf_tma.core.filters.moments import Estimate
from ppf_tma.core.filters.rpekf import bank_ranges, range_interval
from ppf_tma.core.models import STATE_DIM, process_noise_cov, propagate_cv
from ppf_tma.core.noise import StudentT

LEG_FIT_ITERATIONS_FACTOR = 2
"""A two-leg fit gets this many times ``mle.iterations`` Levenberg-Marquardt iterations."""
RESTART_RANGE_RATIO = 0.1
"""A run whose range standard deviation is below this fraction of its range has resolved its
range: its restarts wait ``mle.restart_converged_s`` (:meth:`MaximumLikelihoodFilter.\
_restarts_due`)."""
RESTART_SETTLE_S = 120.0
"""A run whose step left its basin (:meth:`MaximumLikelihoodFilter._jumped`) restarts every
``mle.restart_s`` for this long, resolved or not: a spurious bearing can move a young track
to a basin near the ownship, whose small range looks resolved (the paper scenario, 5 %
spurious bearings, seed 1 run 334, scan 25: the restarts of the next scan found the right
basin again)."""


class MaximumLikelihoodFilter(BearingFilter):
    """Batch ML (MAP) estimator over the bearing history, vectorised over runs (module
    docstring).

    :param config: filter configuration (``mle``, ``likelihood``, ``likelihood_nu``,
        ``huber_c``, ``prior``, ``range_bank``'s interval, ``process_noise``; ``particles``
        and ``ppf`` ignored).
    :param rng: one generator or one per run (never drawn from).
    :ivar last_iterations: Levenberg-Marquardt iterations of the last step's longest solve.
    :ivar last_residuals: bearing residuals the last step evaluated (its work).
    """

    name = "mle"
    particle_count = 0

    def __init__(
        self, config: FilterConfig, rng: np.random.Generator | Sequence[np.random.Generator]
    ) -> None:
        super().__init__(config, rng)
        cfg = self.config
        self.loss = cfg.likelihood_model
        r_min, r_max = range_interval(cfg.prior, cfg.range_bank)
        self.restart_ranges = (
            bank_ranges(r_min, r_max, cfg.mle.restarts)[0] if cfg.mle.restarts else np.zeros(0)
        )
        self._fold_noise = cfg.mle.fold_noise or cfg.process_noise
        self._fit_settings = FitSettings(
            self.loss,
            cfg.prior.velocity_sigma_mps,
            LEG_FIT_ITERATIONS_FACTOR * cfg.mle.iterations,
            leg_fit_rows(self.runs, cfg.mle.restarts),
            math.radians(cfg.legs.turn_rate_deg_s),
            StudentT(cfg.legs.test_nu) if cfg.legs.test_nu > 0.0 else None,
        )
        self._leg_steps = LegSteps(
            cfg, self.runs, self.name, self._fit_settings, self.restart_ranges
        )
        self.last_iterations = 0
        self.last_residuals = 0
        self._history: History | None = None
        self._state: FloatArray = np.zeros((self.runs, STATE_DIM))
        self._cov: FloatArray = np.zeros((self.runs, STATE_DIM, STATE_DIM))
        self._prior: GaussianPrior | None = None
        self._fisher_prior: GaussianPrior | None = None
        self._legs = Legs.first(self.runs, 0.0)
        self._last_restart_s: FloatArray = np.full(self.runs, math.nan)
        self._last_jump_s: FloatArray = np.full(self.runs, -math.inf)

    @classmethod
    def memory_bytes(cls, config: FilterConfig, runs: int = 1) -> int:
        """Peak bytes (see :meth:`BearingFilter.memory_bytes`) once the window is full
        (:func:`~ppf_tma.core.filters.mle_history.window_bytes`).

        :param config: the filter's configuration (``mle.window_scans``, ``mle.restarts``,
            ``legs``).
        :param runs: runs ``R``.
        """
        mle = config.mle
        return window_bytes(mle.window_scans, mle.restarts, runs, config.legs.enabled)

    @property
    def particles(self) -> FloatArray:
        """No particles: ``(R, 0, 4)``."""
        return np.zeros((self.runs, 0, STATE_DIM))

    @property
    def window_scans(self) -> int:
        """Scans in the window now."""
        return 0 if self._history is None else self._history.scans

    @property
    def target_state(self) -> FloatArray:
        """The absolute target state ``[X, VX, Y, VY]`` at the last scan ``(R, 4)`` (a copy)."""
        return self._state.copy()

    # -- public steps -----------------------------------------------------------------------

    def _initialise(
        self, bearing_rad: FloatArray, ownship: FloatArray, time_s: float, with_covariance: bool
    ) -> Estimate:
        """Start from the first bearing: the MAP is the prior's mean (range ``R̄`` along the
        bearing, target at rest), its covariance ``P_1`` of eq. (13) (with the likelihood's
        bearing information); *with_covariance* is accepted for the contract: the covariance
        is always given.
        """
        z, own, t = bearing_rad, ownship, time_s
        prior = self.config.prior
        history = History.empty(self.runs, t).append(
            t, prior.bearing_sigma_rad, z, own, np.ones(self.runs, dtype=bool)
        )
        start = np.zeros((self.runs, STATE_DIM))
        start[:, 0] = own[:, 0] + prior.range_m * np.sin(z)
        start[:, 2] = own[:, 2] + prior.range_m * np.cos(z)
        legs = Legs.first(self.runs, t)
        window = self._window(history, t, None, None, legs)
        solution = levenberg_marquardt(window, self.loss, start, self.config.mle.iterations)
        cov = self._covariance(window, solution.states, None, np.arange(self.runs))
        self._commit(history, solution.states, cov, None, None, legs, own, t)
        phase = self.schedule_phase
        self.leg_record.start(t, phase)
        self._leg_steps.reset(phase)
        self._last_restart_s = np.full(self.runs, t - phase * self.config.mle.restart_s)
        self._last_jump_s = np.full(self.runs, -math.inf)
        self.scans = 1
        self.last_iterations, self.last_residuals = solution.iterations, solution.residuals
        return self._estimate()

    def _step(self, scan: Scan, with_covariance: bool) -> Estimate:
        """Add the scan to the history, fold what leaves the window, solve again; the runs
        without a bearing keep their solution, moved to the scan's time (*with_covariance*
        is accepted for the contract: the covariance is always given).

        :raises ValueError: when a run has no start of finite cost, a non-finite solution or
            a covariance that is not positive definite (the filter is then unchanged).
        """
        if self._history is None:
            raise RuntimeError("call initialise() with the first bearing before step()")
        mask, z, own = scan.detected, scan.bearing_rad, scan.ownship
        sigma, t, dt = scan.sigma_rad, scan.time_s, scan.dt_s
        seen = np.ones(self.runs, dtype=bool) if mask is None else mask
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            # absurd input (an ownship 1e200 m away) overflows: the checks below raise
            history = self._history.append(t, sigma, z, own, seen)
            warm = propagate_cv(self._state, dt)
            prior = None if self._prior is None else move_prior(self._prior, dt)
            fisher = None if self._fisher_prior is None else move_prior(self._fisher_prior, dt)
            legs = self._legs.moved(dt)
            count = fold_count(history.times_s, t, self.config.mle)
            if count:
                previous = self._fold_previous(history, count, legs, t)
                history, prior, fisher = self._fold(history, count, warm, prior, fisher, t)
                legs = legs.folded_from(history.start_time_s, previous)
            restart = self._restarts_due(t)
            solved = self._solve(history, warm, prior, t, seen, own, restart)
            states, cost_ok, iterations, residuals = solved
            require(cost_ok, self.name, "no start with a finite cost")
            due = self.leg_record.due(t)
            revised = accepted = withdrawn = None
            if due:
                fit, revised, withdrawn = self._leg_steps.refit(
                    history, LegFit(states, prior, fisher, legs), t, seen
                )
                fit, accepted, moved = self._leg_steps.changes(history, fit, t, seen, warm)
                if moved is not None:
                    revised = moved if revised is None else np.union1d(revised, moved)
                states, prior, fisher, legs = fit.states, fit.prior, fit.fisher, fit.legs
            window = self._window(history, t, prior, None, legs)
            cov = self._covariance(window, states, fisher, np.arange(self.runs))
            cov = self._leg_steps.mixture_covariance(
                history, LegFit(states, prior, fisher, legs), t, cov
            )
            jumped = self._jumped(warm, states, dt)
        self._commit(history, states, cov, prior, fisher, legs, own, t)
        self._leg_steps.commit_mixture()
        self._last_restart_s[restart] = t
        self._last_jump_s[jumped] = t
        if due:
            self._leg_steps.commit()
            self.leg_record.tested(t)
        if withdrawn is not None:
            self.leg_record.withdraw(withdrawn, legs.start_s[withdrawn], t)
        if revised is not None:
            self.leg_record.revise(revised, legs.start_s[revised], t)
        if accepted is not None:
            self.leg_record.accept(accepted, legs.start_s[accepted], t)
        self.scans += 1
        self.last_iterations, self.last_residuals = iterations, residuals
        return self._estimate()

    # -- the parts of a step ----------------------------------------------------------------

    def _window(
        self,
        history: History,
        t_ref: float,
        prior: GaussianPrior | None,
        rows: npt.NDArray[np.intp] | None,
        legs: Legs | None = None,
    ) -> Window:
        """The solver's view of the history at reference time ``t_ref``
        (:func:`~ppf_tma.core.filters.mle_window.solver_window`; ``legs``, default: the
        filter's)."""
        legs = self._legs if legs is None else legs
        return solver_window(history, t_ref, prior, rows, legs, self.config.prior)

    def _solve(
        self,
        history: History,
        warm: FloatArray,
        prior: GaussianPrior | None,
        t_ref: float,
        detected: BoolArray,
        own: FloatArray,
        restart: BoolArray | None = None,
    ) -> tuple[FloatArray, BoolArray, int, int]:
        """Levenberg-Marquardt from the warm start and, for the runs of ``restart`` (None:
        every run), the restarts of the detected runs; the others keep the warm start.
        Returns the states, whether each run found a solution of finite cost, the
        iterations and the residuals evaluated."""
        states = warm.copy()
        runs = np.flatnonzero(detected)
        if runs.size == 0:
            return states, np.ones(self.runs, dtype=bool), 0, 0
        fresh = self.restart_ranges.shape[0]
        again = np.ones(runs.size, dtype=bool) if restart is None else restart[runs]
        counts = 1 + fresh * again
        rows = np.repeat(runs, counts)
        first = np.cumsum(counts) - counts  # every run's warm start
        starts = np.zeros((rows.size, STATE_DIM))
        starts[first] = warm[runs]
        limits = np.full(rows.size, max(1, self.config.mle.iterations // 2))
        limits[first] = self.config.mle.iterations
        with_restarts = np.flatnonzero(again)
        if with_restarts.size and fresh:
            at = (first[with_restarts, None] + 1 + np.arange(fresh)).reshape(-1)
            these = runs[with_restarts]
            starts[at] = restart_starts(
                own[these, 0],
                own[these, 2],
                history.sin_z[these, -1],
                history.cos_z[these, -1],
                self.restart_ranges,
            ).reshape(-1, STATE_DIM)
        window = self._window(history, t_ref, prior, rows)
        leaders = np.repeat(first, counts)
        solution = levenberg_marquardt(
            window, self.loss, starts, limits, leaders, step_sigmas=WARM_STEP_SIGMAS
        )
        # each run's costs in a (runs, 1 + restarts) table, inf where it had no restart
        cost = np.full((runs.size, 1 + fresh), np.inf)
        slot = np.arange(rows.size) - leaders
        cost[np.repeat(np.arange(runs.size), counts), slot] = solution.cost
        best = np.argmin(cost, axis=1)  # the first of equal costs: the warm start
        states[runs] = solution.states[first + best]
        feasible = np.ones(self.runs, dtype=bool)
        feasible[runs] = np.isfinite(cost[np.arange(runs.size), best])
        return states, feasible, solution.iterations, solution.residuals

    def _restarts_due(self, t: float) -> BoolArray:
        """The runs whose restarts are due at ``t`` (``(R,)``): ``mle.restart_s`` has passed
        since their last scan with restarts, or ``mle.restart_converged_s`` for a run that has
        converged: its range resolved (:meth:`_range_resolved`) and its solution in the same
        basin for :data:`RESTART_SETTLE_S` (:meth:`_jumped`)."""
        options = self.config.mle
        since = t - self._last_restart_s
        due = ~(since < options.restart_s)
        if options.restart_converged_s > options.restart_s:
            settled = ~(t - self._last_jump_s < RESTART_SETTLE_S) & self._range_resolved()
            due &= ~(since < options.restart_converged_s) | ~settled
        return due

    def _jumped(self, warm: FloatArray, states: FloatArray, dt: float) -> BoolArray:
        """The runs whose step left the warm start's basin ``(R,)``: its solution (a restart's,
        a leg change's) is more than :data:`~ppf_tma.core.filters.mle_solver.MERGE_DISTANCE`
        standard deviations (of the last covariance moved to the scan) from the warm start (a
        bearing moves it by 0.02-0.1)."""
        cov = transition(dt) @ self._cov @ transition(dt).T
        gap = states - warm
        step, ok = spd_solve(cov, gap)
        return np.asarray(ok & (np.add.reduce(gap * step, axis=-1) > MERGE_DISTANCE**2))

    def _range_resolved(self) -> BoolArray:
        """The runs whose last solution's range standard deviation (the covariance along the
        line of sight) is below :data:`RESTART_RANGE_RATIO` of the range ``(R,)``."""
        x, y = self._state[:, 0] - self.ownship[:, 0], self._state[:, 2] - self.ownship[:, 2]
        cov = self._cov
        r2 = x * x + y * y
        var_r2 = x * x * cov[:, 0, 0] + 2.0 * x * y * cov[:, 0, 2] + y * y * cov[:, 2, 2]
        # sigma_r / r < ratio  <=>  var_r r^2 = (x, y) P (x, y)^T < ratio^2 r^4
        return np.asarray(var_r2 < RESTART_RANGE_RATIO**2 * r2 * r2)

    def _fold(
        self,
        history: History,
        count: int,
        at: FloatArray,
        prior: GaussianPrior | None,
        fisher: GaussianPrior | None,
        t_ref: float,
    ) -> tuple[History, GaussianPrior, GaussianPrior]:
        """Fold the ``count`` oldest scans (and the range prior with the first scan) into
        the Gaussian priors, linearised at ``at``, then age them with ``Q`` to the new
        window start.

        :returns: the shorter history, the cost-side prior and the Fisher-side prior.
        """
        window = self._window(history.head(count), t_ref, prior, None)
        terms = evaluate(window, self.loss, at)
        step, ok = spd_solve(terms.normal, terms.gradient)
        require(
            ok & np.isfinite(terms.cost) & np.isfinite(step).all(axis=1),
            self.name,
            "folding the oldest scans gave a singular or non-finite prior",
        )
        info = self._fisher_information(window, at, fisher)
        kept = history.drop(count)
        aged = self._age(
            np.concatenate([terms.normal, info]),
            kept.start_time_s - history.start_time_s,
            kept.start_time_s - t_ref,
        )
        runs = self.runs
        return kept, GaussianPrior(at - step, aged[:runs]), GaussianPrior(at, aged[runs:])

    def _fold_previous(
        self, history: History, count: int, legs: Legs, t_ref: float
    ) -> tuple[npt.NDArray[np.intp], GaussianPrior, GaussianPrior] | None:
        """The previous legs' priors of the runs whose last change may still be fitted again
        after folding the ``count`` oldest scans (:meth:`~ppf_tma.core.filters.mle_segments.\
Legs.to_fold`) with the previous leg's dropped scans (and the range prior with the first scan
        where the previous leg has it) folded in as :meth:`_fold` folds the current leg's,
        linearised at the previous leg's own state
        (:attr:`~ppf_tma.core.filters.mle_segments.Legs.previous_state`), then aged; a run whose
        fold is singular or not finite is left out (its refits end).

        :returns: the runs and their previous legs' cost-side and Fisher-side priors (None:
            no run).
        """
        runs = legs.to_fold(float(history.times_s[count]))
        if runs.size == 0:
            return None
        before = legs.previous()
        window = self._window(history.head(count), t_ref, before.previous_prior, runs, before)
        at = legs.previous_state[runs]
        terms = evaluate(window, self.loss, at)
        step, ok = spd_solve(terms.normal, terms.gradient)
        ok &= np.isfinite(terms.cost) & np.isfinite(step).all(axis=1)
        fisher = None if before.previous_fisher is None else before.previous_fisher.take(runs)
        info = self._fisher_information(window, at, fisher)
        ok &= np.isfinite(info).all(axis=(1, 2))
        if not ok.any():
            return None
        good = np.flatnonzero(ok)
        kept = history.drop(count)
        aged = self._age(
            np.concatenate([terms.normal[good], info[good]]),
            kept.start_time_s - history.start_time_s,
            kept.start_time_s - t_ref,
        )
        n, at = good.size, at[good]
        return runs[good], GaussianPrior(at - step[good], aged[:n]), GaussianPrior(at, aged[n:])

    def _age(self, information: FloatArray, aged_s: float, start_tau_s: float) -> FloatArray:
        """Informations ``(2 n, 4, 4)`` on the state at ``t_ref``, the cost side's then the
        Fisher side's, with the process noise ``Q(aged_s)`` added at the window's start
        (``start_tau_s = t_start - t_ref``): each covariance becomes ``P + N``,
        ``N = F(-start_tau) Q F(-start_tau)^T``.  The Fisher side is aged in information form,
        ``L - L (N^-1 + L)^-1 L`` (the matrix inversion lemma of ``(L^-1 + N)^-1``; ``L`` itself
        where ``Q`` is 0): after a leg change it may be singular (the new leg's prior informs
        three directions, :func:`~ppf_tma.core.filters.mle_two_leg.junction_information`), and
        the covariance form then loses every digit."""
        runs = information.shape[0] // 2
        cost_side, fisher_side = information[:runs], information[runs:]
        cov, ok = spd_inverse(cost_side)
        require(ok, self.name, "the folded prior is not positive definite")
        to_start = transition(-start_tau_s)
        noise = to_start @ process_noise_cov(aged_s, self._fold_noise) @ to_start.T
        aged, ok = spd_inverse(cov + noise)
        aged_fisher, ok_fisher = age_information(fisher_side, noise)
        require(ok & ok_fisher, self.name, "the aged prior is not positive definite")
        return np.concatenate([aged, aged_fisher])

    def _fisher_information(
        self, window: Window, states: FloatArray, fisher: GaussianPrior | None
    ) -> FloatArray:
        """The Fisher information at ``states`` for the covariance, with one bearing's
        information the sandwich's per-run ``E[psi']^2 / E[psi^2]`` of the window's residuals
        at ``states``, or the loss's (``mle.covariance``,
        :func:`~ppf_tma.core.filters.mle_cost.covariance_information`); the fold's Fisher side
        takes the same (folded with the loss's, a 1 Hz track's covariance was twice its
        errors')."""
        sandwich = self.config.mle.covariance == "sandwich"
        return covariance_information(window, self.loss, states, fisher, sandwich)

    def _covariance(
        self,
        window: Window,
        states: FloatArray,
        fisher: GaussianPrior | None,
        rows: npt.NDArray[np.intp],
    ) -> FloatArray:
        """Inverse Fisher information at ``states`` (checked)."""
        info = self._fisher_information(window, states, fisher)
        cov, ok = spd_inverse(info)
        good = ok & np.isfinite(states).all(axis=1)  # info PD: its inverse is PD
        require(good, self.name, "non-finite or non-PD covariance", rows)
        return cov

    def _commit(
        self,
        history: History,
        states: FloatArray,
        cov: FloatArray,
        prior: GaussianPrior | None,
        fisher: GaussianPrior | None,
        legs: Legs,
        own: FloatArray,
        t: float,
    ) -> None:
        self._history, self._state, self._cov = history, states, cov
        self._prior, self._fisher_prior = prior, fisher
        self._legs = legs
        self.ownship, self.time_s = own, t

    def _estimate(self) -> Estimate:
        relative = self._state - self.ownship
        return Estimate(
            state=relative,
            time_s=self.time_s,
            scans=self.scans,
            covariance=self._cov.copy(),
            map_state=relative.copy(),
        )


__all__ = ["History", "MaximumLikelihoodFilter", "move_prior"]
