"""A rosbag2 bag on disk: one MCAP file plus ``metadata.yaml`` in a directory; writing, reading, recovering.

Layout and conventions are rosbag2's (Jazzy, storage ``mcap``), so ROS tools and MCAP readers take the
bag as it is: ``<dir>/metadata.yaml`` and ``<dir>/<dir name>_0.mcap``; MCAP profile ``ros2``; one schema
per type in ``ros2msg`` encoding with every nested definition (:mod:`catchwater_bag.schemas`); one channel
per topic, message encoding ``cdr``, channel metadata ``offered_qos_profiles`` (YAML) and
``topic_type_hash`` (RIHS01); messages are the CDR bytes exactly as they came off the wire, log time =
receive time, publish time = the publisher's source timestamp. Chunks are zstd-compressed.

A writer that dies (kill -9) leaves an MCAP without summary or footer and no ``metadata.yaml``; every
chunk it had finished is intact. :func:`recover` reads the file record by record up to the first one
that is cut off and writes a complete bag from what it read: at most the last :data:`FLUSH_PERIOD_S`
seconds are lost, because :class:`BagWriter` closes a chunk at least that often.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
from mcap_ros2.decoder import DecoderFactory

from catchwater_bag import schemas

METADATA_NAME = "metadata.yaml"
#: rosbag2's metadata format as Jazzy writes it.
ROSBAG2_VERSION = 9
PROFILE = "ros2"
LIBRARY = "catchwater-record"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
#: Uncompressed bytes per chunk: about a third of a second of a 6 000-particle rain at 30 Hz.
CHUNK_SIZE = 4 * 1024 * 1024
#: A chunk is closed at least this often, so a killed recorder loses at most this much.
FLUSH_PERIOD_S = 2.0
COMPRESSION = CompressionType.ZSTD


class BagError(RuntimeError):
    """Not a bag this code can read, write or recover."""


def mcap_path(directory: Path) -> Path:
    """The MCAP file of the bag in ``directory`` (rosbag2's name: <dir name>_0.mcap)."""
    return Path(directory) / f"{Path(directory).name}_0.mcap"


def find_mcap(bag: Path) -> Path:
    """The MCAP file of a bag given as its directory or as the file itself."""
    bag = Path(bag)
    if bag.is_dir():
        files = sorted(bag.glob("*.mcap"))
        if not files:
            raise BagError(f"{bag} holds no .mcap file")
        return files[0]
    if not bag.is_file():
        raise BagError(f"{bag} does not exist")
    return bag


#: Durations rosbag2 writes for "infinite".
INFINITE = {"sec": 9223372036, "nsec": 854775807}
#: Every field of a QoS profile as rosbag2 (and readers such as rosbags) expect it; what a given profile
#: leaves out is filled in from here.
_QOS_DEFAULTS = {
    "history": "keep_last",
    "depth": 10,
    "reliability": "reliable",
    "durability": "volatile",
    "deadline": INFINITE,
    "lifespan": INFINITE,
    "liveliness": "system_default",
    "liveliness_lease_duration": INFINITE,
    "avoid_ros_namespace_conventions": False,
}


def full_qos(qos: dict) -> dict:
    """``qos`` with every field rosbag2 writes (a reader like rosbags refuses a profile that lacks one)."""
    full = {key: qos.get(key, default) for key, default in _QOS_DEFAULTS.items()}
    # Copies, so that YAML writes no anchors and aliases for durations shared between profiles.
    return {key: dict(value) if isinstance(value, dict) else value for key, value in full.items()}


def _qos_yaml(qos: dict) -> str:
    """A topic's offered profiles as the MCAP channel metadata holds them: a YAML text (as rosbag2 does)."""
    return yaml.safe_dump([qos], sort_keys=False)


@dataclass
class _Topic:
    name: str
    type_name: str
    qos: dict
    type_hash: str
    channel_id: int
    count: int = 0


@dataclass
class BagWriter:
    """Writes one bag directory; :meth:`close` (or leaving ``with``) finishes the MCAP and writes metadata."""

    directory: Path
    _topics: dict[str, _Topic] = field(default_factory=dict)
    _schema_ids: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.directory = Path(self.directory)
        if self.directory.exists() and any(self.directory.iterdir()):
            raise BagError(f"{self.directory} already exists and is not empty; give a new directory")
        self.directory.mkdir(parents=True, exist_ok=True)
        self.path = mcap_path(self.directory)
        self._file = open(self.path, "wb")  # noqa: SIM115 (closed in close())
        self._writer = Writer(self._file, chunk_size=CHUNK_SIZE, compression=COMPRESSION)
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._last_flush = time.monotonic()
        self._first_ns: int | None = None
        self._last_ns = 0
        self.closed = False

    def add_topic(self, name: str, type_name: str, qos: dict, type_hash: str = "", definition: str = "") -> None:
        """Declare a topic (``type_name`` as pkg/msg/Type, ``qos`` as rosbag2 writes a profile); the schema is
        ``definition``, or else the installed definition of the type."""
        if name in self._topics:
            return
        qos = full_qos(qos)
        schema_id = self._schema_ids.get(type_name)
        if schema_id is None:
            text = definition or schemas.definition(type_name)
            schema_id = self._writer.register_schema(type_name, SCHEMA_ENCODING, text.encode())
            self._schema_ids[type_name] = schema_id
        type_hash = type_hash or schemas.type_hash(type_name)
        metadata = {"offered_qos_profiles": _qos_yaml(qos), "topic_type_hash": type_hash}
        channel_id = self._writer.register_channel(name, MESSAGE_ENCODING, schema_id, metadata)
        self._topics[name] = _Topic(name, type_name, qos, type_hash, channel_id)

    def has_topic(self, name: str) -> bool:
        return name in self._topics

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """One message's CDR bytes on a declared topic."""
        entry = self._topics[topic]
        self._writer.add_message(
            entry.channel_id,
            log_time=log_time_ns,
            data=data,
            publish_time=log_time_ns if publish_time_ns is None else publish_time_ns,
            sequence=entry.count,
        )
        entry.count += 1
        self._first_ns = log_time_ns if self._first_ns is None else min(self._first_ns, log_time_ns)
        self._last_ns = max(self._last_ns, log_time_ns)
        now = time.monotonic()
        if now - self._last_flush >= FLUSH_PERIOD_S:
            self._writer.flush()
            self._last_flush = now

    def counts(self) -> dict[str, int]:
        return {name: t.count for name, t in self._topics.items()}

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self._writer.add_metadata("rosbag2", {"serialized_metadata": self._metadata_yaml()})
        self._writer.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        (self.directory / METADATA_NAME).write_text(self._metadata_yaml())

    def _metadata_yaml(self) -> str:
        return write_metadata_text(self.path.name, list(self._topics.values()), self._first_ns, self._last_ns)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def write_metadata_text(file_name: str, topics: list, first_ns: int | None, last_ns: int) -> str:
    """rosbag2's metadata.yaml for one MCAP file holding ``topics`` (objects with name, type_name, qos, ...)."""
    start = first_ns or 0
    duration = max(0, last_ns - start) if first_ns is not None else 0
    total = sum(t.count for t in topics)
    info = {
        "version": ROSBAG2_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": total,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type_name,
                    "serialization_format": MESSAGE_ENCODING,
                    # Metadata version 9 holds the profiles as a YAML list (a text before it).
                    "offered_qos_profiles": [t.qos],
                    "type_description_hash": t.type_hash,
                },
                "message_count": t.count,
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [
            {
                "path": file_name,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration},
                "message_count": total,
            }
        ],
        "custom_data": {},
        "ros_distro": "jazzy",
    }
    return yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False)


@dataclass(frozen=True)
class BagMessage:
    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


def read(bag: Path) -> Iterator[BagMessage]:
    """Every message of a complete bag (directory or .mcap), in log-time order; no ROS needed."""
    path = find_mcap(bag)
    with open(path, "rb") as f:
        try:
            reader = make_reader(f)
            for schema, channel, message in reader.iter_messages(log_time_order=True):
                yield BagMessage(
                    channel.topic, schema.name if schema else "", message.log_time, message.publish_time, message.data
                )
        except McapError as exc:
            raise BagError(
                f"{path} is not a complete MCAP ({exc}); a killed recorder's file: catchwater bag recover"
            ) from exc


def decoded(bag: Path, only: set[str] | None = None) -> Iterator[tuple[BagMessage, object]]:
    """Every message of a complete bag with its decoded content (attribute access), decoded from the embedded
    schemas by ``mcap-ros2-support``: no ROS needed. ``only``: just these topics."""

    factory = DecoderFactory()
    path = find_mcap(bag)
    with open(path, "rb") as f:
        try:
            for schema, channel, message in make_reader(f).iter_messages(topics=only, log_time_order=True):
                decode = factory.decoder_for(channel.message_encoding, schema)
                if decode is None:
                    raise BagError(f"{path}: no decoder for {channel.topic} ({channel.message_encoding})")
                item = BagMessage(channel.topic, schema.name, message.log_time, message.publish_time, message.data)
                yield item, decode(message.data)
        except McapError as exc:
            raise BagError(f"{path} is not a complete MCAP ({exc})") from exc


def topics(bag: Path) -> dict[str, dict]:
    """topic → {"type", "qos" (list of profiles), "count"} from the MCAP's summary."""
    path = find_mcap(bag)
    with open(path, "rb") as f:
        try:
            summary = make_reader(f).get_summary()
        except McapError as exc:
            raise BagError(f"{path} has no readable summary ({exc})") from exc
    if summary is None:
        raise BagError(f"{path} has no summary (a killed recorder's file: catchwater bag recover)")
    counts = summary.statistics.channel_message_counts if summary.statistics else {}
    out = {}
    for cid, channel in summary.channels.items():
        schema = summary.schemas.get(channel.schema_id)
        out[channel.topic] = {
            "type": schema.name if schema else "",
            "qos": yaml.safe_load(channel.metadata.get("offered_qos_profiles", "") or "[]") or [],
            "count": counts.get(cid, 0),
        }
    return out


def recover(damaged: Path, directory: Path) -> dict[str, int]:
    """Write a complete bag in ``directory`` from a cut-off MCAP (a recorder killed with -9).

    Reads records in file order until the first that cannot be read whole (the chunk being written when the
    writer died) and keeps every message before it. Returns the messages kept per topic."""
    damaged = find_mcap(damaged)
    schemas_by_id: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    with open(damaged, "rb") as f:
        reader = StreamReader(f, skip_magic=False, emit_chunks=False)
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    schemas_by_id[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append(record)
        except Exception:  # noqa: BLE001 - any cut-off or corrupt record ends what can be read
            pass
    if not channels:
        raise BagError(f"{damaged}: nothing recoverable (no complete chunk with a channel in it)")
    messages.sort(key=lambda m: m.log_time)
    with BagWriter(directory) as out:
        for channel in channels.values():
            schema = schemas_by_id.get(channel.schema_id)
            if schema is None:
                continue
            qos_list = yaml.safe_load(channel.metadata.get("offered_qos_profiles", "") or "[]") or [{}]
            type_hash = channel.metadata.get("topic_type_hash", "")
            out.add_topic(channel.topic, schema.name, qos_list[0], type_hash, schema.data.decode())
        for m in messages:
            channel = channels.get(m.channel_id)
            if channel is not None and out.has_topic(channel.topic):
                out.write(channel.topic, m.data, m.log_time, m.publish_time)
        return out.counts()
