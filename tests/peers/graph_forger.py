"""Rewrites the ROS graph's view of one node, in its own OS process, holding no key and no ROS at all.

    graph_forger.py NODE_NAME DURATION_S READY_FILE

ROS 2 tells every participant which nodes own which endpoints on the DDS topic ``ros_discovery_info``
(rmw_dds_common/ParticipantEntitiesInfo), which any participant can write; rclpy cannot name a topic
without the ``/`` prefix, so this writes it raw with a second DDS implementation (Cyclone DDS, loopback
only). It reads the entry of the participant that holds ``NODE_NAME``, then publishes it again every
0.1 s, keyed by the victim participant's id, with that node renamed and its endpoints taken away: every
other node's graph then shows no such node and no owner for its writers. Writes READY_FILE once it
forges; prints one JSON line with the count at the end.
"""

import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

#: Loopback only, no multicast: SPDP to the unicast discovery ports of 127.0.0.1, where the project's
#: Fast DDS (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) listens.
os.environ["CYCLONEDDS_URI"] = (
    "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name='lo'/></Interfaces>"
    "<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
    "<MaxAutoParticipantIndex>60</MaxAutoParticipantIndex><Peers><Peer address='127.0.0.1'/></Peers>"
    "</Discovery></Domain></CycloneDDS>"
)

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl.types import array, bounded_str, sequence, uint8  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

PERIOD_S = 0.1


@dataclass
class Gid(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
    data: array[uint8, 16]


@dataclass
class NodeEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
    node_namespace: bounded_str[256]
    node_name: bounded_str[256]
    reader_gid_seq: sequence[Gid]
    writer_gid_seq: sequence[Gid]


@dataclass
class ParticipantEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"):
    gid: Gid
    node_entities_info_seq: sequence[NodeEntitiesInfo]


def main() -> int:
    target, duration_s, ready = sys.argv[1], float(sys.argv[2]), Path(sys.argv[3])
    participant = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
    qos = Qos(
        Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.TransientLocal, Policy.History.KeepLast(100)
    )
    topic = Topic(participant, "ros_discovery_info", ParticipantEntitiesInfo, qos=qos)
    reader, writer = DataReader(participant, topic, qos=qos), DataWriter(participant, topic, qos=qos)
    victims: dict[bytes, ParticipantEntitiesInfo] = {}
    deadline = time.monotonic() + 60
    while not victims:
        if time.monotonic() > deadline:
            raise SystemExit(f"graph_forger: no node {target!r} on the graph after 60 s")
        for info in reader.take(100):
            if any(n.node_name == target for n in info.node_entities_info_seq):
                victims[bytes(info.gid.data)] = info
        time.sleep(0.05)
    ready.write_text("forging\n")
    forged, end = 0, time.monotonic() + duration_s
    while time.monotonic() < end:
        for info in victims.values():
            nodes = [
                NodeEntitiesInfo(n.node_namespace, "forged_nobody", [], []) if n.node_name == target else n
                for n in info.node_entities_info_seq
            ]
            writer.write(ParticipantEntitiesInfo(info.gid, nodes))
            forged += 1
        time.sleep(PERIOD_S)
    print(json.dumps({"forged": forged, "victims": len(victims)}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
