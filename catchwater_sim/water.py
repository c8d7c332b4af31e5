"""The water of one game: SPH particles, part geometry and the pipe flow network, coupled frame by frame.

Pure Python and numba, no ROS: the ``sim`` node (:mod:`catchwater_sim.node`) wraps one :class:`Water`
and publishes what it reports. One :meth:`Water.step_frame` advances exactly one frame of
``1 / frame_rate_hz`` simulated seconds, whatever the wall clock does:

1. Rain (:class:`~catchwater_sim.sources.Rain`) and the water the network handed back last frame
   (:class:`~catchwater_sim.sources.ReEmitter`) enter as particles.
2. The SPH (:class:`~catchwater_sim.sph.Fluid`) runs the frame in its fixed substeps; the part walls
   stop particles, and three kinds of sink remove and count them: each catcher's transducer disc, a
   disc over each open upward mouth (it catches rain like a small catcher), and the ground, which
   delivers to the zone under the particle.
3. Transducer counts become smooth rates (:class:`~catchwater_sim.flow.TransducerAverage`, time
   constant ``transducer_tau_s``); rain caught by mouths enters at the rate counted this frame. The flow
   network (:class:`~catchwater_sim.flow.FlowNetwork`) steps once with them: water reaching the ground
   through a downward connector on the ground layer is delivered to the zone's owner; water at an open
   connector, or overflowing a full catcher's rim, is queued for step 1 of the next frame.

:meth:`Water.set_world` switches to a new world revision between frames: new walls, sinks and ground
zones for the SPH (particles in flight are kept) and a rebuilt network, whose removed parts' water is
released as particles where they stood. Sim time, not wall time, drives everything, and the only
random source is seeded from the rain's seed, so the same seed and world give the same scores.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from catchwater_model.geometry import GeometryError, Surfaces, collision_surfaces, transducers
from catchwater_model.geometry.catcher import RIM_HALF_SIDE
from catchwater_model.parts import WALL_THICKNESS
from catchwater_model.world import World, Zone
from catchwater_sim.config import MM_PER_H_IN_M_PER_S, SimConfig
from catchwater_sim.flow import (
    RIM,
    Emission,
    FlowNetwork,
    FlowParams,
    FlowResult,
    InvalidNetwork,
    TransducerAverage,
    full_bore_velocity,
)
from catchwater_sim.scoring import ScoreSheet, player_scores
from catchwater_sim.sources import DROP_SPREAD_CELLS, Outlet, Rain, ReEmitter, Shape
from catchwater_sim.sph import Fluid
from catchwater_sim.state_file import RainState, SavedState
from catchwater_sim.stream_tags import NO_STREAM, StreamTags
from catchwater_sim.world_spec import InvalidWorld, WorldSpec, from_world

#: Sink ids: part id × SINK_SLOTS + slot, slot 0 the catcher's transducer, 1 + c the mouth of connector c
#: (parts have at most 5 connectors), so ids are unique and stable across world revisions.
SINK_SLOTS = 8
TRANSDUCER_SLOT = 0
#: Outlet key code of a removed part's released water (connectors are >= 0, the rim is RIM = -1).
RELEASE = -2
#: Ground-zone id of ground no zone covers: it absorbs (delivered, to no player) like any zone. Player
#: ids are uint32, so this one is never a player's.
UNOWNED = 2**32
#: Triangles of a mouth's sink disc.
MOUTH_SECTIONS = 16
#: Spacings of air kept above the rain slab at the top of the fluid's box.
RAIN_MARGIN_SPACINGS = 2
#: The game's tally waits, after the rain's duration, until all but ``SimConfig.tally_settled_fraction`` of
#: the rain that fell has landed (on the ground, or lost), so that water still running down a long network
#: counts ...
#: ... but no longer than this many simulated seconds (water standing in a dead end never lands).
SETTLE_LIMIT_S = 6.0


@dataclass(frozen=True)
class FrameReport:
    """What one frame did; times are wall-clock milliseconds of this frame's work."""

    frame: int
    sim_time: float
    substeps: int
    dt: float
    alive: int
    emitted: int
    sph_ms: float
    collision_ms: float
    flow_ms: float
    max_speed: float
    #: Particles that started the frame in free flight (outside the SPH's substep passes).
    free: int = 0


class _Surfaces(NamedTuple):
    """What the SPH needs from one world revision's geometry: wall triangles, transducer discs (both
    :class:`catchwater_model.geometry.Surfaces`) and the ground-zone grid (nx, ny) of zone ids."""

    walls: Surfaces
    transducers: Surfaces
    ground: np.ndarray


def _disc(centre, direction, radius: float, sections: int) -> np.ndarray:
    """A disc of ``sections`` triangles (sections, 3, 3) m, normal along ``direction``."""
    d = np.asarray(direction, dtype=np.float64)
    helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(d, helper)
    u /= np.linalg.norm(u)
    w = np.cross(d, u)
    angles = 2.0 * math.pi * np.arange(sections + 1) / sections
    rim = np.asarray(centre) + radius * (np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * w)
    tris = np.empty((sections, 3, 3))
    tris[:, 0] = centre
    tris[:, 1] = rim[:-1]
    tris[:, 2] = rim[1:]
    return tris


class Water:
    """SPH + geometry + flow network of one game (see the module docstring).

    ``restored`` carries on from a :class:`SavedState` of the same game (a restarted node; the caller
    checks :meth:`SavedState.fits`): its scores, totals, sim time and rain progress continue; its water
    in flight, in catchers and in pipes is booked as lost.
    """

    def __init__(self, config: SimConfig, world: WorldSpec, restored: SavedState | None = None) -> None:
        self.config = config
        self.params = config.sph_params()
        self.frame_dt = config.frame_period_s
        self.particle_volume = self.params.particle_volume
        self.world = world
        extent = world.extent_m
        headroom = self.params.terminal_speed * self.frame_dt + RAIN_MARGIN_SPACINGS * self.params.spacing
        self.fluid = Fluid(
            self.params,
            bounds_min=(0.0, 0.0, 0.0),
            bounds_max=(extent[0], extent[1], extent[2] + headroom),
            capacity=config.particle_budget,
        )
        flow_params = FlowParams(capacity=config.pipe_capacity_m3_s, cell_size=world.cell_size, bore=config.pipe_bore_m)
        try:
            self.network = FlowNetwork(world.parts, world.links, world.size, world.zones, flow_params)
        except InvalidNetwork as exc:
            raise InvalidWorld(f"world revision {world.revision}: {exc}") from None
        self.transducers = TransducerAverage(config.transducer_tau_s)
        top = extent[2] + headroom - self.params.spacing
        self.rain = Rain((extent[0], extent[1]), top, self.params.terminal_speed, self.particle_volume)
        self.reemitter = ReEmitter(self.params.spacing, self.params.max_speed)
        self.streams = StreamTags()
        self._seed = config.seed
        self._rain_rng, self._outlet_rng = _random_streams(self._seed)
        self._zone_particles: Counter = Counter()
        self._pipe_delivered: dict[int, float] = {}
        self._pipe_unowned = 0.0
        self._carried_players: dict[int, float] = {}
        self._carried_unowned = 0.0
        self._carried_fallen = 0.0
        self._carried_by_pipe: dict[int, float] = {}
        self._carried_out_of_bounds = self._carried_refused = 0.0
        #: Water on its way (in flight, in catchers, in pipes) when the simulation last stopped, m³.
        self._lost_at_restarts = 0.0
        self._frame_base = 0
        self._time_base = 0.0
        self.frame = 0
        #: Sim time at which the rain's duration was first seen used up (None while it rains or never did).
        #: The frame the rain's duration ran out on (frames, not sim time: the limit below is then met on the
        #: same frame of the rain whatever sim time the rain began at; issue 32).
        self._rain_ended_frame: int | None = None
        self.last_flow: FlowResult | None = None
        self._apply_surfaces(self._surfaces(world))
        if restored is not None:
            self._restore(restored)

    # ------------------------------------------------------------------ inputs
    @property
    def sim_time(self) -> float:
        """Simulated seconds: exactly frame_dt per frame since the start (or the restored time)."""
        return self._time_base + (self.frame - self._frame_base) * self.frame_dt

    def set_rain(
        self, raining: bool, intensity_mm_h: float = 0.0, duration_s: float = 0.0, seed: int = 0, key: str | None = None
    ) -> None:
        """Rain on or off at ``intensity_mm_h`` (0: the configured default) for ``duration_s`` of sim time
        (0: until switched off). A new rain (see :meth:`Rain.control`) reseeds the random source with
        ``seed`` (0: the configured seed)."""
        intensity = intensity_mm_h if intensity_mm_h > 0 else self.config.rain_intensity_mm_h
        if self.rain.control(raining, intensity * MM_PER_H_IN_M_PER_S, duration_s, key):
            self._seed = seed if seed > 0 else self.config.seed
            self._rain_rng, self._outlet_rng = _random_streams(self._seed)

    def set_world(self, world: WorldSpec) -> None:
        """Switch to a new world revision (between frames); on invalid input nothing changes."""
        if not world.same_grid(self.world):
            raise InvalidWorld(
                f"world revision {world.revision} changes the grid from {self.world.size} × {self.world.cell_size} m "
                f"to {world.size} × {world.cell_size} m; a new grid needs a new simulation"
            )
        surfaces = self._surfaces(world)
        old_nodes = self.network.topology.nodes
        try:
            releases = self.network.rebuild(world.parts, world.links, world.zones)
        except InvalidNetwork as exc:
            raise InvalidWorld(f"world revision {world.revision}: {exc}") from None
        self.world = world
        drop = DROP_SPREAD_CELLS * world.cell_size
        for release in releases:
            self.reemitter.add((release.part_id, RELEASE), self._drop(release.position, drop), release.volume)
        catchers = [pid for pid, node in self.network.topology.nodes.items() if node.part_type.is_catcher]
        for pid, volume in self.transducers.retain(catchers).items():
            self.reemitter.add((pid, RELEASE), self._drop(old_nodes[pid].centre, drop), volume)
        self._apply_surfaces(surfaces)

    @staticmethod
    def _drop(position, spread: float) -> Outlet:
        return Outlet(Shape.DROP, tuple(position), (0.0, 0.0, 1.0), spread)

    def _surfaces(self, world: WorldSpec) -> _Surfaces:
        """Walls, transducer discs and the ground-zone grid of ``world``; InvalidWorld if its geometry fails."""
        placed = world.parts
        try:
            walls = collision_surfaces(placed, world.cell_size)
            discs = transducers(placed, world.cell_size)
        except (GeometryError, ValueError) as exc:
            raise InvalidWorld(f"world revision {world.revision}: {exc}") from None
        grid = np.full(world.size[:2], UNOWNED, dtype=np.int64)
        for zone in world.zones:
            grid[zone.min_cell[0] : zone.max_cell[0], zone.min_cell[1] : zone.max_cell[1]] = zone.owner
        return _Surfaces(walls, discs, grid)

    def _apply_surfaces(self, surfaces: _Surfaces) -> None:
        """Hand the walls, the sinks (transducers, and a disc over each open upward mouth of the current
        network) and the ground zones to the SPH."""
        cell = self.world.cell_size
        sink_tris = [surfaces.transducers.triangles]
        sink_ids = [surfaces.transducers.part_ids * SINK_SLOTS + TRANSDUCER_SLOT]
        for pid, connector, centre in self.network.topology.open_mouths():
            radius = self.network.topology.nodes[pid].part_type.radius * cell
            disc = _disc(centre, (0.0, 0.0, 1.0), radius, MOUTH_SECTIONS)
            sink_tris.append(disc)
            sink_ids.append(np.full(len(disc), pid * SINK_SLOTS + 1 + connector, dtype=np.int64))
        self.fluid.set_surfaces(surfaces.walls.triangles, surfaces.walls.normals)
        self.fluid.set_sinks(np.concatenate(sink_tris).reshape(-1, 3, 3), np.concatenate(sink_ids))
        self.fluid.set_ground_zones(surfaces.ground, cell)

    # ------------------------------------------------------------------ the frame
    def step_frame(self) -> FrameReport:
        """Advance one frame of ``frame_dt`` s (see the module docstring)."""
        dt = self.frame_dt
        clock = time.perf_counter()
        rain_pos, rain_vel = self.rain.particles(dt, self._rain_rng)
        back_pos, back_vel = self.reemitter.particles(dt, self._outlet_rng)
        positions = np.concatenate([rain_pos, back_pos])
        velocities = np.concatenate([rain_vel, back_vel])
        if len(positions):
            np.clip(positions, self.fluid.bounds_min, self.fluid.bounds_max, out=positions)
            first_id = self.fluid.next_id
            taken = self.fluid.add_particles(positions, velocities)
            self.streams.added(first_id, self._stream_numbers(len(rain_pos))[:taken])
        emit_ms = 1e3 * (time.perf_counter() - clock)

        stats = self.fluid.step_frame(dt)

        clock = time.perf_counter()
        self._flow_step(dt)
        flow_ms = 1e3 * (time.perf_counter() - clock)
        self.frame += 1
        if not self.rain.over:
            self._rain_ended_frame = None
        elif self._rain_ended_frame is None:
            self._rain_ended_frame = self.frame
        collision_ms = stats.stage_ms.get("collide", 0.0)
        return FrameReport(
            frame=self.frame,
            sim_time=self.sim_time,
            substeps=stats.substeps,
            dt=stats.dt,
            alive=stats.alive,
            emitted=len(positions),
            sph_ms=emit_ms + stats.total_ms - collision_ms,
            collision_ms=collision_ms,
            flow_ms=flow_ms,
            max_speed=stats.max_speed,
            free=stats.free,
        )

    def _stream_numbers(self, rain: int) -> np.ndarray:
        """The stream of each particle of this frame: none for the rain and a removed part's water, its
        outlet's for a jet or a spill (:mod:`catchwater_sim.stream_tags`)."""
        numbers = [np.full(rain, NO_STREAM, np.int32)]
        for key, shape, count in self.reemitter.last_emitted:
            number = NO_STREAM if shape is Shape.DROP else self.streams.number(key)
            numbers.append(np.full(count, number, np.int32))
        return np.concatenate(numbers)

    def _flow_step(self, dt: float) -> None:
        """Sink counts → transducer rates and mouth inflows → one network step → deliveries and outlets."""
        volume = self.particle_volume
        counted: dict[int, float] = {}
        mouths: dict[tuple[int, int], float] = {}
        for sink_id, count in self.fluid.take_sink_counts().items():
            pid, slot = divmod(sink_id, SINK_SLOTS)
            if slot == TRANSDUCER_SLOT:
                counted[pid] = count * volume
            else:
                mouths[(pid, slot - 1)] = count * volume / dt
        self._zone_particles.update(self.fluid.take_zone_counts())
        rates = self.transducers.step(dt, counted)
        result = self.network.step(dt, rates, mouths)
        for owner, delivered in result.delivered.items():
            self._pipe_delivered[owner] = self._pipe_delivered.get(owner, 0.0) + delivered
        self._pipe_unowned += result.delivered_unowned
        for emission in result.emissions:
            self.reemitter.add((emission.part_id, emission.connector), self._outlet(emission), emission.volume)
        self.last_flow = result

    def _outlet(self, emission: Emission) -> Outlet:
        """How the water leaving by ``emission`` becomes particles: a rim spill, a mouth spill or a jet."""
        cell = self.world.cell_size
        if emission.connector == RIM:
            return Outlet(Shape.SPILL_SQUARE, emission.position, emission.direction, RIM_HALF_SIDE * cell)
        radius = self.network.topology.nodes[emission.part_id].part_type.radius * cell
        if emission.direction[2] > 0:
            return Outlet(Shape.SPILL_ROUND, emission.position, emission.direction, radius + WALL_THICKNESS * cell)
        speed = max(full_bore_velocity(radius), emission.rate / (math.pi * radius * radius))
        return Outlet(Shape.JET, emission.position, emission.direction, radius, speed)

    # ------------------------------------------------------------------ read-outs
    @property
    def positions(self) -> np.ndarray:
        """(N, 3) live particle positions (m), a read-only view valid until the next frame."""
        return self.fluid.positions

    @property
    def speeds(self) -> np.ndarray:
        """(N,) live particle speeds (m/s)."""
        return np.linalg.norm(self.fluid.velocities, axis=1)

    def stream_tags(self) -> tuple[np.ndarray, np.ndarray]:
        """Each live particle's stream (0: none; :mod:`catchwater_sim.stream_tags`) and its emission order
        among the live particles (0 for the oldest; float32-exact while fewer than 2**24 ids apart)."""
        ids = self.fluid.ids
        if len(ids) == 0:
            return np.zeros(0, np.int32), np.zeros(0, np.int64)
        oldest = int(ids.min())
        self.streams.forget_before(oldest)
        return self.streams.of(ids), ids - oldest

    def delivered_by_pipes(self) -> dict[int, float]:
        """Owner → m³ the network delivered through ground connectors since this Water began."""
        return dict(self._pipe_delivered)

    def delivered_by_particles(self) -> dict[int, float]:
        """Owner → m³ of particles that reached the owner's ground since this Water began."""
        return {o: n * self.particle_volume for o, n in self._zone_particles.items() if o != UNOWNED}

    def _by_pipe(self) -> dict[int, float]:
        """Owner → m³ pipes ran onto the owner's ground, restarts included."""
        by_pipe = dict(self._carried_by_pipe)
        for owner, v in self._pipe_delivered.items():
            by_pipe[owner] = by_pipe.get(owner, 0.0) + v
        return by_pipe

    def _delivered(self) -> tuple[dict[int, float], float]:
        volumes = dict(self._carried_players)
        for owner, v in [*self.delivered_by_particles().items(), *self._pipe_delivered.items()]:
            volumes[owner] = volumes.get(owner, 0.0) + v
        unowned = self._carried_unowned + self._pipe_unowned + self._zone_particles[UNOWNED] * self.particle_volume
        return volumes, unowned

    def scores(self) -> ScoreSheet:
        """Scores and the ledger now (see :mod:`catchwater_sim.scoring`)."""
        volume = self.particle_volume
        ledger = self.fluid.ledger
        volumes, unowned = self._delivered()
        delivered = math.fsum(volumes.values()) + unowned
        fallen = self._carried_fallen + self.rain.count * volume
        in_flight, in_catchers = ledger.alive * volume, self.transducers.total_held
        in_pipes = self.network.total_stored + self.reemitter.total_pending
        out_of_bounds = self._carried_out_of_bounds + ledger.out_of_bounds * volume
        refused = self._carried_refused + ledger.refused * volume
        return ScoreSheet(
            sim_time=self.sim_time,
            players=player_scores(
                volumes, delivered, self.world.zone_areas(), self.world.ground_cells, self._by_pipe()
            ),
            fallen=fallen,
            in_flight=in_flight,
            in_catchers=in_catchers,
            in_pipes=in_pipes,
            delivered=delivered,
            lost=math.fsum((out_of_bounds, refused, self._lost_at_restarts)),
            rain_time=self.rain.elapsed_s,
            rain_over=self._settled(fallen, in_flight + in_catchers + in_pipes),
            lost_out_of_bounds=out_of_bounds,
            lost_refused=refused,
            lost_at_restart=self._lost_at_restarts,
        )

    def _settled(self, fallen: float, on_its_way: float) -> bool:
        """The rain's duration has passed and what it left on its way has landed (or had its time)."""
        if not self.rain.over:
            return False
        ended = self.frame if self._rain_ended_frame is None else self._rain_ended_frame
        return on_its_way <= self.config.tally_settled_fraction * fallen or self.frame - ended >= round(
            SETTLE_LIMIT_S / self.frame_dt
        )

    # ------------------------------------------------------------------ persistence
    def saved_state(self) -> SavedState:
        """A snapshot to carry on from after a restart (see :mod:`catchwater_sim.state_file`)."""
        sheet = self.scores()
        volumes, unowned = self._delivered()
        rain = self.rain
        return SavedState(
            revision=self.world.revision,
            size=self.world.size,
            cell_size=self.world.cell_size,
            frame=self.frame,
            sim_time=self.sim_time,
            fallen=sheet.fallen,
            in_flight=sheet.in_flight,
            in_catchers=sheet.in_catchers,
            in_pipes=sheet.in_pipes,
            lost=sheet.lost,
            delivered_players=volumes,
            delivered_unowned=unowned,
            rain=RainState(rain.key, rain.raining, rain.rate_m_s, rain.duration_s, rain.elapsed_s, self._seed),
            by_pipe_players=self._by_pipe(),
            lost_out_of_bounds=sheet.lost_out_of_bounds,
            lost_refused=sheet.lost_refused,
        )

    def _restore(self, state: SavedState) -> None:
        self._carried_players = dict(state.delivered_players)
        self._carried_unowned = state.delivered_unowned
        self._carried_fallen = state.fallen
        self._carried_by_pipe = dict(state.by_pipe_players)
        self._carried_out_of_bounds, self._carried_refused = state.lost_out_of_bounds, state.lost_refused
        # What was on its way when the simulation stopped is lost at the restart.
        on_its_way = state.in_flight + state.in_catchers + state.in_pipes
        self._lost_at_restarts = state.lost - state.lost_out_of_bounds - state.lost_refused + on_its_way
        self._frame_base = self.frame = state.frame
        self._time_base = state.sim_time
        r = state.rain
        self.rain.control(r.raining, r.rate_m_s, r.duration_s, r.key)
        self.rain.elapsed_s = r.elapsed_s
        self._seed = r.seed
        self._rain_rng, self._outlet_rng = _random_streams(r.seed, state.frame)


def _random_streams(*key: int) -> tuple[np.random.Generator, np.random.Generator]:
    """The rain's and the outlets' random sources, seeded from ``key``: apart, so that the same rain falls
    whatever is built under it (a structure's outlets draw numbers too), and two structures are compared
    under one rain."""
    return np.random.default_rng([*key, 0]), np.random.default_rng([*key, 1])


def warm_up(config: SimConfig, frames: int = 45) -> None:
    """Rain for ``frames`` frames on a catcher over a pipe, and drop the result: numba loads each kernel from
    its cache on the first call, so a warm spare of the sim node (catchwater_game.ops.launcher) does it while it
    waits, and a restarted sim is not slowed by it."""
    world = World((2, 2, 2))
    world.place("vertical_catcher", (0, 0, 1), 0, owner=1)
    world.place("straight", (0, 0, 0), 0, owner=1)
    water = Water(config, from_world(world, [Zone(1, (0, 0), (2, 2))]))
    water.set_rain(True, duration_s=frames * water.frame_dt)
    for _ in range(frames):
        water.step_frame()
    water.scores()
    water.saved_state()
