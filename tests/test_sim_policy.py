"""The sim node's decisions (catchwater_sim.policy), without ROS: new grids, rain that waits for its world
revision, and the frames that report status."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import sim_worlds

from catchwater_sim.config import SimConfig
from catchwater_sim.policy import RainRequest, StatusClock, WorldChange, world_change
from catchwater_sim.sources import Rain
from catchwater_sim.water import Water
from catchwater_sim.world_spec import InvalidWorld, WorldSpec

FRAME_RATE_HZ = 30.0
FRAME_DT = 1.0 / FRAME_RATE_HZ


pytestmark = pytest.mark.usefixtures("one_numba_thread")


def config() -> SimConfig:
    return SimConfig(rain_intensity_mm_h=200_000.0, frame_rate_hz=FRAME_RATE_HZ, particle_budget=4000, seed=3)


def wider(world: WorldSpec) -> WorldSpec:
    """The same parts one column wider: another grid, at the next revision."""
    size = (world.size[0] + 1, *world.size[1:])
    parts = [(p.type, p.cell, p.orientation) for p in world.parts]
    spec = sim_worlds.build(size, parts, sim_worlds.strips(size, [(1, 0, 1), (2, 1, 2), (3, 2, size[0])]))
    return dataclasses.replace(spec, revision=world.revision + 1)


def test_a_world_starts_the_water_a_new_grid_restarts_it_and_a_new_revision_updates_it():
    world = sim_worlds.catcher_over_pipe()
    assert world_change(None, world) is WorldChange.START
    assert world_change(world, world) is WorldChange.SAME
    # A re-delivered revision is the same revision, whatever it holds.
    assert world_change(world, dataclasses.replace(world, parts=())) is WorldChange.SAME
    next_revision = dataclasses.replace(world, revision=world.revision + 1, parts=world.parts[:1])
    assert world_change(world, next_revision) is WorldChange.UPDATE
    assert world_change(world, wider(world)) is WorldChange.RESTART
    finer = dataclasses.replace(world, revision=world.revision + 1, cell_size=0.5)
    assert world_change(world, finer) is WorldChange.RESTART


def test_a_restart_on_a_new_grid_carries_the_scores_sim_time_and_rain():
    world = sim_worlds.catcher_over_pipe()
    water = Water(config(), world)
    RainRequest(True, 0.0, 0.0, 0, "rain-1", world.revision).apply(water)
    for _ in range(45):
        water.step_frame()
    before = water.scores()
    assert before.volumes() and before.in_flight > 0
    new = wider(world)
    with pytest.raises(InvalidWorld, match="grid"):
        water.set_world(new)  # the fluid's box cannot change under the particles: hence the restart
    restarted = Water(config(), new, water.saved_state())
    after = restarted.scores()
    assert after.sim_time == before.sim_time and after.fallen == before.fallen
    assert after.volumes() == before.volumes()
    assert after.lost == pytest.approx(before.lost + before.in_flight + before.in_catchers + before.in_pipes)
    # The latched RainControl, handed over again, continues the same rain.
    RainRequest(True, 0.0, 0.0, 0, "rain-1", world.revision).apply(restarted)
    restarted.step_frame()
    assert restarted.rain.elapsed_s == pytest.approx(water.rain.elapsed_s + FRAME_DT)
    assert restarted.scores().fallen > before.fallen


def test_a_rain_waits_for_the_world_revision_it_falls_on():
    world = sim_worlds.catcher_over_pipe()
    water = Water(config(), world)
    rain = RainRequest(True, 0.0, 0.0, 0, "rain-2", world.revision + 1)
    assert not rain.ready(water.world)
    for _ in range(3):
        water.step_frame()  # the node would run these frames dry
    assert water.scores().fallen == 0.0
    water.set_world(dataclasses.replace(world, revision=world.revision + 1))
    assert rain.ready(water.world)
    rain.apply(water)
    water.step_frame()
    assert water.rain.raining and water.scores().fallen > 0.0
    # A later revision than the rain's still takes it; switching the rain off never waits.
    assert rain.ready(dataclasses.replace(world, revision=world.revision + 5))
    assert RainRequest(False, 0.0, 0.0, 0, "rain-3", world.revision + 9).ready(world)


def due_frames(clock: StatusClock, frames: int, rain_on_before: dict[int, tuple[str, float]]) -> list[int]:
    """The frames 1..frames on which status is due, a rain (key, duration s) switched on before the listed frames."""
    rain = Rain((1.0, 1.0), 1.0, 9.0, 1.0e-4)
    rng = np.random.default_rng(0)
    due = []
    for frame in range(1, frames + 1):
        if frame in rain_on_before:
            key, duration = rain_on_before[frame]
            rain.control(True, 1.0e-5, duration, key)
        rain.particles(FRAME_DT, rng)
        if clock.due(rain, frame, FRAME_DT):
            due.append(frame)
    return due


def test_status_is_due_every_n_frames_counted_from_the_rain_start_and_once_at_its_end():
    clock = StatusClock(FRAME_RATE_HZ, 10.0)
    assert clock.every == 3
    assert due_frames(StatusClock(FRAME_RATE_HZ, 10.0), 12, {}) == [3, 6, 9, 12]
    # A rain of 5 frames begins at frame 8: its 3rd frame (10) reports, and its last (12) at once; after it
    # the count is from that last frame. A second rain (another key) is counted from its own start, and after
    # it from its own last frame (23): 26, 29, not the frame numbers' 24, 27, 30.
    got = due_frames(clock, 30, {8: ("a", 5 * FRAME_DT), 20: ("b", 4 * FRAME_DT)})
    assert got == [3, 6, 10, 12, 15, 18, 22, 23, 26, 29]
