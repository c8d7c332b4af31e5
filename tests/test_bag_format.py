"""The bag format without ROS: what BagWriter writes decodes with mcap + mcap-ros2-support alone, carries
rosbag2's metadata, and a file cut off mid-write (a killed writer) is recovered up to its last whole chunk."""

from __future__ import annotations

import os

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader

from catchwater_bag import bag, schemas

CLOUD = "sensor_msgs/msg/PointCloud2"
SCORES = "catchwater_msgs/msg/Scores"
QOS = {"history": "keep_last", "depth": 1, "reliability": "best_effort", "durability": "volatile"}


def _encoder(type_name: str):
    return serialize_dynamic(type_name, schemas.definition(type_name))[type_name]


def _cloud(i: int, n: int = 50) -> dict:
    xyz = np.random.default_rng(i).random((n, 3), dtype=np.float32)
    fields = [{"name": c, "offset": 4 * k, "datatype": 7, "count": 1} for k, c in enumerate("xyz")]
    return {
        "header": {"stamp": {"sec": i, "nanosec": 5}, "frame_id": "world"},
        "height": 1,
        "width": n,
        "fields": fields,
        "is_bigendian": False,
        "point_step": 12,
        "row_step": 12 * n,
        "data": xyz.tobytes(),
        "is_dense": True,
    }


def _decoded(path):
    factory = DecoderFactory()
    with open(bag.find_mcap(path), "rb") as f:
        reader = make_reader(f)
        return [
            (channel.topic, factory.decoder_for(channel.message_encoding, schema)(message.data))
            for schema, channel, message in reader.iter_messages(log_time_order=True)
        ]


def test_every_nested_definition_is_embedded_and_the_hash_is_the_installed_one():
    text = schemas.definition(SCORES)
    assert "MSG: catchwater_msgs/PlayerScore" in text and "MSG: builtin_interfaces/Time" in text
    assert text.count("MSG: std_msgs/Header") == 1
    assert schemas.type_hash(SCORES).startswith("RIHS01_")
    with pytest.raises(schemas.SchemaError, match="no definition"):
        schemas.definition("catchwater_msgs/msg/NoSuchType")


def test_a_written_bag_decodes_without_ros_and_has_rosbag2_metadata(tmp_path):
    cloud = _encoder(CLOUD)
    with bag.BagWriter(tmp_path / "b") as writer:
        writer.add_topic("/catchwater/particles", CLOUD, QOS)
        for i in range(20):
            writer.write("/catchwater/particles", cloud(_cloud(i)), log_time_ns=(i + 1) * 10**9)
    decoded = _decoded(tmp_path / "b")
    assert len(decoded) == 20
    topic, msg = decoded[7]
    assert topic == "/catchwater/particles" and msg.header.stamp.sec == 7 and msg.width == 50
    sent = np.random.default_rng(7).random((50, 3), dtype=np.float32)
    np.testing.assert_array_equal(np.frombuffer(bytes(msg.data), np.float32).reshape(50, 3), sent)

    meta = yaml.safe_load((tmp_path / "b" / bag.METADATA_NAME).read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap" and meta["message_count"] == 20
    assert meta["relative_file_paths"] == ["b_0.mcap"]
    (entry,) = meta["topics_with_message_count"]
    assert entry["topic_metadata"]["type"] == CLOUD and entry["message_count"] == 20
    assert entry["topic_metadata"]["type_description_hash"] == schemas.type_hash(CLOUD)
    assert meta["duration"]["nanoseconds"] == 19 * 10**9
    assert bag.topics(tmp_path / "b")["/catchwater/particles"]["count"] == 20


def test_a_written_bag_opens_with_rosbags_with_every_qos_field(tmp_path):
    """rosbags refuses a profile without deadline, lifespan, ... (rosbag2 writes them all): a partial one given
    to the writer is completed, and metadata version 9 holds the profiles as a YAML list."""

    cloud = _encoder(CLOUD)
    with bag.BagWriter(tmp_path / "b") as writer:
        writer.add_topic("/catchwater/particles", CLOUD, QOS)
        for i in range(3):
            writer.write("/catchwater/particles", cloud(_cloud(i)), log_time_ns=(i + 1) * 10**9)
    meta = yaml.safe_load((tmp_path / "b" / bag.METADATA_NAME).read_text())["rosbag2_bagfile_information"]
    (profile,) = meta["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"]
    assert profile["reliability"] == "best_effort" and profile["deadline"] == bag.INFINITE
    with Reader(tmp_path / "b") as reader:
        (c,) = reader.connections
        assert (c.topic, c.msgtype, c.msgcount) == ("/catchwater/particles", CLOUD, 3)
        assert c.ext.offered_qos_profiles[0].reliability.name == "BEST_EFFORT"
        assert [t for _, t, _ in reader.messages(reader.connections)] == [10**9, 2 * 10**9, 3 * 10**9]


def test_a_bag_directory_in_use_is_refused(tmp_path):
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "other").write_text("x")
    with pytest.raises(bag.BagError, match="not empty"):
        bag.BagWriter(tmp_path / "b")


def test_a_cut_off_file_is_refused_then_recovered_to_its_last_whole_chunk(tmp_path, monkeypatch):
    monkeypatch.setattr(bag, "FLUSH_PERIOD_S", 0.0)  # a chunk per message: every message but the cut one survives
    cloud = _encoder(CLOUD)
    writer = bag.BagWriter(tmp_path / "b")
    writer.add_topic("/catchwater/particles", CLOUD, QOS)
    for i in range(10):
        writer.write("/catchwater/particles", cloud(_cloud(i)), log_time_ns=(i + 1) * 10**9)
    writer._file.close()  # the process dies here: nothing more is written
    path = writer.path
    size = path.stat().st_size
    # What a kill leaves: no summary, no footer, the last record cut in half.
    os.truncate(path, size - 300)
    with pytest.raises(bag.BagError):
        list(bag.read(tmp_path / "b"))
    counts = bag.recover(tmp_path / "b", tmp_path / "fixed")
    assert 8 <= counts["/catchwater/particles"] <= 10
    decoded = _decoded(tmp_path / "fixed")
    assert [m.header.stamp.sec for _, m in decoded] == list(range(len(decoded)))
    assert (tmp_path / "fixed" / bag.METADATA_NAME).is_file()


def test_recovering_nothing_is_refused(tmp_path):
    (tmp_path / "junk.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\0" * 10)
    with pytest.raises(bag.BagError, match="nothing recoverable"):
        bag.recover(tmp_path / "junk.mcap", tmp_path / "out")
