"""The shared bearing likelihoods (``core/filters/likelihoods``) and their IRLS weights."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from ppf_tma.core.filters.likelihoods import (
    huber_log_likelihood,
    huber_weight,
    student_t_weight,
)

residuals = st.floats(-1e6, 1e6, allow_nan=False)


@given(residuals, st.floats(0.1, 10.0))
def test_huber_is_the_gaussian_inside_c_and_linear_beyond(u: float, c: float) -> None:
    value = float(huber_log_likelihood(np.array([u]), c)[0])
    if abs(u) <= c:
        assert np.isclose(value, -0.5 * u * u, rtol=1e-12, atol=1e-300)
    else:
        assert np.isclose(value, -c * abs(u) + 0.5 * c * c, rtol=1e-12)
    assert value <= 0.0


@given(residuals, st.floats(0.1, 10.0))
def test_huber_weight_is_minus_the_log_likelihood_slope_over_u(u: float, c: float) -> None:
    weight = float(huber_weight(np.array([u]), c)[0])
    assert 0.0 < weight <= 1.0
    if abs(u) > 1e-3:
        h = 1e-6 * max(1.0, abs(u))
        slope = (
            huber_log_likelihood(np.array([u + h]), c)[0]
            - huber_log_likelihood(np.array([u - h]), c)[0]
        ) / (2 * h)
        assert np.isclose(-slope / u, weight, rtol=1e-5, atol=1e-9)


@given(residuals, st.floats(0.5, 1e6))
def test_student_t_weight_tends_to_one_and_bounds_the_influence(u: float, nu: float) -> None:
    weight = float(student_t_weight(np.array([u]), nu)[0])
    assert 0.0 < weight <= (nu + 1.0) / nu
    # the influence w(u) u of any residual is bounded by (nu + 1) / (2 sqrt(nu))
    assert abs(weight * u) <= (nu + 1.0) / (2.0 * np.sqrt(nu)) * (1 + 1e-12)


def test_student_t_weight_at_large_nu_is_one() -> None:
    u = np.linspace(-5, 5, 11)
    assert np.allclose(student_t_weight(u, 1e12), 1.0, atol=1e-10)
