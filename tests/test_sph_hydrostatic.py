"""A column of water at rest in a tank: hydrostatic pressure, and how still it stays once settled."""

from __future__ import annotations

import numpy as np
import pytest

from catchwater_sim.sph import Fluid, SPHParams
from catchwater_sim.sph.scenes import tank_walls

WIDTH = 0.8  # m: 16 particles across, so that the centre is well clear of the walls' layers
HEIGHT = 1.0  # m: 20 layers, so that the deep layers are well below the surface artefacts
CENTRE = 0.2  # m: half-width of the central column that the pressure is read in
SETTLE = 4.0  # s of simulated time before measuring
FRAME = 0.1  # s
PRESSURE_TOLERANCE = 0.05  # relative, on p against ρ0 g d and on its gradient
SHALLOW = 0.4  # m: from this depth on, each layer is held to ρ0 g d (see the test for why not nearer)
DRIFT_LIMIT_RATIO = 0.1  # of h: the rms drift over one second a settled column may have


@pytest.fixture(scope="module")
def settled(one_numba_thread):
    """The settled column, then one more second: (params, fluid, start positions by id, layer samples)."""
    params = SPHParams()
    s = params.spacing
    fluid = Fluid(params, (0.0, 0.0, 0.0), (WIDTH, WIDTH, 2.0 * HEIGHT), capacity=6000, seed=0)
    fluid.set_surfaces(*tank_walls((0.0, 0.0, 0.0), (WIDTH, WIDTH, 2.0 * HEIGHT)))
    xs = (np.arange(round(WIDTH / s)) + 0.5) * s
    zs = (np.arange(round(HEIGHT / s)) + 0.5) * s
    gx, gy, gz = np.meshgrid(xs, xs, zs, indexing="ij")
    positions = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)
    fluid.add_particles(positions, np.zeros_like(positions))
    for _ in range(round(SETTLE / FRAME)):
        fluid.step_frame(FRAME)
    start = fluid.positions[np.argsort(fluid.ids)].copy()
    samples = []
    for _ in range(round(1.0 / FRAME)):
        fluid.step_frame(FRAME)
        samples.append(layer_pressures(params, fluid))
    return params, fluid, start, samples


def layer_pressures(params: SPHParams, fluid: Fluid) -> list[tuple[float, float, float]]:
    """(depth m, mean pressure Pa, mean ρ/ρ0) per particle layer of the central column, top down.

    Depth is measured from the free surface: the top layer's mean height plus half a spacing (each
    particle stands for a cube of edge s).
    """
    s = params.spacing
    p = fluid.positions
    central = np.all(np.abs(p[:, :2] - 0.5 * WIDTH) < CENTRE, axis=1)
    z = p[central, 2]
    pressure = fluid.pressures[central]
    ratio = fluid.densities[central] / params.rest_density
    top_layer = z[z > z.max() - 0.5 * s].mean()
    surface = top_layer + 0.5 * s
    rows = []
    for centre in np.arange(top_layer, 0.0, -s):
        layer = np.abs(z - centre) < 0.5 * s
        rows.append((surface - float(z[layer].mean()), float(pressure[layer].mean()), float(ratio[layer].mean())))
    return rows


@pytest.mark.slow
def test_pressure_is_hydrostatic(settled):
    """Layer pressures averaged over a second, against the weight of the water above.

    The water is weakly compressible (c = 10 m/s), so the weight above depth d is g ∫ρ dz, a few per
    cent more than ρ0 g d: the density error is printed with it. Each layer deeper than SHALLOW must
    be within 5 % of that weight per area, and the pressure gradient over the interior within 5 % of
    ρ g. Interior: more than h below the free surface and above the floor, where SPH pressure is not
    the continuum's (the kernel is cut off at the surface; the wall's boundary layer carries the column
    at the floor). Nearer the surface a constant offset of ~1.5 cm of water (the free surface sits a little
    above the top layer's upper face) exceeds 5 % of the small pressures there."""
    params, _, _, samples = settled
    h, s = params.support_radius, params.spacing
    layers = min(len(sample) for sample in samples)
    depth, pressure, density_ratio = np.array([[sample[k] for k in range(layers)] for sample in samples]).mean(axis=0).T
    rho_g = params.rest_density * params.gravity
    # Weight per area above each layer: trapezoids over the layer densities, from the surface down.
    knots = np.concatenate([[0.0], depth])
    ratios = np.concatenate([[density_ratio[0]], density_ratio])
    weight = rho_g * np.concatenate([[0.0], np.cumsum(np.diff(knots) * 0.5 * (ratios[1:] + ratios[:-1]))])[1:]
    print("\n depth (m)  p (Pa)   ρ0 g d (Pa)  p/ρ0gd   weight (Pa)  p/weight   ρ/ρ0")
    for row in zip(depth, pressure, weight, density_ratio, strict=True):
        d, p, w, r = row
        print(f"  {d:6.3f}  {p:8.1f}  {rho_g * d:8.1f}  {p / (rho_g * d):6.3f}  {w:10.1f}  {p / w:7.3f}  {r:7.3f}")
    interior = (depth >= h + 0.5 * s) & (depth[-1] - depth >= h - 0.5 * s)
    slope = np.polyfit(depth[interior], pressure[interior], 1)[0]
    expected_slope = rho_g * density_ratio[interior].mean()
    print(f"interior pressure gradient {slope:.0f} Pa/m, ρ g = {expected_slope:.0f} Pa/m; "
          f"largest density error {density_ratio[:-1].max() - 1.0:+.1%} at {depth[:-1].max():.2f} m")  # fmt: skip
    assert interior.sum() >= 6
    assert slope == pytest.approx(expected_slope, rel=PRESSURE_TOLERANCE)
    deep = interior & (depth >= SHALLOW)
    assert deep.sum() >= 3
    np.testing.assert_allclose(pressure[deep], weight[deep], rtol=PRESSURE_TOLERANCE)


@pytest.mark.slow
def test_settled_column_rms_drift_over_a_second_is_at_most_a_tenth_of_h(settled):
    """The criterion for still water: over one second a settled column's particles move h/10 or less, rms.

    A few particles still change places with their neighbours, as in a liquid (docs/sph.md), so the worst
    particle's drift is printed, not bounded."""
    params, fluid, start, _ = settled
    end = fluid.positions[np.argsort(fluid.ids)]
    drift = np.linalg.norm(end - start, axis=1)
    limit = DRIFT_LIMIT_RATIO * params.support_radius
    rms, p95, worst = float(np.sqrt(np.mean(drift**2))), np.percentile(drift, 95), drift.max()
    print(f"\ndrift over 1 s: rms {rms * 1e3:.1f} mm (h/10 = {limit * 1e3:.0f} mm), "
          f"95th percentile {p95 * 1e3:.1f} mm, worst particle {worst * 1e3:.1f} mm")  # fmt: skip
    assert rms <= limit
