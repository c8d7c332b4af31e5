"""The game journal: every accepted action, durably on disk before it is acknowledged.

The journal is a list of actions and replay is applying them again.
The file is SQLite (stdlib ``sqlite3``) in WAL mode with ``synchronous=FULL``,
one transaction per action, so an action :meth:`Journal.append` returned for
survives a crash or power cut; the node appends and only then answers the
player. A join row also carries the bytes the node gives it (the client's
X25519 public key and the derived HMAC key), opaque here, so a restarted
server can verify the players' commands again. The file holds those keys,
so it is created readable by its owner only (mode 0600).

Public API::

    journal = Journal(path, config)          # create, or reopen (config must then match)
    journal = Journal(path)                  # open an existing journal to read; never creates or binds one
    outcome = journal.apply(game, action, keys=None)   # game.apply, and append if accepted
    journal.append(action, keys=None)        # -> row number; durable when it returns
    replay = journal.replay()                # Replay(game, keys: {player_id: PlayerKeys})
    journal.actions()                        # [(action, PlayerKeys | None), ...] in order
    journal.spend_seq(player, seq)           # a verified command's seq, used up even if refused
    journal.spend_seqs({player: seq, ...})   # the same for a batch, in one transaction
    journal.spent_seqs()                     # {player: highest seq spent}
    journal.config, journal.game_id, journal.close(), with Journal(...) as journal: ...

If appending raises, the in-memory game is ahead of the file: the node must
stop rather than acknowledge (a restart replays what was written). That is for
the disk failing, never for input: :meth:`Journal.apply` serialises an action
*before* the rules see it and refuses (MALFORMED) one it could not write.

The spent-seq table is the replay guard: every seq whose MAC verified, also
of a command the rules refused, is spent (durably, before the answer), so a
recorded command played back after the node restarts is still STALE_SEQ.
"""

from __future__ import annotations

import json
import os
import secrets
import sqlite3
from dataclasses import dataclass
from pathlib import Path

from catchwater_game.rules.actions import Action, Join, JoinOutcome, Outcome, action_from_dict, action_to_dict
from catchwater_game.rules.config import GameConfig
from catchwater_game.rules.game import Game
from catchwater_msgs_py.codes import JoinCode, ResultCode

#: Bumped when the table layout or the row body changes.
JOURNAL_FORMAT = 1
#: Owner read/write only: the file holds players' HMAC keys.
FILE_MODE = 0o600

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS actions (
    row INTEGER PRIMARY KEY AUTOINCREMENT,
    body TEXT NOT NULL,
    client_public_key BLOB,
    player_key BLOB
);
CREATE TABLE IF NOT EXISTS spent_seq (player INTEGER PRIMARY KEY, seq TEXT NOT NULL);
"""


def _body(action: Action) -> str:
    return json.dumps(action_to_dict(action), allow_nan=False, ensure_ascii=False)


class JournalError(RuntimeError):
    """The journal file is not one this code wrote, belongs to another config, or does not replay."""


@dataclass(frozen=True)
class PlayerKeys:
    """What the node keeps per player to verify commands; bytes, never interpreted here."""

    client_public_key: bytes
    key: bytes

    def __post_init__(self) -> None:
        for name in ("client_public_key", "key"):
            if not isinstance(getattr(self, name), bytes):
                raise TypeError(f"PlayerKeys.{name} must be bytes")


@dataclass(frozen=True)
class Replay:
    """The state rebuilt from a journal, and each joined player's keys by player id."""

    game: Game
    keys: dict[int, PlayerKeys]


class Journal:
    """An append-only SQLite log of accepted game actions (see the module docstring)."""

    def __init__(self, path: str | os.PathLike, config: GameConfig | None = None) -> None:
        self.path = Path(path)
        if config is None and not self.path.exists():
            raise JournalError(f"{self.path}: no such journal (a new one needs the game's config)")
        if not self.path.exists():
            os.close(os.open(self.path, os.O_CREAT | os.O_WRONLY | os.O_EXCL, FILE_MODE))
        self._db = sqlite3.connect(self.path, isolation_level=None)
        try:
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=FULL")
            self._db.executescript(_SCHEMA)
            self.config = self._bind_config(config)
            self.game_id = self._game_id()
        except sqlite3.DatabaseError as exc:
            self._db.close()
            raise JournalError(f"{self.path} is not a usable journal: {exc}") from exc
        except JournalError:
            self._db.close()
            raise

    def _bind_config(self, config: GameConfig | None) -> GameConfig:
        rows = dict(self._db.execute("SELECT key, value FROM meta"))
        if not rows:
            if config is None:
                # Opened to be read, perhaps while its game is still creating it: never bind a default config.
                raise JournalError(f"{self.path} holds no game yet (a new journal needs the game's config)")
            with self._db:
                self._db.execute("BEGIN IMMEDIATE")
                self._db.execute("INSERT INTO meta VALUES ('format', ?)", (str(JOURNAL_FORMAT),))
                self._db.execute("INSERT INTO meta VALUES ('config', ?)", (json.dumps(config.to_dict()),))
            return config
        if rows.get("format") != str(JOURNAL_FORMAT):
            raise JournalError(f"{self.path}: journal format {rows.get('format')!r}, expected {JOURNAL_FORMAT}")
        try:
            stored = GameConfig.from_dict(json.loads(rows["config"]))
        except (KeyError, ValueError, TypeError) as exc:
            raise JournalError(f"{self.path}: stored game config is unreadable: {exc}") from None
        if config is not None and config != stored:
            raise JournalError(f"{self.path} was written for another game config: {stored}")
        return stored

    def _game_id(self) -> int:
        """This game's identity (World.game_id): made once, with the journal, so it survives restarts and
        a replay of the journal is the same game; a journal from before it existed gets one now."""
        row = self._db.execute("SELECT value FROM meta WHERE key = 'game_id'").fetchone()
        if row is not None:
            return int(row[0])
        with self._db:
            self._db.execute("BEGIN IMMEDIATE")
            self._db.execute("INSERT OR IGNORE INTO meta VALUES ('game_id', ?)", (str(secrets.randbits(63) | 1),))
        return int(self._db.execute("SELECT value FROM meta WHERE key = 'game_id'").fetchone()[0])

    def append(self, action: Action, keys: PlayerKeys | None = None) -> int:
        """Write one accepted action (and, for a Join, the player's keys); durable when this returns."""
        if keys is not None and not isinstance(action, Join):
            raise ValueError("only a Join carries player keys")
        body = _body(action)
        public, key = (None, None) if keys is None else (keys.client_public_key, keys.key)
        cursor = self._db.execute(
            "INSERT INTO actions (body, client_public_key, player_key) VALUES (?, ?, ?)", (body, public, key)
        )
        return cursor.lastrowid

    def apply(self, game: Game, action: Action, keys: PlayerKeys | None = None) -> Outcome | JoinOutcome:
        """Apply ``action`` to ``game`` and, if accepted, append it before returning the outcome.

        An action that cannot be written (a NaN, a value JSON cannot hold) never changes ``game``: it
        gets the rules' refusal (tried on a copy), or MALFORMED (BAD_NAME for a join) if they would take it."""
        try:
            _body(action)
        except (TypeError, ValueError) as exc:
            refused = game.clone().apply(action)  # the rules' own, more specific code, if they refuse it too
            if not refused.accepted:
                return refused
            why = f"cannot be journalled: {exc}"
            if isinstance(action, Join):
                return JoinOutcome(False, JoinCode.BAD_NAME, why)
            return Outcome(False, ResultCode.MALFORMED, why, game.world_revision)
        outcome = game.apply(action)
        if outcome.accepted:
            self.append(action, keys)
        return outcome

    def spend_seq(self, player: int, seq: int) -> None:
        """Record that ``player``'s ``seq`` is used; durable when this returns (never lowers the mark)."""
        self.spend_seqs({player: seq})

    def spend_seqs(self, marks: dict[int, int]) -> None:
        """:meth:`spend_seq` for several players in one transaction (one sync to disk for a batch)."""
        with self._db:
            self._db.execute("BEGIN IMMEDIATE")
            for player, seq in marks.items():
                row = self._db.execute("SELECT seq FROM spent_seq WHERE player = ?", (int(player),)).fetchone()
                if row is not None and int(row[0]) >= seq:
                    continue
                self._db.execute(
                    "INSERT INTO spent_seq VALUES (?, ?) ON CONFLICT(player) DO UPDATE SET seq = excluded.seq",
                    (int(player), str(int(seq))),
                )

    def spent_seqs(self) -> dict[int, int]:
        """The highest seq spent per player (uint64 values, stored as text: SQLite integers are signed)."""
        return {int(p): int(s) for p, s in self._db.execute("SELECT player, seq FROM spent_seq")}

    def actions(self) -> list[tuple[Action, PlayerKeys | None]]:
        """Every stored action with its keys, in the order written."""
        out = []
        for row, body, public, key in self._db.execute(
            "SELECT row, body, client_public_key, player_key FROM actions ORDER BY row"
        ):
            try:
                action = action_from_dict(json.loads(body))
            except ValueError as exc:
                raise JournalError(f"{self.path} row {row}: {exc}") from None
            out.append((action, None if public is None else PlayerKeys(bytes(public), bytes(key))))
        return out

    def replay(self) -> Replay:
        """Rebuild the game by applying every stored action to a fresh Game; each must be accepted again."""
        game = Game(self.config)
        keys: dict[int, PlayerKeys] = {}
        for number, (action, player_keys) in enumerate(self.actions(), start=1):
            outcome = game.apply(action)
            if not outcome.accepted:
                raise JournalError(f"{self.path}: action {number} ({action}) was refused on replay: {outcome.reason}")
            if player_keys is not None:
                keys[outcome.player_id] = player_keys
        return Replay(game, keys)

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> Journal:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
