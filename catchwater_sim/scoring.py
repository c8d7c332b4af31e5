"""Scores and the water ledger (the fields of ``Scores.msg``), every volume in m³.

A player's *volume* is the water delivered to their ground zone, by particles reaching the ground
there and by pipes running down onto it, counted the frame it gets there. Their *fair share* is what uniform rain would have given
them: the total delivered to the ground (zones and unowned ground alike) times their zone's share of
the ground area; *ratio* = volume / fair share (0 while nothing has been delivered).

The ledger places every drop of rain that has fallen in exactly one of: in flight (live particles),
in catchers (counted by a transducer, not yet released into the pipes), in pipes (held by the flow
network, or handed back to be re-emitted and not yet a whole particle), delivered, lost (left the
world, refused by the particle budget, or in flight when the simulation restarted). It also says
where each zone's water came from (``by_pipe``: what pipes ran onto its ground) and why water was
lost (one term per cause), so a player can see what a structure did with the rain it met.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass


@dataclass(frozen=True)
class PlayerScore:
    player: int
    volume: float
    fair_share: float
    ratio: float
    #: Of ``volume``, what pipes ran onto the zone's ground.
    by_pipe: float = 0.0


@dataclass(frozen=True)
class ScoreSheet:
    sim_time: float
    players: tuple[PlayerScore, ...]
    fallen: float
    in_flight: float
    in_catchers: float
    in_pipes: float
    delivered: float
    lost: float
    #: Simulated seconds it has rained, and whether the rain's duration has passed in simulated time and
    #: the water it left on its way (in flight, in catchers, in pipes) has landed, all but 0.1 % of what
    #: fell, or had 6 s to (``SimConfig.tally_settled_fraction``): the game's tally then counts
    #: the water a long network was still carrying when the rain stopped.
    rain_time: float = 0.0
    rain_over: bool = False
    #: ``lost`` by cause: left the world box, refused by the particle budget, on its way at a restart.
    lost_out_of_bounds: float = 0.0
    lost_refused: float = 0.0
    lost_at_restart: float = 0.0

    @property
    def residual(self) -> float:
        """fallen − (in flight + in catchers + in pipes + delivered + lost), m³: zero but for rounding."""
        return self.fallen - math.fsum((self.in_flight, self.in_catchers, self.in_pipes, self.delivered, self.lost))

    def player(self, player_id: int) -> PlayerScore:
        for score in self.players:
            if score.player == player_id:
                return score
        raise KeyError(f"no score for player {player_id}")

    def volumes(self) -> dict[int, float]:
        return {p.player: p.volume for p in self.players}


def player_scores(
    volumes: Mapping[int, float],
    delivered: float,
    zone_cells: Mapping[int, int],
    ground_cells: int,
    by_pipe: Mapping[int, float] | None = None,
) -> tuple[PlayerScore, ...]:
    """One score per player with a zone or a volume, by player id (see the module docstring)."""
    by_pipe = by_pipe or {}
    if ground_cells <= 0:
        raise ValueError(f"ground_cells must be positive, got {ground_cells!r}")
    scores = []
    for player in sorted(set(volumes) | set(zone_cells)):
        volume = float(volumes.get(player, 0.0))
        fair = delivered * zone_cells.get(player, 0) / ground_cells
        ratio = volume / fair if fair > 0 else 0.0
        scores.append(PlayerScore(player, volume, fair, ratio, float(by_pipe.get(player, 0.0))))
    return tuple(scores)
