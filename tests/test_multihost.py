"""Two 'hosts' (network namespaces this test makes, on a bridge of their own, tests/netns_support.py): a
player on one cannot even find the game server on the other with the default loopback profile. (With the
multi-host profile whole games are played across four such hosts: tests/test_lan_game.py.)"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from netns_support import Lan, needs_netns
from ros_fixtures import python_module

PLAYER = str(Path(__file__).parent / "peers" / "scripted_player.py")

pytestmark = needs_netns


@pytest.fixture
def two_hosts():
    with Lan(["a", "b"]) as hosts:
        yield hosts


def _play(spawn, ros_env, tmp_path, two_hosts, profile: str, join_timeout: str):
    env = {**ros_env, "CATCHWATER_DDS_PROFILE": profile}
    env.pop("FASTRTPS_DEFAULT_PROFILES_FILE")
    env.pop("ROS_AUTOMATIC_DISCOVERY_RANGE")
    game = python_module(
        "catchwater_game.server.node",
        *(["--multi-host"] if profile == "multihost" else []),
        "--ros-args",
        "-p",
        f"journal_path:={tmp_path / 'j.sqlite'}",
        "-p",
        "min_players:=1",
    )
    spawn(two_hosts.run_in("a", game), name="game-on-a", env=env)
    plan = json.dumps([["vertical_catcher", [1, 1, 3], 0]])
    player = spawn(
        two_hosts.run_in("b", [sys.executable, PLAYER, "zed", str(tmp_path / "keys"), plan]),
        name="player-on-b",
        env={**env, "CATCHWATER_JOIN_TIMEOUT": join_timeout},
    )
    return player


def test_the_default_loopback_profile_does_not_reach_another_host(spawn, ros_env, tmp_path, two_hosts):
    player = _play(spawn, ros_env, tmp_path, two_hosts, "loopback", "8")
    assert player.wait_exit(60) != 0
    assert "no game server answers" in player.output()
