"""A jet as one stream: the particles an outlet emitted, joined in the order they left it.

The simulation tags each particle with the outlet it came from and its emission order (the cloud's
``stream`` and ``order`` fields, :mod:`catchwater_sim.stream_tags`). At the game's particle size a jet
of one catcher's rain is a particle every 0.3 m of its fall: drawn one by one it is a dotted line, and
the spray rule of :mod:`viz.surface` (too few neighbours) calls every one of them spray. Joined, each
particle to the next one its outlet emitted, it is a continuous stream from the mouth to where it lands.

Each joint is a tube holding one particle's volume (radius √(V / (π·d)) for particles ``d`` apart), so
the stream narrows as it speeds up, as a real jet does by continuity; drawn no thinner than a particle
(``min_radius``) so it stays visible. Two particles are joined only if they are close enough to be the
same jet (:data:`LINK_INTERVAL_S` of flight apart, at least :data:`LINK_FLOOR_M`) and still moving
(:data:`MIN_SPEED_M_S`): water that has come to rest is a pool for the surface, not a stream. The line
is smoothed along the stream: a jet's particles leave from anywhere across its bore.

Pure: arrays in, arrays out; imports neither rclpy nor rerun. Every field of the cloud is untrusted: a
non-finite, negative or fractional stream number, or a non-finite order, takes the particle out of
every stream.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Particles of one stream further apart than this many seconds of their flight are not joined: a jet of
#: at least 10 particles a second (1.25 L/s at the game's 0.05 m spacing) reads as one stream.
LINK_INTERVAL_S = 0.1
#: ... but two this close always are (a slow jet near its mouth), m.
LINK_FLOOR_M = 0.25
#: A stream is drawn through the mean of each particle and this many before and after it (see _smoothed).
SMOOTHING = 4
#: Particles slower than this (m/s, the pair's mean) are not joined: resting water is drawn as a surface.
MIN_SPEED_M_S = 0.2


@dataclass(frozen=True)
class Streams:
    """``joints`` (K, 2, 3) float32 m: the pairs of particles joined; ``radii`` (K,) m: each joint's tube;
    ``joined`` (J,) int64: the cloud indices of the particles in some joint."""

    joints: np.ndarray
    radii: np.ndarray
    joined: np.ndarray

    @classmethod
    def empty(cls) -> Streams:
        return cls(np.zeros((0, 2, 3), np.float32), np.zeros(0, np.float32), np.zeros(0, np.int64))


def valid_tags(stream: np.ndarray, order: np.ndarray) -> np.ndarray:
    """True for a particle with a usable stream tag: a whole stream number > 0 and a finite order."""
    stream = np.asarray(stream, np.float64)
    order = np.asarray(order, np.float64)
    with np.errstate(invalid="ignore"):
        return np.isfinite(stream) & np.isfinite(order) & (stream > 0) & (stream == np.round(stream))


def join(
    xyz: np.ndarray,
    stream: np.ndarray,
    order: np.ndarray,
    speed: np.ndarray | None,
    particle_volume: float,
    min_radius: float,
    max_radius: float,
) -> Streams:
    """The joints of every stream in one cloud (see the module docstring); all arrays have the cloud's length."""
    tagged = np.flatnonzero(valid_tags(stream, order))
    if len(tagged) < 2 or speed is None:
        return Streams.empty()
    stream = np.asarray(stream, np.float64)
    order = np.asarray(order, np.float64)
    speed = np.asarray(speed, np.float64)
    points = np.asarray(xyz, np.float64)
    ranked = tagged[np.lexsort((order[tagged], stream[tagged]))]
    a, b = ranked[:-1], ranked[1:]
    apart = np.linalg.norm(points[b] - points[a], axis=1)
    pace = 0.5 * (speed[a] + speed[b])
    with np.errstate(invalid="ignore"):
        link = (
            (stream[a] == stream[b])
            & np.isfinite(pace)
            & (pace >= MIN_SPEED_M_S)
            & (apart > 0)
            & (apart <= np.maximum(LINK_FLOOR_M, pace * LINK_INTERVAL_S))
        )
    if not link.any():
        return Streams.empty()
    drawn = _smoothed(points[ranked], link)
    ends = np.stack([drawn[:-1][link], drawn[1:][link]], axis=1)
    length = np.maximum(np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1), 1e-9)
    radii = np.clip(np.sqrt(particle_volume / (math.pi * length)), min_radius, max_radius).astype(np.float32)
    return Streams(ends.astype(np.float32), radii, np.unique(np.concatenate([a[link], b[link]])))


def _smoothed(points: np.ndarray, link: np.ndarray) -> np.ndarray:
    """``points`` (in stream order) moved to the mean of their :data:`SMOOTHING` neighbours on each side in
    the same chain of links; each chain's two ends stay where they are (the mouth, the landing). A jet's
    particles leave from anywhere across the bore, and joined as they are the stream zigzags."""
    chain = np.concatenate([[0], np.cumsum(~link)])
    n = len(points)
    total, count = np.zeros_like(points), np.zeros(n)
    for offset in range(-SMOOTHING, SMOOTHING + 1):
        lo, hi = max(0, -offset), min(n, n - offset)  # j in [lo, hi) has a neighbour j + offset
        if lo >= hi:
            continue
        same = chain[lo:hi] == chain[lo + offset : hi + offset]
        total[lo:hi] += np.where(same[:, None], points[lo + offset : hi + offset], 0.0)
        count[lo:hi] += same
    out = total / count[:, None]
    first = np.concatenate([[True], chain[1:] != chain[:-1]])
    last = np.concatenate([chain[1:] != chain[:-1], [True]])
    out[first | last] = points[first | last]
    return out
