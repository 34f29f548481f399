"""The bound of the noise that made the bearings (ppf_tma.core.fisher, crlb.noise_bound) and the
figures of a cell held against it."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy import integrate, stats

from ppf_tma.core.cells import CellSpec
from ppf_tma.core.crlb import noise_bound, scenario_bound
from ppf_tma.core.fisher import location_information, mixture_information, scan_information
from ppf_tma.core.models import BearingNoise
from ppf_tma.core.montecarlo import run_study
from ppf_tma.core.presets import load_scenario

SCENARIO = load_scenario("paper")
SIGMA = SCENARIO.bearing_sigma_rad


def _quad_information(sigma: float, nu: float, eps: float) -> float:
    """``int p'^2 / p`` on the circle by scipy's adaptive quadrature, the density written out
    independently of ppf_tma.core.fisher (scipy.stats' pdf, the core's own score)."""
    core = stats.norm(scale=sigma) if math.isinf(nu) else stats.t(nu, scale=sigma)

    shifts = 2 * math.pi * np.arange(-3, 4)

    def integrand(w: float) -> float:
        x = w + shifts
        pdf = core.pdf(x)
        score = -x / sigma**2 if math.isinf(nu) else -(nu + 1) * x / (nu * sigma**2 + x * x)
        p = (1 - eps) * float(pdf.sum()) + eps / (2 * math.pi)
        slope = (1 - eps) * float(np.sum(score * pdf))
        return slope * slope / p if p > 0 else 0.0

    points = [sigma * k for k in (0.5, 1, 2, 4, 8, 16, 32) if sigma * k < math.pi]
    value, _ = integrate.quad(integrand, 0.0, math.pi, points=points, limit=500, epsrel=1e-12)
    return 2.0 * value


@pytest.mark.parametrize(
    ("sigma_deg", "nu", "eps"),
    [
        (1.0, math.inf, 0.05),
        (1.0, math.inf, 0.10),
        (1.0, 3.0, 0.05),
        (0.3, 5.0, 0.2),
        (5.0, math.inf, 0.5),
        (20.0, 3.0, 0.01),
    ],
)
def test_mixture_information_equals_scipy_quad(sigma_deg: float, nu: float, eps: float) -> None:
    sigma = math.radians(sigma_deg)
    assert mixture_information(sigma, nu, eps) == pytest.approx(
        _quad_information(sigma, nu, eps), rel=1e-8
    )


def test_mixture_information_limits_and_closed_forms() -> None:
    assert mixture_information(SIGMA, math.inf, 0.0) == pytest.approx(1 / SIGMA**2, rel=1e-12)
    assert mixture_information(SIGMA, 3.0, 0.0) == pytest.approx(4 / 6 / SIGMA**2, rel=1e-7)
    assert mixture_information(SIGMA, math.inf, 1.0) == 0.0
    values = [mixture_information(SIGMA, math.inf, e) for e in (0.01, 0.05, 0.1, 0.3)]
    assert all(a > b for a, b in itertools.pairwise(values))  # less with more junk
    assert location_information(BearingNoise(SIGMA, 3.0)) == (4 / 6) / SIGMA**2
    noise = BearingNoise(SIGMA, math.inf, 0.05, 0.8)
    assert scan_information(noise) == 0.8 * mixture_information(SIGMA, math.inf, 0.05)


def test_noise_bound_of_each_model_on_the_paper_scenario() -> None:
    gaussian = scenario_bound(SCENARIO)
    assert np.array_equal(noise_bound(SCENARIO, BearingNoise(SIGMA)), gaussian)
    t3 = noise_bound(SCENARIO, BearingNoise(SIGMA, 3.0))
    assert np.array_equal(t3, scenario_bound(SCENARIO, 3.0, student_t_information=True))
    c5 = noise_bound(SCENARIO, BearingNoise(SIGMA, math.inf, 0.05))
    missed = noise_bound(SCENARIO, BearingNoise(SIGMA, math.inf, 0.0, 0.8))
    assert gaussian[-1] == pytest.approx(168.2, abs=0.05)
    assert t3[-1] == pytest.approx(203.1, abs=0.05)  # the numbers
    assert c5[-1] == pytest.approx(172.8, abs=0.05)
    assert (
        t3[0] == gaussian[0] and np.all(t3[1:] > gaussian[1:]) and np.all(missed > gaussian - 1e-9)
    )


def test_a_cell_carries_its_bound_and_both_ratios() -> None:
    specs = [CellSpec("ekf", 0), CellSpec("ekf", 0, 3.0), CellSpec("ekf", 0, outlier_fraction=0.1)]
    results = run_study(SCENARIO, specs, 6, 1, workers=1)
    gaussian = float(scenario_bound(SCENARIO)[-1])
    for spec, result in zip(specs, results, strict=True):
        cell = result.summary(detail=True)
        bound = noise_bound(SCENARIO, spec.noise(SCENARIO))
        assert cell["crlb_m"] == bound.tolist() and cell["final_crlb_m"] == bound[-1]
        assert cell["final_gaussian_crlb_m"] == gaussian
        rms = cell["final_rms_m"]
        assert cell["final_rms_over_crlb"] == pytest.approx(rms / bound[-1])
        assert cell["final_rms_over_gaussian_crlb"] == pytest.approx(rms / gaussian)
        lo, hi = cell["final_rms_over_crlb_ci"]
        glo, ghi = cell["final_rms_over_gaussian_crlb_ci"]
        assert glo == pytest.approx(lo * bound[-1] / gaussian)
        assert ghi == pytest.approx(hi * bound[-1] / gaussian)
    gauss_cell = results[0].summary(detail=True)
    assert gauss_cell["final_rms_over_crlb"] == gauss_cell["final_rms_over_gaussian_crlb"]
