"""Every Rerun entity path and timeline the bridge logs to, defined once.

The tree is a noun hierarchy, so a viewer can show or hide a whole branch:
``/world`` holds everything drawn in 3D (one entity per part, per water body,
per cursor, per zone), ``/scores`` the per-player time series, ``/events`` the
text log and ``/sim`` the simulation's own figures. Player and part entities
are keyed by their numeric ids, which are unique and need no escaping; the
human names appear as series names and labels instead.
"""

from __future__ import annotations

#: Simulation clock, seconds (message stamps, Scores.sim_time): the timeline a game is scrubbed by.
SIM_TIME = "sim_time"
#: Simulation step count, as last reported by SimStats.
STEP = "step"

WORLD = "/world"
BOUNDS = f"{WORLD}/bounds"
PARTS = f"{WORLD}/parts"
#: The live stream's board (viz/live_stream.py): each owner's parts of one type as one instanced mesh.
BOARD = f"{WORLD}/board"
WATER = f"{WORLD}/water"
PARTICLES = f"{WORLD}/particles"
#: The free water reconstructed from the particles: its surface mesh, the streams, and the spray as streaks.
FREE_WATER = f"{WORLD}/free_water"
SURFACE = f"{FREE_WATER}/surface"
SPRAY = f"{FREE_WATER}/spray"
#: Jets and spills joined into streams, each from its outlet's mouth (viz.streams).
STREAMS = f"{FREE_WATER}/streams"
CURSORS = f"{WORLD}/cursors"
ZONES = f"{WORLD}/zones"

#: The game panel: phase, turn and time left as a text document, delivered volume against fair share as bars.
GAME = "/game"
GAME_STATUS = f"{GAME}/status"
GAME_BARS = f"{GAME}/delivered"
GAME_VOLUME_BARS = f"{GAME_BARS}/volume"
GAME_SHARE_MARKS = f"{GAME_BARS}/fair_share"
#: The World revision drawn: which structure a moment of the recording shows, comparable across recordings.
WORLD_REVISION = f"{GAME}/world_revision"

SCORES = "/scores"
EVENTS = "/events"

#: The bridge's own figures (surface reconstruction time, frames skipped).
VIZ = "/viz"

SIM = "/sim"
SIM_FRAME_MS = f"{SIM}/frame_ms"
SIM_WATER = f"{SIM}/water"
#: The SimStats figures logged as /sim/<name> (the frame-time stages go under /sim/frame_ms).
SIM_STATS = ("particles", "real_time_factor", "substeps", "dt_ms")
#: Stages of SimStats' frame time, logged as /sim/frame_ms/<stage>.
FRAME_STAGES = ("total", "sph", "collision", "flow", "publish")
#: Terms of the Scores water ledger, logged as /sim/water/<term> (fallen is the sum of the others).
LEDGER_TERMS = ("fallen", "in_flight", "in_catchers", "in_pipes", "delivered", "lost")
#: Scores' ``lost`` by cause (their sum), logged as /sim/water/<cause> too.
LOSS_CAUSES = ("lost_out_of_bounds", "lost_refused", "lost_at_restart")
#: Every Scores figure logged under /sim/water/: the ledger, then the causes of its loss.
WATER_SERIES = (*LEDGER_TERMS, *LOSS_CAUSES)


def part(part_id: int) -> str:
    """The part's outer (visible) surface."""
    return f"{PARTS}/{int(part_id)}"


def part_inner(part_id: int) -> str:
    """The part's inner (water-side) surface, a child so clearing the part clears it too."""
    return f"{part(part_id)}/inner"


def board(owner: int, type_name: str) -> str:
    """The live board's entities of ``owner``'s parts of one type (its skins are children)."""
    return f"{BOARD}/{int(owner)}/{type_name}"


def board_skin(owner: int, type_name: str, skin: str) -> str:
    """One skin (``outer`` or ``inner``) of :func:`board`: the part's mesh once, and a pose per part."""
    return f"{board(owner, type_name)}/{skin}"


def water(part_id: int) -> str:
    return f"{WATER}/{int(part_id)}"


def cursor(player: int) -> str:
    """A player's ghost part."""
    return f"{CURSORS}/{int(player)}"


def cursor_label(player: int) -> str:
    """The player's name above the ghost."""
    return f"{cursor(player)}/label"


def cursor_open(player: int) -> str:
    """Arrows out of the ghost's connectors that would stay open."""
    return f"{cursor(player)}/open"


def cursor_links(player: int) -> str:
    return f"{cursor(player)}/links"


def cursor_box(player: int) -> str:
    """A wire box around the ghost's cell: a ghost is never mistaken for a placed part."""
    return f"{cursor(player)}/box"


def zone(player: int) -> str:
    return f"{ZONES}/{int(player)}"


def zone_label(player: int) -> str:
    """The owner's name on their zone, in their colour."""
    return f"{zone(player)}/label"


def zone_water(player: int) -> str:
    """The water a player's zone has collected, drawn as a level on it (a child of the zone's slab)."""
    return f"{zone(player)}/water"


def score(player: int) -> str:
    """The player's collected volume, m³."""
    return f"{SCORES}/{int(player)}"


def fair_share(player: int) -> str:
    return f"{score(player)}/fair_share"


def sim_stat(name: str) -> str:
    """A scalar SimStats figure, e.g. ``/sim/particles``."""
    return f"{SIM}/{name}"


def frame_ms(stage: str) -> str:
    """Wall time of one stage of the simulation's frame, ms."""
    return f"{SIM_FRAME_MS}/{stage}"


def ledger(name: str) -> str:
    """One term of the water ledger (Scores totals), m³."""
    return f"{SIM_WATER}/{name}"


def viz_stat(name: str) -> str:
    """One of the bridge's own figures, e.g. ``/viz/surface_ms``."""
    return f"{VIZ}/{name}"
