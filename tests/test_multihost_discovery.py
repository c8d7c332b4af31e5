"""Discovery across 'hosts' (network namespaces this test makes, on a switch of its own, private addresses)
when the network drops multicast: a player finds the game through a discovery server that ``catchwater up
--discovery-server`` starts; without it (or static peers: tests/test_lan_game.py plays a whole game through
them with multicast dropped) it finds nothing."""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import pytest
from netns_support import Lan, multihost_env, needs_netns
from ros_fixtures import python_module

PLAYER = str(Path(__file__).parent / "peers" / "scripted_player.py")
PLAN = json.dumps([["vertical_catcher", [1, 1, 3], 0]])

pytestmark = needs_netns


@pytest.fixture
def lan():
    with Lan(["game", "player"]) as hosts:
        hosts.block_multicast()
        yield hosts


def _game(spawn, tmp_path, lan: Lan, env: dict[str, str], *flags: str):
    argv = python_module(
        "catchwater_game.server.node",
        "--multi-host",
        *flags,
        "--ros-args",
        "-p",
        f"journal_path:={tmp_path / 'j.sqlite'}",
        "-p",
        "min_players:=1",
    )
    return spawn(lan.run_in("game", argv), name="game", env=env)


def _player(spawn, tmp_path, lan: Lan, env: dict[str, str], join_timeout: str):
    return spawn(
        lan.run_in("player", [sys.executable, PLAYER, "zed", str(tmp_path / "keys"), PLAN]),
        name="player",
        env={**env, "CATCHWATER_JOIN_TIMEOUT": join_timeout},
    )


def _played(player) -> None:
    assert player.wait_exit(120) == 0, player.output()
    lines = [json.loads(line) for line in player.output().splitlines() if line.startswith("{")]
    assert lines[0]["joined"] >= 1
    assert lines[1] == {"part": "vertical_catcher", "accepted": True, "reason": "", "part_id": 1}


def test_with_multicast_dropped_multicast_discovery_finds_nothing(spawn, ros_env, tmp_path, lan):
    """The control: the switch really drops what multicast discovery needs."""
    assert not lan.multicast_reaches("player", "game")
    env = multihost_env(ros_env)
    _game(spawn, tmp_path, lan, env)
    player = _player(spawn, tmp_path, lan, env, "10")
    assert player.wait_exit(90) != 0
    assert "no game server answers" in player.output()


def test_a_player_joins_through_the_discovery_server_up_starts(spawn, ros_env, tmp_path, lan):
    params = tmp_path / "params.yaml"
    params.write_text("game:\n  ros__parameters:\n    min_players: 1\n")
    up = spawn(
        lan.run_in(
            "game",
            python_module(
                "catchwater_game.ops.cli",
                "up",
                "--discovery-server",
                "--no-viz",
                "--params",
                str(params),
                "--runs-dir",
                str(tmp_path / "runs"),
            ),
        ),
        name="up",
        env=multihost_env(ros_env),
    )
    player_env = multihost_env(ros_env, discovery_server=lan.address("game"))
    _played(_player(spawn, tmp_path, lan, player_env, "90"))
    log = up.output()
    assert "[catchwater] starting discovery: " in log and "fast-discovery-server -i 0 -l 0.0.0.0 -p 11811" in log
    assert up.alive(), log
    # A super client sees the whole graph through the server, also topics it neither reads nor writes.
    doctor = spawn(
        lan.run_in("player", python_module("catchwater_game.ops.cli", "doctor", "--wait", "60")),
        name="doctor",
        env=player_env,
    )
    assert doctor.wait_exit(120) == 0, doctor.output()
    out = doctor.output()
    assert f"through the discovery server at {lan.address('game')}:11811" in out
    assert re.search(r"/catchwater/particles +published by sim", out), out
    assert re.search(r"^  /game +on another host \(DDS host id [0-9a-f]{4};", out, re.M), out
