"""The fluid: particle arrays, surfaces, emitters, sinks and the step loop.

One :class:`Fluid` owns preallocated structure-of-arrays particle storage for
``capacity`` particles. :meth:`Fluid.step_frame` advances one published frame
in a fixed number of equal substeps (chosen at the frame's start from the CFL
and force limits), each running the physics kernels in order:

emit → grid (counting sort, reorder) → density + pressure → pair forces →
symplectic Euler → continuous collisions → accounting (and compaction).

Drops that will meet nothing during the frame (most of a rain) are taken out of it at the frame's start
and advanced on their own, exactly as the substeps would have moved them (:mod:`free_flight`); one that
comes within reach of other water rejoins the substeps at once.

Nothing in a step loops over particles in Python: the kernels are numba
``parallel=True`` loops and the glue is whole-array NumPy.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numba
import numpy as np

from . import free_flight as flight
from .boundary import (
    BOUNDARY_DEPTH,
    BoundarySet,
    build_boundary,
    flat_wall_volume_scale,
    sample_ground,
    sample_triangles,
)
from .collide import GroundZones, collide
from .density import NeighbourLists, PairSums, density_and_pressure, density_sums
from .emitters import BoxEmitter, DiscEmitter, Emitter, checked_rate, finite_vector
from .forces import ADHESION_AT_CONTACT, packed_pairs, pair_forces, surface_tension
from .grid import Grid, assign_cells, compact, counting_sort, gather_float, gather_int, insert_sorted
from .integrate import airborne_weight, symplectic_euler
from .ledger import Accounts, Ledger
from .params import SPHParams
from .triangle_bins import SOLID, SurfaceSet, as_triangles, build_surface_set, pack_triangles

#: Largest particle budget accepted (particles); 10 M would need ~5 GB.
MAX_CAPACITY = 10_000_000
#: Largest neighbour grid accepted (cells): the grid's start array is rebuilt every step.
MAX_GRID_CELLS = 50_000_000
#: Longest frame accepted (s).
MAX_FRAME_DT = 1.0
#: Half-neighbour-list width (entries per particle) to start with; widened when a particle has more.
INITIAL_NEIGHBOUR_WIDTH = 32
#: Boundary-neighbour-list width to start with (a particle in a corner sees ~3 walls of ~15 particles).
INITIAL_BOUNDARY_WIDTH = 48
#: Neighbour lists are widened to the largest count times this, in steps of NEIGHBOUR_WIDTH_STEP.
NEIGHBOUR_WIDTH_GROWTH = 1.25
NEIGHBOUR_WIDTH_STEP = 16
#: Edge of the surface bins over the kernel support radius (1): a bin then holds a few wall
#: triangles, and a step's segment (≤ λ h) touches at most 8 bins.
SURFACE_BIN_RATIO = 2.0
#: Floor on the gradient moment κ_i by which the pressure term is divided (1): at a free surface κ
#: falls to ~0.5, and the correction is not allowed to grow beyond 2× there.
MIN_GRADIENT_MOMENT = 0.5
#: Work-unit groups per thread in the pair passes (see :func:`density.colour_units`).
GROUPS_PER_THREAD = 4
#: Largest emission rate (particles/s) an emitter accepts.
MAX_EMISSION_RATE = 1.0e7
#: Relative slack on the speed cap for given velocities, so a unit vector times max_speed is accepted.
SPEED_ROUNDING = 1.0e-12
#: Relative slack when dividing a frame into substeps, so 2.5 ms / 2.5 ms is 1 substep, not 2.
SUBSTEP_SLACK = 1.0e-9
#: Names of the per-stage timings in :class:`FrameStats`, in step order.
STAGES = ("emit", "grid", "density", "forces", "integrate", "collide", "account")
#: Ground that delivers nowhere: solid everywhere.
_SOLID_GROUND = GroundZones(np.full((0, 0), -1, dtype=np.int32), np.zeros(2), 1.0, 0)


@dataclass(frozen=True)
class FrameStats:
    """What one :meth:`Fluid.step_frame` did."""

    substeps: int
    #: Substep length (s).
    dt: float
    alive: int
    #: Wall time per stage summed over the substeps (ms), keys :data:`STAGES`.
    stage_ms: dict[str, float] = field(default_factory=dict)
    #: Fastest particle at the end of the frame (m/s).
    max_speed: float = 0.0
    #: Largest ρ/ρ0 in the last substep (1).
    max_density_ratio: float = 0.0
    #: Mean neighbours per particle in the last substep (self excluded; each pair is listed once).
    mean_neighbours: float = 0.0
    #: Particles that started the frame in free flight (:mod:`free_flight`), outside the substeps' passes.
    free: int = 0

    @property
    def total_ms(self) -> float:
        return sum(self.stage_ms.values())


def _widened(count: int) -> int:
    """A neighbour-list width with room for ``count`` and some growth."""
    return NEIGHBOUR_WIDTH_STEP * math.ceil(count * NEIGHBOUR_WIDTH_GROWTH / NEIGHBOUR_WIDTH_STEP)


def _positive_int(value, name: str, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or not low <= value <= high:
        raise ValueError(f"{name} must be an int in [{low}, {high}], got {value!r}")
    return int(value)


class Fluid:
    """SPH water in the box [bounds_min, bounds_max] (m) with an analytic ground plane at z = 0.

    ``capacity`` is the hard particle budget; ``seed`` seeds the only random source (emission), so a run
    with the same inputs is reproducible bit for bit (the kernels sum in a fixed order per particle,
    so this holds for any thread count). ``free_flight`` (default on) advances drops that meet nothing
    outside the substeps' grid and pair passes (:mod:`free_flight`): the same motion, for a fraction of
    the work; off, every particle takes every pass (the solver as it was, kept to compare against).
    """

    def __init__(
        self,
        params: SPHParams | None = None,
        bounds_min=(0.0, 0.0, 0.0),
        bounds_max=(8.0, 8.0, 6.0),
        capacity: int = 20_000,
        seed: int = 0,
        free_flight: bool = True,
    ) -> None:
        self.params = SPHParams() if params is None else params
        if not isinstance(self.params, SPHParams):
            raise ValueError(f"params must be an SPHParams, got {type(params).__name__}")
        self.bounds_min = finite_vector(bounds_min, "bounds_min")
        self.bounds_max = finite_vector(bounds_max, "bounds_max")
        if np.any(self.bounds_max <= self.bounds_min):
            raise ValueError(f"bounds_max must exceed bounds_min on every axis, got {bounds_min} and {bounds_max}")
        self.capacity = _positive_int(capacity, "capacity", 1, MAX_CAPACITY)
        self._seed = _positive_int(seed, "seed", 0, 2**63 - 1)
        self._rng = np.random.default_rng(self._seed)

        p = self.params
        h = p.support_radius
        self._h = h
        self._mass = p.particle_mass
        self._airborne_density = p.airborne_density_ratio * p.rest_density
        self._boundary_scale = flat_wall_volume_scale(p.spacing, h)
        self._grid_dims = np.maximum(np.ceil((self.bounds_max - self.bounds_min) / h).astype(np.int64), 1)
        n_cells = int(np.prod(self._grid_dims))
        if n_cells > MAX_GRID_CELLS:
            raise ValueError(
                f"bounds_max - bounds_min spans {n_cells} grid cells of h = {h} m; at most {MAX_GRID_CELLS} allowed"
            )
        self._n_cells = n_cells
        cell_start = np.zeros(n_cells + 1, dtype=np.int32)  # indices < MAX_CAPACITY
        self._grid = Grid(cell_start, self.bounds_min, 1.0 / h, self._grid_dims)

        cap = self.capacity
        self._n = 0
        self._next_id = 0
        self._pos = np.zeros((3, cap))
        self._vel = np.zeros((3, cap))
        self._ids = np.zeros(cap, dtype=np.int64)
        self._pos_spare = np.zeros((3, cap))
        self._vel_spare = np.zeros((3, cap))
        self._ids_spare = np.zeros(cap, dtype=np.int64)
        self._new_pos = np.zeros((3, cap))
        self._keys = np.zeros(cap, dtype=np.int64)
        self._order = np.zeros(cap, dtype=np.int64)
        self._density = np.zeros(cap)
        self._pressure = np.zeros(cap)
        self._pressure_term = np.zeros(cap)
        self._volume = np.zeros(cap)
        self._sums = PairSums(np.zeros(cap), np.zeros(cap), np.zeros(cap), np.zeros(cap))
        self._water_density = np.zeros(cap)
        self._colour_gradient = np.zeros((3, cap))
        self._colour_laplacian = np.zeros(cap)
        self._pressure_acc = np.zeros((3, cap))
        self._viscosity_acc = np.zeros((3, cap))
        self._surface_acc = np.zeros((3, cap))
        self._force_work = packed_pairs(cap)
        self._acc_magnitude = np.zeros(cap)
        self._status = np.zeros(cap, dtype=np.int32)
        self._lists = NeighbourLists(
            fluid=np.zeros((cap, INITIAL_NEIGHBOUR_WIDTH), dtype=np.int32),
            fluid_count=np.zeros(cap, dtype=np.int32),
            boundary=np.zeros((cap, INITIAL_BOUNDARY_WIDTH), dtype=np.int32),
            boundary_count=np.zeros(cap, dtype=np.int32),
        )
        self._last_max_acceleration = 0.0

        # Free flight (see free_flight): the drops taken out of this frame, and the work arrays of the plan.
        self.free_flight = bool(free_flight)
        self._n_free = 0
        self._free_pos = np.zeros((3, cap))
        self._free_vel = np.zeros((3, cap))
        self._free_ids = np.zeros(cap, dtype=np.int64)
        self._free_flag = np.zeros(cap, dtype=np.uint8)
        self._deviation = np.zeros(cap)
        #: Per particle of the plan, then per free drop: the substep it lands in (0: none) and the zone.
        self._landing = np.zeros((2, cap), dtype=np.int32)
        self._free_landing = np.zeros((2, cap), dtype=np.int32)
        self._landings = np.zeros(1, dtype=np.int64)
        self._free_acc = np.zeros(cap)
        self._drag_coefficient = p.gravity / (p.terminal_speed * p.terminal_speed)
        #: A lone drop's density (its own kernel share, as the density pass computes it) and its air drag.
        self._lone_density = self._mass * (315.0 / (64.0 * math.pi * h**9)) * (h * h * h * h * h * h)
        self._lone_drag = float(airborne_weight(self._lone_density, self._airborne_density, p.rest_density))
        #: Fluid-grid cells where a free drop could meet a wall (free_flight.blocked_cells), after each change.
        self._blocked = np.zeros(n_cells, dtype=np.uint8)
        self._blocked_stale = True
        #: The coarse grid of the free drops' checks: cells of h + twice the largest deviation (≥ h).
        crowd_cell = h * (1.0 + 2.0 * flight.DEVIATION_CAP)
        self._crowd_cell = crowd_cell
        self._crowd_dims = np.maximum(np.ceil((self.bounds_max - self.bounds_min) / crowd_cell).astype(np.int64), 1)
        self._crowd_start = np.zeros(int(np.prod(self._crowd_dims)) + 1, dtype=np.int64)
        self._crowd_keys = np.zeros(cap, dtype=np.int64)
        self._crowd_order = np.zeros(cap, dtype=np.int64)

        self._accounts = Accounts()
        self._emitters: dict[int, Emitter] = {}
        self._next_emitter = 0

        self._solid_rows = np.zeros((0, 16))
        self._sink_rows = np.zeros((0, 16))
        self._sink_kinds = np.zeros(0, dtype=np.int32)
        self._sink_ids = np.zeros(0, dtype=np.int64)
        self._bin_size = SURFACE_BIN_RATIO * h
        self._ground = _SOLID_GROUND
        self._zone_ids = np.zeros(0, dtype=np.int64)
        #: The binned surfaces follow the solid and the sink triangles, the boundary particles the solid
        #: triangles and the ground; each is rebuilt at the next step after a change, so a caller that
        #: sets several pays once.
        self._surfaces = self._rebuild_surfaces()
        self._surfaces_stale = False
        self._boundary = self._rebuild_boundary()
        self._boundary_stale = False

    # ------------------------------------------------------------------ surfaces, sinks, ground
    def set_surfaces(self, triangles, normals) -> None:
        """Replace the solid surfaces: triangles (M, 3, 3) m, normals (M, 3) towards the water side.

        Solid triangles are one-sided: a particle crossing from the normal's side is stopped, one
        behind passes. Zero-area triangles are skipped. Particles in flight are kept as they are.
        """
        tris = as_triangles(triangles, "triangles")
        if len(tris) == 0:
            self._solid_rows = np.zeros((0, 16))
        else:
            self._solid_rows, _ = pack_triangles(tris, normals, "triangles")
        self._surfaces_stale = True
        self._boundary_stale = True

    def set_sinks(self, triangles, sink_ids) -> None:
        """Replace the sink surfaces: triangles (M, 3, 3) m that remove and count particles crossing
        them either way, with ``sink_ids`` (M,) ints ≥ 0 (several triangles may share an id).

        Counts already absorbed stay in the ledger under their ids.
        """
        tris = as_triangles(triangles, "sink triangles")
        ids = np.asarray(sink_ids)
        if ids.shape != (len(tris),) or (len(tris) and not np.issubdtype(ids.dtype, np.integer)):
            raise ValueError(f"sink_ids must be {len(tris)} integers, got shape {ids.shape} of {ids.dtype}")
        if len(tris) and ids.min() < 0:
            raise ValueError(f"sink_ids must be >= 0, got {int(ids.min())}")
        if len(tris) == 0:
            self._sink_rows = np.zeros((0, 16))
            self._sink_kinds = np.zeros(0, dtype=np.int32)
            self._sink_ids = np.zeros(0, dtype=np.int64)
        else:
            rows, kept = pack_triangles(tris, None, "sink triangles")
            self._sink_ids, dense = np.unique(ids.astype(np.int64), return_inverse=True)
            self._sink_rows = rows
            self._sink_kinds = dense[kept].astype(np.int32)
        self._surfaces_stale = True

    def set_ground_zones(self, zone_grid, cell_size: float, origin=(0.0, 0.0)) -> None:
        """Make the ground a sink by zone: zone_grid (gx, gy) ints, cell (i, j) covering
        [origin + (i, j) · cell_size, + cell_size) in x and y (m). A particle reaching the ground in a
        cell with a zone id ≥ 0 is delivered to that zone; negative ids, and ground off the grid, are
        solid (the particle bounces). ``zone_grid=None`` makes the whole ground solid again.
        """
        if zone_grid is None:
            self._ground = _SOLID_GROUND
            self._zone_ids = np.zeros(0, dtype=np.int64)
            self._boundary_stale = True
            return
        grid = np.asarray(zone_grid)
        if grid.ndim != 2 or grid.size == 0 or not np.issubdtype(grid.dtype, np.integer):
            raise ValueError(f"zone_grid must be a non-empty 2-D integer array, got shape {grid.shape} of {grid.dtype}")
        if not (isinstance(cell_size, int | float) and math.isfinite(cell_size) and cell_size > 0.0):
            raise ValueError(f"cell_size must be a finite number > 0 (m), got {cell_size!r}")
        zone_origin = finite_vector(origin, "origin", size=2)
        delivering = grid >= 0
        self._zone_ids, dense = np.unique(grid[delivering].astype(np.int64), return_inverse=True)
        dense_grid = np.full(grid.shape, -1, dtype=np.int32)
        dense_grid[delivering] = dense
        self._ground = GroundZones(dense_grid, zone_origin, 1.0 / float(cell_size), len(self._zone_ids))
        self._boundary_stale = True

    def _rebuild_surfaces(self) -> SurfaceSet:
        rows = np.concatenate([self._solid_rows, self._sink_rows])
        kinds = np.concatenate([np.full(len(self._solid_rows), SOLID, dtype=np.int32), self._sink_kinds])
        return build_surface_set(rows, kinds, self.bounds_min, self.bounds_max, self._bin_size)

    def _rebuild_boundary(self, previous: BoundarySet | None = None) -> BoundarySet:
        """Boundary particles on the solid triangles and the solid ground (see :mod:`boundary`); only
        what changed since ``previous`` is recomputed."""
        spacing = self.params.spacing
        wall_points, wall_normals = sample_triangles(self._solid_rows, spacing)
        ground = self._ground
        solid_cells = ground.cells < 0 if ground.cells.size else None
        ground_points, ground_normals = sample_ground(
            solid_cells, 1.0 / ground.inverse_cell_size, ground.origin, self.bounds_min, self.bounds_max, spacing
        )
        normals = np.concatenate([wall_normals, ground_normals])
        return build_boundary(
            np.concatenate([wall_points, ground_points]) - BOUNDARY_DEPTH * spacing * normals,
            normals,
            self.params.rest_density,
            self.bounds_min,
            self._grid_dims,
            self._h,
            self._boundary_scale,
            previous,
            depth=BOUNDARY_DEPTH * spacing,
        )

    # ------------------------------------------------------------------ emitters
    def add_box_emitter(self, low, high, velocity, *, particles_per_s=None, m3_per_s=None) -> int:
        """Emit at uniformly random points of the box [low, high] (m, inside the bounds) with one velocity
        (m/s, at most max_speed) at a rate in particles/s or m³/s (one of the two). Returns its id."""
        lo, hi = finite_vector(low, "low"), finite_vector(high, "high")
        if np.any(hi < lo) or np.any(lo < self.bounds_min) or np.any(hi > self.bounds_max):
            raise ValueError(f"box [{lo}, {hi}] must satisfy bounds_min <= low <= high <= bounds_max")
        vel = self._checked_velocity(velocity)
        rate = checked_rate(particles_per_s, m3_per_s, self.params.particle_volume, MAX_EMISSION_RATE)
        return self._add_emitter(BoxEmitter(rate=rate, low=lo, high=hi, velocity=vel))

    def add_disc_emitter(self, centre, direction, radius, speed, *, particles_per_s=None, m3_per_s=None) -> int:
        """Emit on a disc (centre m, radius m, its box inside the bounds) facing ``direction``, moving
        along it at ``speed`` (m/s, at most max_speed), at a rate in particles/s or m³/s. Returns its id."""
        c = finite_vector(centre, "centre")
        d = finite_vector(direction, "direction")
        length = float(np.linalg.norm(d))
        if length == 0.0:
            raise ValueError("direction must be non-zero")
        if not (isinstance(radius, int | float) and math.isfinite(radius) and radius >= 0.0):
            raise ValueError(f"radius must be a finite number >= 0 (m), got {radius!r}")
        if np.any(c - radius < self.bounds_min) or np.any(c + radius > self.bounds_max):
            raise ValueError(f"disc at {c} of radius {radius} m must lie inside the bounds")
        if not (isinstance(speed, int | float) and 0.0 <= speed <= self.params.max_speed):
            raise ValueError(f"speed must be in [0, max_speed = {self.params.max_speed}] m/s, got {speed!r}")
        rate = checked_rate(particles_per_s, m3_per_s, self.params.particle_volume, MAX_EMISSION_RATE)
        emitter = DiscEmitter(rate=rate, centre=c, direction=d / length, radius=float(radius), speed=float(speed))
        return self._add_emitter(emitter)

    def set_emitter_rate(self, emitter_id: int, *, particles_per_s=None, m3_per_s=None) -> None:
        """Change an emitter's rate (particles/s or m³/s)."""
        self._emitter(emitter_id).rate = checked_rate(
            particles_per_s, m3_per_s, self.params.particle_volume, MAX_EMISSION_RATE
        )

    def remove_emitter(self, emitter_id: int) -> None:
        """Stop and forget an emitter; the particles it emitted stay."""
        self._emitter(emitter_id)
        del self._emitters[emitter_id]

    def _emitter(self, emitter_id: int) -> Emitter:
        if emitter_id not in self._emitters:
            raise ValueError(f"emitter_id must be one of {sorted(self._emitters)}, got {emitter_id!r}")
        return self._emitters[emitter_id]

    def _add_emitter(self, emitter: Emitter) -> int:
        emitter_id = self._next_emitter
        self._next_emitter += 1
        self._emitters[emitter_id] = emitter
        return emitter_id

    def _checked_velocity(self, velocity) -> np.ndarray:
        vel = finite_vector(velocity, "velocity")
        if np.linalg.norm(vel) > self.params.max_speed * (1.0 + SPEED_ROUNDING):
            raise ValueError(f"|velocity| must be at most max_speed = {self.params.max_speed} m/s, got {vel}")
        return vel

    def add_particles(self, positions, velocities) -> int:
        """Add particles at positions (K, 3) m inside the bounds with velocities (K, 3) m/s (|v| ≤
        max_speed). They count as emitted; those beyond the budget are refused. Returns how many were added."""
        pos = np.asarray(positions, dtype=np.float64)
        vel = np.asarray(velocities, dtype=np.float64)
        if pos.ndim != 2 or pos.shape[1] != 3 or vel.shape != pos.shape:
            raise ValueError(f"positions and velocities must both have shape (K, 3), got {pos.shape} and {vel.shape}")
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))):
            raise ValueError("positions and velocities must be finite")
        if np.any(pos < self.bounds_min) or np.any(pos > self.bounds_max):
            raise ValueError("positions must lie inside [bounds_min, bounds_max]")
        if len(vel) and np.max(np.linalg.norm(vel, axis=1)) > self.params.max_speed * (1.0 + SPEED_ROUNDING):
            raise ValueError(f"|velocities| must be at most max_speed = {self.params.max_speed} m/s")
        return self._append(pos, vel)

    def _append(self, pos: np.ndarray, vel: np.ndarray) -> int:
        """Store as many of the new particles as the budget allows; the ledger records all of them."""
        wanted = len(pos)
        taken = min(wanted, self.capacity - self._n - self._n_free)
        self._accounts.emitted += wanted
        self._accounts.refused += wanted - taken
        lo, hi = self._n, self._n + taken
        self._pos[:, lo:hi] = pos[:taken].T
        self._vel[:, lo:hi] = vel[:taken].T
        self._ids[lo:hi] = np.arange(self._next_id, self._next_id + taken)
        self._lists.fluid_count[lo:hi] = 0  # no neighbours counted yet (free_flight.plan reads it)
        self._next_id += taken
        self._n = hi
        return taken

    # ------------------------------------------------------------------ stepping
    def frame_time_step(self, frame_dt: float) -> tuple[int, float]:
        """(substeps, dt) for a frame of ``frame_dt`` s from the current speeds and last accelerations."""
        p = self.params
        speed = self._max_speed()
        for emitter in self._emitters.values():
            speed = max(speed, emitter.speed)
        expected_speed = min(p.max_speed, speed + p.gravity * frame_dt)
        limit = p.time_step_limit(expected_speed, self._last_max_acceleration)
        substeps = max(1, math.ceil(frame_dt / limit * (1.0 - SUBSTEP_SLACK)))
        return substeps, frame_dt / substeps

    def step_frame(self, frame_dt: float) -> FrameStats:
        """Advance ``frame_dt`` s (0 < frame_dt ≤ 1) in equal substeps; returns what was done."""
        if not (isinstance(frame_dt, int | float) and math.isfinite(frame_dt) and 0.0 < frame_dt <= MAX_FRAME_DT):
            raise ValueError(f"frame_dt must be in (0, {MAX_FRAME_DT}] s, got {frame_dt!r}")
        if self._surfaces_stale:
            self._surfaces = self._rebuild_surfaces()
            self._surfaces_stale = False
            self._blocked_stale = True
        if self._boundary_stale:
            self._boundary = self._rebuild_boundary(self._boundary)
            self._boundary_stale = False
            self._blocked_stale = True
        if self._blocked_stale:
            cells_per_bin = round(self._bin_size / self._h)
            flight.blocked_cells(self._boundary.near, self._surfaces, cells_per_bin, self._grid_dims, self._blocked)
            self._blocked_stale = False
        substeps, dt = self.frame_time_step(frame_dt)
        stage_ms = dict.fromkeys(STAGES, 0.0)
        clock = time.perf_counter()
        self._take_free(substeps, dt)
        free = self._n_free
        stage_ms["grid"] += 1e3 * (time.perf_counter() - clock)
        for substep in range(1, substeps + 1):
            self._substep(substep, dt, stage_ms)
        self._return_free()
        n = self._n
        return FrameStats(
            substeps=substeps,
            dt=dt,
            alive=n,
            stage_ms=stage_ms,
            max_speed=self._max_speed(),
            max_density_ratio=float(self._density[:n].max() / self.params.rest_density) if n else 0.0,
            mean_neighbours=2.0 * float(self._lists.fluid_count[:n].mean()) if n else 0.0,
            free=free,
        )

    def _substep(self, substep: int, dt: float, stage_ms: dict[str, float]) -> None:
        p = self.params
        clock = time.perf_counter()

        def lap(stage: str) -> None:
            nonlocal clock
            now = time.perf_counter()
            stage_ms[stage] += 1e3 * (now - clock)
            clock = now

        for emitter in self._emitters.values():
            count = emitter.count(dt)
            if count:
                self._append(*emitter.sample(count, dt, self._rng))
        lap("emit")

        self._sort_into_grid()
        if self._n_free:
            sorted_count = self._n
            if self._rejoin_touched():
                # The drops that rejoined go into their cells, as a sort of all would put them.
                insert_sorted(
                    sorted_count,
                    self._n,
                    self._pos,
                    self._vel,
                    self._ids,
                    self.bounds_min,
                    1.0 / self._h,
                    self._grid_dims,
                    self._grid.cell_start,
                )
        n = self._n
        lap("grid")

        self._density_pass(n)
        lap("density")

        pair_forces(
            self._pos,
            self._vel,
            self._density,
            self._pressure_term,
            self._volume,
            n,
            self._h,
            self._mass,
            p.rest_density,
            p.viscosity,
            p.wall_viscosity,
            p.wall_adhesion / ADHESION_AT_CONTACT,
            self._grid,
            self._unit_groups(),
            self._boundary,
            self._lists,
            self._pressure_acc,
            self._viscosity_acc,
            self._colour_gradient,
            self._colour_laplacian,
            self._force_work,
        )
        surface_tension(
            self._colour_gradient,
            self._colour_laplacian,
            self._density,
            n,
            p.surface_tension,
            p.surface_threshold / self._h,
            self._surface_acc,
        )
        lap("forces")

        # Air drag fades with the water around a particle, not the walls: a drop falling past a pipe or
        # onto the ground is still a drop (with the walls' share it would lose its drag and overshoot
        # the terminal speed, and with it the CFL step).
        symplectic_euler(
            self._pos,
            self._vel,
            self._water_density,
            self._pressure_acc,
            self._viscosity_acc,
            self._surface_acc,
            n,
            dt,
            p.gravity,
            p.terminal_speed,
            self._airborne_density,
            p.rest_density,
            p.max_speed,
            self._new_pos,
            self._acc_magnitude,
        )
        self._last_max_acceleration = float(self._acc_magnitude[:n].max()) if n else 0.0
        if self._n_free:
            flight.advance(
                self._free_pos,
                self._free_vel,
                self._n_free,
                dt,
                p.gravity,
                self._drag_coefficient,
                self._lone_drag,
                p.max_speed,
                self._free_acc,
            )
            free_most = float(self._free_acc[: self._n_free].max())
            self._last_max_acceleration = max(self._last_max_acceleration, free_most)
            self._land_free(substep)
        lap("integrate")

        collide(
            self._pos,
            self._new_pos,
            self._vel,
            n,
            dt,
            self._surfaces,
            len(self._sink_ids),
            self._ground,
            self.bounds_min,
            self.bounds_max,
            p.restitution,
            p.friction,
            p.splash_speed,
            p.impact_friction,
            p.collision_offset,
            p.max_bounces,
            self._status,
        )
        self._pos, self._new_pos = self._new_pos, self._pos
        lap("collide")

        self._account(n)
        lap("account")

    def _sort_into_grid(self) -> None:
        """Neighbour grid: cell keys, counting sort, physical reorder of the particle arrays."""
        n = self._n
        x, y, z = self._pos
        assign_cells(x, y, z, n, self.bounds_min, 1.0 / self._h, self._grid_dims, self._keys)
        counting_sort(self._keys, n, self._n_cells, self._grid.cell_start, self._order)
        gather_float(self._pos, self._order, n, self._pos_spare)
        gather_float(self._vel, self._order, n, self._vel_spare)
        gather_int(self._ids, self._order, n, self._ids_spare)
        self._pos, self._pos_spare = self._pos_spare, self._pos
        self._vel, self._vel_spare = self._vel_spare, self._vel
        self._ids, self._ids_spare = self._ids_spare, self._ids

    def _rejoin_touched(self) -> bool:
        """Free drops within h of a particle of the substeps (sorted into the grid) rejoin them, at the end of
        the arrays; returns whether any did."""
        reach = self._h * (1.0 + flight.DISTANCE_SLACK)
        if not flight.touching(self._free_pos, self._n_free, self._pos, self._grid, reach, self._free_flag):
            return False
        self._n, self._n_free = flight.rejoin(
            self._free_flag,
            self._n_free,
            self._free_pos,
            self._free_vel,
            self._free_ids,
            self._free_landing,
            self._n,
            self._pos,
            self._vel,
            self._ids,
            self._density,
            self._lone_density,
        )
        return True

    def _take_free(self, substeps: int, dt: float) -> None:
        """Move the particles that meet nothing in the next ``substeps`` substeps out of the arrays, into the
        free store (:mod:`free_flight`), keeping the others' order."""
        n = self._n
        self._n_free = 0
        if not self.free_flight or n == 0:
            return
        p = self.params
        flight.plan(
            self._pos,
            self._vel,
            n,
            substeps,
            dt,
            p.gravity,
            self._drag_coefficient,
            self._lone_drag,
            p.max_speed,
            p.terminal_speed,
            self.bounds_min,
            1.0 / self._h,
            self._grid_dims,
            self._blocked,
            self._lists.fluid_count,
            self.bounds_min,
            self.bounds_max,
            flight.DEVIATION_CAP * self._h,
            self._ground,
            self._free_flag,
            self._deviation,
            self._landing[0],
            self._landing[1],
        )
        flight.crowded(
            self._pos,
            n,
            self._free_flag,
            self._deviation,
            self._h,
            self._crowd_cell,
            self.bounds_min,
            self._crowd_dims,
            self._crowd_keys,
            self._crowd_start,
            self._crowd_order,
        )
        free = self._free_flag[:n].astype(bool)
        m = int(free.sum())
        if m == 0:
            return
        self._free_pos[:, :m] = self._pos[:, :n][:, free]
        self._free_vel[:, :m] = self._vel[:, :n][:, free]
        self._free_ids[:m] = self._ids[:n][free]
        self._free_landing[:, :m] = self._landing[:, :n][:, free]
        self._landings = np.bincount(self._free_landing[0, :m], minlength=substeps + 1)
        kept = ~free
        b = n - m
        self._pos[:, :b] = self._pos[:, :n][:, kept]
        self._vel[:, :b] = self._vel[:, :n][:, kept]
        self._ids[:b] = self._ids[:n][kept]
        self._n, self._n_free = b, m

    def _land_free(self, substep: int) -> None:
        """Book the free drops that land on a delivering zone in this substep (their plan) and drop them."""
        if self._landings[substep] == 0:
            return
        delivered = np.zeros(len(self._zone_ids), dtype=np.int64)
        self._n_free = flight.land(
            substep, self._n_free, self._free_pos, self._free_vel, self._free_ids, self._free_landing, delivered
        )
        accounts = self._accounts
        for dense in np.flatnonzero(delivered):
            zone_id = int(self._zone_ids[dense])
            accounts.delivered[zone_id] += int(delivered[dense])
            accounts.untaken_zones[zone_id] += int(delivered[dense])

    def _return_free(self) -> None:
        """Put every free particle back at the end of the arrays (the frame's end)."""
        n, k = self._n, self._n_free
        self._pos[:, n : n + k] = self._free_pos[:, :k]
        self._vel[:, n : n + k] = self._free_vel[:, :k]
        self._ids[n : n + k] = self._free_ids[:k]
        self._density[n : n + k] = self._lone_density
        self._lists.fluid_count[n : n + k] = 0
        self._n, self._n_free = n + k, 0

    @staticmethod
    def _unit_groups() -> int:
        """Unit groups per colour for the pair passes: a few per thread, so that threads stay busy when
        units hold unequal numbers of particles (the result does not depend on it)."""
        return GROUPS_PER_THREAD * numba.get_num_threads()

    def _density_pass(self, n: int) -> None:
        """Density, pressure and the neighbour lists; widens the lists and repeats if one overflowed."""
        p = self.params
        while True:
            lists = self._lists
            density_sums(self._pos, n, self._h, self._grid, self._unit_groups(), self._boundary, lists, self._sums)
            fluid_most = int(lists.fluid_count[:n].max()) if n else 0
            boundary_most = int(lists.boundary_count[:n].max()) if n else 0
            if fluid_most > lists.fluid.shape[1]:
                lists = lists._replace(fluid=np.zeros((self.capacity, _widened(fluid_most)), dtype=np.int32))
            if boundary_most > lists.boundary.shape[1]:
                lists = lists._replace(boundary=np.zeros((self.capacity, _widened(boundary_most)), dtype=np.int32))
            if lists is self._lists:
                break
            self._lists = lists
        density_and_pressure(
            self._sums,
            n,
            self._h,
            self._mass,
            p.rest_density,
            p.stiffness,
            MIN_GRADIENT_MOMENT,
            self._density,
            self._pressure,
            self._pressure_term,
            self._volume,
            self._water_density,
        )

    def _account(self, n: int) -> None:
        """Book the particles the collisions removed, then compact the arrays to the live ones."""
        n_sinks, n_zones = len(self._sink_ids), len(self._zone_ids)
        counts = np.empty(2 + n_sinks + n_zones, dtype=np.int64)  # compact() fills it
        m = compact(self._status, n, self._pos, self._vel, self._density, self._lists.fluid_count, self._ids, counts)
        if m == n:
            return
        accounts = self._accounts
        for dense in np.flatnonzero(counts[1 : 1 + n_sinks]):
            sink_id = int(self._sink_ids[dense])
            accounts.absorbed[sink_id] += int(counts[1 + dense])
            accounts.untaken_sinks[sink_id] += int(counts[1 + dense])
        for dense in np.flatnonzero(counts[1 + n_sinks : 1 + n_sinks + n_zones]):
            zone_id = int(self._zone_ids[dense])
            accounts.delivered[zone_id] += int(counts[1 + n_sinks + dense])
            accounts.untaken_zones[zone_id] += int(counts[1 + n_sinks + dense])
        accounts.out_of_bounds += int(counts[1 + n_sinks + n_zones])
        self._n = m

    def _max_speed(self) -> float:
        n = self._n
        if n == 0:
            return 0.0
        v = self._vel[:, :n]
        return float(np.sqrt(np.max(np.einsum("ij,ij->j", v, v))))

    # ------------------------------------------------------------------ read-outs
    def _view(self, array: np.ndarray) -> np.ndarray:
        view = array[..., : self._n]
        view = view.T if view.ndim == 2 else view
        view.flags.writeable = False
        return view

    @property
    def count(self) -> int:
        """Particles alive."""
        return self._n

    @property
    def next_id(self) -> int:
        """The id the next particle added will get (ids are consecutive in the order particles are added)."""
        return self._next_id

    @property
    def positions(self) -> np.ndarray:
        """(N, 3) read-only view of the live particles' positions (m); valid until the next step."""
        return self._view(self._pos)

    @property
    def velocities(self) -> np.ndarray:
        """(N, 3) read-only view of the live particles' velocities (m/s); valid until the next step."""
        return self._view(self._vel)

    @property
    def densities(self) -> np.ndarray:
        """(N,) read-only view of the densities (kg/m³) of the last substep; particles added since have 0."""
        return self._view(self._density)

    @property
    def pressures(self) -> np.ndarray:
        """(N,) pressures (Pa) from the densities, p = k max(ρ − ρ0, 0)."""
        p = self.params
        return p.stiffness * np.maximum(self.densities - p.rest_density, 0.0)

    @property
    def ids(self) -> np.ndarray:
        """(N,) read-only view of the particles' ids: unique, in emission order, stable for a particle's life."""
        return self._view(self._ids)

    @property
    def ledger(self) -> Ledger:
        """Exact particle accounts now (see :class:`Ledger`)."""
        return self._accounts.snapshot(self._n)

    def take_sink_counts(self) -> dict[int, int]:
        """Particles absorbed per sink id since the last call."""
        taken = dict(sorted(self._accounts.untaken_sinks.items()))
        self._accounts.untaken_sinks.clear()
        return taken

    def take_zone_counts(self) -> dict[int, int]:
        """Particles delivered per ground zone id since the last call."""
        taken = dict(sorted(self._accounts.untaken_zones.items()))
        self._accounts.untaken_zones.clear()
        return taken
