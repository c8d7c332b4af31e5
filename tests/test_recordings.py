"""Recordings of a real game, read back: the compacted .rrd, the rosbag2 MCAP bag, bag play and exact replay.

One reduced ``catchwater demo`` (every process real; the bots go on building while it rains; the ``game``
fixture of tests/demo_support.py, shared with test_demo) is played while a probe in this process listens to
the same topics, so what the bag holds can be compared with what
was published. The same game is then played back from its bag into a fresh viz bridge, and replayed from
its journal, and each result is compared with the original.
"""

from __future__ import annotations

import bisect
import colorsys
import io
import os
import re
import subprocess
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import viz_recording
import yaml
from browser_support import ARTIFACTS, VIEW_BOX, DevToolsPipe, listening_addresses, viewer_url
from catchwater_msgs.msg import Scores
from demo_support import REDUCED, TIME_LIMIT_S, catchwater_argv
from launch_support import descendants, free_ports
from machine import needs
from PIL import Image
from rerun.chunk import RrdReader
from ros_fixtures import wait_until
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from viewer_state import READ_STATE, cursor
from viz_support import start_viz, stop_viz

from catchwater_bag import bag, schemas
from catchwater_game.rules.actions import Command
from catchwater_game.server.journal import Journal
from catchwater_msgs_py import pointcloud, topics
from catchwater_msgs_py.codes import CommandKind
from catchwater_sim import revisions as switches
from viz import colours, paths, rrd_files

pytestmark = pytest.mark.cpu_heavy

#: Bounds stated for the demo's .rrd (docs/recordings.md), about twice what it measured: 99-102 chunks, one
#: particle chunk for 281-488 rows, 7.6-8.0 MB per minute of rain (15 s of rain, at most ~200 live particles).
MAX_PARTICLE_CHUNKS_PER_100_ROWS = 0.5
MAX_CHUNKS = 200
MAX_MB_PER_RAIN_MINUTE = 16.0
#: Particle frames the bridge logged that neither the probe nor the recorder heard (best-effort delivery,
#: each may lose a frame under load; measured: none).
MAX_UNHEARD_FRAMES = 4
#: The sim publishes one cloud a frame, stamped with its sim time (frame_rate_hz, catchwater_sim/sim.yaml).
FRAME_NS = round(1e9 / 30.0)
GAME_TOPICS = {
    topics.WORLD, topics.GAME_STATE, topics.RAIN, topics.CURSORS, topics.COMMAND, topics.COMMAND_RESULT,
    topics.PARTICLES, topics.FLOWS, topics.SCORES, topics.SIM_STATS,
}  # fmt: skip
#: Reliable topics with one writer, compared message for message (by header stamp) between the bag and the probe.
RELIABLE_TOPICS = (topics.SCORES, topics.FLOWS, topics.GAME_STATE, topics.WORLD, topics.COMMAND_RESULT)
#: How long (stamps, s) the probe may have heard a reliable topic before the recorder's reader had matched its
#: writer (measured: 0.4 s of Scores, sim time, on a loaded machine).
MAX_MATCH_S = 2.0
#: Share of the particle frames the recorder may lose between its first and last (best-effort; measured: none).
MAX_LOST_FRAMES_SHARE = 0.01
RELATIVE = 1e-9


def _stamp_ns(msg) -> int:
    """A header stamp in integer nanoseconds (the same for a ROS message and a decoded bag message)."""
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


def _bag_messages(bag_dir: Path, topic: str) -> list:
    return [msg for _, msg in bag.decoded(bag_dir, {topic})]


def _rain_scores(bag_dir: Path) -> dict[int, object]:
    """Scores while it rains, by rain time (ms, rounded), from a bag: up to and including the report of the
    rain's end (after it the rain time stands still while the water runs on until the processes stop)."""
    found: dict[int, object] = {}
    for m in _bag_messages(bag_dir, topics.SCORES):
        if m.rain_time > 0:
            found.setdefault(round(m.rain_time * 1e3), m)
    return found


def _revisions_at(bag_dir: Path, scores: dict[int, object]) -> dict[int, int]:
    """The world revision the sim simulated at each of ``scores`` (same keys): that of the FlowState of the same
    status report, which the sim publishes with the Scores, stamped with the same sim time."""
    flows = {_stamp_ns(m): m.world_revision for m in _bag_messages(bag_dir, topics.FLOWS)}
    missing = sorted(key for key, s in scores.items() if _stamp_ns(s) not in flows)
    assert not missing, f"{len(missing)} Scores in {bag_dir} without their FlowState (rain ms {missing[:5]})"
    return {key: flows[_stamp_ns(s)] for key, s in scores.items()}


# -- the bag ------------------------------------------------------------------------------------------


def _same_from_both_first(recorded: list[int], probed: list[int], what: str) -> int:
    """Checks that two readers of one reliable writer hold the same messages from the later one's first on;
    returns how far apart (in the list's unit) their first messages are."""
    assert recorded and probed, what
    start = max(recorded[0], probed[0])
    assert start in recorded and start in probed, f"{what}: {start} not heard by both readers"
    tail = recorded[recorded.index(start) :]
    assert tail == probed[probed.index(start) :], (
        f"{what}: {len(tail)} recorded, {len(probed) - probed.index(start)} heard"
    )
    return start - min(recorded[0], probed[0])


def test_the_bag_holds_what_was_published_and_decodes_without_ros(game):
    info = bag.topics(game.bag_dir)
    assert set(info) >= GAME_TOPICS, sorted(info)
    assert info[topics.PARTICLES]["type"] == "sensor_msgs/msg/PointCloud2"
    assert info[topics.SCORES]["type"] == "catchwater_msgs/msg/Scores"
    # Every message decodes from the embedded schemas alone (mcap + mcap-ros2-support).
    decoded_count = sum(1 for _ in bag.decoded(game.bag_dir))
    assert decoded_count == sum(t["count"] for t in info.values())

    # Reliable topics: from the later of the two readers' first messages on (both had matched the writer), the
    # recorder holds every one the probe heard and no other, in order, to the end (the recorder starts first
    # and stops last). Before it, the reader that matched first may have heard a few the other could not:
    # volatile topics are not re-sent to a reader that matches late. Latched topics are re-sent, but only the
    # writer's last sample.
    for topic in RELIABLE_TOPICS:
        recorded = [_stamp_ns(m) for m in _bag_messages(game.bag_dir, topic)]
        probed = [_stamp_ns(m) for m in game.heard[topic]]
        late = _same_from_both_first(recorded, probed, topic)
        assert late <= MAX_MATCH_S * 1e9, f"{topic}: one reader matched {late / 1e9:.1f} s after the other"
    # Commands have one writer per bot, each matched in its own time: the same, bot by bot.
    for player in {m.player for m in game.heard[topics.COMMAND]}:
        recorded = [m.seq for m in _bag_messages(game.bag_dir, topics.COMMAND) if m.player == player]
        probed = [m.seq for m in game.heard[topics.COMMAND] if m.player == player]
        _same_from_both_first(recorded, probed, f"commands of player {player}")
    worlds = {m.revision: m for m in _bag_messages(game.bag_dir, topics.WORLD)}

    # The particle stream is best-effort: the recorder keeps up but may lose a frame to the loaded machine. The
    # sim stamps one cloud a frame, so a lost frame shows as a gap in the stamps.
    clouds = {_stamp_ns(m): m for m in _bag_messages(game.bag_dir, topics.PARTICLES)}
    stamps = sorted(clouds)
    lost = round((stamps[-1] - stamps[0]) / FRAME_NS) + 1 - len(stamps)
    heard = {_stamp_ns(m): m for m in game.heard[topics.PARTICLES]}
    print(f"particle frames: {len(stamps)} recorded, {lost} lost between; {len(heard)} heard by the probe")
    assert lost <= MAX_LOST_FRAMES_SHARE * len(stamps), f"the recorder lost {lost} of {len(stamps)} frames"
    both = sorted(set(clouds) & set(heard))
    assert len(both) >= (1 - 2 * MAX_LOST_FRAMES_SHARE) * len(stamps)
    assert all(bytes(clouds[t].data) == bytes(heard[t].data) for t in both), "a frame recorded differs"

    # Contents of samples: the last Scores field by field, the last World's parts, the last frame's layout.
    last = game.heard[topics.SCORES][-1]
    (twin,) = [m for m in _bag_messages(game.bag_dir, topics.SCORES) if _stamp_ns(m) == _stamp_ns(last)]
    assert twin.sim_time == last.sim_time and twin.delivered == last.delivered and twin.fallen == last.fallen
    assert [(p.player, p.volume, p.fair_share) for p in twin.players] == [
        (p.player, p.volume, p.fair_share) for p in last.players
    ]
    final = game.heard[topics.WORLD][-1]
    assert [(p.id, p.type, list(p.cell), p.owner) for p in worlds[final.revision].parts] == [
        (p.id, p.type, list(p.cell), p.owner) for p in final.parts
    ]
    last_drawn = max(t for t in both if heard[t].width > 0)
    layout = [
        (c.width, c.point_step, [(f.name, f.offset) for f in c.fields]) for c in (clouds[last_drawn], heard[last_drawn])
    ]
    assert layout[0] == layout[1]


def test_the_bag_opens_with_rosbags_and_agrees_with_its_metadata_and_our_reader(game):
    """rosbags (an independent rosbag2 reader, pure Python) reads the bag directory as ROS tools do."""

    meta = yaml.safe_load((game.bag_dir / bag.METADATA_NAME).read_text())["rosbag2_bagfile_information"]
    listed = {e["topic_metadata"]["name"]: e for e in meta["topics_with_message_count"]}
    ours = bag.topics(game.bag_dir)
    with Reader(game.bag_dir) as reader:
        connections = {c.topic: c for c in reader.connections}
        assert set(connections) == set(listed) == set(ours) and set(ours) >= GAME_TOPICS
        for topic, c in connections.items():
            assert c.msgtype == listed[topic]["topic_metadata"]["type"] == ours[topic]["type"], topic
            assert c.msgcount == listed[topic]["message_count"] == ours[topic]["count"], topic
            assert c.digest == listed[topic]["topic_metadata"]["type_description_hash"] == schemas.type_hash(c.msgtype)
            (offered,) = c.ext.offered_qos_profiles
            assert offered.reliability.name.lower() == ours[topic]["qos"][0]["reliability"], topic
            assert offered.durability.name.lower() == ours[topic]["qos"][0]["durability"], topic
        assert reader.message_count == meta["message_count"] == sum(c.msgcount for c in connections.values())
        read = list(reader.messages(reader.connections))
        assert Counter(c.topic for c, _, _ in read) == {t: e["message_count"] for t, e in listed.items()}
        assert [t for _, t, _ in read] == sorted(t for _, t, _ in read)

        # Two typestores: the schemas embedded in the MCAP (rosbags reads them there), whose RIHS01 hashes
        # rosbags recomputes equal to the publishers', and ROS 2 Jazzy's types plus our installed .msg files.
        embedded = get_typestore(Stores.EMPTY)
        for c in reader.connections:
            assert c.msgdef.data, f"{c.topic}: no schema embedded"
            embedded.register(get_types_from_msg(c.msgdef.data, c.msgtype))
        for c in reader.connections:
            assert embedded.hash_rihs01(c.msgtype) == c.digest, c.topic
        installed = get_typestore(Stores.ROS2_JAZZY)
        ours_msgs = {}
        for path in schemas.msg_files("catchwater_msgs"):
            ours_msgs.update(get_types_from_msg(path.read_text(), f"catchwater_msgs/msg/{path.stem}"))
        assert len(ours_msgs) >= 10
        installed.register(ours_msgs)

    # Samples decoded by rosbags equal what our reader (mcap-ros2-support) decodes at the same log time.
    wanted = {topics.PARTICLES, topics.SCORES, topics.WORLD}
    mine = {(m.topic, m.log_time_ns): msg for m, msg in bag.decoded(game.bag_dir, wanted)}
    raw = {topic: [(t, data) for c, t, data in read if c.topic == topic] for topic in wanted}
    cloud_t, cloud_raw = next((t, d) for t, d in reversed(raw[topics.PARTICLES]) if mine[(topics.PARTICLES, t)].width)
    scores_t, scores_raw = raw[topics.SCORES][-1]
    world_t, world_raw = raw[topics.WORLD][-1]
    for store in (embedded, installed):
        cloud = store.deserialize_cdr(cloud_raw, "sensor_msgs/msg/PointCloud2")
        twin = mine[(topics.PARTICLES, cloud_t)]
        assert cloud.width == twin.width > 0 and bytes(cloud.data) == bytes(twin.data)
        assert [f.name for f in cloud.fields] == [f.name for f in twin.fields]
        assert _stamp_ns(cloud) == _stamp_ns(twin)
        scores = store.deserialize_cdr(scores_raw, "catchwater_msgs/msg/Scores")
        twin = mine[(topics.SCORES, scores_t)]
        assert (scores.sim_time, scores.rain_time, scores.delivered) == (twin.sim_time, twin.rain_time, twin.delivered)
        assert [(p.player, p.volume) for p in scores.players] == [(p.player, p.volume) for p in twin.players]
        world = store.deserialize_cdr(world_raw, "catchwater_msgs/msg/World")
        twin = mine[(topics.WORLD, world_t)]
        assert world.revision == twin.revision and len(world.parts) == len(twin.parts) > 0
        assert [(p.id, p.type, list(p.cell)) for p in world.parts] == [(p.id, p.type, list(p.cell)) for p in twin.parts]


def test_rerun_opens_the_bag_and_draws_the_point_clouds_as_points(game, tmp_path):
    mcap = bag.find_mcap(game.bag_dir)
    converted = tmp_path / "bag.rrd"
    done = subprocess.run(
        [rrd_files.rerun_executable(), "mcap", "convert", str(mcap), "-o", str(converted)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    points = viz_recording.rows(converted, "Points3D:positions", topics.PARTICLES)
    assert points, "Rerun drew no points from the bag's PointCloud2"
    clouds = [m for m in _bag_messages(game.bag_dir, topics.PARTICLES) if m.width > 0]
    drawn = [r for r in points if len(r.value) > 0]
    assert len(drawn) >= 0.9 * len(clouds)
    # One frame, point for point: Rerun's positions are the cloud's x, y, z (float32, exact).
    row = drawn[len(drawn) // 2]
    wanted = np.asarray(row.value, np.float32)
    assert any(m.width == len(wanted) and np.array_equal(_xyz(m), wanted) for m in clouds)


def _xyz(cloud) -> np.ndarray:
    """x, y, z of a decoded (ROS-free) PointCloud2 with float32 fields x, y, z at their offsets."""
    offsets = {f.name: f.offset for f in cloud.fields}
    raw = np.frombuffer(bytes(cloud.data), np.uint8).reshape(cloud.width * cloud.height, cloud.point_step)
    return np.stack([raw[:, offsets[c] : offsets[c] + 4].copy().view(np.float32)[:, 0] for c in "xyz"], axis=1)


# -- the .rrd -------------------------------------------------------------------------------------------


def _chunks(path: Path) -> list:
    return RrdReader(path).stream().to_chunks()


def test_the_demo_recording_is_compact_and_complete(game):
    chunks = _chunks(game.rrd)
    particle_chunks = [c for c in chunks if str(c.entity_path) == paths.PARTICLES]
    particle_rows = viz_recording.rows(game.rrd, "Points3D:positions", paths.PARTICLES)
    assert particle_rows
    per_100 = 100 * len(particle_chunks) / len(particle_rows)
    assert per_100 <= MAX_PARTICLE_CHUNKS_PER_100_ROWS, f"{len(particle_chunks)} chunks for {len(particle_rows)} rows"
    assert len(chunks) <= MAX_CHUNKS, f"{len(chunks)} chunks"
    rain_s = REDUCED["game"]["rain_duration_s"]
    mb_per_min = game.rrd.stat().st_size / 1e6 / (rain_s / 60.0)
    print(
        f"the demo's .rrd: {game.rrd.stat().st_size / 1e6:.2f} MB, {mb_per_min:.1f} MB per minute of rain, "
        f"{len(chunks)} chunks, {len(particle_chunks)} of them for {len(particle_rows)} particle rows"
    )
    assert mb_per_min <= MAX_MB_PER_RAIN_MINUTE, f"{mb_per_min:.1f} MB per minute of rain"
    stats = subprocess.run([rrd_files.rerun_executable(), "rrd", "stats", str(game.rrd)], capture_output=True,
                           text=True, timeout=120)  # fmt: skip
    assert stats.returncode == 0, stats.stderr
    assert "unoptimized" not in (stats.stdout + stats.stderr).lower()

    # Every entity and timeline the bridge logs is still there.
    entities = {str(c.entity_path) for c in chunks}
    for wanted in (
        paths.WORLD,
        paths.BOUNDS,
        paths.PARTICLES,
        paths.EVENTS,
        paths.WORLD_REVISION,
        paths.sim_stat("particles"),
    ):
        assert wanted in entities, wanted
    assert any(e.startswith("/world/parts/") for e in entities)
    assert any(e.startswith("/scores/") for e in entities)
    timelines = set()
    for c in chunks:
        timelines |= set(c.to_record_batch().schema.names)
    assert {paths.SIM_TIME, paths.STEP, "log_time"} <= timelines, sorted(timelines)[:20]

    # Every particle frame logged equals, float32 for float32, the cloud the sim published at its time. The
    # clouds published are what the probe or the recorder heard (best-effort: each may lose a frame); a frame
    # neither heard is excused only where both sequences of 30 Hz frames show a gap at its time.
    bagged = {_stamp_ns(m): m for m in _bag_messages(game.bag_dir, topics.PARTICLES)}
    probed = {_stamp_ns(m): m for m in game.heard[topics.PARTICLES]}
    published = {**bagged, **probed}
    unheard = []
    for row in particle_rows:
        assert row.sim_time is not None, "a particle frame logged without its sim time"
        stamp = round(row.sim_time * 1e9)
        cloud = published.get(stamp)
        if cloud is None:
            assert _in_gap(stamp, bagged) and _in_gap(stamp, probed), f"frame at {row.sim_time} s was published"
            unheard.append(row.sim_time)
            continue
        xyz = pointcloud.xyz_of(pointcloud.from_pointcloud2(cloud))
        np.testing.assert_array_equal(np.asarray(row.value, np.float32).reshape(-1, 3), xyz, f"{row.sim_time} s")
    print(f"particle frames logged: {len(particle_rows)}, {len(unheard)} heard by neither listener {unheard}")
    assert len(unheard) <= MAX_UNHEARD_FRAMES, f"{len(unheard)} of {len(particle_rows)} frames unheard"


def _in_gap(stamp_ns: int, clouds: dict[int, object]) -> bool:
    """Whether ``stamp_ns`` falls where the sim's one-a-frame stamps in ``clouds`` skip at least one frame."""
    stamps = sorted(clouds)
    i = bisect.bisect(stamps, stamp_ns)
    if i == 0 or i == len(stamps):
        return True  # before the first heard or after the last: not matched yet, or stopped
    return stamps[i] - stamps[i - 1] > 1.5 * FRAME_NS


# -- bag play ---------------------------------------------------------------------------------------------


_PLACEMENT = re.compile(r"(\S+) #(\d+) at (\([^)]*\))")


def _placements(rrd: Path) -> list[tuple]:
    """Every part placed and removed, in order, from the event log (the owner's name left out: whether it is
    known yet depends on which of World and GameState came first)."""
    found = [(t, _PLACEMENT.search(t)) for t in viz_recording.texts(rrd) if " placed " in t or " removed" in t]
    return [("removed" if " removed" in t else "placed", *m.groups()) for t, m in found if m]


def _scores_logged(rrd: Path) -> dict[float, dict[str, float]]:
    """What a bridge logged of each Scores, by its sim time (s, to 1 µs): entity → value, for each player's volume
    and fair share and the ledger's terms."""
    found: dict[float, dict[str, float]] = {}
    for content in (f"{paths.SCORES}/**", f"{paths.SIM_WATER}/**"):
        for r in viz_recording.rows(rrd, "Scalars:scalars", content):
            found.setdefault(round(r.sim_time, 6), {})[r.entity] = r.value[0]
    return found


def _scores_published(bag_dir: Path) -> dict[float, dict[str, float]]:
    """The same of every Scores in the bag, as the bridge would log it."""
    found = {}
    for m in _bag_messages(bag_dir, topics.SCORES):
        entry = {paths.ledger(term): getattr(m, term) for term in paths.WATER_SERIES}
        for p in m.players:
            entry[paths.score(p.player)], entry[paths.fair_share(p.player)] = p.volume, p.fair_share
        found[round(m.sim_time, 6)] = entry
    return found


def _revisions_logged(rrd: Path) -> list[int]:
    return sorted({round(r.value[0]) for r in viz_recording.rows(rrd, "Scalars:scalars", paths.WORLD_REVISION)})


#: ``bag play --rate``: the rate tested, and how late a message may reach a listener against its recorded offset
#: divided by the rate (relative to the least late). The player schedules every message from one start, so
#: lateness does not add up; what remains is its wake-up, the delivery and the listener's executor, which a
#: loaded machine stretches (measured at load 1: 90 % within 3 ms, all within 7 ms). Over the game's 10 s at
#: 3x, a rate 0.5 % off would leave the last messages 50 ms late, 5 % off 0.5 s.
PLAY_RATE = 3.0
MAX_PLAY_LATE_S, MAX_PLAY_LATE_P90_S = 0.5, 0.05
#: World revisions a bridge may skip, replaced while pending: twice the most measured (none in the original;
#: played at 3x, 0, 1, 1, 1 and 2 of the 17 in five runs).
MAX_WORLDS_SKIPPED = 4


def test_bag_play_into_a_fresh_viz_gives_the_same_worlds_and_scores(game, spawn, ros_env, probe, tmp_path):

    rrd = tmp_path / "played.rrd"
    viz = start_viz(spawn, ros_env, "--save", str(rrd))
    heard = probe.subscribe(Scores, topics.SCORES)

    def viz_listens() -> bool:
        return all(
            any(i.node_name == topics.VIZ_NODE for i in probe.node.get_subscriptions_info_by_topic(t))
            for t in (topics.WORLD, topics.SCORES, topics.PARTICLES)
        )

    wait_until(viz_listens, 60, "the viz bridge's subscriptions")
    argv = catchwater_argv("bag", "play", str(game.bag_dir), "--rate", str(PLAY_RATE))
    player = spawn(argv, name="bag-play")
    assert player.wait_exit(timeout=300) == 0, player.output()[-3000:]
    assert "played" in player.output()
    # The player has sent everything; the bridge may still be taking the last Scores off its reader (a stop
    # now would end its executor first). Its file shows them within the batcher's second.
    last = max(_scores_published(game.bag_dir))
    wait_until(
        lambda: any(
            r.sim_time is not None and abs(r.sim_time - last) < 1e-6
            for r in viz_recording.rows(rrd, "Scalars:scalars", f"{paths.SCORES}/**", live=True)
        ),
        30,
        "the bridge to log the last Scores",
    )
    assert stop_viz(viz) == 0

    # The same worlds: part for part, and revision for revision but for the few the bridge rightly skips: its
    # state worker keeps only the newest pending World (viz/work.py), so a World replaced while the worker is
    # behind (meshes for new parts; at 3x a World comes every 0.5 s) is drawn with the next one.
    assert _placements(rrd) == _placements(game.rrd)
    revisions = sorted({m.revision for m in _bag_messages(game.bag_dir, topics.WORLD)})
    for drawn in (_revisions_logged(game.rrd), _revisions_logged(rrd)):
        assert set(drawn) <= set(revisions) and drawn[-1] == revisions[-1], drawn
        assert len(revisions) - len(drawn) <= MAX_WORLDS_SKIPPED, f"drawn {drawn} of {revisions}"
    # The same Scores: every one in the bag (reliable, the bridge matched before the first), value for value.
    # The original bridge and the recorder each matched the sim at their own moment: they hold the same where
    # both have one, and each misses only Scores from before the other's first.
    published, original, played = _scores_published(game.bag_dir), _scores_logged(game.rrd), _scores_logged(rrd)
    assert played == published
    both = set(original) & set(published)
    assert both and {t: published[t] for t in both} == {t: original[t] for t in both}
    assert all(t < min(published) for t in set(original) - both), sorted(set(original) - both)
    assert all(t < min(original) for t in set(published) - both), sorted(set(published) - both)

    # The original timing: arrival offsets at the probe equal the recorded offsets / rate.
    logged = {_stamp_ns(m): b.log_time_ns for b, m in bag.decoded(game.bag_dir, {topics.SCORES})}
    arrivals = heard.arrivals
    assert [_stamp_ns(m) for _, m in arrivals] == sorted(logged), "Scores lost or reordered on the way"
    late = np.array([t - logged[_stamp_ns(m)] / 1e9 / PLAY_RATE for t, m in arrivals])
    late -= late.min()
    recorded_s = (logged[_stamp_ns(arrivals[-1][1])] - logged[_stamp_ns(arrivals[0][1])]) / 1e9
    played_s = arrivals[-1][0] - arrivals[0][0]
    print(
        f"bag play --rate {PLAY_RATE:g}: {len(arrivals)} Scores over {played_s:.2f} s for {recorded_s:.2f} s recorded;"
        f" late by median {np.median(late) * 1e3:.0f} ms, 90 % {np.percentile(late, 90) * 1e3:.0f} ms,"
        f" max {late.max() * 1e3:.0f} ms (load {os.getloadavg()[0]:.1f})"
    )
    assert np.percentile(late, 90) <= MAX_PLAY_LATE_P90_S and late.max() <= MAX_PLAY_LATE_S


# -- exact replay -----------------------------------------------------------------------------------------


def _journal_placements(journal: Journal) -> list[tuple]:
    """Every accepted PLACE of a journal: (player, part type, cell, orientation), in order."""
    return [
        (a.player, a.part_type, tuple(a.cell), a.orientation)
        for a, _keys in journal.actions()
        if isinstance(a, Command) and a.kind == CommandKind.PLACE
    ]


def _verdict(out: str) -> str:
    """The final table's last line without its figures: "Winner: NAME" or "Draw"."""
    (line,) = re.findall(r"^\[(?:demo|replay)\] ((?:Winner: \S+|Draw))", out, re.M)[-1:]
    return line


def test_a_replay_with_placements_in_the_rain_gives_the_same_scores_and_revisions(game, tmp_path):
    journal = game.run_dir / "journal.sqlite"
    revisions = game.run_dir / "revisions.jsonl"
    assert revisions.is_file() and revisions.read_text().strip(), "no part was placed during the rain"
    done = subprocess.run(
        catchwater_argv("replay", str(journal), "--runs-dir", str(tmp_path), "--time-limit", str(TIME_LIMIT_S)),
        env=dict(os.environ), capture_output=True, text=True, timeout=TIME_LIMIT_S + 90,
    )  # fmt: skip
    out = done.stdout + done.stderr
    (tmp_path / "replay.log").write_text(out)
    assert done.returncode == 0, out[-4000:]
    (run_dir,) = tmp_path.glob("*-replay")
    assert (run_dir / "revisions.jsonl").read_text() == revisions.read_text()
    # The same parts, in the same order, to the end of the game, and the same verdict.
    with Journal(journal) as recorded, Journal(run_dir / "journal.sqlite") as replay:
        assert _journal_placements(replay) == _journal_placements(recorded) and _journal_placements(recorded)
        assert replay.replay().game.phase.name == "OVER"
    assert (run_dir / "game.rrd").is_file()
    assert _verdict(out) == _verdict(game.out), (_verdict(out), _verdict(game.out))

    original, replayed = _rain_scores(game.bag_dir), _rain_scores(run_dir / "bag")
    decided = max(original)
    common = sorted(set(original) & set(replayed))
    assert common and max(common) >= decided * 0.95, (len(original), len(replayed))
    for key in common:
        a, b = original[key], replayed[key]
        assert b.delivered == pytest.approx(a.delivered, rel=RELATIVE, abs=1e-15), key
        for p_a, p_b in zip(a.players, b.players, strict=True):
            assert p_b.volume == pytest.approx(p_a.volume, rel=RELATIVE, abs=1e-15), key

    # The revision simulated at each Scores, by rain time: the same in both, and the one the log says.
    at_original = _revisions_at(game.bag_dir, original)
    at_replay = _revisions_at(run_dir / "bag", replayed)
    assert [at_original[k] for k in common] == [at_replay[k] for k in common]
    rain_s = REDUCED["game"]["rain_duration_s"]
    during = [s for s in switches.load(revisions) if 0.0 < s.rain_elapsed_s < rain_s]
    assert during, "no revision took effect while it rained"
    assert len(set(at_original.values())) > 1, "the world simulated did not change during the rain"
    first = at_original[min(at_original)]
    for key, scores in original.items():
        if scores.rain_time >= rain_s - 1e-6:
            continue  # the rain's last report stands for every moment after it: switches there share its time
        logged = [s.revision for s in during if s.rain_elapsed_s < scores.rain_time]
        assert at_original[key] == (logged[-1] if logged else first), f"rain time {scores.rain_time:.3f} s"
    print(
        f"replay: {len(common)} rain Scores compared; revisions {sorted(set(at_original.values()))} simulated in the"
        f" rain, {len(during)} switches logged during it"
    )
    table = re.compile(r"\[(?:demo|replay)\] ((?:Winner|Draw).*)")
    assert table.findall(out) == table.findall(game.out)


def test_view_serves_a_bag_to_the_web_viewer(game, spawn):

    web_port, grpc_port = free_ports(2)
    argv = ["view", str(game.bag_dir), "--web", "--web-port", str(web_port), "--grpc-port", str(grpc_port)]
    view = spawn(catchwater_argv(*argv), name="view-bag")
    wait_until(lambda: listening_addresses(web_port) and listening_addresses(grpc_port), 60, "the viewer's servers")
    assert view.alive(), view.output()[-2000:]
    assert bag.find_mcap(game.bag_dir).name in " ".join(Path(f"/proc/{pid}/cmdline").read_text() for pid in
                                                         descendants(view.pid))  # fmt: skip


# -- the web viewer -------------------------------------------------------------------------------------

#: The stated bound: the demo's recording shows its final state within this long of opening it, whatever the
#: load (17 s measured with the load at 2.5 on 2 cores; the software renderer takes longer a frame when busier).
FINAL_STATE_DEADLINE_S = 60.0
#: A pixel of a player's colour: saturated (max - min channel) at least this much, its hue this close (degrees)
#: to the player's. See-through parts over the dark background and the pale zones keep the hue.
SATURATED = 30
HUE_TOLERANCE_DEG = 12.0
#: Share of the 3D view in each part owner's colour once the scene is drawn (measured in three runs: 0.022 to
#: 0.088 for one player, 0.009 to 0.038 for the other), asked only once the viewer's cursor is at the end.
MIN_OWNER_SHARE = 0.005


def _owner_shares(png: bytes, owners: set[int]) -> dict[int, float]:
    """Share of the screenshot's 3D view in each owner's colour (hue and saturation, not exact: lit and blended)."""

    image = Image.open(io.BytesIO(png)).convert("RGB")
    w, h = image.size
    x0, y0, x1, y1 = VIEW_BOX
    view = image.crop((int(x0 * w), int(y0 * h), int(x1 * w), int(y1 * h)))
    rgb = np.asarray(view, dtype=np.int16)
    saturated = rgb.max(axis=2) - rgb.min(axis=2) >= SATURATED
    hue = np.asarray(view.convert("HSV"), dtype=np.float64)[:, :, 0] * (360.0 / 255.0)
    shares = {}
    for owner in owners:
        wanted = 360.0 * colorsys.rgb_to_hsv(*(c / 255.0 for c in colours.player_colour(owner)))[0]
        near = np.abs((hue - wanted + 180.0) % 360.0 - 180.0) <= HUE_TOLERANCE_DEG
        shares[owner] = float((saturated & near).mean())
    return shares


def _last_sim_time_ns(rrd: Path) -> int:
    """The latest sim time anything in the recording is logged at: where the viewer's time cursor ends."""

    last = 0
    for chunk in _chunks(rrd):
        batch = chunk.to_record_batch()
        if paths.SIM_TIME in batch.schema.names:
            times = [t for t in batch.column(paths.SIM_TIME).cast(pa.int64()).to_pylist() if t is not None]
            last = max([last, *times])
    return last


@pytest.mark.browser
@needs("chromium")
def test_the_web_viewer_shows_the_demo_recordings_final_state_within_60_s(game, spawn, tmp_path):

    end_ns = _last_sim_time_ns(game.rrd)
    final = max(_bag_messages(game.bag_dir, topics.WORLD), key=lambda m: m.revision)
    owners = {int(p.owner) for p in final.parts}
    assert end_ns > 0 and len(owners) >= 2, (end_ns, owners)
    web_port, grpc_port = free_ports(2)
    argv = ["view", str(game.rrd), "--web", "--web-port", str(web_port), "--grpc-port", str(grpc_port)]
    view = spawn(catchwater_argv(*argv), name="view-rrd")
    url = viewer_url(view)
    wait_until(lambda: listening_addresses(web_port) and listening_addresses(grpc_port), 60, "the viewer's servers")
    load = os.getloadavg()[0]
    deadline = FINAL_STATE_DEADLINE_S
    browser = DevToolsPipe(tmp_path / "profile", tmp_path / "chromium.log")
    shots: list[bytes] = []
    seen: list = []
    try:
        opened = time.monotonic()
        tab = browser.open(url + "&renderer=webgl")

        def final_state_shown() -> bool:
            # The viewer's own state first: the active recording's time cursor on sim_time, at the file's end.
            left = max(1.0, deadline - (time.monotonic() - opened))
            reply = browser.call("Runtime.evaluate", {"expression": READ_STATE, "returnByValue": True}, tab, left)
            raw = reply["result"].get("value")
            now = cursor(bytes(raw)) if raw else None
            seen.append(now)
            if now is None or now.timeline != paths.SIM_TIME or round(now.time_s * 1e9) != end_ns:
                return False
            shots.append(browser.screenshot(tab))
            return min(_owner_shares(shots[-1], owners).values()) >= MIN_OWNER_SHARE

        try:
            wait_until(final_state_shown, deadline, "the demo's recording's final state to be shown", 1.0)
        except AssertionError as exc:
            shares = _owner_shares(shots[-1], owners) if shots else None
            raise AssertionError(f"{exc}: cursor {seen[-1:]}, end {end_ns / 1e9} s, owner shares {shares}") from None
        took = time.monotonic() - opened
    finally:
        browser.close()
        if shots:
            ARTIFACTS.mkdir(exist_ok=True)
            (ARTIFACTS / "demo_recording_final.png").write_bytes(shots[-1])
    # The picture is the final state: the cursor at the recording's last time, every part standing in its
    # owner's colour (test-artifacts/demo_recording_final.png).
    shares = _owner_shares(shots[-1], owners)
    print(
        f"the demo's recording showed its final state {took:.1f} s after opening it (bound {deadline:.0f} s; load"
        f" {load:.1f} at the start, {os.getloadavg()[0]:.1f} now, {os.cpu_count()} cores); cursor {seen[-1]};"
        f" owner colour shares {', '.join(f'{o}: {v:.3f}' for o, v in sorted(shares.items()))}"
    )
    assert took <= deadline, f"shown after {took:.1f} s (load {load:.1f})"
