"""The game's rule parameters (:class:`GameConfig`), checked on construction, and the value checks the rules share.

Every field has a default that plays; ``ConfigError`` (a ValueError) names the
field that is out of range, so a node given a bad parameter exits with the
reason (``node_main``), and nothing else starts.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from enum import StrEnum

from catchwater_model.world import DEFAULT_SIZE, as_cell
from catchwater_trust.wire import MAX_AXIS_CELLS, MAX_GRID_CELLS, MAX_SEATS


class RainRule(StrEnum):
    """Who may start the rain: any seated player, or all active seated players once each has asked."""

    ANY = "any"
    ALL = "all"


class ConfigError(ValueError):
    """A GameConfig value is out of range; the message names the field."""


@dataclass(frozen=True)
class GameConfig:
    """Every rule parameter; volumes in m³, times in seconds. ``turn_timeout_s = 0`` means no timeout."""

    #: Grid cells (nx, ny, nz); at most nx seats, as zones are strips along x.
    size: tuple[int, int, int] = DEFAULT_SIZE
    #: Seated players needed to start building, and seats at the table.
    min_players: int = 2
    max_players: int = 4
    #: Once ``min_players`` are seated, building starts this long after the last join unless the table
    #: fills or every seated player is READY first (0: start as soon as ``min_players`` are seated).
    start_delay_s: float = 20.0
    #: Seats the all-ready start waits for (``catchwater up`` sets it to the bots and people it expects).
    expected_players: int = 0
    #: A turn with no part placed passes after this long (0: never).
    turn_timeout_s: float = 30.0
    #: Building turns after which the rain starts by itself (0: no limit; a round of passes starts it too).
    max_build_turns: int = 60
    rain_rule: RainRule = RainRule.ANY
    #: How long it rains; the game is decided by the simulation's tally after it (Scores.rain_over).
    rain_duration_s: float = 60.0
    #: Draw if, after the rain time, the simulation has sent no Scores for this long (Tick.sim_reporting).
    score_wait_s: float = 30.0
    #: Score lost per UNDO, m³ (keep it comparable to what a catcher collects).
    undo_penalty_m3: float = 0.01
    #: A win needs score > fair share × (1 + margin) at the tally (docs/rules.md: how it was chosen).
    margin: float = 0.02
    #: Total to the ground by the tally without which the game is a draw, m³.
    min_delivered_m3: float = 0.5
    #: Token bucket per player: refill rate and depth.
    command_rate_per_s: float = 10.0
    command_burst: int = 20

    def __post_init__(self) -> None:
        size = as_cell(self.size)
        _require(size is not None and min(size) >= 1, f"size must be three positive integers, got {self.size!r}")
        object.__setattr__(self, "size", size)
        _require(
            max(size) <= MAX_AXIS_CELLS and size[0] * size[1] * size[2] <= MAX_GRID_CELLS,
            f"size {size} is beyond {MAX_AXIS_CELLS} cells an axis or {MAX_GRID_CELLS} cells in all",
        )
        for name in ("min_players", "max_players", "command_burst", "max_build_turns", "expected_players"):
            value = getattr(self, name)
            _require(isinstance(value, int) and not isinstance(value, bool), f"{name} must be an integer")
        _require(1 <= self.min_players <= self.max_players, "need 1 <= min_players <= max_players")
        _require(self.max_players <= MAX_SEATS, f"max_players must be at most {MAX_SEATS}")
        _require(
            self.max_players <= size[0],
            f"max_players {self.max_players} exceeds the {size[0]} columns of ground to divide into zones",
        )
        _require(self.command_burst >= 1, "command_burst must be at least 1")
        _require(self.max_build_turns >= 0, "max_build_turns must be 0 (no limit) or more")
        _require(0 <= self.expected_players <= self.max_players, "expected_players must be 0 (none) up to max_players")
        for name in ("start_delay_s", "turn_timeout_s", "score_wait_s", "undo_penalty_m3", "margin"):
            _require(
                finite_number(getattr(self, name)) and getattr(self, name) >= 0, f"{name} must be a finite number >= 0"
            )
        for name in ("rain_duration_s", "min_delivered_m3", "command_rate_per_s"):
            _require(
                finite_number(getattr(self, name)) and getattr(self, name) > 0, f"{name} must be a finite number > 0"
            )
        try:
            object.__setattr__(self, "rain_rule", RainRule(self.rain_rule))
        except ValueError:
            raise ConfigError(
                f"rain_rule must be one of {[r.value for r in RainRule]}, got {self.rain_rule!r}"
            ) from None

    def to_dict(self) -> dict:
        d = asdict(self)
        d["size"] = list(self.size)
        d["rain_rule"] = self.rain_rule.value
        return d

    @classmethod
    def from_dict(cls, data: Mapping) -> GameConfig:
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ConfigError(f"unknown GameConfig fields: {sorted(unknown)}")
        return cls(**{k: tuple(v) if k == "size" else v for k, v in data.items()})


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ConfigError(message)


def finite_number(value) -> bool:
    """A real int or float (not a bool) that is finite."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def integer(value) -> bool:
    """An int that is not a bool."""
    return isinstance(value, int) and not isinstance(value, bool)
