"""Property tests (hypothesis) of the Kalman filters' numerics: the batch-stable algebra,
angle wrapping, and covariances that stay symmetric positive definite over random
geometries."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from ppf_tma.core.filters import FilterConfig, PriorConfig, UKFOptions, make_filter
from ppf_tma.core.filters.ekf import ekf_update
from ppf_tma.core.filters.kalman_common import (
    REL_EIGEN_FLOOR,
    cholesky,
    dot,
    matmul,
    matvec,
    representable_covariance,
    wrap_innovation,
)
from ppf_tma.core.filters.ukf import sigma_weights
from ppf_tma.core.models import KNOT_MPS, bearing_residual

finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
matrices = hnp.arrays(np.float64, (3, 4, 4), elements=finite)
vectors = hnp.arrays(np.float64, (3, 4), elements=finite)
angles = st.floats(-50.0, 50.0, allow_nan=False)


@settings(max_examples=100, deadline=None)
@given(matrices, matrices, vectors)
def test_small_matrix_algebra_matches_numpy_and_is_batch_stable(
    a: np.ndarray, b: np.ndarray, v: np.ndarray
) -> None:
    scale = 1.0 + np.abs(a).max() * np.abs(b).max()
    np.testing.assert_allclose(matmul(a, b), a @ b, rtol=1e-12, atol=1e-12 * scale)
    np.testing.assert_allclose(
        matvec(a, v),
        np.einsum("rij,rj->ri", a, v),
        rtol=1e-12,
        atol=1e-12 * (1.0 + np.abs(a).max() * np.abs(v).max()),
    )
    np.testing.assert_allclose(dot(v, v), (v * v).sum(axis=1), rtol=1e-12)
    for r in range(3):
        assert np.array_equal(matmul(a[r : r + 1], b[r : r + 1])[0], matmul(a, b)[r])
        assert np.array_equal(matvec(a[r], v[r]), matvec(a, v)[r])


@settings(max_examples=100, deadline=None)
@given(hnp.arrays(np.float64, (5, 4, 4), elements=st.floats(-10.0, 10.0)))
def test_cholesky_matches_numpy_and_flags_non_positive_definite(m: np.ndarray) -> None:
    spd = m @ np.swapaxes(m, 1, 2) + 0.1 * np.eye(4)
    chol, ok = cholesky(spd)
    assert ok.all()
    np.testing.assert_allclose(chol, np.linalg.cholesky(spd), rtol=1e-8, atol=1e-10)
    indefinite = spd.copy()
    indefinite[:, 2, 2] = -1.0
    assert not cholesky(indefinite)[1].any()
    singular = np.zeros((1, 4, 4))
    assert not cholesky(singular)[1].any()


@settings(max_examples=100, deadline=None)
@given(
    hnp.arrays(np.float64, (4, 4), elements=st.floats(-1.0, 1.0)),
    st.floats(1e-3, 1e9),
    st.integers(0, 3),
)
def test_a_covariance_lost_to_rounding_is_floored_and_a_sound_one_kept_bit_for_bit(
    m: np.ndarray, scale: float, thin: int
) -> None:
    q, _ = np.linalg.qr(m + 4.0 * np.eye(4))
    sound = scale * (q @ np.diag([1.0, 2.0, 3.0, 4.0]) @ q.T)
    sound = 0.5 * (sound + sound.T)
    # one direction 1e-20 of the others: positive in exact arithmetic, lost in a double
    values = np.array([1.0, 2.0, 3.0, 4.0]) * 1e15
    values[thin] = 1e-5
    lost = q @ np.diag(values) @ q.T
    lost = 0.5 * (lost + lost.T)
    broken = np.full((4, 4), np.nan)
    out = representable_covariance(np.stack([sound, lost, broken]))
    assert np.array_equal(out[0], sound)  # untouched, bit for bit
    np.testing.assert_array_equal(out[1], out[1].T)
    eig = np.linalg.eigvalsh(out[1])
    assert eig.min() > 0.5 * REL_EIGEN_FLOOR * eig.max()
    np.testing.assert_allclose(eig.max(), values.max(), rtol=1e-9)
    assert np.isnan(out[2]).all()  # left for the caller's check to name


@settings(max_examples=300, deadline=None)
@given(angles)
def test_wrap_innovation_is_in_minus_pi_to_pi(a: float) -> None:
    w = float(wrap_innovation(np.array(a)))
    assert -math.pi < w <= math.pi
    assert math.isclose(math.remainder(w - a, 2.0 * math.pi), 0.0, abs_tol=1e-12)
    assert float(wrap_innovation(np.array(-math.pi))) == math.pi


@settings(max_examples=300, deadline=None)
@given(
    st.floats(10.0, 1e5),
    st.floats(-math.pi, math.pi),
    st.floats(-4 * math.pi, 4 * math.pi),
)
def test_ekf_innovation_is_the_wrapped_bearing_difference(r: float, b: float, z: float) -> None:
    mean = np.array([[r * math.sin(b), 1.0, r * math.cos(b), -1.0]])
    cov = np.eye(4)[None] * np.array([1e4, 1.0, 1e4, 1.0])[:, None]
    _, _, innovation, s = ekf_update(mean, cov, np.array([z]), 0.01)
    nu = float(innovation[0])
    # a half-turn at most; exactly at the boundary rounding decides between -pi and pi
    assert -math.pi <= nu <= math.pi
    assert math.isclose(math.remainder(nu - (z - b), 2.0 * math.pi), 0.0, abs_tol=1e-9)
    assert nu == float(bearing_residual(mean[0, 0], mean[0, 2], z))
    assert s[0] > 0.01**2


@settings(max_examples=100, deadline=None)
@given(st.floats(0.05, 3.0), st.floats(0.0, 4.0), st.floats(-3.9, 10.0))
def test_sigma_point_weights(alpha: float, beta: float, kappa: float) -> None:
    scale, mean_w, cov_w = sigma_weights(UKFOptions(alpha, beta, kappa))
    assert scale > 0.0
    assert math.isclose(mean_w.sum(), 1.0, rel_tol=1e-9, abs_tol=1e-9)
    assert math.isclose(cov_w.sum(), 2.0 - alpha**2 + beta, rel_tol=1e-9, abs_tol=1e-9)


@dataclass(frozen=True)
class Geometry:
    """A random encounter: target at ``range_m`` on ``bearing_rad`` moving at
    ``target_kn`` on ``target_course``; the ownship at ``own_kn`` on ``own_course`` turns to
    ``new_course`` at scan ``turn_scan``; the filters' prior range and its relative sigma;
    the bearing noise; the scan interval."""

    range_m: float
    bearing_rad: float
    target_kn: float
    target_course: float
    own_kn: float
    own_course: float
    turn_scan: int
    new_course: float
    prior_range_m: float
    prior_sigma_frac: float
    sigma_deg: float
    noise_seed: int
    dt_s: float

    def encounter(self, scans: int = 9) -> tuple[np.ndarray, np.ndarray]:
        """Ownship states ``(scans, 4)`` and noisy bearings ``(scans,)``."""
        tv = self.target_kn * KNOT_MPS
        target = np.array(
            [
                self.range_m * math.sin(self.bearing_rad),
                tv * math.sin(self.target_course),
                self.range_m * math.cos(self.bearing_rad),
                tv * math.cos(self.target_course),
            ]
        )
        own = np.zeros((scans, 4))
        course = self.own_course
        for k in range(scans):
            if k == self.turn_scan:
                course = self.new_course
            if k > 0:
                own[k, [0, 2]] = own[k - 1, [0, 2]] + self.dt_s * own[k - 1, [1, 3]]
            own[k, 1] = self.own_kn * KNOT_MPS * math.sin(course)
            own[k, 3] = self.own_kn * KNOT_MPS * math.cos(course)
        times = self.dt_s * np.arange(scans)
        rel = target + np.outer(times, [target[1], 0.0, target[3], 0.0]) - own
        noise = np.random.default_rng(self.noise_seed).standard_normal(scans)
        return own, np.arctan2(rel[:, 0], rel[:, 2]) + math.radians(self.sigma_deg) * noise


geometries = st.builds(
    Geometry,
    range_m=st.floats(1000.0, 40_000.0),
    bearing_rad=st.floats(-math.pi, math.pi),
    target_kn=st.floats(0.0, 20.0),
    target_course=st.floats(-math.pi, math.pi),
    own_kn=st.floats(0.0, 20.0),
    own_course=st.floats(-math.pi, math.pi),
    turn_scan=st.integers(1, 7),
    new_course=st.floats(-math.pi, math.pi),
    prior_range_m=st.floats(2000.0, 40_000.0),
    prior_sigma_frac=st.floats(0.05, 0.6),
    sigma_deg=st.floats(0.1, 5.0),
    noise_seed=st.integers(0, 2**32 - 1),
    dt_s=st.floats(5.0, 120.0),
)


CLOSING_DEAD_AHEAD = Geometry(
    range_m=1000.0, bearing_rad=0.0, target_kn=0.0, target_course=0.0, own_kn=9.0,
    own_course=0.0, turn_scan=4, new_course=0.0, prior_range_m=2000.0, prior_sigma_frac=0.6,
    sigma_deg=0.25, noise_seed=1, dt_s=53.0,
)  # fmt: skip
"""A random draw that failed CI: the ownship closes a contact 1 km dead ahead and passes it,
the bearing flips, mpekf holds ``1 / r`` at its floor and its Cartesian covariance (condition
~3e18) had an eigenvalue of -0.04."""


@pytest.mark.parametrize("name", ["ekf", "mpekf", "rpekf", "ukf", "imm"])
@settings(max_examples=40, deadline=None)
@given(g=geometries)
@example(g=CLOSING_DEAD_AHEAD)
def test_covariance_stays_symmetric_positive_definite(name: str, g: Geometry) -> None:
    """Over random geometries every covariance is exactly symmetric and positive definite,
    every number finite; the only other outcome allowed is a clear ValueError."""
    own, z = g.encounter()
    sigma = math.radians(g.sigma_deg)
    prior = PriorConfig(
        range_m=g.prior_range_m,
        range_sigma_m=g.prior_sigma_frac * g.prior_range_m,
        bearing_sigma_rad=sigma,
    )
    flt = make_filter(
        name, FilterConfig(bearing_sigma_rad=sigma, prior=prior), np.random.default_rng(0)
    )
    for k in range(z.shape[0]):
        try:
            if k == 0:
                est = flt.initialise(z[0], own[0])
            else:
                est = flt.step(z[k], own[k], k * g.dt_s)
        except ValueError as exc:
            assert name in str(exc) and "run(s) [0]" in str(exc)
            return
        cov = est.covariance
        assert cov is not None
        assert np.isfinite(est.state).all() and np.isfinite(cov).all()
        np.testing.assert_array_equal(cov, np.swapaxes(cov, 1, 2))
        assert np.linalg.eigvalsh(cov[0]).min() > 0.0
