"""What the simulation keeps across a restart: scores, ledger totals, sim time and the rain's progress.

Persisted, not re-derived: the particles in flight cannot be rebuilt from the game's latched topics,
but the scores must never go backwards, so the node writes this small JSON file before every Scores
message it publishes. A restarted node reads it back: the volumes delivered, rain fallen and lost stay;
what was in flight, in catchers and in pipes at the last save is booked as lost (that water vanished
with the old process), so the ledger stays exact. The file is written to a temporary name and renamed
over the old one, so a kill at any instant leaves either the old or the new state, never a torn one.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

#: Format version written into the file; a file of another version is refused.
STATE_VERSION = 1


class StateFileError(ValueError):
    """The state file exists but cannot be used (unreadable, another format, bad values)."""


@dataclass(frozen=True)
class RainState:
    """The rain's progress: its identity (the RainControl stamp), switch, rate (m/s), duration and time rained (s)."""

    key: str | None = None
    raining: bool = False
    rate_m_s: float = 0.0
    duration_s: float = 0.0
    elapsed_s: float = 0.0
    seed: int = 0


@dataclass(frozen=True)
class SavedState:
    """A snapshot at the end of one frame; volumes in m³, times in s."""

    revision: int
    size: tuple[int, int, int]
    cell_size: float
    frame: int
    sim_time: float
    fallen: float
    in_flight: float
    in_catchers: float
    in_pipes: float
    lost: float
    delivered_players: dict[int, float] = field(default_factory=dict)
    delivered_unowned: float = 0.0
    rain: RainState = field(default_factory=RainState)
    #: Of ``delivered_players``, what pipes ran onto each zone's ground.
    by_pipe_players: dict[int, float] = field(default_factory=dict)
    #: Of ``lost``: left the world box, and refused by the particle budget (the rest was lost at restarts).
    lost_out_of_bounds: float = 0.0
    lost_refused: float = 0.0

    def fits(self, size, cell_size: float, revision: int) -> bool:
        """Whether this state can belong to a world of that grid at that revision (revisions never go back)."""
        return tuple(self.size) == tuple(size) and self.cell_size == cell_size and self.revision <= revision

    @property
    def delivered(self) -> float:
        return math.fsum(self.delivered_players.values()) + self.delivered_unowned

    def to_json(self) -> str:
        data = asdict(self)
        data["delivered_players"] = {str(k): v for k, v in sorted(self.delivered_players.items())}
        data["by_pipe_players"] = {str(k): v for k, v in sorted(self.by_pipe_players.items())}
        return json.dumps({"version": STATE_VERSION, **data}, indent=1, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> SavedState:
        try:
            data = json.loads(text)
            if data.pop("version", None) != STATE_VERSION:
                raise StateFileError(f"state file is not version {STATE_VERSION}")
            data["size"] = tuple(int(n) for n in data["size"])
            data["delivered_players"] = {int(k): float(v) for k, v in data["delivered_players"].items()}
            data["by_pipe_players"] = {int(k): float(v) for k, v in data.get("by_pipe_players", {}).items()}
            data["rain"] = RainState(**data["rain"])
            state = cls(**data)
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            if isinstance(exc, StateFileError):
                raise
            raise StateFileError(f"state file does not hold a simulation state: {exc!r}") from None
        numbers = (
            *(state.sim_time, state.fallen, state.in_flight, state.in_catchers, state.in_pipes, state.lost),
            *(state.lost_out_of_bounds, state.lost_refused, *state.by_pipe_players.values()),
        )
        if not all(isinstance(x, (int, float)) and math.isfinite(x) and x >= 0 for x in numbers):
            raise StateFileError("state file holds a negative or non-finite time or volume")
        return state


def save(path: Path | str, state: SavedState) -> None:
    """Write ``state`` to ``path`` atomically (temporary file in the same folder, then rename)."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    temporary = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    temporary.write_text(state.to_json())
    os.replace(temporary, target)


def load(path: Path | str) -> SavedState | None:
    """The state saved at ``path``, or None if there is none; StateFileError if it is unusable."""
    target = Path(path)
    try:
        text = target.read_text()
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise StateFileError(f"cannot read state file {target}: {exc}") from None
    return SavedState.from_json(text)
