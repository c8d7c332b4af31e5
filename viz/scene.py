"""What each game and simulation message becomes in Rerun, logged only when it changed.

A :class:`Scene` owns one ``rerun.RecordingStream`` and the last state it
logged: the parts, zones, cursors and water levels already drawn. Latched and
repeated messages (World, GameState, FlowState, Cursors) are compared with
that state, so a part's mesh is logged once when it appears and cleared once
when it goes, not every frame; particles are logged every frame they arrive.

Every log sets two timelines: ``sim_time`` (the message's own simulation
stamp, or for game-side messages the latest simulation time seen, so events
line up with the water) and ``step`` (the simulation step last reported by
SimStats). Rerun adds wall-clock ``log_time`` itself.

Takes messages but imports no rclpy, so it runs (and is tested) without a ROS
graph. A malformed message raises ValueError before anything of it is logged;
a bad element inside a good message (one unknown part, an impossible fill) is
reported through ``warn`` and skipped. The node calls :meth:`Scene.particles`
from its ROS callback and everything else from its state thread
(:mod:`viz.work`); the two share only the current simulation time and step.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import rerun as rr

from catchwater_game import parts
from catchwater_msgs_py import pointcloud, stamps
from viz import colours, meshes, paths
from viz.events import Event, EventTracker

#: Cell edge assumed until the first World arrives, metres (DESIGN.md §1).
DEFAULT_CELL_SIZE_M = 1.0
#: Drawn radius of one SPH particle, metres.
DEFAULT_PARTICLE_RADIUS_M = 0.03
#: Particle frames logged per second of simulated time: smooth to the eye, half the sim's 30 Hz, so a
#: recording holds half the bytes. Positions stay float32, colours packed RGBA (16 bytes a particle).
DEFAULT_PARTICLE_RATE_HZ = 15.0
#: Water meshes are re-logged only when the fill level crosses one of this many steps (0..1).
WATER_LEVELS = 25
#: Thickness of a ground zone's slab, metres (thin, so it reads as paint on the ground).
ZONE_THICKNESS_M = 0.01
#: Line radius of the world's bounding box, metres.
BOUNDS_LINE_RADIUS_M = 0.01
#: Line radius of a cursor's would-be links, metres.
LINK_LINE_RADIUS_M = 0.03
#: Width of a fair-share series against the player's own volume (px).
FAIR_SHARE_LINE_WIDTH = 1.0
VOLUME_LINE_WIDTH = 2.5


@dataclass(frozen=True)
class _PartView:
    type_name: str
    cell: tuple[int, int, int]
    orientation: int
    owner: int


def _cell(values) -> tuple[int, ...]:
    return tuple(int(c) for c in values)


def _finite_time(seconds: float) -> float | None:
    return float(seconds) if math.isfinite(seconds) and seconds >= 0 else None


class Scene:
    """Logs game and simulation messages to ``rec``, re-logging only what changed."""

    def __init__(
        self,
        rec: rr.RecordingStream,
        *,
        particle_radius_m: float = DEFAULT_PARTICLE_RADIUS_M,
        speed_full_scale_m_per_s: float = colours.SPEED_FULL_SCALE_M_PER_S,
        warn: Callable[[str], None] = lambda text: None,
        particle_rate_hz: float = DEFAULT_PARTICLE_RATE_HZ,
    ):
        if not particle_radius_m > 0:
            raise ValueError(f"particle radius must be positive, got {particle_radius_m!r} m")
        if not speed_full_scale_m_per_s > 0:
            raise ValueError(f"speed full scale must be positive, got {speed_full_scale_m_per_s!r} m/s")
        if not particle_rate_hz > 0:
            raise ValueError(f"particle rate must be positive, got {particle_rate_hz!r} Hz")
        self._rec = rec
        self._particle_period = 1.0 / float(particle_rate_hz)
        self._particles_at: float | None = None
        self._radius = float(particle_radius_m)
        self._full_scale = float(speed_full_scale_m_per_s)
        self._warn = warn
        self._events = EventTracker()
        self.sim_time = 0.0
        self.step = 0
        self.frames_logged = 0
        self._revision = -1
        self._grid: tuple | None = None
        self._cell_size = DEFAULT_CELL_SIZE_M
        self._parts: dict[int, _PartView] = {}
        self._zones: dict[int, tuple] = {}
        self._zone_cells: dict[int, tuple] = {}
        self._cursors: dict[int, tuple] = {}
        self._water: dict[int, int] = {}
        self._styled: dict[int, str] = {}

    # -- time and shared helpers ---------------------------------------------------------------

    def _at(self, sim_time: float | None = None) -> None:
        if sim_time is not None:
            checked = _finite_time(sim_time)
            if checked is None:
                self._warn(f"ignoring simulation time {sim_time!r} s (not finite and non-negative)")
            else:
                self.sim_time = checked
        self._rec.set_time(paths.SIM_TIME, duration=self.sim_time)
        self._rec.set_time(paths.STEP, sequence=self.step)

    def _log_events(self, events: list[Event]) -> None:
        for event in events:
            self._rec.log(paths.EVENTS, rr.TextLog(event.text, level=event.level))

    def _clear(self, path: str, *, recursive: bool = True) -> None:
        self._rec.log(path, rr.Clear(recursive=recursive))

    def start(self) -> None:
        """Log what never changes (the z-up world axes, the ledger series' names); build the part meshes once."""
        meshes.warm_up()
        self._rec.log(paths.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for term in paths.LEDGER_TERMS:
            self._rec.log(paths.ledger(term), rr.SeriesLines(names=[term.replace("_", " ")]), static=True)

    # -- world: bounds, parts, zones ----------------------------------------------------------

    def world(self, msg) -> None:
        revision = int(msg.revision)
        if revision < self._revision:
            self._warn(f"ignoring World revision {revision}, older than {self._revision} already drawn")
            return
        cell_size = float(msg.cell_size)
        if not (math.isfinite(cell_size) and cell_size > 0):
            self._warn(f"ignoring World revision {revision}: cell size {cell_size!r} m is not positive")
            return
        self._revision = revision
        self._at()
        grid = (_cell(msg.size), cell_size)
        regrid = grid != self._grid
        if regrid:
            self._grid = grid
            self._cell_size = cell_size
            size_m = np.asarray(grid[0], dtype=np.float64) * cell_size
            self._rec.log(
                paths.BOUNDS,
                rr.Boxes3D(mins=[[0.0, 0.0, 0.0]], sizes=[size_m], colors=[colours.BOUNDS], radii=BOUNDS_LINE_RADIUS_M),
                static=True,
            )
        self._log_events(self._events.world(msg))
        current = {}
        for p in msg.parts:
            try:
                view = _PartView(parts.by_code(p.type).name, _cell(p.cell), int(p.orientation), int(p.owner))
            except parts.UnknownPart as exc:
                self._warn(f"part #{p.id} not drawn: {exc}")
                continue
            current[int(p.id)] = view
            if regrid or self._parts.get(int(p.id)) != view:
                self._log_part(int(p.id), view)
        for pid in self._parts.keys() - current.keys():
            self._clear(paths.part(pid))
            self._clear(paths.water(pid))
            self._water.pop(pid, None)
        self._parts = current
        self._zone_cells = {int(z.owner): (_cell(z.min_cell), _cell(z.max_cell)) for z in msg.zones}
        self._log_zones()

    def _log_mesh(self, path: str, mesh, rgba) -> None:
        """One triangle mesh (vertices, triangles, normals) at ``path``, tinted ``rgba``."""
        self._rec.log(
            path,
            rr.Mesh3D(
                vertex_positions=mesh.vertices,
                triangle_indices=mesh.triangles,
                vertex_normals=mesh.normals,
                albedo_factor=rgba,
            ),
        )

    def _log_part(self, pid: int, view: _PartView) -> None:
        try:
            outer, inner = meshes.part_meshes(view.type_name, view.cell, view.orientation, self._cell_size)
        except ValueError as exc:
            self._warn(f"part #{pid} not drawn: {exc}")
            return
        colour = colours.player_colour(view.owner)
        self._log_mesh(paths.part(pid), outer, colours.with_alpha(colour, colours.PART_ALPHA))
        self._log_mesh(paths.part_inner(pid), inner, colours.with_alpha(colour, colours.INNER_ALPHA))
        self._water.pop(pid, None)

    def _log_zones(self) -> None:
        wanted = {
            owner: (cells, self._events.name(owner), self._cell_size) for owner, cells in self._zone_cells.items()
        }
        for owner, sig in wanted.items():
            if self._zones.get(owner) == sig:
                continue
            (lo, hi), name, cell_size = sig
            mins = [lo[0] * cell_size, lo[1] * cell_size, 0.0]
            sizes = [(hi[0] - lo[0]) * cell_size, (hi[1] - lo[1]) * cell_size, ZONE_THICKNESS_M]
            self._rec.log(
                paths.zone(owner),
                rr.Boxes3D(
                    mins=[mins],
                    sizes=[sizes],
                    labels=[name],
                    fill_mode="solid",
                    colors=[colours.with_alpha(colours.player_colour(owner), colours.ZONE_ALPHA)],
                ),
            )
        for owner in self._zones.keys() - wanted.keys():
            self._clear(paths.zone(owner))
        self._zones = wanted

    # -- game state, commands, cursors ---------------------------------------------------------

    def game_state(self, msg) -> None:
        self._at()
        self._log_events(self._events.game_state(msg))
        for pid in self._styled:
            self._style_series(pid)
        self._log_zones()

    def command_result(self, msg) -> None:
        self._at()
        self._log_events(self._events.command_result(msg))

    def cursors(self, msg) -> None:
        """Each player's ghost, cell box and would-be links; each of the three re-logged only when it changed."""
        self._at()
        seen = set()
        for c in msg.cursors:
            player = int(c.player)
            seen.add(player)
            cell = _cell(c.cell)
            links = tuple(b if a == 0 else a for a, b in ((int(k.part_a), int(k.part_b)) for k in c.links))
            ghost = (int(c.part_type), cell, int(c.orientation), bool(c.legal), self._cell_size)
            label = (cell, bool(c.legal), c.reason, self._events.name(player), self._cell_size)
            linked = (cell, bool(c.legal), tuple(self._parts[o].cell if o in self._parts else None for o in links))
            before = self._cursors.get(player, (None, None, None))
            if before[0] != ghost:
                self._log_ghost(player, *ghost)
            if before[1] != label:
                self._log_cursor_cell(player, *label)
            if before[2] != linked:
                self._log_cursor_links(player, *linked)
            self._cursors[player] = (ghost, label, linked)
        for player in self._cursors.keys() - seen:
            self._clear(paths.cursor(player))
            del self._cursors[player]

    def _log_ghost(self, player: int, part_type: int, cell, orientation_index: int, legal: bool, cell_size) -> None:
        tint = colours.GHOST_LEGAL if legal else colours.GHOST_ILLEGAL
        try:
            ghost, _ = meshes.part_meshes(parts.by_code(part_type).name, cell, orientation_index, cell_size)
        except ValueError:
            self._clear(paths.cursor(player), recursive=False)  # nothing (valid) selected: the cell box alone
            return
        self._log_mesh(paths.cursor(player), ghost, colours.with_alpha(tint, colours.GHOST_ALPHA))

    def _log_cursor_cell(self, player: int, cell, legal: bool, reason: str, name: str, cell_size: float) -> None:
        label = name if legal or not reason else f"{name}: {reason}"
        self._rec.log(
            paths.cursor_cell(player),
            rr.Boxes3D(
                mins=[np.asarray(cell, dtype=np.float64) * cell_size],
                sizes=[[cell_size] * 3],
                colors=[colours.player_colour(player)],
                labels=[label],
            ),
        )

    def _log_cursor_links(self, player: int, cell, legal: bool, targets) -> None:
        tint = colours.GHOST_LEGAL if legal else colours.GHOST_ILLEGAL
        centre = meshes.cell_centre(cell, self._cell_size)
        strips = [[centre, meshes.cell_centre(t, self._cell_size)] for t in targets if t is not None]
        if strips:
            self._rec.log(paths.cursor_links(player), rr.LineStrips3D(strips, colors=[tint], radii=LINK_LINE_RADIUS_M))
        else:
            self._clear(paths.cursor_links(player), recursive=False)

    # -- simulation: particles, water, scores, stats -------------------------------------------

    def particles(self, msg) -> None:
        """One frame of the particle cloud (x, y, z, speed), coloured by speed; a frame closer than the
        particle period (in simulated time) to the last one logged is skipped."""
        stamp = stamps.to_seconds(msg.header.stamp)
        last = self._particles_at
        if last is not None and 0.0 <= stamp - last < self._particle_period * (1.0 - 1e-6):
            return
        fields = pointcloud.from_pointcloud2(msg)
        xyz = pointcloud.xyz_of(fields)
        self._particles_at = stamp
        speed = fields.get("speed")
        if speed is None:
            tint = colours.speed_colours(np.zeros(1), self._full_scale)
        else:
            tint = colours.speed_colours(speed, self._full_scale)
        self._at(stamp)
        self._rec.log(paths.PARTICLES, rr.Points3D(xyz.astype(np.float32, copy=False), colors=tint, radii=self._radius))
        self.frames_logged += 1

    def flows(self, msg) -> None:
        """Water inside each part, from its fill level; re-logged only when the level moves a step."""
        self._at(float(msg.sim_time))
        for flow in msg.parts:
            pid = int(flow.part_id)
            view = self._parts.get(pid)
            fill = float(flow.fill)
            if view is None:
                continue
            if not 0.0 <= fill <= 1.0:
                self._warn(f"part #{pid}: fill {fill!r} outside [0, 1], water not drawn")
                continue
            level = round(fill * WATER_LEVELS)
            if self._water.get(pid, 0) == level:
                continue
            self._water[pid] = level
            body = meshes.water_mesh(view.type_name, view.orientation, level / WATER_LEVELS, view.cell, self._cell_size)
            if body is None:
                self._clear(paths.water(pid))
            else:
                self._log_mesh(paths.water(pid), body, colours.WATER)

    def _style_series(self, player: int) -> None:
        name = self._events.name(player)
        if self._styled.get(player) == name:
            return
        self._styled[player] = name
        colour = colours.player_colour(player)
        self._rec.log(
            paths.score(player), rr.SeriesLines(names=[name], colors=[colour], widths=[VOLUME_LINE_WIDTH]), static=True
        )
        self._rec.log(
            paths.fair_share(player),
            rr.SeriesLines(names=[f"{name} fair share"], colors=[colour], widths=[FAIR_SHARE_LINE_WIDTH]),
            static=True,
        )

    def scores(self, msg) -> None:
        """Each player's volume and fair share (m³), and the water ledger."""
        self._at(float(msg.sim_time))
        for score in msg.players:
            player = int(score.player)
            self._style_series(player)
            self._rec.log(paths.score(player), rr.Scalars(float(score.volume)))
            self._rec.log(paths.fair_share(player), rr.Scalars(float(score.fair_share)))
        for term in paths.LEDGER_TERMS:
            self._rec.log(paths.ledger(term), rr.Scalars(float(getattr(msg, term))))

    def sim_stats(self, msg) -> None:
        self.step = int(msg.step)
        self._at(float(msg.sim_time))
        figures = {
            "particles": msg.particles,
            "real_time_factor": msg.real_time_factor,
            "substeps": msg.substeps,
            "dt_ms": msg.dt * 1e3,
        }
        for name in paths.SIM_STATS:
            self._rec.log(paths.sim_stat(name), rr.Scalars(float(figures[name])))
        stages = {
            "total": msg.frame_ms,
            "sph": msg.sph_ms,
            "collision": msg.collision_ms,
            "flow": msg.flow_ms,
            "publish": msg.publish_ms,
        }
        for stage in paths.FRAME_STAGES:
            self._rec.log(paths.frame_ms(stage), rr.Scalars(float(stages[stage])))
