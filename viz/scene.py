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
from its ROS callback, :meth:`Scene.free_water` from its surface thread and
everything else from its state thread (:mod:`viz.work`); they share only the
current simulation time and step (Rerun's time is per thread).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
import rerun as rr

from catchwater_model import orientation as rotations
from catchwater_model import parts
from catchwater_model.world import PlacedPart
from catchwater_msgs_py import pointcloud, stamps
from catchwater_msgs_py.codes import Phase
from viz import blueprint, colours, meshes, panel, paths, streams, surface
from viz.cloud_limit import CloudLimit
from viz.events import Event, EventTracker

#: Cell edge assumed until the first World arrives, metres.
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
#: A part's two skins, as the live board names its entities (meshes.part_meshes' order).
BOARD_SKINS = ("outer", "inner")
#: Rain is drawn as streaks: each spray drop the length it falls in this long (a camera's exposure), as thick
#: as this fraction of the drawn particle radius.
STREAK_EXPOSURE_S = 1.0 / 30.0
STREAK_RADIUS_FRACTION = 0.5
#: A stream's tube is never drawn thicker than this many particle radii (slow water close together).
STREAM_MAX_RADIUS_FRACTION = 2.0
#: A zone's collected water is drawn as a level on its ground this many times the depth it would stand at if
#: it pooled there (volume / zone area): a default game's 5 m³ on a 32 m² zone is 0.16 m deep, 0.5 m drawn
#: (at 5x it hid the parts standing on the ground).
ZONE_LEVEL_SCALE = 3.0
#: Line radius of the edges that draw a zone's water level, metres.
ZONE_WATER_LINE_RADIUS_M = 0.03
#: Line radius of the world's bounding box, metres.
BOUNDS_LINE_RADIUS_M = 0.01
#: Line radius of a cursor's would-be links, metres.
LINK_LINE_RADIUS_M = 0.03
#: A ghost's open-connector arrows: start and length as fractions of the cell (from its centre), shaft radius
#: as a fraction of the cell; short, so they point the way without crossing into the next cell's part.
OPEN_ARROW_START = 0.45
OPEN_ARROW_LENGTH = 0.35
OPEN_ARROW_RADIUS_M = 0.02
#: Line radius of the wire box drawn around a ghost's cell, metres.
GHOST_BOX_RADIUS_M = 0.015
#: Radius of the (nearly invisible) point that carries a cursor's name label, metres.
LABEL_POINT_RADIUS_M = 0.01
#: Width of a fair-share series against the player's own volume (px).
FAIR_SHARE_LINE_WIDTH = 1.0
VOLUME_LINE_WIDTH = 2.5


def _cell(values) -> tuple[int, ...]:
    return tuple(int(c) for c in values)


def drawn_fill(flow) -> float:
    """How full a part is drawn, 0..1 of its bore, from its PartFlow: the flow model's ``fill``.

    The one place the drawing reads the flow state, so that when the flow model's depth relation
    changes the drawing follows by changing this alone.
    """
    return float(flow.fill)


def _rain_streaks(found, speeds: np.ndarray | None, radius: float, in_streams: np.ndarray) -> rr.LineStrips3D:
    """Spray as rain reads: each drop a short streak up from it, as long as the way it fell in
    :data:`STREAK_EXPOSURE_S` at its speed (the cloud has no directions: rain falls, and a splash's short
    streak is hardly more than a dot), at least its diameter. Drops drawn in a stream (``in_streams``, cloud
    indices) are left out."""
    drops = np.asarray(found.spray, np.float32).reshape(-1, 3)
    index = np.asarray(found.spray_index)
    if len(in_streams) and len(index) == len(drops):
        alone = ~np.isin(index, in_streams)
        drops, index = drops[alone], index[alone]
    if speeds is not None and len(index) == len(drops) and (len(index) == 0 or index.max() < len(speeds)):
        length = np.maximum(np.asarray(speeds, np.float32)[index] * STREAK_EXPOSURE_S, 2 * radius)
    else:
        length = np.full(len(drops), 2 * radius, np.float32)
    tops = drops.copy()
    tops[:, 2] += length
    strips = np.stack([drops, tops], axis=1) if len(drops) else np.zeros((0, 2, 3), np.float32)
    return rr.LineStrips3D(strips, colors=[colours.SPRAY], radii=STREAK_RADIUS_FRACTION * radius)


def _finite_time(seconds: float) -> float | None:
    return float(seconds) if math.isfinite(seconds) and seconds >= 0 else None


def _mesh3d(mesh: meshes.TriMesh, rgba) -> rr.Mesh3D:
    """A triangle mesh (vertices, triangles, normals) tinted ``rgba``: a part's skin or its water."""
    return rr.Mesh3D(
        vertex_positions=mesh.vertices, triangle_indices=mesh.triangles, vertex_normals=mesh.normals, albedo_factor=rgba
    )


class Scene:
    """Logs game and simulation messages to ``rec``, re-logging only what changed."""

    def __init__(
        self,
        rec: rr.RecordingStream,
        *,
        particle_radius_m: float = DEFAULT_PARTICLE_RADIUS_M,
        speed_full_scale_m_per_s: float = colours.SPEED_FULL_SCALE_M_PER_S,
        surface_params: surface.SurfaceParams | None = None,
        reconstruct: Callable[[np.ndarray], surface.Surface] | None = None,
        warn: Callable[[str], None] = lambda text: None,
        particle_rate_hz: float = DEFAULT_PARTICLE_RATE_HZ,
        cloud_limit: CloudLimit | None = None,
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
        #: Frames not logged because they came sooner than the particle period after the last one.
        self.frames_skipped_by_rate = 0
        #: What a cloud may add to the recording (points, bytes a second): beyond it, it is refused.
        self.cloud_limit = cloud_limit or CloudLimit()
        self._radius = float(particle_radius_m)
        self._full_scale = float(speed_full_scale_m_per_s)
        self._surface = surface_params or surface.SurfaceParams()
        #: The surface of a cloud: in this thread by default; the node passes a SurfaceProcess.
        self._reconstruct = reconstruct or (lambda xyz: surface.reconstruct(xyz, self._surface))
        self._warn = warn
        self._events = EventTracker()
        self.sim_time = 0.0
        self.step = 0
        self.frames_logged = 0
        self.surfaces_logged = 0
        self._revision = -1
        self._grid: tuple | None = None
        self._cell_size = DEFAULT_CELL_SIZE_M
        self._parts: dict[int, PlacedPart] = {}
        #: (owner, part type) → the (cell, orientation) of each of its parts on the live board.
        self._board: dict[tuple[int, str], list] = {}
        self._zones: dict[int, tuple] = {}
        self._zone_cells: dict[int, tuple] = {}
        self._cursors: dict[int, tuple] = {}
        self._water: dict[int, int] = {}
        self._styled: dict[int, str] = {}
        self._state = None
        self._scores = None
        #: The speeds and the stream tags (stream, order) of the last particle frame logged (the viz node
        #: hands them to free_water with it).
        self.last_speeds: np.ndarray | None = None
        self.last_tags: tuple[np.ndarray, np.ndarray] | None = None
        self._zone_levels: dict[int, float] = {}
        self._rain_duration_s: float | None = None
        self._panel_text: str | None = None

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
        for term in paths.WATER_SERIES:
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
        self._rec.log(paths.WORLD_REVISION, rr.Scalars(float(revision)))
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
            self._rec.send_blueprint(blueprint.default_blueprint(size_m))  # the camera framed on this world
        self._log_events(self._events.world(msg))
        current = {}
        for p in msg.parts:
            try:
                view = PlacedPart(int(p.id), parts.by_code(p.type), _cell(p.cell), int(p.orientation), int(p.owner))
            except (parts.UnknownPart, rotations.InvalidOrientation) as exc:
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
        self._log_board(regrid)
        self._zone_cells = {int(z.owner): (_cell(z.min_cell), _cell(z.max_cell)) for z in msg.zones}
        self._log_zones()

    def _log_mesh(self, path: str, mesh, rgba) -> None:
        """One triangle mesh at ``path``, tinted ``rgba``."""
        self._rec.log(path, _mesh3d(mesh, rgba))

    def _log_part(self, pid: int, view: PlacedPart) -> None:
        try:
            outer, inner = meshes.part_meshes(view.type, view.cell, view.orientation, self._cell_size)
        except ValueError as exc:
            self._warn(f"part #{pid} not drawn: {exc}")
            return
        colour = colours.player_colour(view.owner)
        self._log_mesh(paths.part(pid), outer, colours.with_alpha(colour, colours.PART_ALPHA))
        self._log_mesh(paths.part_inner(pid), inner, colours.with_alpha(colour, colours.INNER_ALPHA))
        self._water.pop(pid, None)

    def _log_board(self, regrid: bool) -> None:
        """The live viewers' board (viz/live_stream.py): each owner's parts of one type as one mesh in the
        part's own frame, drawn at an instance pose per part; only a group that changed goes again. Nothing
        here for a plain recording stream (the file has each part's own mesh)."""
        if not hasattr(self._rec, "log_live"):
            return
        groups: dict[tuple[int, str], list[tuple[tuple[int, int, int], int]]] = {}
        for view in self._parts.values():
            groups.setdefault((view.owner, view.type.name), []).append((view.cell, view.orientation))
        for key in self._board.keys() | groups.keys():
            placed = sorted(groups.get(key, []))
            if not regrid and self._board.get(key) == placed:
                continue
            owner, type_name = key
            if not placed:
                self._rec.log_live(paths.board(owner, type_name), rr.Clear(recursive=True))
                del self._board[key]
                continue
            try:
                skins = meshes.part_meshes(type_name, (0, 0, 0), 0, 1.0)
            except ValueError:
                continue  # said once per part by _log_part
            colour = colours.player_colour(owner)
            poses = rr.InstancePoses3D(
                translations=[meshes.cell_centre(cell, self._cell_size) for cell, _ in placed],
                mat3x3=[rotations.matrix(o).astype(np.float64) * self._cell_size for _, o in placed],
            )
            origin = meshes.cell_centre((0, 0, 0), 1.0).astype(np.float32)  # the part's own frame, one cell wide
            # The mesh goes again with each change (a few kB, a placement every few seconds at most): a server
            # that had to drop a group's rows for want of room gives a late viewer the whole group next time.
            for skin, mesh, alpha in zip(BOARD_SKINS, skins, (colours.PART_ALPHA, colours.INNER_ALPHA), strict=True):
                body = _mesh3d(
                    meshes.TriMesh(mesh.vertices - origin, mesh.triangles), colours.with_alpha(colour, alpha)
                )
                self._rec.log_live(paths.board_skin(owner, type_name, skin), body, poses)  # one chunk
            self._board[key] = placed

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
                rr.Boxes3D(mins=[mins], sizes=[sizes], fill_mode="solid", colors=[colours.zone_colour(owner)]),
            )
            # The name in the owner's full colour (a label takes its entity's colour: on the pale slab's own
            # colour white text did not read).
            middle = [mins[0] + 0.5 * sizes[0], mins[1] + 0.5 * sizes[1], ZONE_THICKNESS_M]
            self._rec.log(
                paths.zone_label(owner),
                rr.Points3D(
                    [middle], radii=LABEL_POINT_RADIUS_M, colors=[colours.player_colour(owner)], labels=[name]
                ),  # fmt: skip
            )
        for owner in self._zones.keys() - wanted.keys():
            self._clear(paths.zone(owner))  # its water level with it
            self._zone_levels.pop(owner, None)
        self._zones = wanted

    def _log_zone_water(self, msg) -> None:
        """Each zone's delivered volume as a water level on its ground (ZONE_LEVEL_SCALE), re-logged when it
        moves by a millimetre of drawn height."""
        for score in msg.players:
            owner = int(score.player)
            cells = self._zone_cells.get(owner)
            if cells is None or not np.isfinite(score.volume) or score.volume < 0:
                continue
            (lo, hi), size = cells, self._cell_size
            area = (hi[0] - lo[0]) * (hi[1] - lo[1]) * size * size
            height = ZONE_LEVEL_SCALE * float(score.volume) / area if area > 0 else 0.0
            if abs(self._zone_levels.get(owner, -1.0) - height) < 1e-3:
                continue
            self._zone_levels[owner] = height
            self._rec.log(
                paths.zone_water(owner),
                rr.Boxes3D(
                    mins=[[lo[0] * size, lo[1] * size, ZONE_THICKNESS_M]],
                    sizes=[[(hi[0] - lo[0]) * size, (hi[1] - lo[1]) * size, height]],
                    fill_mode="majorwireframe",  # a tank's edges: the zone's own colour stays seen under it
                    radii=ZONE_WATER_LINE_RADIUS_M,
                    colors=[colours.zone_water_colour(owner)],
                ),
            )

    # -- game state, commands, cursors ---------------------------------------------------------

    def game_state(self, msg) -> None:
        self._at()
        self._log_events(self._events.game_state(msg))
        for pid in self._styled:
            self._style_series(pid)
        self._log_zones()
        self._state = msg
        self._log_panel()
        if self._over():
            self._clear_cursors(set())

    def rain(self, msg) -> None:
        """The rain's duration, for the time left on the panel."""
        duration = float(msg.duration_s)
        if not (math.isfinite(duration) and duration >= 0):
            self._warn(f"ignoring rain duration {duration!r} s (not finite and non-negative)")
            return
        self._at()
        self._rain_duration_s = duration if duration > 0 else None
        self._log_panel()

    def refresh_panel(self, _tick=None) -> None:
        """Re-render the panel for the clock (the turn's time left); logged only when its text changes."""
        self._at()
        self._log_panel()

    def _log_panel(self) -> None:
        text = panel.status_markdown(self._state, self._scores, self._rain_duration_s, self._events.names, time.time())
        if text != self._panel_text:
            self._panel_text = text
            self._rec.log(paths.GAME_STATUS, rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN))

    def _log_bars(self) -> None:
        found = panel.bars(self._scores, self._events.names)
        if not found:
            return
        half = 0.5 * panel.BAR_WIDTH
        self._rec.log(
            paths.GAME_VOLUME_BARS,
            rr.LineStrips2D(
                [[(b.x, 0.0), (b.x, -b.volume)] for b in found],
                radii=half,
                colors=[colours.player_colour(b.player) for b in found],
                labels=[b.label for b in found],
            ),
        )
        self._rec.log(
            paths.GAME_SHARE_MARKS,
            rr.LineStrips2D(
                [[(b.x - 1.2 * half, -b.fair_share), (b.x + 1.2 * half, -b.fair_share)] for b in found],
                radii=0.05 * panel.BAR_WIDTH,
                colors=[colours.FAIR_SHARE_MARK],
            ),
        )

    def command_result(self, msg) -> None:
        self._at()
        self._log_events(self._events.command_result(msg))

    def cursors(self, msg) -> None:
        """Each player's ghost, name label, open connectors and would-be links; each re-logged only when it
        changed. No sentences in the scene: why a placement is illegal is the client's line and the event log's."""
        self._at()
        seen = set()
        for c in () if self._over() else msg.cursors:  # after the game nobody is about to place anything
            player = int(c.player)
            seen.add(player)
            cell = _cell(c.cell)
            legal = bool(c.legal)
            links = tuple(b if a == 0 else a for a, b in ((int(k.part_a), int(k.part_b)) for k in c.links))
            joined = frozenset(int(k.connector_a) if int(k.part_a) == 0 else int(k.connector_b) for k in c.links)
            ghost = (int(c.part_type), cell, int(c.orientation), legal, self._cell_size)
            label = (cell, self._events.name(player), self._cell_size)
            ends = (int(c.part_type), cell, int(c.orientation), legal, joined, self._cell_size)
            linked = (cell, legal, tuple(self._parts[o].cell if o in self._parts else None for o in links))
            before = self._cursors.get(player, (None,) * 4)
            if before[0] != ghost:
                self._log_ghost(player, *ghost)
            if before[1] != label:
                self._log_cursor_label(player, *label)
            if before[2] != ends:
                self._log_open_connectors(player, *ends)
            if before[3] != linked:
                self._log_cursor_links(player, *linked)
            self._cursors[player] = (ghost, label, ends, linked)
        self._clear_cursors(seen)

    def _over(self) -> bool:
        return self._state is not None and int(self._state.phase) == Phase.OVER

    def _clear_cursors(self, keep: set[int]) -> None:
        """Take every ghost but those of the players in ``keep`` out of the scene."""
        for player in self._cursors.keys() - keep:
            self._clear(paths.cursor(player))
            del self._cursors[player]

    def _log_ghost(self, player: int, part_type: int, cell, orientation_index: int, legal: bool, cell_size) -> None:
        try:
            ghost, _ = meshes.part_meshes(parts.by_code(part_type).name, cell, orientation_index, cell_size)
        except ValueError:
            self._clear(paths.cursor(player), recursive=False)  # nothing (valid) selected: the label alone
            return
        tint = colours.ghost_colour(player, legal)
        self._log_mesh(paths.cursor(player), ghost, tint)
        centre = meshes.cell_centre(cell, cell_size)
        self._rec.log(
            paths.cursor_box(player),
            rr.Boxes3D(
                centers=[centre],
                half_sizes=[[0.5 * cell_size] * 3],
                colors=[(*tint[:3], 255)],
                radii=GHOST_BOX_RADIUS_M,
                fill_mode="majorwireframe",
            ),  # fmt: skip
        )

    def _log_cursor_label(self, player: int, cell, name: str, cell_size: float) -> None:
        top = meshes.cell_centre(cell, cell_size) + np.array([0.0, 0.0, 0.5 * cell_size])
        self._rec.log(
            paths.cursor_label(player),
            rr.Points3D([top], radii=LABEL_POINT_RADIUS_M, colors=[colours.player_colour(player)], labels=[name]),
        )

    def _log_open_connectors(self, player: int, part_type: int, cell, orientation_index: int, legal: bool,
                             joined: frozenset, cell_size: float) -> None:  # fmt: skip
        """A short arrow out of each connector of the ghost that would stay open (water leaves there)."""
        try:
            table = parts.by_code(part_type).connectors
            ends = [rotations.rotate(orientation_index, v) for i, v in enumerate(table) if i not in joined]
        except ValueError:
            ends = []
        if not ends:
            self._clear(paths.cursor_open(player), recursive=False)
            return
        centre = meshes.cell_centre(cell, cell_size)
        out = np.asarray(ends, dtype=np.float64) * cell_size
        self._rec.log(
            paths.cursor_open(player),
            rr.Arrows3D(
                origins=centre + OPEN_ARROW_START * out,
                vectors=OPEN_ARROW_LENGTH * out,
                colors=[colours.GHOST_LEGAL if legal else colours.GHOST_ILLEGAL],
                radii=OPEN_ARROW_RADIUS_M * cell_size,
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

    def particles(self, msg) -> np.ndarray | None:
        """One frame of the particle cloud (x, y, z, speed), coloured by speed; returns the positions (N, 3).
        A frame closer than the particle period (in simulated time) to the last one logged is skipped
        (returns None)."""
        stamp = stamps.to_seconds(msg.header.stamp)
        last = self._particles_at
        if last is not None and 0.0 <= stamp - last < self._particle_period * (1.0 - 1e-6):
            self.frames_skipped_by_rate += 1
            return None
        if why := self.cloud_limit.problem(msg):
            raise ValueError(why)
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
        self.last_speeds = None if speed is None else np.asarray(speed, np.float32)
        stream, order = fields.get("stream"), fields.get("order")
        self.last_tags = None if stream is None or order is None else (np.array(stream), np.array(order))
        return xyz

    def free_water(
        self,
        xyz: np.ndarray,
        sim_time: float,
        speeds: np.ndarray | None = None,
        tags: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        """The surface of one particle frame, its streams and its spray, at the frame's time (the state
        thread's time stays the game's). An empty cloud logs empty ones: the last surface does not linger."""
        started = time.perf_counter()
        found = self._reconstruct(xyz)
        reconstruct_ms = 1e3 * (time.perf_counter() - started)
        jets = self._streams(xyz, speeds, tags)
        self._rec.set_time(paths.SIM_TIME, duration=sim_time)
        self._rec.set_time(paths.STEP, sequence=self.step)
        self._log_mesh(paths.SURFACE, found.mesh, colours.WATER)
        self._rec.log(paths.STREAMS, rr.LineStrips3D(jets.joints, colors=[colours.STREAM], radii=jets.radii))
        self._rec.log(paths.SPRAY, _rain_streaks(found, speeds, self._surface.particle_radius, jets.joined))
        self._rec.log(paths.viz_stat("surface_ms"), rr.Scalars(reconstruct_ms))
        self.surfaces_logged += 1

    def _streams(self, xyz, speeds, tags) -> streams.Streams:
        """The cloud's jets joined into streams (viz.streams), as thick as their water, at least a drawn drop."""
        if tags is None or speeds is None or not (len(tags[0]) == len(tags[1]) == len(xyz) == len(speeds)):
            return streams.Streams.empty()
        radius = self._surface.particle_radius
        volume = 4.0 / 3.0 * math.pi * radius**3
        return streams.join(xyz, *tags, speeds, volume, self._radius, STREAM_MAX_RADIUS_FRACTION * radius)

    def flows(self, msg) -> None:
        """Water inside each part, from its fill level; re-logged only when the level moves a step."""
        self._at(float(msg.sim_time))
        for flow in msg.parts:
            pid = int(flow.part_id)
            view = self._parts.get(pid)
            fill = drawn_fill(flow)
            if view is None:
                continue
            if not 0.0 <= fill <= 1.0:
                self._warn(f"part #{pid}: fill {fill!r} outside [0, 1], water not drawn")
                continue
            level = round(fill * WATER_LEVELS)
            if self._water.get(pid, 0) == level:
                continue
            self._water[pid] = level
            body = meshes.water_mesh(view.type, view.orientation, level / WATER_LEVELS, view.cell, self._cell_size)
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
        for term in paths.WATER_SERIES:
            self._rec.log(paths.ledger(term), rr.Scalars(float(getattr(msg, term))))
        self._log_zone_water(msg)
        self._scores = msg
        self._log_panel()
        self._log_bars()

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
