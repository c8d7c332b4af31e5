"""Where particles come from: rain over the world's footprint, and the network's water put back as particles.

Both hand the simulation whole particles once per frame, each volume ``spacing³``, so the simulation
can count every drop exactly: the rain knows how many it made, and the re-emitter holds the fraction
of a particle each outlet has not yet emitted (:attr:`ReEmitter.total_pending`, counted with the
water in pipes). A frame's particles are spread along their direction of travel over the distance
they cover in one frame, as if they had left their source at a random instant of it, so a source
makes a steady stream, not one sheet per frame.

- :class:`Rain`: uniform over [0, X) × [0, Y) at the top of the fluid's box, falling at terminal speed.
- :class:`ReEmitter`: per outlet (docs/rules.md) a *jet* (a disc at an open connector's mouth,
  moving out along it: :class:`catchwater_sim.sph.emitters.DiscEmitter`), a *spill* (over the edge of a
  catcher's rim or of an upward mouth that is full, moving outward so it does not fall back in) or a
  *drop* (the water of a removed part, released at rest where the part stood).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from catchwater_sim.sph.emitters import DiscEmitter

#: Horizontal speed (m/s) of water spilling over a rim: enough to clear a 2 cm wall in one frame, small
#: against the fall.
SPILL_SPEED = 0.5
#: Radius (m, in cell edges) of the ball in which a removed part's water is released: inside every
#: part's bore (0.2), so that it starts in no wall of a part placed in the same cell.
DROP_SPREAD_CELLS = 0.1


def _empty() -> tuple[np.ndarray, np.ndarray]:
    return np.zeros((0, 3)), np.zeros((0, 3))


#: Rain time closer than this to the duration counts as the whole duration, s.
DURATION_TOLERANCE_S = 1e-9


class Rain:
    """Rain of ``rate_m_s`` (m³ per m² per s) over the footprint, for ``duration_s`` of rain (0: no end).

    Particles start in the slab of one frame's fall just below ``top_m`` and move down at ``speed_m_s``.
    ``elapsed_s`` counts the simulated time it has rained; the rain stops by itself once it reaches the
    duration, and a last, shorter share of a frame rains only the time that was left.
    """

    def __init__(self, footprint_m: tuple[float, float], top_m: float, speed_m_s: float, particle_volume: float):
        self.footprint_m = (float(footprint_m[0]), float(footprint_m[1]))
        self.top_m = float(top_m)
        self.speed_m_s = float(speed_m_s)
        self.particle_volume = float(particle_volume)
        self.raining = False
        self.rate_m_s = 0.0
        self.duration_s = 0.0
        self.elapsed_s = 0.0
        #: The identity of the rain being simulated (the game's RainControl stamp), or None.
        self.key: str | None = None
        self._carry = 0.0
        #: Particles made so far.
        self.count = 0

    @property
    def area_m2(self) -> float:
        return self.footprint_m[0] * self.footprint_m[1]

    @property
    def active(self) -> bool:
        """Raining now: switched on, and the duration (if any) not yet used up."""
        return self.raining and self.rate_m_s > 0 and (self.duration_s <= 0 or not self._used_up)

    @property
    def _used_up(self) -> bool:
        # Frame lengths summed in floating point fall short of the duration by ~1e-16 s.
        return self.elapsed_s >= self.duration_s - DURATION_TOLERANCE_S

    @property
    def over(self) -> bool:
        """A rain with a duration has used all of it (in simulated time)."""
        return self.raining and self.duration_s > 0 and self._used_up

    def control(self, raining: bool, rate_m_s: float, duration_s: float, key: str | None) -> bool:
        """Apply a rain command; returns True when it starts a new rain (elapsed time reset).

        A command for the rain already falling (same ``key``, or no key while it rains) only updates
        the rate and duration, so a re-delivered latched message neither restarts nor lengthens it.
        """
        if not (math.isfinite(rate_m_s) and rate_m_s >= 0):
            raise ValueError(f"rain rate must be finite and >= 0 m/s, got {rate_m_s!r}")
        if not (math.isfinite(duration_s) and duration_s >= 0):
            raise ValueError(f"rain duration must be finite and >= 0 s (0: no end), got {duration_s!r}")
        same = self.raining if key is None else key == self.key
        fresh = raining and not same
        if fresh:
            self.elapsed_s = 0.0
            self._carry = 0.0
        self.raining = bool(raining)
        self.rate_m_s = float(rate_m_s)
        self.duration_s = float(duration_s)
        if key is not None:
            self.key = key
        return fresh

    def particles(self, dt: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """This frame's rain drops: positions and velocities (K, 3), m and m/s."""
        if not self.active:
            return _empty()
        span = dt if self.duration_s <= 0 else min(dt, self.duration_s - self.elapsed_s)
        self.elapsed_s += span
        self._carry += self.rate_m_s * self.area_m2 * span / self.particle_volume
        count = int(self._carry)
        self._carry -= count
        self.count += count
        draws = rng.random((count, 3))
        positions = np.empty((count, 3))
        positions[:, 0] = draws[:, 0] * self.footprint_m[0]
        positions[:, 1] = draws[:, 1] * self.footprint_m[1]
        positions[:, 2] = self.top_m - draws[:, 2] * self.speed_m_s * dt
        velocities = np.zeros((count, 3))
        velocities[:, 2] = -self.speed_m_s
        return positions, velocities


class Shape(Enum):
    JET = "jet"
    SPILL_SQUARE = "spill_square"
    SPILL_ROUND = "spill_round"
    DROP = "drop"


@dataclass(frozen=True)
class Outlet:
    """Where and how one outlet emits: ``centre`` (m), outward unit ``direction``, ``size`` (m: the jet's
    disc radius, the spill edge's half side or radius, the drop's spread) and the jet's ``speed`` (m/s)."""

    shape: Shape
    centre: tuple[float, float, float]
    direction: tuple[float, float, float]
    size: float
    speed: float = 0.0


def _plane_axes(direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning the plane normal to ``direction`` (grid axes when it is one)."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(direction[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(direction, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(direction, u)


class ReEmitter:
    """Water the network hands back (m³) becomes whole particles; each outlet keeps its remainder.

    ``spacing`` (m) is the particle spacing (volume spacing³); spills start one spacing beyond the
    edge and one above it, jets one spacing inside the bore's wall.
    """

    def __init__(self, spacing: float, max_speed: float) -> None:
        self.spacing = float(spacing)
        self.particle_volume = self.spacing**3
        self.max_speed = float(max_speed)
        self._outlets: dict[tuple[int, int], Outlet] = {}
        self._pending: dict[tuple[int, int], float] = {}
        #: Particles made so far.
        self.count = 0
        #: The outlets of the last :meth:`particles` call and how many each emitted, in the order returned.
        self.last_emitted: list[tuple[tuple[int, int], Shape, int]] = []

    @property
    def total_pending(self) -> float:
        """Water handed over but not yet emitted (m³): less than one particle per outlet."""
        return math.fsum(self._pending.values())

    def add(self, key: tuple[int, int], outlet: Outlet, volume: float) -> None:
        """Queue ``volume`` m³ for the outlet ``key`` (part id, connector or a negative code)."""
        if not (math.isfinite(volume) and volume >= 0):
            raise ValueError(f"re-emitted volume must be finite and >= 0 m³, got {volume!r}")
        self._outlets[key] = outlet
        self._pending[key] = self._pending.get(key, 0.0) + volume

    def particles(self, dt: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """This frame's particles from every outlet holding at least one particle's volume, by key order."""
        chunks = []
        self.last_emitted = []
        for key in sorted(self._pending):
            count = int(self._pending[key] // self.particle_volume)
            if count == 0:
                continue
            self._pending[key] -= count * self.particle_volume
            self.count += count
            self.last_emitted.append((key, self._outlets[key].shape, count))
            chunks.append(self._sample(self._outlets[key], count, dt, rng))
        if not chunks:
            return _empty()
        return np.concatenate([c[0] for c in chunks]), np.concatenate([c[1] for c in chunks])

    def _sample(self, outlet: Outlet, count: int, dt: float, rng: np.random.Generator):
        centre = np.asarray(outlet.centre, dtype=np.float64)
        direction = np.asarray(outlet.direction, dtype=np.float64)
        direction = direction / np.linalg.norm(direction)
        if outlet.shape is Shape.JET:
            speed = min(outlet.speed, self.max_speed)
            radius = max(outlet.size - self.spacing, 0.0)
            disc = DiscEmitter(rate=0.0, centre=centre, direction=direction, radius=radius, speed=speed)
            return disc.sample(count, dt, rng)
        if outlet.shape is Shape.DROP:
            draws = rng.standard_normal((count, 3))
            draws /= np.maximum(np.linalg.norm(draws, axis=1, keepdims=True), 1e-300)
            radii = outlet.size * rng.random(count) ** (1.0 / 3.0)
            return centre + draws * radii[:, None], np.zeros((count, 3))
        u, w = _plane_axes(direction)
        reach = outlet.size + self.spacing
        if outlet.shape is Shape.SPILL_ROUND:
            angle = 2.0 * math.pi * rng.random(count)
            outward = np.cos(angle)[:, None] * u + np.sin(angle)[:, None] * w
            along_edge = np.zeros((count, 3))
        else:
            draws = rng.random((count, 2))
            side = np.minimum((draws[:, 0] * 4).astype(np.int64), 3)
            normals = np.stack([u, -u, w, -w])
            tangents = np.stack([w, w, u, u])
            outward = normals[side]
            along_edge = ((2.0 * draws[:, 1] - 1.0) * outlet.size)[:, None] * tangents[side]
        positions = centre + reach * outward + along_edge + self.spacing * direction
        return positions, SPILL_SPEED * outward
