"""Rain drawn as drops apart (catchwater_sim.sph.spacing): none within the gap of another, the same count, uniform."""

from __future__ import annotations

import numpy as np

from catchwater_sim.sources import Rain
from catchwater_sim.sph.spacing import hard_core

FRAME_DT = 1.0 / 30.0
SPEED = 9.0
GAP = 0.11
#: 300 000 mm/h over 8 × 8 m in particles of 0.05 m: the benchmark's heaviest rain, ~1 500 drops a frame.
HEAVY_M_S = 300_000.0 / 1000.0 / 3600.0
VOLUME = 0.05**3


def greedy(candidates: np.ndarray, wanted: int, gap: float, neighbours: np.ndarray) -> list[int]:
    """The selection by its definition, brute force: each candidate in order, kept if it clears all kept so far."""
    kept: list[int] = []
    others = list(neighbours)
    for k, point in enumerate(candidates):
        if len(kept) == wanted:
            break
        if all(np.sum((point - other) ** 2) >= gap * gap for other in others):
            kept.append(k)
            others.append(point)
    return kept


def test_the_kernel_keeps_exactly_the_candidates_the_definition_keeps():
    rng = np.random.default_rng(3)
    low, high = np.array([0.0, 0.0, 0.0]), np.array([1.0, 1.0, 0.3])
    candidates = low + rng.random((400, 3)) * (high - low)
    # Neighbours inside the box, below it (within the gap of its floor) and far outside it.
    neighbours = np.concatenate([rng.random((30, 3)) * (high - low), [[0.5, 0.5, -0.05], [5.0, 5.0, 5.0]]])
    kept = np.empty(len(candidates), dtype=np.int64)
    for wanted in (10, 150, 400):
        count = hard_core(candidates, wanted, GAP, neighbours, low, high, kept)
        assert list(kept[:count]) == greedy(candidates, wanted, GAP, neighbours)
    assert 50 < count < 400  # the box is crowded: many were refused


def falling_rain(frames: int, gap: float, seed: int = 0) -> tuple[Rain, list[np.ndarray], np.ndarray]:
    """A heavy rain over 8 × 8 m for ``frames`` frames, its drops moved down at the rain's speed between frames
    (as the solver moves drops at terminal speed); returns the rain, each frame's new drops and all drops."""
    rain = Rain((8.0, 8.0), 6.0, SPEED, VOLUME, gap)
    rain.control(True, HEAVY_M_S, 0.0, "heavy")
    rng = np.random.default_rng(seed)
    falling = np.zeros((0, 3))
    made = []
    for _ in range(frames):
        falling[:, 2] -= SPEED * FRAME_DT
        positions, velocities = rain.particles(FRAME_DT, rng, falling)
        assert np.all(velocities == [0.0, 0.0, -SPEED])
        made.append(positions)
        falling = np.concatenate([falling, positions])
    return rain, made, falling


def nearest(points: np.ndarray) -> np.ndarray:
    """Distance from each point to its nearest other point (m), brute force in blocks."""
    out = np.empty(len(points))
    for a in range(0, len(points), 512):
        block = points[a : a + 512]
        d2 = ((block[:, None, :] - points[None, :, :]) ** 2).sum(-1)
        d2[np.arange(len(block)), np.arange(a, a + len(block))] = np.inf
        out[a : a + 512] = np.sqrt(d2.min(1))
    return out


def test_heavy_rain_falls_as_drops_apart_with_the_volume_it_should():
    frames = 12
    rain, made, falling = falling_rain(frames, GAP)
    expected = HEAVY_M_S * 64.0 * FRAME_DT * frames / VOLUME
    assert abs(rain.count - expected) <= 1 and rain.count == len(falling)
    assert nearest(falling).min() >= GAP
    # The same rain drawn without the gap: about a quarter of its drops start within 0.1 m of another.
    _, _, poisson = falling_rain(frames, 0.0)
    assert len(poisson) == len(falling)
    poisson_close = np.mean(nearest(poisson) < 0.1)
    print(f"{len(falling)} drops: none closer than {GAP} m; uniformly at random {poisson_close:.1%} within 0.1 m")
    assert poisson_close > 0.15


def test_spaced_rain_is_uniform_over_the_ground_and_the_slab():
    _, _, falling = falling_rain(30, GAP, seed=5)
    # Drops per 1 m cell of the footprint: a chi-square against equal shares, far below its 0.1 % quantile
    # (63 degrees of freedom: 103.4) for a uniform rain; a rain pushed to the edges or the middle fails.
    counts, _, _ = np.histogram2d(falling[:, 0], falling[:, 1], bins=8, range=[[0, 8], [0, 8]])
    mean = counts.mean()
    chi2 = float(((counts - mean) ** 2 / mean).sum())
    print(f"{len(falling)} drops, {mean:.0f} a cell, chi-square {chi2:.1f} on 63 degrees of freedom")
    assert chi2 < 103.4
    # Along the fall: the drops' heights, frame by frame, fill the slab evenly (one frame's fall per slab).
    depth = SPEED * FRAME_DT
    phase = np.mod(6.0 - falling[:, 2], depth) / depth
    shares, _ = np.histogram(phase, bins=5, range=(0, 1))
    assert np.all(np.abs(shares / len(falling) - 0.2) < 0.02), shares


def test_a_rain_too_dense_for_the_gap_still_makes_every_drop():
    rain = Rain((0.5, 0.5), 1.0, SPEED, VOLUME, 0.3)
    rain.control(True, 0.05, 0.0, None)  # 0.05 m/s on 0.25 m²: ~33 drops a frame in a 0.5 × 0.5 × 0.3 m slab
    positions, _ = rain.particles(FRAME_DT, np.random.default_rng(0), None)
    assert len(positions) == rain.count == int(0.05 * 0.25 * FRAME_DT / VOLUME)
    assert np.all((positions[:, :2] >= 0.0) & (positions[:, :2] <= 0.5))
