"""The pure coupling of SPH, geometry and flow network (catchwater_sim.water), against hand-derived figures.

Expected volumes come from the documented model, not from the code: rain of intensity q (m/s) over an
area A gives Q = q·A; the transducer average (a first-order store) and then the parts (each delays the
water by its transit: a fall from rest √(2 L / g) through a drop, volume × wetted fraction / flow along a
level part) deliver, once past their transients, Q·(T − t_fall − Σ lags), the lag of the transducer's
discrete release being dt·e^(−dt/τ)/(1 − e^(−dt/τ)).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sim_worlds

from catchwater_model.parts import PIPE_RADIUS
from catchwater_model.world import World
from catchwater_sim.config import MM_PER_H_IN_M_PER_S, SimConfig
from catchwater_sim.flow import fill_for_flow
from catchwater_sim.state_file import SavedState, StateFileError
from catchwater_sim.water import SETTLE_LIMIT_S, Water
from catchwater_sim.world_spec import InvalidWorld, WorldSpec, from_world

#: Heavy rain: a 1 m² catcher counts ~440 particles/s, so a few seconds give percent statistics.
INTENSITY_MM_H = 200_000.0
#: Generous pipe capacity (m³/s): nothing backs up, level parts run at a few hundredths of a second.
CAPACITY = 1.0
TAU_S = 0.25
FRAME_RATE_HZ = 30.0
#: The water runs in the bore the pipes are drawn with: at this rain it falls through a drop as a film.
BORE = 2 * PIPE_RADIUS
ARM_VOLUME = math.pi * PIPE_RADIUS**2 * 0.5
#: Rain time of the delivery tests (s): long against the delays not modelled here (water sliding down a
#: catcher's funnel takes a few tenths of a second), so that they stay well inside the 10 % tolerance.
RAIN_S = 8.0


pytestmark = pytest.mark.usefixtures("one_numba_thread")


def config(**overrides) -> SimConfig:
    values = {
        "rain_intensity_mm_h": INTENSITY_MM_H,
        "transducer_tau_s": TAU_S,
        "pipe_capacity_m3_s": CAPACITY,
        "pipe_bore_m": BORE,
        "frame_rate_hz": FRAME_RATE_HZ,
        "particle_budget": 4000,
        "seed": 11,
    }
    values.update(overrides)
    return SimConfig(**values)


def run(water: Water, seconds: float, each=None) -> None:
    for _ in range(round(seconds * FRAME_RATE_HZ)):
        water.step_frame()
        if each is not None:
            each(water)


def transducer_lag(dt: float, tau: float) -> float:
    release = -math.expm1(-dt / tau)
    return dt * (1.0 - release) / release


def drop(length_m: float) -> float:
    """Transit of a drop: a fall from rest through ``length_m``."""
    return math.sqrt(2.0 * length_m / 9.81)


def level(arms: int, flow: float) -> float:
    """Transit of a level part of ``arms`` arms carrying ``flow`` m³/s: its wetted volume over the flow."""
    return ARM_VOLUME * arms * fill_for_flow(flow / CAPACITY) / flow


def chain_delay(water: Water, transits, drain_height_m: float) -> float:
    """Fall from the rain slab's middle to the drain at terminal speed, plus the transducer lag and the
    parts' ``transits``."""
    rain = water.rain
    start = rain.top_m - 0.5 * rain.speed_m_s * water.frame_dt
    fall = (start - drain_height_m) / rain.speed_m_s
    return fall + transducer_lag(water.frame_dt, TAU_S) + sum(transits)


def rain_rate() -> float:
    return INTENSITY_MM_H * MM_PER_H_IN_M_PER_S


def test_a_catcher_over_a_pipe_delivers_the_rain_on_its_rim_to_the_zone_below():
    water = Water(config(), sim_worlds.catcher_over_pipe())
    water.set_rain(True)
    seconds = RAIN_S
    run(water, seconds)
    delay = chain_delay(water, (drop(0.5), drop(1.0)), drain_height_m=1.5)
    expected = rain_rate() * 1.0 * (seconds - delay)  # the rim covers its whole 1 m × 1 m cell
    assert water.delivered_by_pipes()[2] == pytest.approx(expected, rel=0.10)
    below = water.scores().player(2)
    assert below.volume == pytest.approx(expected, rel=0.10)
    # The ledger tells the pipe's water from the rain: the catcher shelters its cell, so nearly all of
    # zone 2's water came by pipe, and the open zones beside it got rain only.
    assert below.by_pipe == pytest.approx(expected, rel=0.10) and below.volume - below.by_pipe < 0.1 * expected
    assert water.scores().player(1).by_pipe == water.scores().player(3).by_pipe == 0.0


def test_a_tee_splits_the_catch_into_equal_halves():
    water = Water(config(), sim_worlds.tee_split())
    water.set_rain(True)
    seconds = RAIN_S
    run(water, seconds)
    delay = chain_delay(water, (drop(0.5), level(3, rain_rate()), drop(1.0), drop(1.0)), drain_height_m=2.5)
    half = 0.5 * rain_rate() * 1.0 * (seconds - delay)
    piped = water.delivered_by_pipes()
    assert piped[1] == pytest.approx(half, rel=0.10)
    assert piped[3] == pytest.approx(half, rel=0.10)
    assert piped[1] == pytest.approx(piped[3], rel=0.10)
    assert 2 not in piped


def test_an_open_elbow_re_emits_its_flow_as_a_jet_at_its_mouth():
    water = Water(config(), sim_worlds.open_elbow())
    water.set_rain(True)
    mouth = np.array([2.0, 0.5, 1.5])
    jet = []

    def look(w: Water) -> None:
        p, v = w.positions, w.fluid.velocities
        radial = np.hypot(p[:, 1] - mouth[1], p[:, 2] - mouth[2])
        just_out = (p[:, 0] > mouth[0]) & (p[:, 0] < mouth[0] + 0.15) & (radial < PIPE_RADIUS)
        jet.append(int(np.count_nonzero(just_out & (v[:, 0] > 1.0))))

    run(water, 3.0, look)
    assert water.last_flow is not None
    elbow = water.last_flow.part(2)
    assert elbow.emission_rate == pytest.approx(elbow.inflow, rel=0.2)
    assert max(jet) > 0, "no particle ever left the elbow's mouth moving out along +x"
    # Everything the network emitted became particles, but for this frame's emission (released at the
    # start of the next) and less than one particle.
    assert water.reemitter.total_pending < elbow.emission_rate * water.frame_dt + water.particle_volume
    assert water.reemitter.count > 0.5 * rain_rate() * 1.0 * 2.0 / water.particle_volume


def test_a_jet_out_of_the_world_is_booked_lost_out_of_bounds_and_nothing_else():
    """An elbow whose mouth opens on the world's edge: the catch it pours out leaves the box. The ledger
    books it as lost out of bounds (the rest of the rain over open ground lands), nothing by pipe."""
    size = (2, 1, 3)
    world = sim_worlds.build(size, [("vertical_catcher", (1, 0, 2), 0), ("elbow", (1, 0, 1), 0)],
                             sim_worlds.strips(size, [(1, 0, 1), (2, 1, 2)]))  # fmt: skip
    water = Water(config(), world)
    water.set_rain(True)
    run(water, 4.0)
    sheet = water.scores()
    poured = water.reemitter.count * water.particle_volume
    assert poured > 0.5 * rain_rate() * 1.0 * 2.0  # the catcher caught and the elbow poured
    # What left the box is what the elbow poured (and a little rain splashed over the edge at most).
    assert 0.5 * poured < sheet.lost_out_of_bounds <= poured + 0.02 * sheet.fallen
    assert sheet.lost_refused == sheet.lost_at_restart == 0.0
    assert sheet.lost == pytest.approx(sheet.lost_out_of_bounds) and abs(sheet.residual) < 1e-12
    assert all(p.by_pipe == 0.0 for p in sheet.players)


def test_an_open_upward_mouth_catches_the_rain_falling_into_it():
    world = sim_worlds.build(
        (3, 1, 1), [("straight", (1, 0, 0), 0)], sim_worlds.strips((3, 1, 1), [(1, 0, 1), (2, 1, 2), (3, 2, 3)])
    )
    intensity = 4 * INTENSITY_MM_H
    water = Water(config(rain_intensity_mm_h=intensity), world)
    water.set_rain(True)
    seconds = 5.0
    run(water, seconds)
    rain = water.rain
    fall = (rain.top_m - 0.5 * rain.speed_m_s * water.frame_dt - 1.0) / rain.speed_m_s
    mouth_area = math.pi * PIPE_RADIUS**2
    expected = intensity * MM_PER_H_IN_M_PER_S * mouth_area * (seconds - fall - drop(1.0))
    assert water.delivered_by_pipes()[2] == pytest.approx(expected, rel=0.10)


def test_a_full_catcher_spills_over_its_rim_outward_not_back_in():
    size = (3, 3, 2)
    world = sim_worlds.build(size, [("vertical_catcher", (1, 1, 0), 0)], sim_worlds.strips(size, [(1, 0, 3)]))
    water = Water(config(pipe_capacity_m3_s=1e-4), world)  # the catcher drains next to nothing: it fills
    water.set_rain(True)
    centre = np.array([1.5, 1.5])
    spilled = []
    seen = {"last_id": -1}

    def look(w: Water) -> None:
        ids = np.asarray(w.fluid.ids)
        new = ids > seen["last_id"]
        seen["last_id"] = max(seen["last_id"], int(ids.max(initial=-1)))
        low = new & (np.asarray(w.positions)[:, 2] < 1.5)  # fresh rain is still above 1.7 m
        offset = np.asarray(w.positions)[low, :2] - centre
        outward = np.einsum("ij,ij->i", offset, np.asarray(w.fluid.velocities)[low, :2])
        spilled.append((offset, outward))

    run(water, 3.0, look)
    offsets = np.concatenate([o for o, _ in spilled])
    outward = np.concatenate([v for _, v in spilled])
    assert len(offsets) > 50, "the full catcher did not spill"
    assert (np.abs(offsets).max(axis=1) > 0.5).all(), "spilt water started inside the rim"
    assert (outward > 0).all(), "spilt water moved inward"


def test_no_particle_is_ever_inside_a_pipe_wall():
    world = sim_worlds.pipes_in_the_rain()
    water = Water(config(), world)
    water.set_rain(True)
    found = []
    run(water, 3.0, lambda w: found.append(sim_worlds.inside_a_pipe_wall(np.asarray(w.positions), world)))
    assert sum(found) == 0, f"particles inside a wall in {sum(1 for n in found if n)} of {len(found)} frames"
    piped = water.delivered_by_pipes()
    assert piped, "the open upright pipe caught no rain: the wall test saw no water inside a pipe"


def _world_without(size, zones, parts, removed) -> WorldSpec:
    world = World(size)
    placed = [world.place(name, cell, orient, owner=1) for name, cell, orient in parts]
    for index in removed:
        world.remove(placed[index].id)
    return from_world(world, zones)


def test_the_ledger_is_exact_every_frame_through_backing_up_refusals_and_rebuilds():
    size = (5, 1, 3)
    zones = sim_worlds.strips(size, [(1, 0, 2), (2, 2, 3), (3, 3, 5)])
    base = sim_worlds.tee_split()
    parts = [(p.type, p.cell, p.orientation) for p in base.parts]
    # Capacity far below the catch (the catcher fills in ~3.6 s, then overflows its rim: with the budget
    # full, rain enters as fast as particles leave, and rain that splashes onto the funnel slides down
    # it from rest) and a particle budget the rain overruns.
    water = Water(config(pipe_capacity_m3_s=1e-4, particle_budget=400), base)
    water.set_rain(True)
    residuals = []
    rim_spills = []

    def check(w: Water) -> None:
        sheet = w.scores()
        residuals.append(abs(sheet.residual))
        ledger = w.fluid.ledger
        assert ledger.imbalance == 0
        assert ledger.emitted == w.rain.count + w.reemitter.count
        rim_spills.append(any(e.connector == -1 for e in w.last_flow.emissions))

    run(water, 4.5, check)
    assert water.fluid.ledger.refused > 0 and any(rim_spills)
    sheet = water.scores()  # lost by cause: here the particle budget only
    assert sheet.lost_refused == pytest.approx(water.fluid.ledger.refused * water.particle_volume)
    assert sheet.lost == pytest.approx(sheet.lost_out_of_bounds + sheet.lost_refused + sheet.lost_at_restart)
    assert sheet.lost_at_restart == 0.0

    before = water.scores()
    stored = water.network.stored
    tee_id = base.parts[1].id
    assert stored[tee_id] > 0
    water.set_world(_world_without(size, zones, parts, removed=[1]))  # take the tee out, full of water
    after = water.scores()
    assert after.in_pipes == pytest.approx(before.in_pipes, abs=1e-12)
    assert abs(after.residual) < 1e-12
    run(water, 0.5, check)

    held = water.transducers.total_held
    assert held > 0
    before = water.scores()
    water.set_world(_world_without(size, zones, parts, removed=[0, 1]))  # and the catcher, holding its count
    after = water.scores()
    assert after.in_catchers == 0.0
    assert after.in_pipes == pytest.approx(before.in_pipes + held, abs=1e-12)
    run(water, 0.5, check)
    assert max(residuals) < 1e-12


def test_the_same_seed_and_world_give_the_same_scores_and_another_seed_does_not():
    def game(seed: int):
        water = Water(config(), sim_worlds.tee_split())
        water.set_rain(True, seed=seed)
        run(water, 1.5)
        return water.scores(), np.array(water.positions)

    first, again, other = game(5), game(5), game(6)
    assert first[0] == again[0]
    np.testing.assert_array_equal(first[1], again[1])
    assert not np.array_equal(first[1][: len(other[1])], other[1][: len(first[1])])


def test_the_tally_waits_at_most_its_limit_for_water_that_never_lands():
    size = (1, 1, 2)
    world = sim_worlds.build(size, [("vertical_catcher", (0, 0, 1), 0), ("elbow", (0, 0, 0), 0)], [])
    water = Water(config(pipe_capacity_m3_s=1e-4), world)  # the catcher drains next to nothing for minutes
    water.set_rain(True, duration_s=1.0)
    run(water, 3.0)
    sheet = water.scores()
    assert water.rain.over and not sheet.rain_over and sheet.in_pipes > 0.05 * sheet.fallen
    run(water, SETTLE_LIMIT_S - 1.0)
    assert water.scores().rain_over


def test_rain_stops_once_its_duration_has_fallen():
    world = sim_worlds.build((2, 1, 1), [], sim_worlds.strips((2, 1, 1), [(1, 0, 2)]))
    water = Water(config(), world)
    water.set_rain(True, duration_s=1.0)
    run(water, 0.5)
    assert not water.scores().rain_over and water.scores().rain_time == pytest.approx(0.5)
    run(water, 0.5)
    assert water.rain.over and water.scores().rain_time == pytest.approx(1.0)
    expected = rain_rate() * 2.0 * 1.0 / water.particle_volume  # over the 2 m² footprint
    assert abs(water.rain.count - expected) <= 1
    fallen = water.scores().fallen
    # The tally waits for the last drops, still falling, to land.
    assert not water.scores().rain_over and water.scores().in_flight > 0.005 * fallen
    run(water, 0.5)
    assert water.scores().fallen == fallen
    run(water, 2.0)
    assert water.scores().rain_over and water.scores().in_flight <= 0.005 * fallen
    # A re-delivered command for the same rain neither restarts nor lengthens it.
    water.set_rain(True, duration_s=1.0)
    run(water, 0.2)
    assert water.scores().fallen == fallen


def test_a_new_world_revision_keeps_the_particles_in_flight():
    world = sim_worlds.catcher_over_pipe()
    water = Water(config(), world)
    water.set_rain(True)
    run(water, 0.5)
    ids = np.array(water.fluid.ids)
    grown = World(world.size)
    for p in world.parts:
        grown.place(p.type, p.cell, p.orientation, owner=1)
    grown.place("straight", (0, 0, 0), 0, owner=1)
    water.set_world(from_world(grown, world.zones))
    np.testing.assert_array_equal(np.array(water.fluid.ids), ids)
    assert water.world.revision == grown.revision
    run(water, 0.2)
    assert abs(water.scores().residual) < 1e-12


def test_a_restored_state_keeps_the_scores_and_books_the_water_in_flight_as_lost():
    world = sim_worlds.catcher_over_pipe()
    water = Water(config(), world)
    water.set_rain(True, key="rain-1")
    run(water, 2.0)
    saved = SavedState.from_json(water.saved_state().to_json())
    before = water.scores()
    assert before.in_flight > 0 and before.in_catchers > 0 and before.in_pipes > 0

    again = Water(config(), world, restored=saved)
    again.set_rain(True, key="rain-1")  # the latched RainControl of the same rain
    restored = again.scores()
    assert restored.sim_time == before.sim_time
    assert restored.volumes() == before.volumes()
    assert restored.fallen == before.fallen
    assert restored.lost == pytest.approx(before.lost + before.in_flight + before.in_catchers + before.in_pipes)
    assert restored.lost_at_restart == pytest.approx(before.in_flight + before.in_catchers + before.in_pipes)
    assert (restored.lost_out_of_bounds, restored.lost_refused) == (before.lost_out_of_bounds, before.lost_refused)
    assert [p.by_pipe for p in restored.players] == [p.by_pipe for p in before.players]
    assert restored.player(2).by_pipe > 0
    assert restored.in_flight == restored.in_catchers == restored.in_pipes == 0.0
    run(again, 1.0)
    later = again.scores()
    assert later.sim_time == pytest.approx(before.sim_time + 1.0)
    assert later.fallen > before.fallen and abs(later.residual) < 1e-12
    assert all(later.player(p).volume >= v for p, v in before.volumes().items())
    assert again.rain.elapsed_s == pytest.approx(3.0)


def test_bad_worlds_are_refused_and_change_nothing():
    world = sim_worlds.catcher_over_pipe()
    water = Water(config(), world)
    with pytest.raises(InvalidWorld, match="grid"):
        water.set_world(WorldSpec(world.revision + 1, (4, 1, 2), 1.0, world.parts, world.links, world.zones))
    broken = WorldSpec(
        world.revision + 1,
        world.size,
        1.0,
        world.parts,
        (world.links[0]._replace(connector_b=1),),
        world.zones,
    )
    with pytest.raises(InvalidWorld, match="revision"):
        water.set_world(broken)
    assert water.world is world
    run(water, 0.1)
    with pytest.raises(InvalidWorld, match="size"):
        WorldSpec(1, (0, 1, 1), 1.0)


@pytest.mark.parametrize("text", ["{}", '{"version": 99}', "not json", '{"version": 1, "size": [1]}'])
def test_an_unusable_state_file_is_refused_by_name(text):
    with pytest.raises(StateFileError):
        SavedState.from_json(text)
