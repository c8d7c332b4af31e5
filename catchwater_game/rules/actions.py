"""The actions that change a :class:`~catchwater_game.rules.game.Game` and the outcomes it answers with.

Actions are plain frozen values, so that the journal can store them
(:func:`action_to_dict`) and replay them (:func:`action_from_dict`) exactly.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass

from catchwater_model.world import Zone
from catchwater_msgs_py.codes import JoinCode, ResultCode


@dataclass(frozen=True)
class Join:
    """A JoinGame request the node decided to put to the rules (its key checks passed)."""

    name: str
    spectator: bool = False
    now: float = 0.0


@dataclass(frozen=True)
class Command:
    """A PlayerCommand whose MAC verified; fields as in the .msg. ``orientation`` may also be a quaternion (x, y, z, w)."""

    player: int
    seq: int
    kind: int
    now: float = 0.0
    part_type: int = 0
    delta: tuple[int, int, int] = (0, 0, 0)
    axis: int = 0
    turns: int = 0
    cell: tuple[int, int, int] = (0, 0, 0)
    orientation: int | tuple[float, float, float, float] = 0


@dataclass(frozen=True)
class Tick:
    """Time has passed: turn timeouts, a delayed start, the end of rain without scores.

    ``away`` names the seated players the node no longer sees on the network (their client vanished,
    e.g. a link down past the DDS lease): the rules pass an away player's turn at once. It is part of
    the action, so a replay passes the same turns.

    ``sim_reporting``: the simulation's signed Scores reached the node within the last ``score_wait_s``.
    While it does, the rules wait for its word that the rain is over however late that comes (a
    simulation slower than real time is still simulating); only a silent one ends the game in a draw.
    False for a journal written before the field existed: its ticks meant what they did then.

    ``dismissed`` names spectators who no longer hold a place in the node's gallery (silent for
    ``spectator_expiry_s``, or their place went to a newcomer): the rules forget them, so the players
    the game carries stay within ``max_players`` seats and ``max_spectators`` places.
    """

    now: float
    away: tuple[int, ...] = ()
    sim_reporting: bool = False
    dismissed: tuple[int, ...] = ()


@dataclass(frozen=True)
class ScoreReport:
    """The simulation's Scores: m³ delivered to each player's zone and in total to the ground.

    ``rain_over`` is the simulation's word that its rain time has passed *in
    simulated time* (Scores.rain_over). When given it decides the end of the
    rain, so a simulation slower than real time still gets its whole rain and
    the verdict does not depend on wall-clock speed; None falls back to the
    game's own clock.
    """

    now: float
    volumes: Mapping[int, float]
    delivered: float
    rain_over: bool | None = None
    #: The simulation's clock at this report (Scores.sim_time), s: names the report that decided the game.
    sim_time: float = 0.0


Action = Join | Command | Tick | ScoreReport
_ACTION_TYPES = {"join": Join, "command": Command, "tick": Tick, "scores": ScoreReport}


def action_to_dict(action: Action) -> dict:
    """JSON-able form of an action (the journal's row body)."""
    for tag, cls in _ACTION_TYPES.items():
        if type(action) is cls:
            body = asdict(action)
            if cls is ScoreReport:
                body["volumes"] = [[int(k), float(v)] for k, v in action.volumes.items()]
            for key in ("delta", "cell", "orientation", "away", "dismissed"):
                if isinstance(body.get(key), tuple):
                    body[key] = list(body[key])
            return {"type": tag, **body}
    raise TypeError(f"not a game action: {action!r}")


def action_from_dict(data: Mapping) -> Action:
    """Inverse of :func:`action_to_dict`; raises ValueError on anything else."""
    try:
        body = dict(data)
        cls = _ACTION_TYPES[body.pop("type")]
        if cls is ScoreReport:
            body["volumes"] = {int(k): float(v) for k, v in body["volumes"]}
        for key in ("delta", "cell", "orientation", "away", "dismissed"):
            if isinstance(body.get(key), list):
                body[key] = tuple(body[key])
        return cls(**body)
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"not a serialised game action: {exc!r}") from None


@dataclass(frozen=True)
class Outcome:
    """The answer to a Command, Tick or ScoreReport; ``events`` are lines for the game's event log."""

    accepted: bool
    code: ResultCode
    reason: str
    world_revision: int
    part_id: int = 0
    events: tuple[str, ...] = ()


@dataclass(frozen=True)
class JoinOutcome:
    """The answer to a Join (JoinGame.srv response, less the keys)."""

    accepted: bool
    code: JoinCode
    reason: str
    player_id: int = 0
    seat: int | None = None
    zone: Zone | None = None
    events: tuple[str, ...] = ()
