"""Every catchwater_msgs type crosses real DDS between two OS processes intact."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from catchwater_msgs.srv import JoinGame
from peers import samples
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2

from catchwater_msgs_py.pointcloud import PointCloudError, from_pointcloud2, to_pointcloud2, xyz_of

PEER = str(Path(__file__).parent / "peers" / "interface_peer.py")
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def test_every_message_type_arrives_intact_from_another_process(probe, spawn):

    collectors = {
        name: probe.subscribe(samples.get_message(f"catchwater_msgs/msg/{name}"), f"/itest/{name}", LATCHED)
        for name in samples.MESSAGE_TYPES
    }
    cloud_collector = probe.subscribe(PointCloud2, "/itest/cloud", LATCHED)
    peer = spawn([sys.executable, PEER, "publish"], name="publisher")

    for name, collector in collectors.items():
        got = collector.wait_for(what=f"{name} from the peer process (log: {peer.log_path})")
        assert samples.to_plain(got) == samples.to_plain(samples.sample(name)), name

    cloud = cloud_collector.wait_for(what="the 100k-point cloud")
    _, xyz, speed = samples.sample_cloud()
    fields = from_pointcloud2(cloud)
    assert cloud.width == samples.CLOUD_POINTS
    assert [f.name for f in cloud.fields] == ["x", "y", "z", "speed"]
    np.testing.assert_array_equal(xyz_of(fields), xyz)
    np.testing.assert_array_equal(fields["speed"], speed)
    assert cloud.header.stamp.sec == 12 and cloud.header.stamp.nanosec == 500_000_000


def test_join_game_is_a_real_service_across_processes(probe, spawn):

    spawn([sys.executable, PEER, "join"], name="join-server")
    key = list(range(32))
    reply = probe.call(JoinGame, "/itest/join", JoinGame.Request(name="alice", client_public_key=key))
    assert reply.accepted and reply.code == JoinGame.Response.OK
    assert reply.player_id == 5 and reply.seat == 1 and reply.reason == "welcome alice"
    assert list(reply.zone.max_cell) == [4, 8]
    assert list(reply.server_public_key) == key[::-1]


@pytest.mark.parametrize("kind", ["point_step", "data_length", "field_offset", "row_step", "datatype"])
def test_inconsistent_cloud_is_rejected_not_read_out_of_bounds(kind):

    cloud = to_pointcloud2(np.zeros((10, 3), np.float32), {"speed": np.ones(10, np.float32)})
    if kind == "point_step":
        cloud.point_step = 12  # the speed field at offset 12 no longer fits
        cloud.row_step = 120
    elif kind == "data_length":
        cloud.data = bytes(cloud.data)[:-4]
    elif kind == "field_offset":
        cloud.fields[3].offset = 14
    elif kind == "row_step":
        cloud.row_step = 10
    elif kind == "datatype":
        cloud.fields[0].datatype = 42
    with pytest.raises(PointCloudError):
        from_pointcloud2(cloud)
