"""Particle sources: a box (rain) and a disc (an open pipe connector).

An emitter owns a rate in particles per second and a fractional carry, so
that over any run it emits floor(rate · t) particles give or take one,
whatever the step: ``count(dt)`` adds rate · dt to the carry and emits its
whole part. Positions come from the fluid's seeded generator, so a run is
reproducible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


def finite_vector(value, name: str, size: int = 3) -> np.ndarray:
    """``value`` as a float64 vector of ``size`` finite entries, or ValueError naming ``name``."""
    array = np.asarray(value, dtype=np.float64)
    if array.shape != (size,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be {size} finite numbers, got {value!r}")
    return array


def checked_rate(particles_per_s, m3_per_s, particle_volume: float, max_rate: float) -> float:
    """Rate in particles/s from exactly one of the two units, or ValueError."""
    if (particles_per_s is None) == (m3_per_s is None):
        raise ValueError("give exactly one of particles_per_s and m3_per_s")
    rate = float(particles_per_s) if m3_per_s is None else float(m3_per_s) / particle_volume
    name = "particles_per_s" if m3_per_s is None else "m3_per_s"
    if not (math.isfinite(rate) and 0.0 <= rate <= max_rate):
        limit = max_rate if m3_per_s is None else max_rate * particle_volume
        raise ValueError(f"{name} must be in [0, {limit:g}], got {particles_per_s if m3_per_s is None else m3_per_s!r}")
    return rate


@dataclass
class Emitter:
    """Common part: the rate (particles/s) and the carried fraction of a particle."""

    rate: float
    carry: float = field(default=0.0, init=False)

    def count(self, dt: float) -> int:
        """Particles due in a step of dt (s)."""
        self.carry += self.rate * dt
        whole = math.floor(self.carry)
        self.carry -= whole
        return int(whole)


@dataclass
class BoxEmitter(Emitter):
    """Uniformly random positions in the box [low, high] (m), all with one velocity (m/s)."""

    low: np.ndarray = field(default_factory=lambda: np.zeros(3))
    high: np.ndarray = field(default_factory=lambda: np.zeros(3))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def sample(self, count: int, dt: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """(positions, velocities), each (count, 3)."""
        positions = self.low + rng.random((count, 3)) * (self.high - self.low)
        return positions, np.broadcast_to(self.velocity, (count, 3)).copy()

    @property
    def speed(self) -> float:
        return float(np.linalg.norm(self.velocity))


@dataclass
class DiscEmitter(Emitter):
    """Uniformly random positions on a disc (centre, radius in m) facing ``direction``, moving along it.

    Each particle is also pushed along the direction by a random share of one step's travel, as if it
    had left the disc at a random instant of the step: the jet is a stream, not a stack of sheets.
    """

    centre: np.ndarray = field(default_factory=lambda: np.zeros(3))
    direction: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -1.0]))
    radius: float = 0.0
    speed: float = 0.0

    def sample(self, count: int, dt: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """(positions, velocities), each (count, 3)."""
        d = self.direction
        helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        u = np.cross(d, helper)
        u /= np.linalg.norm(u)
        w = np.cross(d, u)
        draws = rng.random((count, 3))
        r = self.radius * np.sqrt(draws[:, 0])
        theta = 2.0 * math.pi * draws[:, 1]
        along = self.speed * dt * draws[:, 2]
        positions = (
            self.centre + (r * np.cos(theta))[:, None] * u + (r * np.sin(theta))[:, None] * w + along[:, None] * d
        )
        return positions, np.broadcast_to(self.speed * d, (count, 3)).copy()
