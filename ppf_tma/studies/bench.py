"""``ppf-tma bench``: cost of one filter step against a plain-numpy bootstrap PF.

Our filters run on one run (``R = 1``), as in a tracker node: :meth:`initialise` once, then
:meth:`step` on each of the paper scenario's 48 scans.  The runners are interleaved repeat
by repeat (the order rotates, so none always runs first); each time is the median over the
repeats of the mean step time over the 48 steps, and each ratio the median over the repeats
of that repeat's ratio (robust to a shared machine's drift).  The PPF and the PF are timed without
and with the covariance output (``with_covariance=True``, what the tracker node asks for).

The yardstick, :class:`CarefulBootstrapPF`, is a bootstrap PF written in plain numpy as a
careful user would write it, so that a ratio below 1 says something.  What makes it honest:

- nothing is built per step that depends only on the interval: the per-axis Cholesky factor
  ``[[a, 0], [b, c]]`` of ``Q(T)`` is computed once per distinct ``T`` and cached, and there
  is no ``np.kron`` and no 4x4 product (the motion ``F`` is two fused in-place updates);
- the cloud is component-major ``(4, N)``, so each update is a contiguous pass, written in
  place into one preallocated temporary; the random numbers go into a reused buffer
  (``standard_normal(out=...)``), four normals a particle and one uniform a step, as ours;
- the likelihood is one ``arctan2``, a wrap of the residual to ``[-pi, pi)``, log-weights
  shifted by their maximum (no underflow to an all-zero weight vector), ``exp`` and a
  normalisation by the sum;
- the estimate is a BLAS matrix-vector product ``x @ w``;
- systematic resampling is a ``cumsum``, a ``searchsorted`` of the ``N`` sorted positions
  ``(u + m) / N`` (the grid ``m / N`` built once) and one ``np.take`` along the particles.

It does only what a bootstrap PF must: no input validation, no missed-detection mask, no
MAP particle and no covariance (our filters do all of these; the covariance is timed
separately).  Component-major arrays were measured a little faster than ``(N, 4)`` rows with
cached ``F`` and ``L`` matrices (``x @ F.T``, ``noise @ L.T``), so the yardstick uses them.

:class:`NaiveBootstrapPF` is the same filter as one first writes it from a textbook: ``(N,
4)`` rows, ``np.kron`` for ``F`` and ``Q`` and a Cholesky factorisation every step, matrix
products for the motion and the noise.  It is shown for comparison only; the ratios are
against the careful one.
"""

from __future__ import annotations

import math
import time
import tracemalloc
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.filters import make_filter
from ppf_tma.core.models import measure_bearings
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.scenario import Scenario


class Runner(Protocol):
    """What the bench times: a filter stepped over the scenario."""

    def initialise(self, z: float, own: FloatArray, t: float) -> object:
        """Start from the first bearing."""

    def step(self, z: float, own: FloatArray, t: float) -> object:
        """Process one bearing."""


def _prior_mean_and_factor(
    scenario: Scenario, z: float, own: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Mean and Cholesky factor of the prior of eq. (13) around the first bearing.

    :param scenario: supplies the prior.
    :param z: first bearing.
    :param own: ownship state ``[x, vx, y, vy]``.
    """
    p = scenario.prior
    s, c = math.sin(z), math.cos(z)
    mean = np.array([p.range_m * s, -own[1], p.range_m * c, -own[3]])
    cross = (p.range_m * p.bearing_sigma_rad) ** 2
    cov = np.diag(
        [
            p.range_sigma_m**2 * s * s + cross * c * c,
            p.velocity_sigma_mps**2,
            p.range_sigma_m**2 * c * c + cross * s * s,
            p.velocity_sigma_mps**2,
        ]
    )
    cov[0, 2] = cov[2, 0] = (p.range_sigma_m**2 - cross) * s * c
    return mean, np.linalg.cholesky(cov)


class _BootstrapPF:
    """What both plain-numpy bootstrap PFs hold: the particle count, the scenario (sigma, q,
    the prior), the generator and the last step's ownship state and time.

    :param particles: number of particles.
    :param scenario: supplies sigma, q and the prior.
    :param rng: generator.
    """

    def __init__(self, particles: int, scenario: Scenario, rng: np.random.Generator) -> None:
        self.particles = particles
        self.scenario = scenario
        self.process_noise = scenario.process_noise
        self.rng = rng
        self.ownship = np.zeros(4)
        self.time_s = 0.0


class CarefulBootstrapPF(_BootstrapPF):
    """A plain-numpy bootstrap PF as a careful user writes it (the benchmark's yardstick):
    particles as columns ``(4, N)``, buffers reused, ``Q``'s factor cached by ``dt``."""

    def __init__(self, particles: int, scenario: Scenario, rng: np.random.Generator) -> None:
        super().__init__(particles, scenario, rng)
        self.log_scale = -0.5 / scenario.bearing_sigma_rad**2
        self.states = np.zeros((4, particles))
        self.noise = np.empty((4, particles))
        self.tmp = np.empty((2, particles))
        self.grid = np.arange(particles) / particles
        self.factors: dict[float, tuple[float, float, float]] = {}

    def _factor(self, dt: float) -> tuple[float, float, float]:
        """``(a, b, c)`` of the per-axis Cholesky factor of ``Q(dt)``, cached by ``dt``."""
        abc = self.factors.get(dt)
        if abc is None:
            a = math.sqrt(self.process_noise * dt**3 / 3.0)
            b = self.process_noise * dt**2 / 2.0 / a
            abc = self.factors[dt] = (a, b, math.sqrt(self.process_noise * dt - b * b))
        return abc

    def initialise(self, z: float, own: FloatArray, t: float) -> FloatArray:
        """Sample the prior of eq. (13) around the first bearing."""
        mean, chol = _prior_mean_and_factor(self.scenario, z, own)
        self.rng.standard_normal(out=self.noise)
        self.states = mean[:, None] + chol @ self.noise
        self.ownship, self.time_s = own, t
        return mean

    def step(self, z: float, own: FloatArray, t: float) -> FloatArray:
        """Predict, weight, estimate, resample."""
        dt = t - self.time_s
        a, b, c = self._factor(dt)
        x, e, tmp = self.states, self.noise, self.tmp
        o = self.ownship
        u = own - np.array([o[0] + dt * o[1], o[1], o[2] + dt * o[3], o[3]])
        x[0::2] += np.multiply(x[1::2], dt, out=tmp)
        x -= u[:, None]
        self.rng.standard_normal(out=e)
        x[0::2] += np.multiply(e[0::2], a, out=tmp)
        x[1::2] += np.multiply(e[0::2], b, out=tmp)
        x[1::2] += np.multiply(e[1::2], c, out=tmp)
        err = np.arctan2(x[0], x[2])
        np.subtract(z + math.pi, err, out=err)
        np.mod(err, 2.0 * math.pi, out=err)
        err -= math.pi
        err *= err
        err *= self.log_scale
        err -= err.max()
        w = np.exp(err, out=err)
        w /= w.sum()
        estimate = x @ w
        cdf = np.cumsum(w)
        idx = np.searchsorted(cdf, self.rng.random() / self.particles + self.grid)
        np.minimum(idx, self.particles - 1, out=idx)
        self.states = np.take(x, idx, axis=1)
        self.ownship, self.time_s = own, t
        return estimate


class NaiveBootstrapPF(_BootstrapPF):
    """The same bootstrap PF as first written from a textbook (for comparison only):
    particles as rows ``(N, 4)``, matrices built at every step."""

    def __init__(self, particles: int, scenario: Scenario, rng: np.random.Generator) -> None:
        super().__init__(particles, scenario, rng)
        self.sigma_rad = scenario.bearing_sigma_rad
        self.states = np.zeros((particles, 4))

    def initialise(self, z: float, own: FloatArray, t: float) -> FloatArray:
        """Sample the prior of eq. (13) around the first bearing."""
        mean, chol = _prior_mean_and_factor(self.scenario, z, own)
        self.states = mean + self.rng.standard_normal((self.particles, 4)) @ chol.T
        self.ownship, self.time_s = own, t
        return mean

    def step(self, z: float, own: FloatArray, t: float) -> FloatArray:
        """Predict, weight, estimate, resample."""
        dt = t - self.time_s
        f = np.kron(np.eye(2), np.array([[1.0, dt], [0.0, 1.0]]))
        q = np.kron(
            np.eye(2), self.process_noise * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
        )
        u = own - f @ self.ownship
        noise = self.rng.standard_normal((self.particles, 4)) @ np.linalg.cholesky(q).T
        self.states = self.states @ f.T - u + noise
        err = (
            np.mod(z - np.arctan2(self.states[:, 0], self.states[:, 2]) + np.pi, 2 * np.pi) - np.pi
        )
        w = np.exp(-0.5 * (err / self.sigma_rad) ** 2)
        w /= w.sum()
        estimate = w @ self.states
        positions = (self.rng.random() + np.arange(self.particles)) / self.particles
        idx = np.minimum(np.searchsorted(np.cumsum(w), positions), self.particles - 1)
        self.states = self.states[idx]
        self.ownship, self.time_s = own, t
        return estimate


class _Ours:
    """One of our filters on one run, stepped with or without the covariance output."""

    def __init__(
        self,
        name: str,
        particles: int,
        scenario: Scenario,
        rng: np.random.Generator,
        with_covariance: bool,
    ) -> None:
        self.flt = make_filter(name, scenario.filter_config(particles), rng)
        self.with_covariance = with_covariance

    def initialise(self, z: float, own: FloatArray, t: float) -> object:
        return self.flt.initialise(z, own, t, with_covariance=self.with_covariance)

    def step(self, z: float, own: FloatArray, t: float) -> object:
        return self.flt.step(z, own, t, with_covariance=self.with_covariance)


RUNNERS = ("ppf", "pf", "ppf+cov", "pf+cov", "reference", "naive")
"""What the bench times: our filters without and with the covariance, the yardstick and the
naive reference."""


def _runner(name: str, particles: int, scenario: Scenario, seed: int) -> Runner:
    rng = np.random.default_rng(seed)
    if name == "reference":
        return CarefulBootstrapPF(particles, scenario, rng)
    if name == "naive":
        return NaiveBootstrapPF(particles, scenario, rng)
    filter_name, _, cov = name.partition("+")
    return _Ours(filter_name, particles, scenario, rng, with_covariance=bool(cov))


def _time_pass(flt: Runner, bearings: FloatArray, ownship: FloatArray, times: FloatArray) -> float:
    flt.initialise(float(bearings[0]), ownship[0], float(times[0]))
    start = time.perf_counter()
    for k in range(1, times.shape[0]):
        flt.step(float(bearings[k]), ownship[k], float(times[k]))
    return (time.perf_counter() - start) / (times.shape[0] - 1)


def _peak_bytes(run: Callable[..., object], *args: Any) -> int:
    """Peak traced allocation while ``run(*args)`` executes (the filter is built before)."""
    tracemalloc.start()
    try:
        run(*args)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def _interleaved_seconds(
    runners: dict[str, Runner],
    repeats: int,
    bearings: FloatArray,
    ownship: FloatArray,
    times: FloatArray,
) -> dict[str, FloatArray]:
    """Seconds per step of each runner in each repeat, the runners interleaved repeat by
    repeat (the order rotating).

    :param runners: the runners by name.
    :param repeats: timed passes per runner (after one warm-up pass each).
    :param bearings: the scenario's bearings.
    :param ownship: its ownship states.
    :param times: its scan times.
    :returns: ``(repeats,)`` per runner.
    """
    names = list(runners)
    samples: dict[str, list[float]] = {name: [] for name in names}
    for name in names:  # warm-up pass
        _time_pass(runners[name], bearings, ownship, times)
    for rep in range(repeats):
        order = names[rep % len(names) :] + names[: rep % len(names)]
        for name in order:
            samples[name].append(_time_pass(runners[name], bearings, ownship, times))
    return {name: np.array(v) for name, v in samples.items()}


def _bench_row(
    seconds: dict[str, FloatArray], peak: dict[str, int], particles: int
) -> dict[str, Any]:
    """One row of :func:`run_bench`: median ms per step, and each ratio as the median over
    the repeats of that repeat's ratio (the runners of a repeat ran back to back, so a
    ratio cancels most of a shared machine's drift).

    :param seconds: per runner, seconds per step in each repeat.
    :param peak: peak traced bytes per runner.
    :param particles: the particle count.
    """

    def ms(name: str) -> float:
        return 1e3 * float(np.median(seconds[name]))

    def ratio(name: str, to: str = "reference") -> float:
        return float(np.median(seconds[name] / seconds[to]))

    row: dict[str, Any] = {"particles": particles}
    for name in ("ppf", "pf"):
        row[f"{name}_ms"] = ms(name)
        row[f"{name}_ratio"] = ratio(name)
        row[f"{name}_cov_ms"] = ms(f"{name}+cov")
        row[f"{name}_cov_ratio"] = ratio(f"{name}+cov")
        # What the covariance output adds, as a share of the step without it.
        row[f"{name}_cov_share"] = ratio(f"{name}+cov", name) - 1.0
    row["reference_ms"] = ms("reference")
    row["naive_ms"] = ms("naive")
    row["naive_ratio"] = ratio("naive")
    for name in ("ppf", "pf", "reference", "naive"):
        row[f"{name}_peak_mib"] = peak[name] / 2**20
    return row


def run_bench(particles: Sequence[int], repeats: int, seed: int) -> list[dict[str, Any]]:
    """Time the PPF and the PF (without and with the covariance), the careful reference and
    the naive one at each particle count.

    :param particles: particle counts.
    :param repeats: timed passes over the scenario per runner.
    :param seed: seed of the bearings and the filters.
    :returns: one row per particle count.
    """
    scenario = load_scenario("paper")
    times = scenario.scan_times
    ownship = scenario.ownship.state(times)
    rel = scenario.relative_states(scenario.target_states())
    bearings = measure_bearings(rel, scenario.noise(), np.random.default_rng(seed))
    rows = []
    for n in particles:
        runners = {name: _runner(name, n, scenario, seed) for name in RUNNERS}
        seconds = _interleaved_seconds(runners, repeats, bearings, ownship, times)
        peak = {
            name: _peak_bytes(
                _time_pass, _runner(name, n, scenario, seed), bearings, ownship, times
            )
            for name in ("ppf", "pf", "reference", "naive")
        }
        rows.append(_bench_row(seconds, peak, n))
    return rows


def bench_table(rows: Sequence[dict[str, Any]]) -> str:
    """Markdown table of :func:`run_bench` rows: ms per step, ratios to the careful
    reference, the steps with the covariance output (and what it adds), peak memory."""
    lines = [
        "| N | PPF ms/step | PF ms/step | reference ms/step | naive ms/step | PPF / ref "
        "| PF / ref | naive / ref | PPF+cov ms (+%) | PF+cov ms (+%) "
        "| peak MiB PPF / PF / ref / naive |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['particles']} | {r['ppf_ms']:.3f} | {r['pf_ms']:.3f} | "
            f"{r['reference_ms']:.3f} | {r['naive_ms']:.3f} | {r['ppf_ratio']:.2f} | "
            f"{r['pf_ratio']:.2f} | {r['naive_ratio']:.2f} | "
            f"{r['ppf_cov_ms']:.3f} ({100 * r['ppf_cov_share']:+.0f}) | "
            f"{r['pf_cov_ms']:.3f} ({100 * r['pf_cov_share']:+.0f}) | "
            f"{r['ppf_peak_mib']:.1f} / {r['pf_peak_mib']:.1f} / "
            f"{r['reference_peak_mib']:.1f} / {r['naive_peak_mib']:.1f} |"
        )
    return "\n".join(lines)
