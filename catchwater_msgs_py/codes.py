"""The message constants the game core speaks, mirrored once as Python enums.

The pure core (:mod:`catchwater_model.world`, :mod:`catchwater_game.rules.game`)
must not import ROS, yet its answers travel in ROS messages. So every number
it shares with an interface lives here, with the same name and value as in
the ``.msg``/``.srv`` file it mirrors; ``tests/test_rules.py`` reads those
files and checks that they agree.

- :class:`ResultCode` — ``CommandResult.*`` (why a command was refused).
- :class:`JoinCode` — ``JoinGame.srv`` response codes.
- :class:`CommandKind` — ``PlayerCommand.*`` kinds.
- :class:`Phase` — ``GameState.PHASE_*``.
- :class:`CursorMode` — ``Cursor.MODE_*``.
- :data:`NO_SEAT` — ``Player.NO_SEAT``, the seat a spectator shows.
"""

from __future__ import annotations

from enum import IntEnum


class ResultCode(IntEnum):
    """``CommandResult.msg``: OK or the specific reason a command was rejected."""

    OK = 0
    BAD_MAC = 1
    UNKNOWN_PLAYER = 2
    NOT_YOUR_TURN = 3
    GAME_OVER = 4
    OCCUPIED = 5
    OUT_OF_BOUNDS = 6
    UNKNOWN_PART = 7
    INVALID_ORIENTATION = 8
    STALE_SEQ = 9
    MALFORMED = 10
    NOTHING_TO_UNDO = 11
    RAIN_ALREADY = 12
    RATE_LIMITED = 13
    WRONG_PHASE = 14
    NOT_SEATED = 15


class JoinCode(IntEnum):
    """``JoinGame.srv`` response codes."""

    OK = 0
    NAME_TAKEN = 1
    TABLE_FULL = 2
    GAME_STARTED = 3
    BAD_NAME = 4
    BAD_KEY = 5
    RATE_LIMITED = 6


class CommandKind(IntEnum):
    """``PlayerCommand.msg`` kinds."""

    SELECT_PART = 1
    MOVE = 2
    ROTATE = 3
    TOGGLE_MODE = 4
    COMMIT = 5
    CANCEL = 6
    PLACE = 7
    UNDO = 8
    REQUEST_RAIN = 9
    LEAVE = 10
    PASS = 11
    READY = 12
    HEARTBEAT = 13


class Phase(IntEnum):
    """``GameState.PHASE_*``."""

    LOBBY = 0
    BUILDING = 1
    RAINING = 2
    OVER = 3


class CursorMode(IntEnum):
    """``Cursor.MODE_*``: which of the keyboard's two key maps is active."""

    MOVE = 0
    ROTATE = 1


#: ``Player.NO_SEAT``: the seat number a spectator is shown with.
NO_SEAT = 255
