"""Internet mode's environment and profiles (catchwater_msgs_py/wan.py, env.py), its flags on every command,
the gateway's checks of what comes in from the internet, and ``doctor --wan`` on a port that nobody
opened. The whole game over an emulated internet is tests/test_wan_game.py."""

from __future__ import annotations

import socket
import xml.etree.ElementTree as ET

import pytest
from ros_fixtures import python_module

from catchwater_game.ops import cli, wan_gateway
from catchwater_msgs_py import env, wan
from catchwater_msgs_py.key_dir import key_dir
from catchwater_trust import auth, wan_tls

NS = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"
BASE = {"PATH": "/usr/bin", "ROS_DOMAIN_ID": "7"}


@pytest.fixture(autouse=True)
def certificate():
    """The game host's certificate in this run's key directory, as a player has it after copying it."""
    cert, _key = wan_tls.ensure_server_certificate(key_dir())
    return cert


def _profile(path) -> ET.Element:
    return ET.parse(path).getroot()


def _texts(root: ET.Element, tag: str) -> list[str]:
    return [e.text for e in root.iter(NS + tag)]


def test_a_client_speaks_tcp_out_to_the_server_only(certificate):
    out = env.ros_environment({**BASE, env.DISCOVERY_SERVER: "10.0.0.9:11811", env.STATIC_PEERS: "10.0.0.8"},
                              wan="203.0.113.7:7411")  # fmt: skip
    assert out[wan.WAN_VARIABLE] == "203.0.113.7:7411" and out[env.PROFILE_VARIABLE] == "wan"
    assert env.DISCOVERY_SERVER not in out and env.STATIC_PEERS not in out  # Fast DDS would add a UDP client
    assert out[env.DISCOVERY_RANGE] == "SUBNET"  # LOCALHOST makes rmw_fastrtps add a UDP transport
    assert out["RMW_FASTRTPS_PUBLICATION_MODE"] == "ASYNCHRONOUS"
    root = _profile(out["FASTRTPS_DEFAULT_PROFILES_FILE"])
    assert _texts(root, "type") == ["TCPv4"]  # no UDP, no shared memory
    assert not list(root.iter(NS + "listening_ports"))  # connects out, listens on nothing
    assert _texts(root, "useBuiltinTransports") == ["false"]
    assert _texts(root, "discoveryProtocol") == ["CLIENT"]
    assert _texts(root, "address") == ["203.0.113.7"] and _texts(root, "physical_port") == ["7411"]
    assert [e.get("prefix") for e in root.iter(NS + "RemoteServer")] == [wan.SERVER_PREFIX]
    assert _texts(root, "sendBufferSize") == [str(wan.SEND_BUFFER_BYTES)]
    # TLS, trusting the game host's own certificate only, TLS 1.2 at least.
    assert _texts(root, "verify_file") == [str(certificate)] and _texts(root, "verify") == ["VERIFY_PEER"]
    assert _texts(root, "handshake_role") == ["CLIENT"] and "NO_TLSV1_1" in _texts(root, "option")
    assert "over the internet, through the game host's gateway at 203.0.113.7:7411" in env.describe(out)


def test_the_mode_travels_to_child_processes_and_gives_way_to_an_explicit_lan_mode():
    child = env.ros_environment({**BASE, wan.WAN_VARIABLE: "203.0.113.7:7411"})
    assert child[env.PROFILE_VARIABLE] == "wan" and child[wan.WAN_VARIABLE] == "203.0.113.7:7411"
    lan = env.ros_environment({**BASE, wan.WAN_VARIABLE: "203.0.113.7:7411"}, peers="10.0.0.8")
    assert wan.WAN_VARIABLE not in lan and lan[env.PROFILE_VARIABLE] == "multihost"


def test_the_server_listens_on_its_one_port_and_announces_a_public_address_when_given():
    tls = wan_tls.ensure_server_certificate(key_dir())
    root = _profile(wan.server_profile_file(7411, tls))
    assert _texts(root, "type") == ["TCPv4"] and _texts(root, "port")[0] == "7411"
    assert _texts(root, "discoveryProtocol") == ["SERVER"] and _texts(root, "prefix") == [wan.SERVER_PREFIX]
    assert not list(root.iter(NS + "wan_addr"))
    forwarded = _profile(wan.server_profile_file(7411, tls, "198.51.100.4"))
    assert _texts(forwarded, "wan_addr") == ["198.51.100.4"]
    env_ = wan_gateway.outer_environment(7411, None, wan_tls.ensure_server_certificate(key_dir()))
    assert env_[env.PROFILE_VARIABLE] == "wan" and env.DISCOVERY_SERVER not in env_
    assert env_["RMW_FASTRTPS_PUBLICATION_MODE"] == "ASYNCHRONOUS"
    secure = _profile(env_["FASTRTPS_DEFAULT_PROFILES_FILE"])
    assert _texts(secure, "handshake_role") == ["SERVER"]
    assert _texts(secure, "private_key_file") == [str(key_dir() / wan_tls.KEY_NAME)]
    assert (key_dir() / wan_tls.KEY_NAME).stat().st_mode & 0o077 == 0  # the private half is the user's alone


def test_a_client_without_the_game_hosts_certificate_is_refused_saying_what_to_copy(tmp_path, monkeypatch):
    monkeypatch.setenv("CATCHWATER_KEYS", str(tmp_path / "empty"))
    with pytest.raises(env.AddressError, match=r"certificate .*empty/wan-tls.pem is missing: copy wan-tls.pem"):
        env.ros_environment(BASE, wan="203.0.113.7:7411")


@pytest.mark.parametrize(
    ("value", "says"),
    [
        ("203.0.113.7", "give the game's host and port"),
        (":7411", "give the game's host and port"),
        ("203.0.113.7:http", "the port is not a number"),
        ("203.0.113.7:80", "choose a TCP port in 1024-65535"),
        ("203.0.113.7:70000", "choose a TCP port in 1024-65535"),
        ("239.255.0.1:7411", "is not the IPv4 address of one host"),
        ("no-such-host.invalid:7411", "does not resolve"),
    ],
)
def test_a_bad_remote_is_refused_naming_what_is_wrong(value, says):
    with pytest.raises(wan.WanAddressError, match=says):
        wan.parse_remote(value)
    with pytest.raises(env.AddressError, match=says):
        env.ros_environment(BASE, wan=value)


def test_a_host_name_is_resolved_once():
    assert wan.parse_remote("localhost:7411") == ("127.0.0.1", 7411)


def test_wan_is_a_mode_of_its_own():
    with pytest.raises(env.AddressError, match="--wan is a mode of its own"):
        env.ros_environment(BASE, wan="203.0.113.7:7411", peers="10.0.0.8")
    with pytest.raises(env.AddressError, match="--wan is a mode of its own"):
        env.ros_environment(BASE, wan="203.0.113.7:7411", multi_host=True)


def test_up_takes_a_port_and_the_others_a_host_and_port(capsys):
    parser = cli.build_parser()
    assert parser.parse_args(["up", "--wan", "7411"]).wan == 7411
    assert parser.parse_args(["play", "--name", "ann", "--wan", "game.example.org:7411"]).wan == "game.example.org:7411"
    with pytest.raises(SystemExit):
        parser.parse_args(["up", "--wan", "80"])
    assert "choose a TCP port in 1024-65535" in capsys.readouterr().err


def test_the_gateway_lets_in_only_what_is_a_command():
    """What the outer half forwards from the internet: a well-formed command of a sane size; nothing else."""
    from catchwater_msgs.msg import PlayerCommand
    from rclpy.serialization import serialize_message

    cmd = PlayerCommand(player=2, seq=7, kind=1)
    auth.sign(cmd, b"k" * 32)
    raw = serialize_message(cmd)
    assert wan_gateway.admissible_command(raw)
    assert not wan_gateway.admissible_command(b"\x00\x01\x00\x00" + b"\xff" * 40)  # not a command
    assert not wan_gateway.admissible_command(raw + b"\x00" * wan_gateway.MAX_COMMAND_BYTES)  # too large


def _closed_port() -> int:
    """A loopback TCP port nothing listens on (bound and released: the kernel will refuse a connection)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_doctor_on_a_port_nobody_opened_says_so_and_what_to_check(spawn):
    port = _closed_port()
    while port < 1024:
        port = _closed_port()
    doctor = spawn(python_module("catchwater_game.ops.cli", "doctor", "--wan", f"127.0.0.1:{port}"), name="doctor")
    assert doctor.wait_exit(60) == 1, doctor.output()
    out = doctor.output()
    assert f"Game host's port 127.0.0.1:{port} (TCP): NOT reachable (refused)" in out, out
    assert f"is `catchwater up --wan {port}` running there" in out, out
    assert "The game is NOT seen from this host." in out
