"""Property-based fuzzing of the trust boundary: the command path and every receiver's message checks.

Properties: no exception escapes (a node never stops on input), and what is accepted obeys the rules —
an accepted command is journalled and replays to the same game, the world never holds a part out of
bounds or two in one cell; a message a receiver admits can be used by every consumer of it.
"""

from __future__ import annotations

import math

from catchwater_msgs.msg import (
    CommandResult,
    Cursor,
    Cursors,
    FlowState,
    GameEvent,
    GameState,
    Link,
    Part,
    PartFlow,
    Player,
    PlayerCommand,
    PlayerScore,
    RainControl,
    Scores,
    SimStats,
    World,
    Zone,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.serialization import serialize_message

from catchwater_game.players.client import world_from_msg, zone_from_msg
from catchwater_game.rules.actions import Command, Join, ScoreReport, Tick
from catchwater_game.rules.config import GameConfig
from catchwater_game.rules.game import Game
from catchwater_game.server.journal import Journal
from catchwater_msgs_py import topics
from catchwater_msgs_py.codes import CommandKind
from catchwater_sim import messages
from catchwater_trust import auth, command_cdr, wire
from catchwater_trust.gate import CHECKS, Gate
from catchwater_trust.signing import SIGNER_OF

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
floats = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from([0.0, 1.0, -0.0, 0.5, 1e308])
small_ints = st.integers(-3, 12)
any_ints = small_ints | st.integers(-(2**31), 2**31 - 1)
u8 = st.integers(0, 255)
u32 = st.integers(0, 2**32 - 1)
u64 = st.integers(0, 2**64 - 1)
text = st.text(max_size=40) | st.sampled_from(["alice", "world", "x" * 5000, "\x00", "bo\u200bb"])


# --- the command path: rules + journal ---------------------------------------------------------------------

orientations = (
    st.integers(-2, 30)
    | st.tuples(floats, floats, floats, floats)
    | st.sampled_from([(0.0, 0.0, 0.0, 1.0), (math.nan, 0.0, 0.0, 1.0), 3.0, "x", None])
)
commands = st.builds(
    Command,
    player=st.integers(0, 4) | st.sampled_from([True, -1, 2**40]),
    seq=st.integers(-1, 40) | st.sampled_from([2**64, 2**64 - 1, 1.5, math.nan]),
    kind=st.integers(0, 12),
    now=st.floats(0, 100),
    part_type=st.integers(0, 9) | floats,
    delta=st.tuples(small_ints, small_ints, small_ints) | st.sampled_from([(0, 0), (1.5, 0, 0), (math.nan, 0, 0)]),
    axis=st.integers(-1, 4),
    turns=st.integers(-3, 3) | floats,
    cell=st.tuples(small_ints, small_ints, small_ints) | st.sampled_from([(0, 0, math.inf), "abc"]),
    orientation=orientations,
)
others = st.builds(
    ScoreReport,
    now=st.floats(0, 100),
    volumes=st.dictionaries(st.integers(0, 4), floats, max_size=3),
    delivered=floats,
    rain_over=st.sampled_from([None, True, False]),
    sim_time=floats,
) | st.builds(Tick, now=st.floats(0, 100))


@SETTINGS
@given(actions=st.lists(commands | others, max_size=40))
def test_the_command_path_never_raises_and_journals_exactly_what_it_accepts(tmp_path_factory, actions):
    path = tmp_path_factory.mktemp("fuzz") / "j.sqlite"
    config = GameConfig(size=(4, 4, 3), min_players=2, max_players=2, turn_timeout_s=0.0, rain_duration_s=5.0)
    with Journal(path, config) as journal:
        game = Game(config)
        for name, spectator in (("alice", False), ("bob", False), ("eve", True)):
            assert journal.apply(game, Join(name, spectator, 0.0)).accepted
        for action in sorted(actions, key=lambda a: a.now):
            before = game.to_dict()
            outcome = journal.apply(game, action)
            if not outcome.accepted:
                assert game.to_dict() == before, action
            parts = list(game.world.parts.values())
            assert all(0 <= c < n for p in parts for c, n in zip(p.cell, game.world.size, strict=True))
            assert len({p.cell for p in parts}) == len(parts)
        assert journal.replay().game == game


def _command_msg(draw):

    cmd = PlayerCommand(
        player=draw(u32), seq=draw(u64), kind=draw(u8), part_type=draw(u8), axis=draw(u8), orientation=draw(u8)
    )
    cmd.turns = draw(st.integers(-128, 127))
    cmd.delta = draw(st.lists(any_ints, min_size=3, max_size=3))
    cmd.cell = draw(st.lists(any_ints, min_size=3, max_size=3))
    cmd.use_rotation = draw(st.booleans())
    cmd.rotation.x, cmd.rotation.y, cmd.rotation.z, cmd.rotation.w = (draw(floats) for _ in range(4))
    cmd.header.frame_id = draw(
        st.text(alphabet=st.characters(min_codepoint=1, exclude_categories=["Cs"]), max_size=300)
    )
    cmd.header.stamp.sec = draw(st.integers(-(2**31), 2**31 - 1))
    cmd.header.stamp.nanosec = draw(u32)
    cmd.mac = draw(st.lists(u8, min_size=32, max_size=32))
    return cmd


@SETTINGS
@given(data=st.data())
def test_the_raw_command_reader_agrees_with_rclpy_and_never_raises(data):

    cmd = _command_msg(data.draw)
    raw = serialize_message(cmd)
    head = command_cdr.parse(raw)
    assert head is not None and head.signed == auth.command_bytes(cmd)
    assert (head.player, head.seq, head.kind, head.mac) == (cmd.player, cmd.seq, cmd.kind, bytes(bytearray(cmd.mac)))
    key = bytes(32)
    auth.sign(cmd, key)
    assert auth.verify_bytes(command_cdr.parse(serialize_message(cmd)).signed, bytes(bytearray(cmd.mac)), key)
    # Truncated, padded or flipped bytes: a None or a command whose MAC no longer verifies, never an exception.
    cut = data.draw(st.integers(0, len(raw)))
    for mangled in (raw[:cut], raw + b"\0" * cut, bytes(b ^ 0xFF for b in raw[:cut]) + raw[cut:]):
        command_cdr.parse(mangled)


@SETTINGS
@given(raw=st.binary(max_size=400))
def test_the_raw_command_reader_takes_any_bytes(raw):
    command_cdr.parse(raw)
    command_cdr.parse(b"\x00\x01\x00\x00" + raw)


# --- every receiver's checks ---------------------------------------------------------------------------------


def _quaternion(draw, q):
    q.x, q.y, q.z, q.w = (draw(floats | st.sampled_from([0.0, 1.0])) for _ in range(4))


def _world(draw):

    size = draw(st.lists(st.integers(-2, 12) | st.integers(-(2**31), 2**31 - 1), min_size=3, max_size=3))
    msg = World(revision=draw(u64 | st.integers(0, 5)), size=size, cell_size=draw(floats | st.sampled_from([1.0])))
    for _ in range(draw(st.integers(0, 6))):
        part = Part(id=draw(st.integers(0, 8)), type=draw(st.integers(0, 9)), orientation=draw(st.integers(0, 30)))
        part.cell = draw(st.lists(st.integers(-2, 12), min_size=3, max_size=3))
        part.owner = draw(st.integers(0, 3))
        _quaternion(draw, part.rotation)
        msg.parts.append(part)
    for _ in range(draw(st.integers(0, 4))):
        ids = st.integers(0, 8)
        msg.links.append(Link(part_a=draw(ids), connector_a=draw(u8), part_b=draw(ids), connector_b=draw(u8)))
    for _ in range(draw(st.integers(0, 3))):
        cells = st.lists(st.integers(-2, 12), min_size=2, max_size=2)
        msg.zones.append(Zone(owner=draw(st.integers(0, 3)), min_cell=draw(cells), max_cell=draw(cells)))
    return msg


def _game_state(draw):

    msg = GameState(
        phase=draw(st.integers(0, 6)), current_player=draw(st.integers(0, 5)), winner=draw(st.integers(0, 5))
    )
    for _ in range(draw(st.integers(0, 4))):
        name = draw(text)
        msg.players.append(Player(id=draw(st.integers(0, 5)), name=name, seat=draw(u8), undos=draw(u32)))
    msg.seat_order = draw(st.lists(st.integers(0, 6), max_size=4))
    msg.margin, msg.decided_sim_time, msg.result = draw(floats), draw(floats), draw(text)
    for _ in range(draw(st.integers(0, 3))):
        ids = st.integers(0, 5)
        msg.story.append(GameEvent(index=draw(u32), player=draw(ids), part=draw(u32), text=draw(text)))
    return msg


def _scores(draw):

    msg = Scores(sim_time=draw(floats), rain_time=draw(floats), rain_over=draw(st.booleans()))
    msg.fallen, msg.in_flight, msg.in_catchers, msg.in_pipes, msg.delivered, msg.lost = (draw(floats) for _ in range(6))
    for _ in range(draw(st.integers(0, 4))):
        p = PlayerScore(
            player=draw(st.integers(0, 4)), volume=draw(floats), fair_share=draw(floats), ratio=draw(floats)
        )
        msg.players.append(p)
    return msg


def _flows(draw):

    msg = FlowState(world_revision=draw(u64), sim_time=draw(floats))
    for _ in range(draw(st.integers(0, 4))):
        part = PartFlow(part_id=draw(u32), inflow=draw(floats), fill=draw(floats))
        part.outflow = draw(st.lists(floats, max_size=8))
        part.transducer_rate, part.emission_rate = draw(floats), draw(floats)
        msg.parts.append(part)
    return msg


def _rain(draw):

    return RainControl(
        raining=draw(st.booleans()),
        intensity_mm_per_h=draw(floats),
        duration_s=draw(floats),
        seed=draw(u32),
        world_revision=draw(u64),
    )


def _result(draw):

    return CommandResult(
        player=draw(u32), seq=draw(u64), kind=draw(u8), accepted=draw(st.booleans()), code=draw(u8), reason=draw(text)
    )


def _cursors(draw):

    msg = Cursors()
    for _ in range(draw(st.integers(0, 3))):
        c = Cursor(player=draw(u32), part_type=draw(u8), orientation=draw(u8), mode=draw(u8), reason=draw(text))
        msg.cursors.append(c)
    return msg


def _sim_stats(draw):

    msg = SimStats(particles=draw(u32), step=draw(u64), substeps=draw(u32))
    msg.sim_time, msg.frame_ms, msg.sph_ms, msg.dt, msg.real_time_factor = (draw(floats) for _ in range(5))
    return msg


BUILDERS = {
    topics.WORLD: _world,
    topics.GAME_STATE: _game_state,
    topics.SCORES: _scores,
    topics.FLOWS: _flows,
    topics.RAIN: _rain,
    topics.COMMAND_RESULT: _result,
    topics.CURSORS: _cursors,
    topics.SIM_STATS: _sim_stats,
}
#: Topics nobody signs (they only draw): checked for content only.
UNSIGNED = frozenset({topics.SIM_STATS})


def _use(topic: str, msg) -> None:
    """What each consumer does with an admitted message; must not raise."""

    if topic == topics.WORLD:
        world_from_msg(msg)
        messages.world_spec(msg)
    elif topic == topics.GAME_STATE:
        [zone_from_msg(p.zone) for p in msg.players]
    elif topic == topics.SCORES:
        report = ScoreReport(
            0.0, {int(p.player): float(p.volume) for p in msg.players}, msg.delivered, True, msg.sim_time
        )
        Game().apply(report)
        assert all(math.isfinite(v) for v in (msg.sim_time, msg.delivered, *report.volumes.values()))
    elif topic == topics.FLOWS:
        assert all(math.isfinite(v) for p in msg.parts for v in (p.inflow, p.fill, *p.outflow))
    elif topic == topics.RAIN:
        assert 0 <= msg.intensity_mm_per_h <= wire.MAX_RAIN_MM_PER_H and math.isfinite(msg.duration_s)


@SETTINGS
@given(data=st.data(), topic=st.sampled_from(sorted(BUILDERS)))
def test_every_check_takes_any_message_and_what_it_admits_every_consumer_can_use(data, topic):
    msg = BUILDERS[topic](data.draw)
    why = CHECKS[topic](msg)
    assert why is None or isinstance(why, str)
    if why is None:
        _use(topic, msg)


@SETTINGS
@given(data=st.data(), topic=st.sampled_from(sorted(BUILDERS)))
def test_the_gate_drops_every_unsigned_message_on_a_signed_topic_without_raising(tmp_path_factory, data, topic):
    lines: list[str] = []
    gate = Gate(lines.append, tmp_path_factory.mktemp("keys"))
    msg = BUILDERS[topic](data.draw)
    if topic not in UNSIGNED:
        msg.signature = data.draw(st.lists(u8, min_size=64, max_size=64))
    admitted = gate.admit(topic, msg)
    if topic in UNSIGNED:
        assert admitted == (CHECKS[topic](msg) is None)
    else:
        assert not admitted and lines and topic in lines[0]


def test_every_signed_topic_has_a_check_and_a_fuzzer():

    assert set(SIGNER_OF) <= set(CHECKS) == set(BUILDERS)
    assert CommandKind.LEAVE in set(CommandKind)
