"""``catchwater doctor``: on a host that sees the game it lists the game node, its host and the round-trip
(exit 0); on a host cut off, or looking on another domain id, it says the game is not seen and names the
likely causes (exit 1). The multi-host cases run on 'hosts' made of network namespaces (tests/netns_support.py)."""

from __future__ import annotations

import random
import re
import struct
from pathlib import Path

import pytest
from netns_support import Lan, multihost_env, needs_netns
from ros_fixtures import python_module, wait_until

from catchwater_game.ops import rtps
from catchwater_msgs_py import env as cw_env
from catchwater_msgs_py import host_network, topics

WAIT = "30"


def _doctor(*flags: str) -> list[str]:
    return python_module("catchwater_game.ops.cli", "doctor", "--wait", WAIT, *flags)


def _game(spawn, tmp_path, env, lan: Lan | None = None, *flags: str):
    """The game node, on this machine or (``lan``) on the LAN's game host."""
    argv = python_module(
        "catchwater_game.server.node", *flags, "--ros-args", "-p", f"journal_path:={tmp_path / 'j.sqlite'}"
    )
    return spawn(lan.run_in("game", argv) if lan else argv, name="game", env=env)


def test_doctor_on_this_machine_lists_the_game_and_the_round_trip(spawn, ros_env, tmp_path, probe):
    _game(spawn, tmp_path, ros_env)
    probe.wait_for_node("game", timeout=60)
    doctor = spawn(_doctor(), name="doctor")
    assert doctor.wait_exit(90) == 0, doctor.output()
    out = doctor.output()
    assert "Discovery: this machine only (loopback profile" in out
    assert re.search(r"^  /game +on this host$", out, re.M), out
    assert re.search(r"Round trip to the game: \d+\.\d ms", out), out
    assert re.search(r"/catchwater/world +published by game", out), out
    assert "Game: Lobby 0/4: nobody yet | starts: table full, all ready (Enter)" in out, out


def test_doctor_without_a_game_says_so_and_points_to_multi_host(spawn, ros_env):
    doctor = spawn(python_module("catchwater_game.ops.cli", "doctor", "--wait", "3"), name="doctor")
    assert doctor.wait_exit(60) == 1, doctor.output()
    out = doctor.output()
    assert "The game is NOT seen from this host." in out
    assert "add --multi-host" in out


def test_doctor_rejects_a_bad_domain_id(spawn):
    doctor = spawn(python_module("catchwater_game.ops.cli", "doctor", "--domain", "300"), name="doctor")
    assert doctor.wait_exit(60) == 2
    assert "domain id '300' must be a whole number 0-232" in doctor.output()


# --- the announcements it reads


def _spdp(prefix: bytes, address: str) -> bytes:
    locator = struct.pack("<iI", 1, 7410) + bytes(12) + bytes(int(x) for x in address.split("."))
    params = struct.pack("<HH", 0x0050, 16) + prefix + bytes.fromhex("000001c1")
    params += struct.pack("<HH", 0x0032, 24) + locator + struct.pack("<HH", 0x0001, 0)
    payload = b"\x00\x03\x00\x00" + params
    body = struct.pack("<HH", 0, 16) + bytes(4) + bytes.fromhex("000100c2") + struct.pack("<iI", 0, 1) + payload
    return b"RTPS\x02\x03\x01\x0f" + prefix + bytes([0x15, 0x05]) + struct.pack("<H", len(body)) + body


def test_an_announcement_gives_the_participant_and_its_address():
    prefix = bytes(range(12))
    assert rtps.parse_spdp(_spdp(prefix, "10.1.2.3")) == (prefix, {"10.1.2.3"})


def test_anything_else_on_the_port_is_ignored():
    good = _spdp(bytes(12), "10.1.2.3")
    assert rtps.parse_spdp(b"") is None
    assert rtps.parse_spdp(b"RTPX" + good[4:]) is None
    for cut in range(len(good)):  # every truncation parses to something or to None, never raises
        rtps.parse_spdp(good[:cut])
    assert rtps.parse_spdp(good[:20] + bytes([0x15, 0x05, 0xFF, 0xFF])) is None
    rng = random.Random(19)
    for _ in range(3000):  # random corruptions: never an exception, addresses only ever dotted quads
        bad = bytearray(good)
        for _ in range(rng.randint(1, 8)):
            bad[rng.randrange(len(bad))] = rng.randrange(256)
        parsed = rtps.parse_spdp(bytes(bad))
        assert parsed is None or all(a.count(".") == 3 for a in parsed[1])


# --- across hosts


@pytest.fixture
def lan():
    with Lan(["game", "doctor"]) as hosts:
        yield hosts


@needs_netns
def test_doctor_on_another_host_lists_the_game_and_its_host(spawn, ros_env, tmp_path, lan):
    env = multihost_env(ros_env)
    _game(spawn, tmp_path, env, lan, "--multi-host")
    doctor = spawn(lan.run_in("doctor", _doctor("--multi-host")), name="doctor", env=env)
    assert doctor.wait_exit(120) == 0, doctor.output()
    out = doctor.output()
    assert "Discovery: across machines, multicast discovery" in out
    assert f" {lan.address('doctor')} " in out  # this host's own address
    assert re.search(rf"^  /game +on host {re.escape(lan.address('game'))}$", out, re.M), out
    # The game's topics, with who publishes and reads them (the doctor's own join request reads the state).
    assert re.search(rf"^  {topics.GAME_STATE} +published by game; read by", out, re.M), out
    assert re.search(rf"^  {topics.WORLD} +published by game;", out, re.M), out
    assert "The game is seen and answers" in out


@needs_netns
def test_doctor_on_another_domain_id_names_the_domain_the_game_is_on(spawn, ros_env, tmp_path, lan):
    env = multihost_env(ros_env)
    game_domain = int(env["ROS_DOMAIN_ID"])
    other = (game_domain + 1) % 100
    _game(spawn, tmp_path, env, lan, "--multi-host")
    # It waits its whole --wait for a game that never comes: 12 s hear the game's announcements many times.
    argv = _doctor("--multi-host", "--domain", str(other), "--wait", "12")
    doctor = spawn(lan.run_in("doctor", argv), name="doctor", env=env)
    assert doctor.wait_exit(120) == 1, doctor.output()
    out = doctor.output()
    assert "The game is NOT seen from this host." in out
    assert f"announce on domain {game_domain}, not on yours ({other})" in out, out


@needs_netns
def test_doctor_on_a_host_cut_off_says_so_and_names_the_causes(spawn, ros_env, tmp_path, lan):
    env = multihost_env(ros_env)
    _game(spawn, tmp_path, env, lan, "--multi-host")
    lan.link_down("doctor")  # the cable pulled at the switch: the host's interface stays up, without a carrier
    doctor = spawn(lan.run_in("doctor", _doctor("--multi-host", "--wait", "8")), name="doctor", env=env)
    assert doctor.wait_exit(120) == 1, doctor.output()
    out = doctor.output()
    assert "The game is NOT seen from this host." in out
    assert re.search(r"^  eth0 +10\.\S+ +up, no carrier \(no link: cable or Wi-Fi\), multicast$", out, re.M), out
    assert "no network interface besides loopback has a link and an IPv4 address" in out
    assert "this host has no network link besides loopback" in out
    assert "a firewall on either host may drop UDP ports" in out
    assert "--peers" in out


@needs_netns
def test_a_profile_asking_more_than_the_kernel_allows_warns_once_per_launch_and_still_works(
    spawn, ros_env, tmp_path, lan
):
    """The kernel's real cap, read from /proc (a child namespace cannot lower it here): a profile asking
    four times as much stands for a host whose cap is below the 4 MiB the multi-host profile asks."""
    cap = host_network.kernel_buffer_caps()["receive"]
    profile = tmp_path / "big-buffers.xml"
    profile.write_text(Path(cw_env.profile_path("multihost")).read_text().replace("4194304", str(4 * cap)))
    env = {
        k: v for k, v in multihost_env(ros_env).items() if k not in ("CATCHWATER_OWNS_PROFILE", cw_env.BUFFER_CHECKED)
    }
    env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)  # a user's own profile is respected
    up = spawn(
        lan.run_in(
            "game",
            python_module(
                "catchwater_game.ops.cli", "up", "--multi-host", "--no-viz", "--runs-dir", str(tmp_path / "r")
            ),
        ),
        name="up",
        env=env,
    )
    doctor = spawn(lan.run_in("doctor", _doctor("--multi-host")), name="doctor", env=env)
    assert doctor.wait_exit(120) == 0, doctor.output()
    command = f"sysctl -w net.core.rmem_max={4 * cap} net.core.wmem_max={4 * cap}"
    assert command in doctor.output()
    # Once both children have started talking, each would have warned already (it does so before rclpy.init).
    wait_until(lambda: re.search(r"^\[sim\] ", up.output(), re.M), 120, "the sim's first output line")
    log = up.output()
    assert log.count("caps UDP socket buffers") == 1, log
    assert command in log
