"""Two 'hosts' (network namespaces this test makes, joined by its own veth link): a player on one
joins and plays against the game server on the other with the multi-host profile — and cannot
even find it with the default loopback profile."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import uuid
from pathlib import Path

import pytest
from ros_fixtures import python_module

PLAYER = str(Path(__file__).parent / "peers" / "scripted_player.py")
#: Private addresses on the test's own link; nothing else is ever addressed.
HOST_A, HOST_B, PREFIX = "10.231.7.1", "10.231.7.2", 24

pytestmark = pytest.mark.skipif(
    os.geteuid() != 0 or shutil.which("ip") is None, reason="network namespaces need root and iproute2"
)


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True)


@pytest.fixture
def two_hosts():
    tag = uuid.uuid4().hex[:6]
    a, b = f"cw-a-{tag}", f"cw-b-{tag}"
    va, vb = f"cwa{tag}", f"cwb{tag}"
    _ip("netns", "add", a)
    _ip("netns", "add", b)
    try:
        _ip("link", "add", va, "type", "veth", "peer", "name", vb)
        for ns, dev, addr in ((a, va, HOST_A), (b, vb, HOST_B)):
            _ip("link", "set", dev, "netns", ns)
            _ip("-n", ns, "addr", "add", f"{addr}/{PREFIX}", "dev", dev)
            _ip("-n", ns, "link", "set", dev, "up")
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", dev)
        yield a, b
    finally:
        _ip("netns", "del", a)
        _ip("netns", "del", b)


def _in(ns: str, argv: list[str]) -> list[str]:
    return ["ip", "netns", "exec", ns, *argv]


def _play(spawn, ros_env, tmp_path, two_hosts, profile: str, join_timeout: str):
    a, b = two_hosts
    env = {**ros_env, "CATCHWATER_DDS_PROFILE": profile}
    env.pop("FASTRTPS_DEFAULT_PROFILES_FILE")
    env.pop("ROS_AUTOMATIC_DISCOVERY_RANGE")
    game = python_module(
        "catchwater_game.node",
        *(["--multi-host"] if profile == "multihost" else []),
        "--ros-args",
        "-p",
        f"journal_path:={tmp_path / 'j.sqlite'}",
        "-p",
        "min_players:=1",
    )
    spawn(_in(a, game), name="game-on-a", env=env)
    plan = json.dumps([["vertical_catcher", [1, 1, 3], 0]])
    player = spawn(
        _in(b, [sys.executable, PLAYER, "zed", str(tmp_path / "keys"), plan]),
        name="player-on-b",
        env={**env, "CATCHWATER_JOIN_TIMEOUT": join_timeout},
    )
    return player


def test_a_player_on_another_host_plays_with_the_multihost_profile(spawn, ros_env, tmp_path, two_hosts):
    player = _play(spawn, ros_env, tmp_path, two_hosts, "multihost", "30")
    assert player.wait_exit(60) == 0, player.output()
    lines = [json.loads(line) for line in player.output().splitlines() if line.startswith("{")]
    assert lines[0]["joined"] >= 1 and lines[1] == {
        "part": "vertical_catcher",
        "accepted": True,
        "reason": "",
        "part_id": 1,
    }


def test_the_default_loopback_profile_does_not_reach_another_host(spawn, ros_env, tmp_path, two_hosts):
    player = _play(spawn, ros_env, tmp_path, two_hosts, "loopback", "8")
    assert player.wait_exit(60) != 0
    assert "no game server answers" in player.output()
