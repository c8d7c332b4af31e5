"""QoS profiles named by intent, one per topic (docs/architecture.md), used by every node.

Latched state (world, game state, rain) is reliable + transient-local depth 1
so that a node that starts or restarts late gets the current value at once.
Streams (particles, cursors, stats) are best-effort keep-last 1: a late frame
is worthless, a new one is coming.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from catchwater_msgs_py import topics


def _reliable(depth: int) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def _stream() -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
COMMANDS = _reliable(50)
STREAM = _stream()

#: topic name → QoS profile; publishers and subscribers both look it up here.
BY_TOPIC: dict[str, QoSProfile] = {
    topics.COMMAND: COMMANDS,
    topics.COMMAND_RESULT: COMMANDS,
    topics.WORLD: LATCHED,
    topics.CURSORS: STREAM,
    topics.GAME_STATE: LATCHED,
    topics.RAIN: LATCHED,
    topics.PARTICLES: STREAM,
    topics.FLOWS: _reliable(1),
    topics.SCORES: _reliable(10),
    topics.SIM_STATS: STREAM,
}


#: A subscriber's history on latched topics. A late joiner gets the one latched sample of *every* writer
#: on the topic; with a history of one, an impostor's sample (an old World, replayed and latched) could
#: overwrite the rightful node's before the subscriber reads it, and the receiver would never see the real
#: one. A deeper history lets the receiver's checks see them all and keep the right one.
LATCHED_READER_DEPTH = 16
#: A subscriber's history on Scores: the reader's DDS cache holds what its executor has not yet taken, and
#: a full one drops the oldest. The viz bridge's executor also logs every particle frame; with 10 it lost
#: 4 of a played bag's Scores (played at 3x, on a loaded machine: test_recordings). 300 is 10 s of Scores
#: at 3x, a few tens of kB.
SCORES_READER_DEPTH = 300


def reader(name: str) -> QoSProfile:
    """The QoS a subscriber of ``name`` uses: the topic's, with a deeper history on latched topics and on
    Scores (see the depths above)."""
    profile = for_topic(name)
    if name == topics.SCORES:
        return _reliable(SCORES_READER_DEPTH)
    if profile is not LATCHED:
        return profile
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=LATCHED_READER_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


def for_topic(name: str) -> QoSProfile:
    """The project's QoS for ``name``; a KeyError names a topic that has none."""
    try:
        return BY_TOPIC[name]
    except KeyError:
        raise KeyError(f"no QoS profile defined for topic {name!r}") from None
