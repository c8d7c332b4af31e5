"""Helpers shared by the player tests: start the real game node, make clients, wait for states.

Loaded as a pytest plugin (``tests/conftest.py``), so its fixture ``clients`` serves every test; the
functions are imported by the tests that use them.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from catchwater_game.ops.launcher import entry_point, ros_args
from catchwater_game.players.client import GameClient
from catchwater_msgs_py.codes import Phase

#: Seconds for the game node to start and answer the join service (first start imports rclpy and rosidl).
SERVER_START_S = 30.0


def game_argv(journal: Path, **params) -> list[str]:
    """argv of the real game node on ``journal`` with parameter overrides (values as ROS would parse them)."""
    return entry_point(
        "catchwater-game", "catchwater_game.server.node", *ros_args(None, journal_path=journal, **params)
    )


def start_game(spawn, tmp_path: Path, name: str = "game", **params):
    """The game node as its own process (two seats, no turn timeout unless overridden)."""
    params.setdefault("min_players", 2)
    params.setdefault("max_players", 2)
    params.setdefault("start_delay_s", 0.0)
    params.setdefault("turn_timeout_s", 0.0)
    return spawn(game_argv(tmp_path / "journal.sqlite", **params), name=name)


def joined(name: str, state_dir: Path, **kwargs) -> GameClient:
    client = GameClient(name, state_dir=state_dir, **kwargs)
    try:
        client.join(SERVER_START_S)
    except Exception:
        client.close()
        raise
    return client


def wait_phase(client: GameClient, phase: Phase, timeout: float = SERVER_START_S) -> None:
    assert client.wait_for(lambda: client.phase() is phase, timeout), f"phase is {client.phase()}, not {phase.name}"


@pytest.fixture
def clients():
    """The game clients a test made (it appends them); each is closed when the test ends."""
    made: list[GameClient] = []
    yield made
    for client in made:
        client.close()
