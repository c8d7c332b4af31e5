"""Jets drawn as streams: the sim tags each particle with its outlet, the viewer joins an outlet's particles.

No ROS: the sim's :class:`Water` on a small world (a catcher's jet falling from an open mouth) and
:mod:`viz.streams` on a ballistic jet whose geometry is known; the scene's streams read back from a
real recording.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import viz_recording as rec_read
from viz_support import Recorded, strict_rerun  # noqa: F401 — the fixture applies to this module too

from catchwater_model.world import World, Zone
from catchwater_sim.config import SimConfig
from catchwater_sim.stream_tags import NO_STREAM, StreamTags
from catchwater_sim.water import Water
from catchwater_sim.world_spec import from_world
from viz import paths, streams

GRAVITY = 9.81
SPACING_M = 0.05
PARTICLE_VOLUME = SPACING_M**3


def test_stream_tags_keep_runs_of_ids_and_forget_the_dead_ones():
    tags = StreamTags()
    jet, spill = tags.number(("part 3", 0)), tags.number(("part 5", -1))
    assert (jet, spill) == (1, 2) and tags.number(("part 3", 0)) == jet
    tags.added(0, np.array([0, 0, 0, jet, jet, spill]))  # a frame: three drops of rain, then two outlets
    tags.added(6, np.array([0, jet]))
    np.testing.assert_array_equal(tags.of(np.arange(8)), [0, 0, 0, jet, jet, spill, 0, jet])
    runs = tags.runs
    tags.forget_before(6)
    assert tags.runs < runs
    np.testing.assert_array_equal(tags.of(np.array([6, 7])), [0, jet])
    assert tags.of(np.array([1_000])).tolist() == [jet]  # the last run holds every later id until told
    before = tags.runs
    tags.added(8, np.array([jet, jet]))  # the jet goes on: no new run
    assert tags.runs == before and tags.of(np.array([9])).tolist() == [jet]


def test_a_catchers_jet_is_tagged_and_falls_in_emission_order():
    """A vertical catcher on a straight whose open end is 2 m up: the jet's particles carry the straight's
    stream, the rain none, and below the mouth the later a particle left the higher it still is (a falling
    jet), so joining them in emission order draws the jet from the mouth down."""
    world = World((2, 2, 4))
    world.place("vertical_catcher", (0, 0, 3), 0, owner=1)
    world.place("straight", (0, 0, 2), 0, owner=1)
    water = Water(SimConfig(threads=1, particle_budget=6000), from_world(world, [Zone(1, (0, 0), (2, 2))]))
    water.set_rain(True, duration_s=0.0)
    jet_seen = 0
    for _ in range(150):
        water.step_frame()
        stream, order = water.stream_tags()
        xyz = np.asarray(water.positions)
        assert len(stream) == len(order) == len(xyz)
        jet = np.flatnonzero(stream != NO_STREAM)
        if len(jet) < 5:
            continue
        jet_seen += 1
        assert set(stream[jet].tolist()) == {1}, "one outlet, one stream"
        below = jet[xyz[jet, 2] < 1.9]
        ranked = below[np.argsort(order[below])]
        if len(ranked) > 3:  # emission order against height: the jet falls, so order and height rise together
            assert np.corrcoef(order[ranked], xyz[ranked, 2])[0, 1] > 0.9
        # Every tagged particle came out of the mouth's column (0..1, 0..1 in x and y).
        assert np.all((xyz[jet, :2] > -0.1) & (xyz[jet, :2] < 1.1))
    assert jet_seen > 50, f"the jet ran in only {jet_seen} of 150 frames"
    rain = np.flatnonzero(water.stream_tags()[0] == NO_STREAM)
    assert len(rain) > 20  # 11 L/s of rain on the 4 m² world: about 40 drops in the air


def ballistic_jet(height: float, v0: float, rate_per_s: float, x0=(1.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
    """Particles of a jet leaving a mouth at ``height`` straight down at ``v0``, one every 1/rate s, until
    they reach the ground: positions (oldest first) and speeds."""
    ages = np.arange(0.0, 10.0, 1.0 / rate_per_s)
    z = height - v0 * ages - 0.5 * GRAVITY * ages**2
    ages, z = ages[z > 0], z[z > 0]
    xyz = np.column_stack([np.full(len(z), x0[0]), np.full(len(z), x0[1]), z])[::-1]
    return xyz.astype(np.float32), (v0 + GRAVITY * ages)[::-1]


def test_a_ballistic_jet_is_one_stream_from_its_mouth_to_the_ground_holding_its_own_volume():
    xyz, speed = ballistic_jet(3.0, 2.0, 22.0)  # one catcher's default rain, 0.125 L particles
    n = len(xyz)
    found = streams.join(xyz, np.ones(n), np.arange(n), speed, PARTICLE_VOLUME, 0.0, 1.0)
    assert len(found.joints) == n - 1, "every particle joined to the next one it left after"
    z = found.joints[:, :, 2]
    assert z.max() > 2.85 and z.min() < 0.4  # from the mouth to the ground
    # Continuity: each joint's tube holds one particle's volume, so the stream narrows as it falls.
    lengths = np.linalg.norm(found.joints[:, 1] - found.joints[:, 0], axis=1)
    volume = float(np.sum(math.pi * found.radii.astype(np.float64) ** 2 * lengths))
    assert volume == pytest.approx((n - 1) * PARTICLE_VOLUME, rel=1e-3)
    top, bottom = np.argmax(z.max(axis=1)), np.argmin(z.min(axis=1))
    assert found.radii[top] > found.radii[bottom]


def test_two_jets_are_not_joined_to_each_other_and_resting_water_is_no_stream():
    a, va = ballistic_jet(3.0, 2.0, 22.0, x0=(1.0, 1.0))
    b, vb = ballistic_jet(3.0, 2.0, 22.0, x0=(1.2, 1.0))  # right beside it
    pool = np.column_stack([np.full(20, 3.0), np.linspace(3.0, 3.5, 20), np.full(20, 0.05)]).astype(np.float32)
    xyz = np.concatenate([a, b, pool])
    stream = np.concatenate([np.full(len(a), 1), np.full(len(b), 2), np.full(len(pool), 3)])
    order = np.concatenate([np.arange(len(a)), np.arange(len(b)), np.arange(len(pool))]).astype(np.float64)
    # Interleave the orders as the sim's ids would (both jets emit every frame).
    order[: len(a)] *= 2
    order[len(a) : len(a) + len(b)] = 2 * order[len(a) : len(a) + len(b)] + 1
    speed = np.concatenate([va, vb, np.zeros(len(pool))])
    found = streams.join(xyz, stream, order, speed, PARTICLE_VOLUME, 0.0, 1.0)
    assert len(found.joints) == len(a) - 1 + len(b) - 1
    x_of_joint = found.joints[:, :, 0]
    assert np.all(np.ptp(x_of_joint, axis=1) < 1e-6), "no joint goes from one jet to the other"
    assert not np.isin(np.arange(len(a) + len(b), len(xyz)), found.joined).any(), "the pool is left to the surface"


def test_a_jet_too_thin_to_be_one_breaks_into_drops():
    xyz, speed = ballistic_jet(3.0, 2.0, 3.0)  # three drops a second: a drip, not a jet
    n = len(xyz)
    found = streams.join(xyz, np.ones(n), np.arange(n), speed, PARTICLE_VOLUME, 0.0, 1.0)
    assert len(found.joints) <= 2, "only the slow drops by the mouth may still be close enough"


@pytest.mark.parametrize(
    "stream,order",
    [
        ([np.nan, 1, 1, 1], [0, 1, 2, 3]),
        ([1, 1, 1, 1], [np.inf, 1, 2, 3]),
        ([-1, 1, 1, 1], [0, 1, 2, 3]),
        ([1.5, 1, 1, 1], [0, 1, 2, 3]),
    ],
)
def test_a_particle_with_an_unusable_tag_is_in_no_stream(stream, order):
    xyz = np.array([[1, 1, 2.0], [1, 1, 1.9], [1, 1, 1.8], [1, 1, 1.7]], np.float32)
    found = streams.join(xyz, np.array(stream), np.array(order), np.full(4, 3.0), PARTICLE_VOLUME, 0.0, 1.0)
    assert 0 not in found.joined
    assert len(found.joints) == 2  # the three good ones are still one stream


def test_the_scene_logs_streams_and_leaves_their_drops_out_of_the_rain(tmp_path):
    recorded = Recorded(tmp_path / "streams.rrd")
    xyz, speed = ballistic_jet(3.0, 2.0, 22.0)
    rain = np.array([[5.0, 5.0, 4.0], [6.0, 5.0, 3.0]], np.float32)
    cloud = np.concatenate([xyz, rain])
    stream = np.concatenate([np.ones(len(xyz)), np.zeros(2)])
    order = np.arange(len(cloud), dtype=np.float64)
    speeds = np.concatenate([speed, [9.0, 9.0]]).astype(np.float32)
    recorded.scene.free_water(cloud, 1.0, speeds, (stream, order))
    recorded.scene.free_water(rain, 2.0, speeds[-2:], (np.zeros(2), np.arange(2.0)))
    path = recorded.read()
    strips = [len(r.value) for r in rec_read.rows(path, "LineStrips3D:strips", paths.STREAMS)]
    assert strips == [len(xyz) - 1, 0]  # the stream, then none: nothing lingers
    spray = [len(r.value) for r in rec_read.rows(path, "LineStrips3D:strips", paths.SPRAY)]
    assert spray == [2, 2], "the jet's drops are not also drawn as rain"


def test_a_jet_leaving_from_across_its_bore_is_drawn_straighter_than_its_particles():
    xyz, speed = ballistic_jet(3.0, 2.0, 22.0)
    rng = np.random.default_rng(3)
    xyz[:, :2] += rng.uniform(-0.05, 0.05, (len(xyz), 2))  # anywhere across a 0.1 m bore
    n = len(xyz)
    found = streams.join(xyz, np.ones(n), np.arange(n), speed, PARTICLE_VOLUME, 0.0, 1.0)
    drawn = found.joints[:, 0, :2]
    wander = lambda p: float(np.sqrt(np.mean(np.sum((p - [1.0, 1.0]) ** 2, axis=1))))  # noqa: E731
    assert wander(drawn[2:-2]) < 0.6 * wander(xyz[2:-2, :2])
    np.testing.assert_allclose(found.joints[-1, 1], xyz[-1], atol=1e-6)  # the newest, by the mouth, stays put
