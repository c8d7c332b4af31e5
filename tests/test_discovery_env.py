"""The environment each discovery mode produces (catchwater_msgs_py.env), the flags that choose it on every
command, and the rejection of addresses that do not parse; the socket buffer check
(catchwater_msgs_py.host_network)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import rclpy

from catchwater_game.ops import cli, launcher
from catchwater_msgs_py import env, host_network, node_main

BASE = {"PATH": "/usr/bin", "ROS_DOMAIN_ID": "7"}


def test_the_default_is_this_machine_only_and_drops_any_discovery_variables():
    out = env.ros_environment({**BASE, env.STATIC_PEERS: "10.0.0.9", env.DISCOVERY_SERVER: "10.0.0.9:11811"})
    assert out[env.DISCOVERY_RANGE] == "LOCALHOST"
    assert out["FASTRTPS_DEFAULT_PROFILES_FILE"] == env.profile_path("loopback")
    assert env.STATIC_PEERS not in out and env.DISCOVERY_SERVER not in out and env.SUPER_CLIENT not in out
    assert out["ROS_DOMAIN_ID"] == "7"


def test_multicast_mode():
    out = env.ros_environment(BASE, multi_host=True)
    assert out[env.DISCOVERY_RANGE] == "SUBNET"
    assert out["FASTRTPS_DEFAULT_PROFILES_FILE"] == env.profile_path("multihost")
    assert env.discovery_mode(out) == env.MULTICAST
    assert not {env.STATIC_PEERS, env.DISCOVERY_SERVER, env.SUPER_CLIENT} & out.keys()


def test_static_peers_keep_this_host_reachable_and_the_range_that_honours_them():
    out = env.ros_environment(BASE, peers="10.1.2.3, game-host.lan,10.1.2.3")
    assert out[env.STATIC_PEERS] == "10.1.2.3;game-host.lan;127.0.0.1"
    assert out[env.DISCOVERY_RANGE] == "SUBNET"  # OFF would make rmw_fastrtps ignore the peers
    assert out[env.PROFILE_VARIABLE] == "multihost"  # peers imply --multi-host
    assert env.discovery_mode(out) == env.PEERS


def test_a_discovery_server_makes_every_process_a_super_client():
    out = env.ros_environment({**BASE, env.STATIC_PEERS: "10.0.0.1"}, discovery_server="10.1.2.3")
    assert out[env.DISCOVERY_SERVER] == "10.1.2.3:11811"
    assert out[env.SUPER_CLIENT] == "TRUE"
    assert out[env.DISCOVERY_RANGE] == "SUBNET"
    assert env.STATIC_PEERS not in out
    assert env.ros_environment(BASE, discovery_server="ds.lan:12000")[env.DISCOVERY_SERVER] == "ds.lan:12000"


def test_the_mode_travels_to_children_in_the_environment():
    parent = env.ros_environment(BASE, peers=["10.1.2.3"])
    child = env.ros_environment(parent, multi_host=None)  # what node_main does in a launched child
    assert child[env.STATIC_PEERS] == parent[env.STATIC_PEERS] and child[env.PROFILE_VARIABLE] == "multihost"
    server = env.ros_environment(BASE, discovery_server="10.1.2.3:11888")
    assert env.ros_environment(server, multi_host=True)[env.DISCOVERY_SERVER] == "10.1.2.3:11888"


@pytest.mark.parametrize(
    ("peers", "why"),
    [
        ("", "at least one host"),
        ("10.0.0.1,,10.0.0.2", "empty entry"),
        ("10.0.0.256", "not an IPv4 address"),
        ("10.0.0", "not an IPv4 address"),
        ("fe80::1", "IPv6"),
        ("10.0.0.1:7400", "has a port"),
        ("bad host", "neither an IPv4 address nor a host name"),
        ("-x.lan", "neither an IPv4 address nor a host name"),
        ("239.255.0.1", "not the address of one host"),
        ("0.0.0.0", "not the address of one host"),
    ],
)
def test_bad_peers_are_rejected_by_name(peers, why):
    with pytest.raises(env.AddressError, match=why):
        env.ros_environment(BASE, peers=peers)


@pytest.mark.parametrize(
    ("server", "why"),
    [
        ("10.0.0.1:abc", "not a number"),
        ("10.0.0.1:", "not a number"),
        ("10.0.0.1:70000", "outside 1-65535"),
        ("10.0.0.1:0", "outside 1-65535"),
        ("300.1.1.1", "not an IPv4 address"),
        (":11811", "empty discovery server"),
    ],
)
def test_bad_discovery_servers_are_rejected_by_name(server, why):
    with pytest.raises(env.AddressError, match=why):
        env.ros_environment(BASE, discovery_server=server)


def test_peers_and_a_server_at_once_are_refused():
    with pytest.raises(env.AddressError, match="not both"):
        env.ros_environment(BASE, peers="10.0.0.1", discovery_server="10.0.0.2")


@pytest.mark.parametrize(
    "argv",
    [
        ["play", "--name", "a"],
        ["bot", "--name", "a"],
        ["up"],
        ["demo"],
        ["replay", "j.sqlite"],
        ["record"],
        ["bag", "play", "b"],
    ],
)
def test_every_command_that_joins_ros_takes_the_discovery_flags(argv):
    parser = cli.build_parser()
    args = parser.parse_args([*argv, "--peers", "10.0.0.1,10.0.0.2"])
    assert args.peers == "10.0.0.1,10.0.0.2"
    args = parser.parse_args([*argv, "--discovery-server", "10.0.0.3:11811"])
    assert args.discovery_server == "10.0.0.3:11811"


def test_up_alone_with_discovery_server_starts_one_and_uses_it(monkeypatch):
    for name in (*env.DISCOVERY_VARIABLES, env.PROFILE_VARIABLE, env.DISCOVERY_RANGE):
        monkeypatch.delenv(name, raising=False)
    # Undone after the test: the multi-host check marks this process as checked, which its children inherit.
    monkeypatch.setenv(env.BUFFER_CHECKED, "1")
    parser = cli.build_parser()
    args = parser.parse_args(["up", "--discovery-server", "--discovery-port", "11900"])
    assert launcher.starts_discovery_server(args)
    try:
        cli._apply_environment(parser, args)
        assert args.multi_host
        assert os.environ[env.DISCOVERY_SERVER] == "127.0.0.1:11900"
    finally:
        env.apply(multi_host=False)  # this test process's ROS environment as the plugin set it
    spec = launcher.discovery_server_spec(11900)
    assert Path(spec.argv[0]).is_file() and spec.argv[-2:] == ["-p", "11900"]


def test_a_bad_address_on_the_command_line_is_a_usage_error_naming_it():
    run = subprocess.run(
        [sys.executable, "-m", "catchwater_game.ops.cli", "bot", "--name", "a", "--peers", "10.0.0.300"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 2
    assert "peer '10.0.0.300' is not an IPv4 address" in run.stderr


def test_a_node_rejects_a_bad_address_before_ros_starts(capsys):
    status = node_main.run(lambda: pytest.fail("no node may start"), "catchwater-x", argv=["x", "--peers", "a b"])
    assert status == node_main.EXIT_BAD_PARAMETER
    assert "neither an IPv4 address nor a host name" in capsys.readouterr().err


def test_a_node_whose_work_ends_runs_it_in_place_of_the_spin_then_shuts_down(monkeypatch):
    """``catchwater bag play``'s shape: the environment applied first, the work given the node, the node
    destroyed and rclpy shut down after it, status 0; Ctrl-C during the work ends it the same way."""

    applied, worked = [], []
    monkeypatch.setattr(node_main.env, "apply", lambda **kw: applied.append(kw))

    class Node:
        destroyed = False

        def destroy_node(self):
            self.destroyed = True

    def work(node):
        assert rclpy.ok(), "the work runs between rclpy.init and shutdown"
        worked.append(node)

    node = Node()
    assert node_main.run(lambda: node, "catchwater-x", argv=["x", "--multi-host"], work=work) == 0
    assert applied == [{"multi_host": True, "peers": None, "discovery_server": None, "wan": None}]
    assert worked == [node] and node.destroyed and not rclpy.ok()

    def interrupted(node):
        raise KeyboardInterrupt

    node = Node()
    assert node_main.run(lambda: node, "catchwater-x", argv=["x"], work=interrupted) == 0
    assert node.destroyed and not rclpy.ok()


def test_take_flag_takes_both_spellings():
    args = ["prog", "--peers", "a,b", "--discovery-server=c:1", "--ros-args"]
    assert node_main.take_flag(args, "--peers") == "a,b"
    assert node_main.take_flag(args, "--discovery-server") == "c:1"
    assert args == ["prog", "--ros-args"]
    with pytest.raises(env.AddressError, match="needs a value"):
        node_main.take_flag(["prog", "--peers"], "--peers")


# --- socket buffers


def test_the_multihost_profile_asks_4_mib_both_ways_and_loopback_leaves_it_to_shared_memory():
    assert host_network.profile_buffer_sizes(env.profile_path("multihost")) == {"send": 4194304, "receive": 4194304}
    assert host_network.profile_buffer_sizes(env.profile_path("loopback")) == {}


def test_the_warning_names_the_short_caps_and_the_command_that_raises_them():
    asked = {"send": 4194304, "receive": 4194304}
    text = host_network.buffer_warning(asked, {"receive": 212992, "send": 4194304})
    assert "receive 208 KiB (the profile asks 4 MiB)" in text and "send" not in text.split("asks:")[1].split(".")[0]
    assert text.endswith("sysctl -w net.core.rmem_max=4194304")
    both = host_network.buffer_warning(asked, {"receive": 212992, "send": 212992})
    assert both.endswith("sysctl -w net.core.rmem_max=4194304 net.core.wmem_max=4194304")
    assert host_network.buffer_warning(asked, {"receive": 4194304, "send": 8388608}) is None
    assert host_network.buffer_warning(asked, {"receive": None, "send": None}) is None


def test_the_caps_are_read_from_the_kernel(tmp_path):
    real = host_network.kernel_buffer_caps()
    assert real["receive"] == int(Path("/proc/sys/net/core/rmem_max").read_text())
    assert real["send"] == int(Path("/proc/sys/net/core/wmem_max").read_text())
    (tmp_path / "rmem_max").write_text("212992\n")
    (tmp_path / "wmem_max").write_text("garbage\n")
    assert host_network.kernel_buffer_caps(tmp_path) == {"receive": 212992, "send": None}


def test_a_multihost_process_warns_once_at_start_when_the_caps_are_low(monkeypatch, capsys):
    monkeypatch.setattr(host_network, "kernel_buffer_caps", lambda sysctl_dir=None: {"receive": 212992, "send": 212992})
    for name in (env.BUFFER_CHECKED, env.PROFILE_VARIABLE, *env.DISCOVERY_VARIABLES):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("CATCHWATER_OWNS_PROFILE", "1")
    try:
        env.apply(multi_host=True)
        env.apply(multi_host=True)
        err = capsys.readouterr().err
        assert err.count("caps UDP socket buffers") == 1
        assert "sysctl -w net.core.rmem_max=4194304 net.core.wmem_max=4194304" in err
    finally:
        env.apply(multi_host=False)  # this test process's ROS environment as the plugin set it
