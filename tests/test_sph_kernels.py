"""Smoothing kernels: unit integral over the support, and derivatives against finite differences."""

from __future__ import annotations

import math

import numpy as np
import pytest

from catchwater_sim.sph import kernels

H = 0.1  # m, the default support radius
#: Gauss–Legendre nodes: the radial integrands are polynomials of degree ≤ 9, integrated exactly.
NODES, WEIGHTS = np.polynomial.legendre.leggauss(16)
#: Central-difference step (m) and the agreement expected of second-order differences at that step.
FD_STEP = 1e-6
FD_RTOL = 1e-5


def radial_integral(kernel) -> float:
    """∫ W dV over the ball of radius H, as ∫_0^H 4π r² W(r) dr by Gauss–Legendre."""
    r = 0.5 * H * (NODES + 1.0)
    values = np.array([kernel(float(ri)) for ri in r])
    return float(0.5 * H * np.sum(WEIGHTS * 4.0 * math.pi * r**2 * values))


@pytest.mark.parametrize(
    "kernel",
    [
        pytest.param(lambda r: kernels.poly6(r * r, H), id="poly6"),
        pytest.param(lambda r: kernels.spiky(r, H), id="spiky"),
        pytest.param(lambda r: kernels.viscosity(r, H), id="viscosity"),
    ],
)
def test_kernel_integrates_to_one(kernel):
    assert radial_integral(kernel) == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("h", [0.05, 0.1, 0.37])
def test_kernels_vanish_outside_support(h):
    for r in (h, 1.01 * h, 3.0 * h):
        assert kernels.poly6(r * r, h) == 0.0
        assert kernels.spiky(r, h) == 0.0
        assert kernels.viscosity(r, h) == 0.0
        assert kernels.viscosity_laplacian(r, h) == 0.0
        assert kernels.spiky_gradient_factor(r, h) == 0.0


def sample_offsets(count: int, seed: int) -> np.ndarray:
    """Offsets (m) with 0.15 H < |d| < 0.85 H, away from the origin and the support edge."""
    rng = np.random.default_rng(seed)
    directions = rng.normal(size=(count, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    return directions * rng.uniform(0.15 * H, 0.85 * H, size=(count, 1))


def numeric_gradient(field, d: np.ndarray) -> np.ndarray:
    step = np.eye(3) * FD_STEP
    return np.array([(field(d + e) - field(d - e)) / (2.0 * FD_STEP) for e in step])


def numeric_laplacian(field, d: np.ndarray, step: float = 1e-4) -> float:
    """Second differences with Richardson extrapolation (error O(step⁴)): the viscosity kernel's h/2r
    term has large fourth derivatives near r = 0.15 H."""

    def second_differences(s: float) -> float:
        centre = field(d)
        return sum((field(d + e) - 2.0 * centre + field(d - e)) / s**2 for e in np.eye(3) * s)

    return (4.0 * second_differences(0.5 * step) - second_differences(step)) / 3.0


def poly6_field(d):
    return kernels.poly6(float(d @ d), H)


def spiky_field(d):
    return kernels.spiky(float(np.linalg.norm(d)), H)


def viscosity_field(d):
    return kernels.viscosity(float(np.linalg.norm(d)), H)


@pytest.mark.parametrize("seed", range(3))
def test_poly6_gradient_matches_finite_differences(seed):
    for d in sample_offsets(20, seed):
        analytic = kernels.poly6_gradient_factor(float(d @ d), H) * d
        np.testing.assert_allclose(analytic, numeric_gradient(poly6_field, d), rtol=FD_RTOL, atol=1e-3)


@pytest.mark.parametrize("seed", range(3))
def test_spiky_gradient_matches_finite_differences(seed):
    for d in sample_offsets(20, seed):
        analytic = kernels.spiky_gradient_factor(float(np.linalg.norm(d)), H) * d
        np.testing.assert_allclose(analytic, numeric_gradient(spiky_field, d), rtol=FD_RTOL, atol=1e-3)


@pytest.mark.parametrize("seed", range(3))
def test_poly6_laplacian_matches_finite_differences(seed):
    for d in sample_offsets(20, seed):
        analytic = kernels.poly6_laplacian(float(d @ d), H)
        assert analytic == pytest.approx(numeric_laplacian(poly6_field, d), rel=1e-5, abs=1.0)


@pytest.mark.parametrize("seed", range(3))
def test_viscosity_laplacian_matches_finite_differences(seed):
    for d in sample_offsets(20, seed):
        analytic = kernels.viscosity_laplacian(float(np.linalg.norm(d)), H)
        assert analytic == pytest.approx(numeric_laplacian(viscosity_field, d), rel=1e-5, abs=1.0)


def test_spiky_gradient_has_no_direction_at_zero():
    """Coincident particles get a zero push rather than a NaN."""
    assert kernels.spiky_gradient_factor(0.0, H) == 0.0
