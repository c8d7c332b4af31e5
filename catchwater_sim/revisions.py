"""When, in the rain, each world revision took effect: written by a game, obeyed by its replay.

A part placed while it rains reaches the simulation whenever the network and the node's frame loop
let it; the frame it takes effect on decides where every later particle goes. So the node logs, for
each revision it switches to while raining, the rain's elapsed simulated time at the switch (one JSON
object a line: ``{"revision": R, "rain_elapsed_s": e}``), and a replay given that log as its schedule
switches to revision R exactly at that rain time, holding an early World until then and pausing the
water (frames not run) until a late one arrives. Rain time, not sim time: a replay's rain may start at
another sim time, its drops are the same relative to the rain's start.

:class:`RevisionLog` and :class:`Schedule` are these decisions without ROS; :class:`catchwater_sim.node.SimNode`
only wires them to its messages and timer (tests/test_revisions.py).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from dataclasses import dataclass
from enum import Enum
from pathlib import Path

from catchwater_sim.world_spec import WorldSpec

#: Wall seconds a replay waits for a scheduled world revision before it gives up on exactness.
WAIT_LIMIT_S = 30.0


class ScheduleError(ValueError):
    """A revision log that cannot be used as a schedule."""


@dataclass(frozen=True)
class Switch:
    revision: int
    rain_elapsed_s: float


def append(path: Path | str, revision: int, rain_elapsed_s: float) -> None:
    """Add one switch to the log at ``path`` (flushed at once, so a killed node's log is complete)."""
    with open(path, "a") as f:
        f.write(json.dumps({"revision": int(revision), "rain_elapsed_s": float(rain_elapsed_s)}) + "\n")


def load(path: Path | str) -> list[Switch]:
    """The switches logged at ``path``, in order; ScheduleError names a line that is not one."""
    switches = []
    try:
        lines = Path(path).read_text().splitlines()
    except OSError as exc:
        raise ScheduleError(f"cannot read revision schedule {path}: {exc}") from None
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            data = json.loads(line)
            switch = Switch(int(data["revision"]), float(data["rain_elapsed_s"]))
        except (ValueError, KeyError, TypeError) as exc:
            raise ScheduleError(f"{path} line {number} is not a revision switch: {exc!r}") from None
        if switch.revision < 0 or not (math.isfinite(switch.rain_elapsed_s) and switch.rain_elapsed_s >= 0):
            raise ScheduleError(f"{path} line {number}: revision {switch.revision} at {switch.rain_elapsed_s} s")
        switches.append(switch)
    return switches


class RevisionLog:
    """The log a game's sim writes at ``path``: a switch is logged only while it rains, and the revision
    the rain begins on once, at rain time 0, when its first frame runs (:meth:`rain_begins`).

    Switches before the rain are not logged one by one (no water moves before the first drop), but the
    revision in effect when it begins is: the World of a part placed just after the rain was asked for may
    reach the sim before the RainControl in one game and after it in its replay."""

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        self._last: Switch | None = None

    def switched(self, revision: int, raining: bool, rain_elapsed_s: float) -> bool:
        """Log that ``revision`` took effect at ``rain_elapsed_s``, if it rains; whether it was logged.
        OSError when the file cannot be written."""
        if not raining:
            return False
        self._append(Switch(int(revision), float(rain_elapsed_s)))
        return True

    def rain_begins(self, revision: int) -> bool:
        """Before a rain's first frame: log ``revision`` at rain time 0 unless the last line says so already
        (it switched at rain time 0); whether it was logged. OSError when the file cannot be written."""
        switch = Switch(int(revision), 0.0)
        if self._last == switch:
            return False
        self._append(switch)
        return True

    def _append(self, switch: Switch) -> None:
        append(self.path, switch.revision, switch.rain_elapsed_s)
        self._last = switch


class Arrival(Enum):
    """What a replay does with a World of a new revision on the same grid."""

    #: Take it into the water now.
    SWITCH = "switch"
    #: Keep it until its scheduled rain time (:meth:`Schedule.step` hands it back then).
    HELD = "held"
    #: Drop it: the recorded game went past it in its rain without simulating it.
    SKIPPED = "skipped"


@dataclass(frozen=True)
class Run:
    """No scheduled switch is due: the frame runs."""


@dataclass(frozen=True)
class Release:
    """Take ``spec``, held until now, into the water: its rain time has come."""

    spec: WorldSpec


@dataclass(frozen=True)
class Wait:
    """``revision``'s rain time has come but its World has not: run no frame. ``first``: the first such frame."""

    revision: int
    first: bool


@dataclass(frozen=True)
class GiveUp:
    """``revision`` did not come within the wait limit: it is struck from the schedule, the water goes on."""

    revision: int


Step = Run | Release | Wait | GiveUp


class Schedule:
    """A replay's schedule: which revision takes effect at which rain time, and the Worlds held until then.

    Empty (no ``revision_schedule``), it never holds, skips or waits: every World switches on arrival.
    """

    def __init__(self, switches: Iterable[Switch] = (), wait_limit_s: float = WAIT_LIMIT_S) -> None:
        #: revision → rain time it takes effect at; a revision leaves once it has taken effect or is given up.
        self._at: dict[int, float] = {s.revision: s.rain_elapsed_s for s in switches}
        self._held: dict[int, WorldSpec] = {}
        self.wait_limit_s = wait_limit_s
        #: (revision, monotonic time) of the first frame that waited for a World that had not come; a later
        #: revision's wait starts its own clock.
        self._waiting: tuple[int, float] | None = None

    def __bool__(self) -> bool:
        return bool(self._at)

    def at(self, revision: int) -> float:
        """The rain time ``revision`` is scheduled at (KeyError: not scheduled, or no longer)."""
        return self._at[revision]

    def arrived(self, spec: WorldSpec, current: int, raining: bool) -> Arrival:
        """What to do with ``spec``, a new revision on the grid of the water's revision ``current``.

        A scheduled revision is held (a re-delivery replaces the held copy). An unscheduled one between
        ``current`` and the last scheduled revision, while it rains, is one the recorded game never
        simulated (a newer World came before it was read): skipping it here too keeps the water the same.
        Any other switches at once."""
        if spec.revision in self._at and spec.revision > current:
            self._held[spec.revision] = spec
            return Arrival.HELD
        if self._at and raining and current < spec.revision < max(self._at):
            return Arrival.SKIPPED
        return Arrival.SWITCH

    def step(self, current: int, raining: bool, rain_elapsed_s: float, frame_dt: float, now_s: float) -> Step:
        """Before a frame of ``frame_dt`` s, with the water at revision ``current`` and the rain at
        ``rain_elapsed_s`` (if ``raining``): the next thing to do, ``now_s`` being a monotonic wall clock.

        Call again after a :class:`Release` or :class:`GiveUp` (each strikes one revision off, so the calls
        end) until :class:`Run` or :class:`Wait`. A revision is due from half a frame before its rain time:
        the frame that starts nearest to it is the first to run on it."""
        for revision in sorted(self._at):
            if revision <= current:
                self._drop(revision)
                continue
            if not raining or rain_elapsed_s < self._at[revision] - frame_dt / 2:
                return Run()
            if revision in self._held:
                return Release(self._drop(revision))
            if self._waiting is None or self._waiting[0] != revision:
                self._waiting = (revision, now_s)
                return Wait(revision, first=True)
            if now_s - self._waiting[1] < self.wait_limit_s:
                return Wait(revision, first=False)
            self._drop(revision)
            return GiveUp(revision)
        return Run()

    def release_for_rain(self, rain_revision: int) -> tuple[WorldSpec, float] | None:
        """The held World a rain that falls on ``rain_revision`` needs now (the lowest held revision at or
        above it) and the rain time it was scheduled at, struck from the schedule; None when none is held.
        A rain never waits for the schedule: one scheduled at rain time 0 is taken exactly, a later one
        means the replay has parted from its recording."""
        ready = sorted(r for r in self._held if r >= rain_revision)
        if not ready:
            return None
        when = self._at[ready[0]]
        return self._drop(ready[0]), when

    def _drop(self, revision: int) -> WorldSpec | None:
        """Strike ``revision`` off the schedule; its held World, if any."""
        self._at.pop(revision, None)
        return self._held.pop(revision, None)
