"""What a message from the domain may hold: limits and checks for every message a node acts on.

Every topic is untrusted input (docs/security.md): anything on the DDS domain
can publish anything. Each ``check_*`` function takes a received message and
returns ``None`` when it is well formed, or one sentence saying what is wrong
with it. They check sizes and counts against the limits below, that every
float is finite, every enum is known and every reference points at something
in the same message — before a receiver allocates, journals or builds
anything from it. A signed message is checked too: a signature says who sent
it, not that the sender is bug-free.

The checks read messages by attribute only (no ROS import), so the pure
tests and the property-based fuzzing can feed them plain objects as well.
"""

from __future__ import annotations

import math
import re

from catchwater_model.orientation import COUNT as ORIENTATIONS
from catchwater_model.parts import BY_CODE
from catchwater_msgs_py.codes import CursorMode, Phase, ResultCode

#: Player names: what a terminal can show, a log can quote unambiguously and a key file can be named after.
NAME_PATTERN = re.compile(r"[A-Za-z0-9_-]{1,32}")
#: Seats are uint8 with 255 reserved for spectators (Player.NO_SEAT).
MAX_SEATS = 254
#: The largest grid every receiver is prepared to build (the game's config refuses a larger one too).
MAX_AXIS_CELLS = 1024
MAX_GRID_CELLS = 1 << 22

#: Cells along one axis of the grid and in the whole grid (MAX_AXIS_CELLS, MAX_GRID_CELLS, from the game's
#: config checks): what a receiver is prepared to allocate for.
#: Cell edge, m.
MAX_CELL_SIZE_M = 100.0
#: Parts in one World (never more than cells either), links per part, players (seated and spectators).
MAX_PARTS = 1 << 16
MAX_CONNECTORS = max(len(p.connectors) for p in BY_CODE.values())
MAX_PLAYERS = 1024
#: Events one GameState's story carries (the rules keep 16).
MAX_STORY = 64
#: Bytes of a free-text field (a reason, a result line) and of a header's frame id.
MAX_TEXT_BYTES = 4096
MAX_FRAME_ID_BYTES = 256
#: A world revision above this is no revision the game server could have reached (and would lose
#: precision as a float): a receiver that took it would ignore every real World after it.
MAX_REVISION = 1 << 53
#: Rain the simulation is prepared to make: intensity mm/h (tests drive 200 000), duration s.
MAX_RAIN_MM_PER_H = 1e6
MAX_RAIN_DURATION_S = 1e6
#: The one seat number a spectator shows (Player.NO_SEAT).
NO_SEAT = 255


def finite(*values) -> bool:
    """Whether every value is a real number (bool excluded) that is finite."""
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values)


def _text(value, limit: int = MAX_TEXT_BYTES) -> bool:
    return isinstance(value, str) and len(value.encode("utf-8", "surrogatepass")) <= limit


def _header(msg) -> str | None:
    if not _text(msg.header.frame_id, MAX_FRAME_ID_BYTES):
        return f"header.frame_id longer than {MAX_FRAME_ID_BYTES} bytes"
    return None


def _grid(size, cell_size) -> str | None:
    size = [int(n) for n in size]
    if len(size) != 3 or not all(1 <= n <= MAX_AXIS_CELLS for n in size):
        return f"grid size {size} is not three cell counts in 1..{MAX_AXIS_CELLS}"
    if math.prod(size) > MAX_GRID_CELLS:
        return f"grid size {size} holds more than {MAX_GRID_CELLS} cells"
    if not finite(cell_size) or not 0 < cell_size <= MAX_CELL_SIZE_M:
        return f"cell_size {cell_size!r} is not a length in (0, {MAX_CELL_SIZE_M:g}] m"
    return None


def _zone(z, size) -> str | None:
    lo, hi = [int(v) for v in z.min_cell], [int(v) for v in z.max_cell]
    if not all(0 <= lo[i] < hi[i] <= size[i] for i in (0, 1)):
        return f"zone of player {z.owner} ({lo}..{hi}) is not a patch of the {size[0]}x{size[1]} ground"
    return None


def check_world(msg) -> str | None:
    """A World: bounded grid and counts, known part types inside the grid, links between its parts."""
    if problem := _header(msg) or _grid(msg.size, msg.cell_size):
        return problem
    if msg.revision > MAX_REVISION:
        return f"revision {msg.revision} is beyond any the game reaches ({MAX_REVISION})"
    size = [int(n) for n in msg.size]
    if len(msg.parts) > min(MAX_PARTS, math.prod(size)):
        return f"{len(msg.parts)} parts is more than the grid or the limit {MAX_PARTS} allows"
    connectors: dict[int, int] = {}
    for p in msg.parts:
        kind = BY_CODE.get(int(p.type))
        if kind is None:
            return f"part {p.id} has unknown type code {p.type}; known: {sorted(BY_CODE)}"
        if p.id == 0 or p.id in connectors:
            return f"part id {p.id} is 0 or repeated"
        if not all(0 <= int(c) < n for c, n in zip(p.cell, size, strict=True)):
            return f"part {p.id} at {list(p.cell)} is outside the {size} grid"
        if p.orientation >= ORIENTATIONS:
            return f"part {p.id} has orientation {p.orientation}, not one of 0..{ORIENTATIONS - 1}"
        q = p.rotation
        if not finite(q.x, q.y, q.z, q.w):
            return f"part {p.id} has a rotation that is not finite"
        connectors[int(p.id)] = len(kind.connectors)
    if len(msg.links) > len(msg.parts) * MAX_CONNECTORS:
        return f"{len(msg.links)} links is more than {len(msg.parts)} parts can have"
    for k in msg.links:
        for part, connector in ((k.part_a, k.connector_a), (k.part_b, k.connector_b)):
            if connector >= connectors.get(int(part), 0):
                return f"link {k.part_a}:{k.connector_a}-{k.part_b}:{k.connector_b} names a part or connector not there"
    if len(msg.zones) > MAX_SEATS:
        return f"{len(msg.zones)} zones is more than {MAX_SEATS} seats"
    for z in msg.zones:
        if problem := _zone(z, size):
            return problem
    return None


def check_game_state(msg) -> str | None:
    """A GameState: known phase, bounded and valid players, seat order and winner among them, finite numbers."""
    if problem := _header(msg):
        return problem
    if msg.phase not in set(Phase):
        return f"unknown phase {msg.phase}"
    if len(msg.players) > MAX_PLAYERS:
        return f"{len(msg.players)} players is more than {MAX_PLAYERS}"
    ids = set()
    for p in msg.players:
        if not NAME_PATTERN.fullmatch(p.name):
            return f"player {p.id} has a name that is not 1-32 letters, digits, '_' or '-'"
        if p.id == 0 or p.id in ids:
            return f"player id {p.id} is 0 or repeated"
        if p.seat >= MAX_SEATS and p.seat != NO_SEAT:
            return f"player {p.id} has seat {p.seat}"
        ids.add(int(p.id))
    if len(msg.seat_order) > MAX_SEATS or not set(int(i) for i in msg.seat_order) <= ids:
        return "seat_order names a player that is not in players"
    if msg.max_players > MAX_SEATS:
        return f"max_players {msg.max_players} is beyond {MAX_SEATS} seats"
    for field in ("current_player", "winner"):
        if getattr(msg, field) not in ids | {0}:
            return f"{field} {getattr(msg, field)} is not a player"
    if not finite(msg.margin, msg.decided_sim_time) or msg.decided_sim_time < 0:
        return "margin or decided_sim_time is not a finite number"
    if not _text(msg.result):
        return f"result longer than {MAX_TEXT_BYTES} bytes"
    return _story(msg.story, ids)


def _story(story, ids: set[int]) -> str | None:
    if len(story) > MAX_STORY:
        return f"{len(story)} story events is more than {MAX_STORY}"
    last = 0
    for event in story:
        if event.index <= last:
            return f"story event {event.index} is not after {last}"
        last = int(event.index)
        if event.player not in ids | {0}:
            return f"story event {event.index} names player {event.player}, who is not in players"
        if event.part > MAX_PARTS or not _text(event.text):
            return f"story event {event.index} has part {event.part} or a text longer than {MAX_TEXT_BYTES} bytes"
    return None


def check_rain(msg) -> str | None:
    """A RainControl: finite, non-negative and bounded intensity and duration."""
    if problem := _header(msg):
        return problem
    if not finite(msg.intensity_mm_per_h) or not 0 <= msg.intensity_mm_per_h <= MAX_RAIN_MM_PER_H:
        return f"intensity {msg.intensity_mm_per_h!r} mm/h is not in 0..{MAX_RAIN_MM_PER_H:g}"
    if not finite(msg.duration_s) or not 0 <= msg.duration_s <= MAX_RAIN_DURATION_S:
        return f"duration {msg.duration_s!r} s is not in 0..{MAX_RAIN_DURATION_S:g}"
    if msg.world_revision > MAX_REVISION:
        return f"world_revision {msg.world_revision} is beyond any the game reaches"
    return None


def check_command_result(msg) -> str | None:
    """A CommandResult: a known code that agrees with ``accepted``, a bounded reason."""
    if problem := _header(msg):
        return problem
    if msg.code not in set(ResultCode) or bool(msg.accepted) != (msg.code == ResultCode.OK):
        return f"code {msg.code} is unknown or disagrees with accepted={msg.accepted}"
    if not _text(msg.reason):
        return f"reason longer than {MAX_TEXT_BYTES} bytes"
    if msg.world_revision > MAX_REVISION:
        return f"world_revision {msg.world_revision} is beyond any the game reaches"
    return None


#: SimStats bounds: a step count a year of simulation at 10 kHz stays under (and a Rerun sequence holds),
#: a simulated time, a frame's milliseconds, substeps in a frame, live particles.
MAX_STEP = 1 << 48
MAX_SIM_TIME_S = 1e9
MAX_FRAME_MS = 1e7
MAX_SUBSTEPS = 1 << 16
MAX_LIVE_PARTICLES = 10_000_000


def check_sim_stats(msg) -> str | None:
    """A SimStats (unsigned, display only): integers in range, finite non-negative times and rates."""
    if problem := _header(msg):
        return problem
    if not 0 <= msg.step <= MAX_STEP:
        return f"step {msg.step} is beyond {MAX_STEP}"
    if not 0 <= msg.substeps <= MAX_SUBSTEPS or not 0 <= msg.particles <= MAX_LIVE_PARTICLES:
        return f"substeps {msg.substeps} or particles {msg.particles} out of range"
    times = (msg.frame_ms, msg.sph_ms, msg.collision_ms, msg.flow_ms, msg.publish_ms)
    if not finite(*times) or not all(0 <= t <= MAX_FRAME_MS for t in times):
        return "a stage time is not a finite number of milliseconds >= 0"
    if not finite(msg.sim_time, msg.dt, msg.real_time_factor) or not 0 <= msg.sim_time <= MAX_SIM_TIME_S:
        return f"sim_time {msg.sim_time!r}, dt or real_time_factor is not finite or out of range"
    if msg.dt < 0 or msg.real_time_factor < 0:
        return "dt or real_time_factor is negative"
    return None


def check_scores(msg) -> str | None:
    """A Scores: finite times and ledger, a bounded list of players with finite, non-negative volumes."""
    if problem := _header(msg):
        return problem
    if not finite(msg.sim_time, msg.rain_time) or msg.sim_time < 0 or msg.rain_time < 0:
        return "sim_time or rain_time is not a finite number >= 0"
    ledger = (msg.fallen, msg.in_flight, msg.in_catchers, msg.in_pipes, msg.delivered, msg.lost)
    causes = (msg.lost_out_of_bounds, msg.lost_refused, msg.lost_at_restart)
    if not finite(*ledger, *causes) or msg.delivered < 0 or min(causes) < 0:
        return "a ledger volume is not finite (or delivered or a cause of loss < 0)"
    if len(msg.players) > MAX_PLAYERS:
        return f"{len(msg.players)} players is more than {MAX_PLAYERS}"
    seen = set()
    for p in msg.players:
        numbers = (p.volume, p.fair_share, p.ratio, p.by_pipe)
        if not finite(*numbers) or min(p.volume, p.fair_share, p.by_pipe) < 0 or p.player in seen:
            return f"player {p.player}'s score is not finite and non-negative, or repeated"
        seen.add(int(p.player))
    return None


def check_flow_state(msg) -> str | None:
    """A FlowState: bounded parts and connectors, every rate finite."""
    if problem := _header(msg):
        return problem
    if not finite(msg.sim_time) or msg.sim_time < 0 or msg.world_revision > MAX_REVISION:
        return "sim_time is not a finite number >= 0, or world_revision is out of range"
    if len(msg.parts) > MAX_PARTS:
        return f"{len(msg.parts)} parts is more than {MAX_PARTS}"
    for p in msg.parts:
        if len(p.outflow) > MAX_CONNECTORS:
            return f"part {p.part_id} has {len(p.outflow)} outflows, more than {MAX_CONNECTORS} connectors"
        if not finite(p.inflow, p.fill, p.transducer_rate, p.emission_rate, *p.outflow):
            return f"part {p.part_id} has a rate that is not finite"
    return None


def check_cursors(msg) -> str | None:
    """A Cursors: bounded count, known part types and modes, bounded reasons and links."""
    if problem := _header(msg):
        return problem
    if len(msg.cursors) > MAX_SEATS:
        return f"{len(msg.cursors)} cursors is more than {MAX_SEATS} seats"
    for c in msg.cursors:
        if int(c.part_type) not in BY_CODE or c.mode not in set(CursorMode) or c.orientation >= ORIENTATIONS:
            return f"cursor of player {c.player} has an unknown part type, mode or orientation"
        if not _text(c.reason) or len(c.links) > MAX_CONNECTORS:
            return f"cursor of player {c.player} has a reason or link list too long"
    return None
