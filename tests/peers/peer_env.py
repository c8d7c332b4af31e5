"""The ROS environment of a test peer from the flags every Catchwater node takes (node_main): ``--multi-host``,
``--peers HOST,...``, ``--discovery-server HOST[:PORT]``, ``--wan HOST:PORT``; they are removed from ``argv``."""

from __future__ import annotations

from catchwater_msgs_py import env, node_main


def apply(argv: list[str]) -> None:
    multi_host = node_main.MULTI_HOST_FLAG in argv
    if multi_host:
        argv.remove(node_main.MULTI_HOST_FLAG)
    peers = node_main.take_flag(argv, node_main.PEERS_FLAG)
    server = node_main.take_flag(argv, node_main.DISCOVERY_SERVER_FLAG)
    wan = node_main.take_flag(argv, node_main.WAN_FLAG)
    env.apply(multi_host=True if multi_host else None, peers=peers, discovery_server=server, wan=wan)
