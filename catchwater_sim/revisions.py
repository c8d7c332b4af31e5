"""When, in the rain, each world revision took effect: written by a game, obeyed by its replay.

A part placed while it rains reaches the simulation whenever the network and the node's frame loop
let it; the frame it takes effect on decides where every later particle goes. So the node logs, for
each revision it switches to while raining, the rain's elapsed simulated time at the switch (one JSON
object a line: ``{"revision": R, "rain_elapsed_s": e}``), and a replay given that log as its schedule
switches to revision R exactly at that rain time, holding an early World until then and pausing the
water (frames not run) until a late one arrives. Rain time, not sim time: a replay's rain may start at
another sim time, its drops are the same relative to the rain's start.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path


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
