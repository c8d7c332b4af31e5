"""The bridge's recording as two streams of one recording id: every row to the file, fewer to live viewers.

A web viewer in a browser without a GPU (software WebGL) takes longer to ingest a row than the bridge
takes to log it, and fell further and further behind the game (bench/bench_live_viewer.py). The saved
recording keeps every row; the live stream leaves out what a spectator does not see and sends the heavy
meshes at a lower rate:

- the raw particles are not sent live (the layout hides them; the water is drawn by the surface, the
  streams and the rain streaks);
- each entity under :data:`THINNED` gets at most that many rows a second; a row that comes sooner is held,
  and the newest held row of an entity is sent once its period is over (:meth:`TwoStreams.send_held`, from
  the node's timer), so the live view always ends on the newest state (an emptied surface does not linger).

- the board and the zones are sent live as *static* rows (:func:`live_state`): a live viewer shows the
  newest state anyway, and the gRPC server drops static rows last, so its buffer for late viewers can be
  small (``server_memory_limit``, viz/outputs.py) and a spectator who opens the viewer mid-game gets the
  board now and the last seconds of water, not the whole game to replay before the view is current
  (bench/bench_live_viewer.py ``--join-at``). The board goes live as one instanced mesh per owner and part
  type (:meth:`TwoStreams.log_live`, the scene's ``paths.BOARD``) instead of a mesh per part (the file's
  ``paths.PARTS``, not sent live): 60 parts of the seven types are ~0.8 MB of mesh data (13.6 kB a part on
  average), more than the buffer, and a late viewer lost some of the board; as a board they are a mesh per
  owner and type and a pose per part.

Static rows, clears, blueprints and everything else go to both streams as they come. A viewer that opens the
file later sees everything. Time is per thread in Rerun: each stream is given the same times as they are
set, and a held row is sent with the times it was logged at.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import rerun as rr

from viz import paths

#: Entity paths (and their children) live viewers are not sent.
LEFT_OUT = (paths.PARTICLES, paths.PARTS)
#: Entity path prefix → most rows a second a live viewer gets of each entity below it. A live viewer's cost is
#: mostly per chunk (the batcher makes one per entity a second at most), so the simulation's and the bridge's
#: own figures (the diagnostic plots' tabs, 19 series) go once every 5 s, the score plot's and the bars' six
#: series and each pipe's water every 1-2 s, the free water five times a second; docs/viz.md has the figures.
THINNED = {
    paths.FREE_WATER: 5.0,
    paths.WATER: 1.0,
    paths.SCORES: 0.5,
    paths.GAME_BARS: 0.5,
    paths.SIM: 0.2,
    paths.VIZ: 0.2,
}


def _under(path: str, prefix: str) -> bool:
    return path == prefix or path.startswith(prefix + "/")


def live_state(path: str) -> bool:
    """Whether a live viewer gets the entity's rows as static rows: the board and the zones' slabs and names,
    logged when they change and otherwise never again, so they are the rows the server must keep for a late
    viewer. What changes all game (a zone's water level, the panel, the ghosts, the water) is sent as it is:
    the server's buffer always holds its last seconds."""
    return _under(path, paths.BOARD) or (_under(path, paths.ZONES) and not path.endswith("/water"))


class TwoStreams:
    """The RecordingStream calls the scene makes (``log``, ``set_time``, ``send_blueprint``, ``flush``,
    ``disconnect``), each passed to the ``full`` stream as it is and to the ``live`` one thinned (module
    docstring). Either may be None: no file, or no live viewer."""

    def __init__(
        self,
        full: rr.RecordingStream | None,
        live: rr.RecordingStream | None,
        *,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.full = full
        self.live = live
        self._clock = clock
        self._times = threading.local()
        self._lock = threading.Lock()
        #: Entity path → when its last live row was sent.
        self._sent_at: dict[str, float] = {}
        #: Entity path → (its period, the times, the log arguments) of its newest row held back.
        self._held: dict[str, tuple[float, dict, tuple, dict]] = {}
        #: Rows not sent live: left out, and held then replaced by a newer one.
        self.left_out = 0
        self.replaced = 0

    @property
    def streams(self) -> list[rr.RecordingStream]:
        return [s for s in (self.full, self.live) if s is not None]

    def set_time(self, timeline: str, **time_kwargs) -> None:
        for stream in self.streams:
            stream.set_time(timeline, **time_kwargs)
        if not hasattr(self._times, "now"):
            self._times.now = {}
        self._times.now[timeline] = time_kwargs

    def log(self, path: str, *args, static: bool = False, **kwargs) -> None:
        if self.full is not None:
            self.full.log(path, *args, static=static, **kwargs)
        if self.live is None:
            return
        if not static and any(_under(path, p) for p in LEFT_OUT):
            self.left_out += 1
            return
        static = static or live_state(path)
        period = None if static else next((1.0 / hz for p, hz in THINNED.items() if _under(path, p)), None)
        if period is None:
            self.live.log(path, *args, static=static, **kwargs)
            return
        now = self._clock()
        with self._lock:
            if now - self._sent_at.get(path, -float("inf")) < period:
                if path in self._held:
                    self.replaced += 1
                self._held[path] = (period, dict(getattr(self._times, "now", {})), args, kwargs)
                return
            self._sent_at[path] = now
            self._held.pop(path, None)
        self.live.log(path, *args, **kwargs)

    def log_live(self, path: str, *args, **kwargs) -> None:
        """A static row for live viewers only (the live board: the file has each part's own mesh)."""
        if self.live is not None:
            self.live.log(path, *args, static=True, **kwargs)

    def send_held(self, *, all_of_them: bool = False) -> int:
        """Send each held row whose entity's period is over (or every one: at the close), at the times it was
        logged at; how many."""
        if self.live is None:
            return 0
        now = self._clock()
        with self._lock:
            due = {
                p: h for p, h in self._held.items() if all_of_them or now - self._sent_at.get(p, -float("inf")) >= h[0]
            }
            for path in due:
                del self._held[path]
                self._sent_at[path] = now
        for path, (_period, times, args, kwargs) in due.items():
            for timeline, time_kwargs in times.items():
                self.live.set_time(timeline, **time_kwargs)
            self.live.log(path, *args, **kwargs)
        mine = getattr(self._times, "now", {})  # this thread's own times again, for its next rows
        for timeline, time_kwargs in mine.items():
            self.live.set_time(timeline, **time_kwargs)
        return len(due)

    def send_blueprint(self, blueprint, **kwargs) -> None:
        for stream in self.streams:
            stream.send_blueprint(blueprint, **kwargs)

    def flush(self, timeout_sec: float = 1e38) -> None:
        """Flush both; a failure of one (a dead network sink) is raised after the other was flushed."""
        failure = None
        for stream in self.streams:
            try:
                stream.flush(timeout_sec=timeout_sec)
            except RuntimeError as exc:
                failure = exc
        if failure is not None:
            raise failure

    def disconnect(self) -> None:
        for stream in self.streams:
            stream.disconnect()
