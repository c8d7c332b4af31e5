"""A random game played through the rules (every kind of command, by every player), for the tests of the
rules, the journal and the messages."""

from __future__ import annotations

import random

from catchwater_game.rules.actions import Command, Join, ScoreReport, Tick
from catchwater_game.rules.config import GameConfig
from catchwater_game.rules.game import Game
from catchwater_msgs_py.codes import CommandKind, Phase


def play_random_game(seed: int, steps: int = 600) -> tuple[Game, list]:
    """Random players until ``steps`` actions, then everybody asks for rain and the final scores end it."""
    rng = random.Random(seed)
    config = GameConfig(
        size=(4, 4, 3),
        min_players=rng.choice([1, 2, 3]),
        max_players=4,
        rain_rule=rng.choice(["any", "all"]),
        turn_timeout_s=rng.choice([0.0, 3.0]),
        rain_duration_s=200.0,
        command_burst=5,
        start_delay_s=0.0,
        max_build_turns=rng.choice([0, 12]),
    )
    game = Game(config)
    accepted: list = []
    seqs: dict[int, int] = {}
    clock = [0.0]

    def apply(action):
        before = game.to_dict()
        current, revision, turn = game.current_player, game.world_revision, game.turn
        outcome = game.apply(action)
        if not outcome.accepted:
            assert game.to_dict() == before
            return outcome
        accepted.append(action)
        assert game.world_revision - revision in (0, 1)
        if isinstance(action, Command):
            seqs[action.player] = action.seq
            if action.kind in (K.PLACE, K.COMMIT):
                assert action.player == current and game.turn == turn + 1
                assert outcome.part_id in game.world.parts and game.world_revision == revision + 1
            elif action.kind == K.UNDO:
                assert outcome.part_id not in game.world.parts and game.world_revision == revision + 1
            else:
                assert game.world_revision == revision
        check_invariants(game)
        return outcome

    names = ["ann", "ben", "cat", "dan", "eve"][: rng.randint(config.min_players, 5)]
    for k, name in enumerate(names):
        apply(Join(name, k >= config.min_players and rng.random() < 0.3, clock[0]))
    assert game.phase is Phase.BUILDING
    for _ in range(steps):
        if game.phase is Phase.OVER:
            break
        clock[0] += rng.choice([0.0, 0.05, 0.3, 1.0, 4.0])
        roll = rng.random()
        if roll < 0.1:
            apply(Tick(clock[0]))
        elif roll < 0.15 and game.phase is Phase.RAINING:
            volumes = {pid: rng.random() * 0.2 for pid in game.seat_order}
            apply(ScoreReport(clock[0], volumes, sum(volumes.values()) + rng.random() * 0.1))
        else:
            pid = rng.choice([p.id for p in game.players] + [99])
            if rng.random() < 0.5 and game.current_player:
                pid = game.current_player
            apply(random_command(rng, game, pid, seqs.get(pid, 0) + 1, clock[0]))
    for pid in game.seat_order:
        clock[0] += 1.0
        apply(Command(pid, seqs.get(pid, 0) + 1, K.REQUEST_RAIN, now=clock[0]))
    if game.phase is Phase.RAINING:
        clock[0] = max(clock[0], game.rain_ends_at)
        assert apply(ScoreReport(clock[0], {}, 0.0)).accepted
    assert game.phase is Phase.OVER
    return game, accepted


K = CommandKind


def random_command(rng: random.Random, game: Game, pid: int, seq: int, now: float) -> Command:
    """Mostly sensible commands, with junk mixed in."""
    nx, ny, nz = game.config.size
    kind = rng.choices(list(KIND_WEIGHTS), weights=list(KIND_WEIGHTS.values()))[0]
    if rng.random() < 0.03:
        kind = rng.choice([0, 12, 255])
    axis = rng.choice([0, 1, 2, 2, 3])
    delta = [0, 0, 0]
    delta[rng.randrange(3)] = rng.choice([-1, 1, 1, 2])
    return Command(
        player=pid,
        seq=seq if rng.random() > 0.03 else max(0, seq - 2),
        kind=kind,
        now=now,
        part_type=rng.choice(list(range(1, 8)) + [0, 9]),
        delta=tuple(delta),
        axis=axis,
        turns=rng.choice([-1, 1, 1, 0]),
        cell=(rng.randrange(-1, nx + 1), rng.randrange(ny), rng.randrange(nz)),
        orientation=rng.choice(list(range(24)) + [24]),
    )


def check_invariants(game: Game) -> None:
    w = game.world
    for part in w.parts.values():
        for c in range(len(part.directions)):
            end = w.link_of(part.id, c)
            if end is not None:
                assert w.link_of(end.part, end.connector) == (part.id, c)
                assert w.parts[end.part].directions[end.connector] == tuple(-x for x in part.directions[c])
    current = game.current_player
    if game.phase in (Phase.BUILDING, Phase.RAINING):
        assert game.player(current).active and game.player(current).seat is not None
    else:
        assert current == 0
    assert game.phase is not Phase.OVER or game.draw == (game.winner == 0)


#: How often a random player tries each kind: mostly building, rarely leaving.
KIND_WEIGHTS = {
    K.SELECT_PART: 4,
    K.MOVE: 8,
    K.ROTATE: 4,
    K.TOGGLE_MODE: 1,
    K.COMMIT: 4,
    K.CANCEL: 1,
    K.PLACE: 12,
    K.UNDO: 2,
    K.REQUEST_RAIN: 0.2,
    K.LEAVE: 0.1,
}
