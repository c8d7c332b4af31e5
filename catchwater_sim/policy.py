"""The sim node's decisions, without ROS: what a World message does to the water, when a rain may begin,
and on which frames status is reported. :class:`catchwater_sim.node.SimNode` holds the state and does
the ROS side; it asks these, so each rule is tested on its own (tests/test_sim_policy.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from catchwater_sim.sources import Rain
from catchwater_sim.water import Water
from catchwater_sim.world_spec import WorldSpec


class WorldChange(Enum):
    """What a world revision asks of the water."""

    #: No water yet: start one.
    START = "start"
    #: The revision the water holds already (a re-delivered latched World): nothing.
    SAME = "same"
    #: Another grid: the fluid's box changes, so a new Water carries on from the old one's saved state.
    RESTART = "restart"
    #: The same grid: :meth:`Water.set_world`, which keeps the particles in flight.
    UPDATE = "update"


def world_change(held: WorldSpec | None, new: WorldSpec) -> WorldChange:
    """What ``new`` asks of water that holds ``held`` (None: no water yet)."""
    if held is None:
        return WorldChange.START
    if new.revision == held.revision:
        return WorldChange.SAME
    return WorldChange.UPDATE if new.same_grid(held) else WorldChange.RESTART


@dataclass(frozen=True)
class RainRequest:
    """The latest rain command (RainControl), as :meth:`Water.set_rain` takes it."""

    raining: bool
    intensity_mm_h: float
    duration_s: float
    seed: int
    key: str
    #: The world revision the rain falls on (RainControl.world_revision).
    world_revision: int = 0

    def ready(self, world: WorldSpec) -> bool:
        """Whether water holding ``world`` may take this command: a rain waits for the revision it falls on.

        The game publishes the World before the rain, but a node busy with a long frame (a cold numba
        cache takes seconds) may run frames before it reads that World; raining on the older world in the
        meantime would make the scores depend on the node's timing (and a replay differ). Rain off never
        waits."""
        return not self.raining or world.revision >= self.world_revision

    def apply(self, water: Water) -> None:
        water.set_rain(self.raining, self.intensity_mm_h, self.duration_s, self.seed, self.key)


class StatusClock:
    """On which frames status (Scores, FlowState, SimStats) is due: every ``every`` frames — counted from the
    rain's start while it rains, so that a replay's score reports fall at the same moments of its rain —
    and at once on the frame a rain ends, then every ``every`` frames counted from that frame (so the tally,
    the first report with the water settled, falls on the same frame of the rain however long the building
    before it took: a replay, or the water model run on its own, tallies what the game did)."""

    def __init__(self, frame_rate_hz: float, status_rate_hz: float) -> None:
        self.every = max(1, round(frame_rate_hz / status_rate_hz))
        #: The key of the last rain whose end was reported, and the frame it was reported on.
        self._over_reported: str | None = None
        self._over_frame = 0

    def due(self, rain: Rain, frame: int, frame_dt: float) -> bool:
        """Whether the frame numbered ``frame`` (of ``frame_dt`` s), which has just run ``rain``, reports."""
        if rain.over and self._over_reported != rain.key:
            self._over_reported, self._over_frame = rain.key, frame
            return True
        if rain.raining and not rain.over:
            return round(rain.elapsed_s / frame_dt) % self.every == 0
        return (frame - self._over_frame) % self.every == 0
