"""``catchwater record`` as its own process: it finds topics as they appear, records them exactly, closes
the bag cleanly on SIGTERM, and a kill -9 leaves a file that ``catchwater bag recover`` makes whole."""

from __future__ import annotations

import signal
import time

import pytest
from catchwater_msgs.msg import PlayerScore, Scores, World
from rclpy.duration import Duration
from ros_fixtures import wait_until
from std_msgs.msg import String

from catchwater_bag import bag
from catchwater_game.ops.launcher import entry_point
from catchwater_msgs_py import topics
from catchwater_trust.budget import TokenBucket

TIMEOUT_S = 60.0


def rclpy_duration(seconds: float):

    return Duration(seconds=seconds)


def _record(spawn, output):
    proc = spawn(entry_point("catchwater", "catchwater_game.ops.cli", "record", "--output", str(output)), name="record")
    wait_until(lambda: "recording every" in proc.output(), TIMEOUT_S, f"the recorder to start ({proc.log_path})")
    return proc


def _scores(i: int):

    msg = Scores(sim_time=0.1 * i, rain_time=0.1 * i, delivered=0.001 * i, fallen=0.002 * i)
    msg.players = [PlayerScore(player=1, volume=0.0005 * i, fair_share=0.0004 * i, ratio=1.25)]
    msg.header.stamp.sec, msg.header.stamp.nanosec = i, 1000 + i
    return msg


def _publish_until_recorded(probe, proc, output, count: int, first: int = 0):
    """Publish Scores ``first`` .. ``first + count - 1`` once the recorder has subscribed to the topic."""

    pub = probe.publisher(Scores, topics.SCORES)
    wait_until(lambda: f"recording {topics.SCORES}" in proc.output(), TIMEOUT_S, "the recorder to find the topic")
    probe.wait_for_subscribers(pub)
    for i in range(first, first + count):
        pub.publish(_scores(i))
        time.sleep(0.01)
    return pub


def _recorded(directory) -> list:
    return [msg for _, msg in bag.decoded(directory, {topics.SCORES})]


def test_sigterm_closes_a_complete_bag_with_every_message(spawn, probe, tmp_path):

    output = tmp_path / "bag"
    proc = _record(spawn, output)
    world = probe.publisher(World, topics.WORLD)
    world.publish(World(revision=7, size=[4, 4, 3], cell_size=1.0))  # latched: recorded though published first
    pub = _publish_until_recorded(probe, proc, output, 50)
    wait_until(lambda: f"recording {topics.WORLD}" in proc.output(), TIMEOUT_S, "the recorder to find the world")
    assert pub.wait_for_all_acked(rclpy_duration(TIMEOUT_S))
    proc.kill(signal.SIGTERM)
    assert proc.wait_exit(TIMEOUT_S) == 0, proc.output()[-3000:]
    assert (output / bag.METADATA_NAME).is_file()
    recorded = _recorded(output)
    assert [m.header.stamp.sec for m in recorded] == list(range(50))
    assert recorded[7].players[0].volume == _scores(7).players[0].volume
    assert recorded[7].delivered == _scores(7).delivered
    (w,) = [m for _, m in bag.decoded(output, {topics.WORLD})]
    assert w.revision == 7 and list(w.size) == [4, 4, 3]
    info = bag.topics(output)
    assert info[topics.SCORES]["count"] == 50 and info[topics.SCORES]["qos"][0]["reliability"] == "reliable"


def test_only_the_games_topics_as_their_own_types_are_recorded(spawn, probe, tmp_path):
    """Anyone can publish anything under /catchwater: an invented topic, or another type on a game topic,
    adds nothing to the bag."""

    output = tmp_path / "bag"
    proc = _record(spawn, output)
    invented = probe.publisher(String, f"{topics.NAMESPACE}/invented", qos=10)
    wrong_type = probe.publisher(String, topics.SIM_STATS)
    pub = _publish_until_recorded(probe, proc, output, 5)
    wait_until(lambda: "not recording /catchwater/invented" in proc.output(), TIMEOUT_S, "the invented topic refused")
    for _ in range(5):
        invented.publish(String(data="x" * 1000))
        wrong_type.publish(String(data="y"))
    assert pub.wait_for_all_acked(rclpy_duration(TIMEOUT_S))
    proc.kill(signal.SIGTERM)
    assert proc.wait_exit(TIMEOUT_S) == 0, proc.output()[-3000:]
    assert "not one of the game's topics" in proc.output()
    assert set(bag.topics(output)) == {topics.SCORES}
    assert [m.header.stamp.sec for m in _recorded(output)] == list(range(5))


def test_a_topic_beyond_its_byte_rate_is_cut_to_it():

    now = [0.0]
    budget = TokenBucket(1000, clock=lambda: now[0])
    assert [budget.take(300) for _ in range(4)] == [True, True, True, False]
    now[0] += 0.5  # half a second: 500 bytes more (and 100 left)
    assert budget.take(600) and not budget.take(1) and budget.refused == 2
    now[0] += 10.0  # never more than one second's burst
    assert budget.take(1000) and not budget.take(1)


def test_a_recorder_killed_with_9_leaves_a_bag_that_recover_restores(spawn, probe, tmp_path):
    output = tmp_path / "bag"
    proc = _record(spawn, output)
    _publish_until_recorded(probe, proc, output, 100)
    # Past one flush period after the last message, the writer has closed a chunk holding all of them.
    published_at = time.monotonic()
    wait_until(lambda: time.monotonic() - published_at > bag.FLUSH_PERIOD_S + 1.0, 10, "a flush period")
    _publish_until_recorded(probe, proc, output, 5, first=100)  # the flush happens on the next message
    wait_until(lambda: bag.mcap_path(output).stat().st_size > 2000, TIMEOUT_S, "the recorder to write a chunk")
    proc.kill(signal.SIGKILL)
    proc.wait_exit(TIMEOUT_S)
    assert not (output / bag.METADATA_NAME).exists()
    with pytest.raises(bag.BagError):
        bag.topics(output)

    fixed = tmp_path / "fixed"
    cli = entry_point("catchwater", "catchwater_game.ops.cli", "bag", "recover", str(output), str(fixed))
    recover = spawn(cli, name="recover")
    assert recover.wait_exit(TIMEOUT_S) == 0, recover.output()
    assert "recovered" in recover.output()
    recorded = _recorded(fixed)
    stamps = [m.header.stamp.sec for m in recorded]
    assert stamps[:100] == list(range(100)), stamps[:10]
    assert recorded[42].players[0].fair_share == _scores(42).players[0].fair_share
    assert (fixed / bag.METADATA_NAME).is_file()
    assert bag.topics(fixed)[topics.SCORES]["count"] == len(recorded)


def test_record_refuses_a_directory_in_use(spawn, tmp_path):
    output = tmp_path / "bag"
    output.mkdir()
    (output / "something").write_text("x")
    proc = spawn(entry_point("catchwater", "catchwater_game.ops.cli", "record", "--output", str(output)), name="record")
    assert proc.wait_exit(TIMEOUT_S) == 2
    assert "not empty" in proc.output()


def test_up_with_record_leaves_a_bag_beside_the_recording(spawn, tmp_path):
    rrd = tmp_path / "game.rrd"
    argv = ["up", "--save", str(rrd), "--record", "--runs-dir", str(tmp_path / "runs")]
    up = spawn(entry_point("catchwater", "catchwater_game.ops.cli", *argv), name="up")

    def started() -> bool:
        out = up.output()
        recorded = all(f"first {name} message recorded" in out for name in (topics.WORLD, topics.SIM_STATS))
        return recorded and "logging to Rerun" in out

    wait_until(started, 120, f"the bag to get the world and the sim's stats, the bridge to log ({up.log_path})")
    assert up.stop(timeout=60) == 0, up.output()[-3000:]
    info = bag.topics(tmp_path / "bag")
    assert {topics.WORLD, topics.GAME_STATE, topics.RAIN, topics.SIM_STATS} <= set(info), sorted(info)
    assert info[topics.WORLD]["count"] >= 1 and rrd.is_file()
    (run,) = (tmp_path / "runs").iterdir()  # the journal and the sim's state, in the runs folder it was given
    assert (run / "journal.sqlite").is_file()
