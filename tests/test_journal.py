"""The journal: accepted actions on SQLite, reopened and replayed into the exact same game."""

from __future__ import annotations

import sqlite3
import stat

import pytest
from rules_support import play_random_game

from catchwater_game.rules.actions import Command, Join, ScoreReport, Tick
from catchwater_game.rules.config import GameConfig
from catchwater_game.rules.game import Game
from catchwater_game.server.journal import Journal, JournalError, PlayerKeys
from catchwater_msgs_py.codes import CommandKind, Phase

K = CommandKind
CONFIG = GameConfig(size=(6, 6, 4), turn_timeout_s=5.0, undo_penalty_m3=0.02, start_delay_s=0.0)


def keys(n: int) -> PlayerKeys:
    return PlayerKeys(bytes([n]) * 32, bytes([255 - n]) * 32)


def scripted_game(journal: Journal) -> Game:
    """Joins, cursor work, placements, an undo, a timeout, rain and a win, all through the journal."""
    game = Game(journal.config)
    for pid, name in enumerate(("alice", "bob"), start=1):
        assert journal.apply(game, Join(name, False, 0.0), keys(pid)).accepted
    assert journal.apply(game, Join("sam", True, 0.5), keys(3)).accepted
    steps = [
        Command(1, 1, K.PLACE, now=1.0, part_type=6, cell=(1, 1, 2)),
        Command(2, 1, K.MOVE, now=1.1, delta=(0, 0, -1)),
        Command(2, 2, K.SELECT_PART, now=1.2, part_type=2),
        Command(2, 3, K.ROTATE, now=1.3, axis=2, turns=1),
        Command(2, 4, K.COMMIT, now=1.4),
        Command(1, 2, K.PLACE, now=2.0, part_type=1, cell=(1, 1, 1)),
        Tick(7.9),  # bob's turn times out
        Command(1, 3, K.PLACE, now=8.0, part_type=1, cell=(1, 1, 0)),
        Command(2, 5, K.PLACE, now=8.5, part_type=3, cell=(4, 4, 0), orientation=5),
        Command(1, 4, K.UNDO, now=9.0),
        Command(1, 5, K.REQUEST_RAIN, now=9.5),
        ScoreReport(30.0, {1: 0.8, 2: 0.2}, 1.0, rain_over=True),
    ]
    for action in steps:
        assert journal.apply(game, action).accepted, action
    # Refused actions never reach the journal.
    assert not journal.apply(game, Command(1, 5, K.MOVE, now=31.0, delta=(1, 0, 0))).accepted
    assert not journal.apply(game, Tick(31.0)).accepted
    assert game.phase is Phase.OVER and game.winner == 1
    return game


def test_reopening_the_file_replays_the_exact_game(tmp_path):
    path = tmp_path / "game.sqlite"
    with Journal(path, CONFIG) as journal:
        game = scripted_game(journal)
        rows = len(journal.actions())
    assert rows == 3 + 12
    with Journal(path) as reopened:
        assert reopened.config == CONFIG
        replay = reopened.replay()
    assert replay.game == game
    g = replay.game
    assert (g.world_revision, g.turn, g.seat_order, g.current_player) == (6, 6, (1, 2), 0)
    assert [p.name for p in g.players] == ["alice", "bob", "sam"]
    assert g.world.links() == game.world.links() and len(g.world.parts) == 4
    assert replay.keys == {1: keys(1), 2: keys(2), 3: keys(3)}


def test_a_second_reader_sees_every_acknowledged_action_before_the_writer_closes(tmp_path):
    # Nothing is killed: a fresh connection opened while the writer still holds
    # the file sees exactly what append() returned for, as a restart would.
    path = tmp_path / "game.sqlite"
    writer = Journal(path, CONFIG)
    game = scripted_game(writer)
    reader = Journal(path, CONFIG)
    try:
        assert reader.replay().game == game
    finally:
        reader.close()
        writer.close()


@pytest.mark.parametrize("seed", range(3))
def test_random_games_replay_from_the_file(tmp_path, seed):
    game, accepted = play_random_game(seed)
    path = tmp_path / "random.sqlite"
    with Journal(path, game.config) as journal:
        live = Game(game.config)
        for action in accepted:
            assert journal.apply(live, action).accepted
    assert live == game
    with Journal(path) as journal:
        assert journal.replay().game == game


def test_durability_settings_and_owner_only_file(tmp_path):
    path = tmp_path / "game.sqlite"
    with Journal(path, CONFIG) as journal:
        assert journal._db.execute("PRAGMA synchronous").fetchone()[0] == 2  # FULL
    raw = sqlite3.connect(path)
    try:
        assert raw.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    finally:
        raw.close()
    assert stat.S_IMODE(path.stat().st_mode) == 0o600


def test_another_config_or_a_foreign_file_is_refused(tmp_path):
    path = tmp_path / "game.sqlite"
    Journal(path, CONFIG).close()
    with pytest.raises(JournalError, match="another game config"):
        Journal(path, GameConfig())
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"this is not a database, just some bytes " * 100)
    with pytest.raises(JournalError, match="not a usable journal"):
        Journal(junk)


def test_opening_to_read_never_creates_a_journal_or_binds_a_default_config(tmp_path):
    missing = tmp_path / "missing.sqlite"
    with pytest.raises(JournalError, match="no such journal"):
        Journal(missing)
    assert not missing.exists()
    # A file its game has created but not yet bound (a reader racing the writer) stays unbound.
    fresh = tmp_path / "fresh.sqlite"
    sqlite3.connect(fresh).close()
    with pytest.raises(JournalError, match="holds no game yet"):
        Journal(fresh)
    with Journal(fresh, CONFIG) as journal:
        assert journal.config == CONFIG


def test_an_action_that_no_longer_replays_is_reported(tmp_path):
    path = tmp_path / "game.sqlite"
    with Journal(path, CONFIG) as journal:
        journal.append(Join("alice", False, 0.0))
        journal.append(Join("alice", False, 0.0))  # appended unchecked: the rules refuse it
        with pytest.raises(JournalError, match="action 2 .* refused on replay"):
            journal.replay()


def test_a_corrupt_row_is_reported(tmp_path):
    path = tmp_path / "game.sqlite"
    with Journal(path, CONFIG) as journal:
        journal.append(Tick(1.0))
        journal._db.execute('INSERT INTO actions (body) VALUES (\'{"type": "teleport"}\')')
        with pytest.raises(JournalError, match="row 2"):
            journal.actions()


def test_keys_belong_to_joins_and_are_bytes(tmp_path):
    with Journal(tmp_path / "game.sqlite", CONFIG) as journal, pytest.raises(ValueError, match="only a Join"):
        journal.append(Tick(1.0), keys(1))
    with pytest.raises(TypeError, match="bytes"):
        PlayerKeys("abc", b"k")
