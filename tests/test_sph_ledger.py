"""Particle lifecycle: emitters, sinks, ground zones, world bounds and the budget keep an exact ledger."""

from __future__ import annotations

import numpy as np

from catchwater_sim.sph import Fluid, SPHParams
from catchwater_sim.sph.scenes import quad

PARAMS = SPHParams()
STEP = PARAMS.max_time_step  # s: frames of one substep each, so the ledger is checked after every step
FRAME = 1.0 / 30.0  # s


def check(fluid: Fluid) -> None:
    ledger = fluid.ledger
    assert ledger.imbalance == 0
    assert ledger.alive == fluid.count == len(fluid.positions)
    accounted = ledger.alive + sum(ledger.absorbed.values()) + sum(ledger.delivered.values()) + ledger.lost
    assert ledger.emitted == accounted
    assert np.all(np.isfinite(fluid.positions)) and np.all(np.isfinite(fluid.velocities))


def rainy_world(capacity: int) -> Fluid:
    """A 2 × 2 × 2 m world: rain over all of it, a sink square (id 7) at z = 1 over one quarter, a spout
    (disc emitter) aimed out through the +x bound, and the ground split into zones 10, 11, 12 and one
    solid cell."""
    fluid = Fluid(PARAMS, (0.0, 0.0, 0.0), (2.0, 2.0, 2.0), capacity=capacity, seed=5)
    fluid.add_box_emitter((0.0, 0.0, 1.8), (2.0, 2.0, 1.95), (0.0, 0.0, -5.0), particles_per_s=3000.0)
    fluid.add_disc_emitter((1.5, 1.0, 0.6), (1.0, 0.0, 0.3), 0.1, 6.0, m3_per_s=0.05)
    sink, _ = quad((0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), 3, 3)
    fluid.set_sinks(sink, np.full(len(sink), 7))
    fluid.set_ground_zones(np.array([[10, 11], [-1, 12]]), 1.0)
    return fluid


def test_ledger_is_exact_after_every_step_and_frame():
    fluid = rainy_world(capacity=800)
    taken_sinks: dict[int, int] = {}
    taken_zones: dict[int, int] = {}
    for frame in range(200):
        fluid.step_frame(STEP if frame < 100 else FRAME)
        check(fluid)
        for key, value in fluid.take_sink_counts().items():
            taken_sinks[key] = taken_sinks.get(key, 0) + value
        for key, value in fluid.take_zone_counts().items():
            taken_zones[key] = taken_zones.get(key, 0) + value
    ledger = fluid.ledger
    assert taken_sinks == ledger.absorbed and taken_zones == ledger.delivered
    assert set(ledger.absorbed) == {7}
    assert set(ledger.delivered) == {10, 11, 12}
    assert ledger.out_of_bounds > 0, "the spout aims out of the world"
    assert ledger.refused > 0, "3 000 particles/s of rain overflow a budget of 800"
    assert fluid.count <= fluid.capacity
    # Rain falls uniformly: the sink covers a quarter of the footprint, so it takes about a quarter
    # of the rain that reached z = 1 (the spout's jet is below it).
    rain_down = ledger.absorbed[7] + sum(ledger.delivered.values())
    assert 0.15 < ledger.absorbed[7] / rain_down < 0.35


def test_emission_rate_and_units():
    fluid = Fluid(PARAMS, (0.0, 0.0, 0.0), (1.0, 1.0, 1.0), capacity=10_000, seed=1)
    box = fluid.add_box_emitter((0.2, 0.2, 0.8), (0.8, 0.8, 0.9), (0.0, 0.0, 0.0), particles_per_s=1234.0)
    disc = fluid.add_disc_emitter((0.5, 0.5, 0.5), (0.0, 0.0, -1.0), 0.05, 1.0, m3_per_s=0.01)
    for _ in range(30):
        fluid.step_frame(FRAME)
    seconds = 30 * FRAME
    disc_rate = 0.01 / PARAMS.particle_volume
    assert abs(fluid.ledger.emitted - (1234.0 + disc_rate) * seconds) <= 2
    fluid.set_emitter_rate(box, particles_per_s=0.0)
    fluid.remove_emitter(disc)
    before = fluid.ledger.emitted
    fluid.step_frame(FRAME)
    assert fluid.ledger.emitted == before
    check(fluid)


def test_rebuilding_surfaces_keeps_particles_in_flight():
    fluid = Fluid(PARAMS, (0.0, 0.0, 0.0), (2.0, 2.0, 2.0), capacity=5000, seed=3)
    fluid.add_box_emitter((0.5, 0.5, 1.5), (1.5, 1.5, 1.9), (0.0, 0.0, -3.0), particles_per_s=2000.0)
    roof, roof_normals = quad((0.0, 0.0, 1.0), (2.0, 0.0, 0.0), (0.0, 2.0, 0.0), (0.0, 0.0, 1.0), 4, 4)
    for frame in range(30):
        if frame % 10 == 5:
            before_ids = np.sort(fluid.ids)
            before = fluid.ledger
            if frame == 15:
                fluid.set_surfaces(np.zeros((0, 3, 3)), np.zeros((0, 3)))
            else:
                fluid.set_surfaces(roof, roof_normals)
            np.testing.assert_array_equal(np.sort(fluid.ids), before_ids)
            assert fluid.ledger == before
        fluid.step_frame(FRAME)
        check(fluid)
    assert fluid.ledger.refused == 0


def test_sinks_replaced_keep_their_counts():
    fluid = Fluid(PARAMS, (0.0, 0.0, 0.0), (1.0, 1.0, 1.0), capacity=2000, seed=4)
    fluid.add_box_emitter((0.1, 0.1, 0.8), (0.9, 0.9, 0.9), (0.0, 0.0, -2.0), particles_per_s=1000.0)
    sink, _ = quad((0.0, 0.0, 0.5), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    fluid.set_sinks(sink, [3, 3])
    for _ in range(20):
        fluid.step_frame(FRAME)
    first = fluid.ledger.absorbed[3]
    assert first > 0
    fluid.set_sinks(sink, [4, 4])
    for _ in range(20):
        fluid.step_frame(FRAME)
    assert fluid.ledger.absorbed[3] == first and fluid.ledger.absorbed[4] > 0
    check(fluid)
