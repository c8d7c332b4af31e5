"""The trust boundary in one process: MACs over any command, keys, names, journalling, signatures, gates."""

from __future__ import annotations

import math

import pytest
from catchwater_msgs.msg import Part, PlayerCommand, PlayerScore, Scores, SimStats, World
from rclpy.serialization import deserialize_message, serialize_message

from catchwater_game.rules.actions import Command, Join, ScoreReport
from catchwater_game.rules.config import ConfigError, GameConfig
from catchwater_game.rules.game import Game, name_skeleton
from catchwater_game.server.journal import Journal
from catchwater_game.server.node import FloodGuard
from catchwater_msgs_py import topics
from catchwater_msgs_py.codes import CommandKind, JoinCode, Phase, ResultCode
from catchwater_trust import auth, signing, wire
from catchwater_trust.budget import TokenBucket
from catchwater_trust.gate import Gate, RateLimitedWarnings

P = 2**255 - 19


def _game(**config) -> Game:
    return Game(GameConfig(**{"min_players": 2, "max_players": 2, "turn_timeout_s": 0.0, **config}))


# --- commands: every message that deserialises can be MACed, and NaN never reaches the journal ---------


def test_a_frame_id_of_65536_bytes_or_more_has_a_mac_and_it_verifies():

    key = bytes(range(32))
    for length in (65_535, 65_536, 200_000):
        cmd = PlayerCommand(player=1, seq=1, kind=int(CommandKind.MOVE))
        cmd.header.frame_id = "x" * length
        auth.sign(cmd, key)
        assert auth.verify(cmd, key)
        cmd.header.frame_id = "y" * length
        assert not auth.verify(cmd, key)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("kind", list(CommandKind))
def test_a_non_finite_rotation_is_refused_for_every_kind_and_the_journal_holds(tmp_path, kind, bad):
    journal = Journal(tmp_path / "j.sqlite", _game().config)
    game = Game(journal.config)
    journal.apply(game, Join("alice", now=1.0))
    journal.apply(game, Join("bob", now=1.0))
    journal.apply(game, Join("watcher", spectator=True, now=1.0))
    for player in (1, 3):  # a seated player and a spectator (LEAVE is the spectator's one command)
        before = game.to_dict()
        outcome = journal.apply(game, Command(player, 5, int(kind), 2.0, part_type=1, orientation=(bad, 0, 0, 1)))
        assert (outcome.accepted, outcome.code) == (False, ResultCode.INVALID_ORIENTATION), outcome
        assert game.to_dict() == before
    assert journal.replay().game == game


def test_an_action_json_cannot_hold_is_refused_before_the_rules_see_it(tmp_path):
    journal = Journal(tmp_path / "j.sqlite", _game().config)
    game = Game(journal.config)
    journal.apply(game, Join("alice", now=1.0))
    before = len(journal.actions())
    # A ScoreReport whose sim_time is NaN (attack 3) and one with a NaN volume key: both refused, nothing written.
    for report in (
        ScoreReport(2.0, {1: 0.0}, 0.0, True, math.nan),
        ScoreReport(2.0, {1: math.nan}, 1.0, True, 1.0),
        ScoreReport(2.0, {1: 0.0}, 0.0, True, math.inf),
    ):
        outcome = journal.apply(game, report)
        assert (outcome.accepted, outcome.code) == (False, ResultCode.MALFORMED)
    assert len(journal.actions()) == before


def test_scores_with_nan_sim_time_during_rain_change_nothing():
    game = _game(rain_duration_s=1.0)
    game.apply(Join("alice", now=0.0))
    game.apply(Join("bob", now=0.0))
    assert game.apply(Command(1, 1, int(CommandKind.REQUEST_RAIN), 1.0)).accepted
    assert game.phase is Phase.RAINING
    before = game.to_dict()
    outcome = game.apply(ScoreReport(2.0, {1: 0.5, 2: 0.0}, 0.5, True, math.nan))
    assert outcome.code == ResultCode.MALFORMED and game.to_dict() == before


# --- keys ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "raw",
    [
        b"\xff" * 32,  # top bit set and u >= p
        (P).to_bytes(32, "little"),
        (P + 1).to_bytes(32, "little"),
        bytes(32),  # u = 0
        (1).to_bytes(32, "little"),
        (P - 1).to_bytes(32, "little"),
        (325606250916557431795983626356110631294008115727848805560023387167927233504).to_bytes(32, "little"),
        (39382357235489614581723060781553021112529911719440698176882885853963445705823).to_bytes(32, "little"),
        b"\x09" * 31,
    ],
)
def test_degenerate_or_non_canonical_public_keys_are_refused(raw):
    with pytest.raises(ValueError):
        auth.check_public_key(raw)
    with pytest.raises(ValueError):
        auth.KeyPair().derive(raw, "alice")


def test_a_real_public_key_is_accepted_and_both_sides_agree():
    a, b = auth.KeyPair(), auth.KeyPair()
    assert auth.check_public_key(a.public) == a.public
    assert a.derive(b.public, "alice") == b.derive(a.public, "alice")


# --- names -----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("look_alike", ["aIice", "a1ice", "ALICE", "alIce", "a|ice"])
def test_a_look_alike_of_a_seated_name_is_name_taken(look_alike):
    game = _game()
    assert game.apply(Join("alice")).accepted
    outcome = game.apply(Join(look_alike, spectator=True))
    if "|" in look_alike:  # not a name character at all
        assert outcome.code == JoinCode.BAD_NAME
    else:
        assert outcome.code == JoinCode.NAME_TAKEN, outcome
    assert len(game.players) == 1


def test_distinct_names_stay_distinct_and_skeletons_fold_what_looks_alike():
    game = _game()
    for name in ("alice", "bob", "carol"):
        assert game.apply(Join(name, spectator=True)).accepted
    assert name_skeleton("rnary") == name_skeleton("mary") and name_skeleton("B0B") == name_skeleton("bob")
    assert name_skeleton("alice") != name_skeleton("alina")


@pytest.mark.parametrize("name", ["bo\x00b", "bob\n", "\x1b[31mbob", "bo\u200bb", "bob\x7f", ""])
def test_control_and_invisible_characters_are_bad_names(name):
    outcome = _game().apply(Join(name))
    assert outcome.code == JoinCode.BAD_NAME and not outcome.accepted


# --- the replay guard ----------------------------------------------------------------------------------


def test_spent_seqs_survive_reopening_the_journal_and_never_go_down(tmp_path):
    path = tmp_path / "j.sqlite"
    with Journal(path, GameConfig()) as journal:
        journal.spend_seq(1, 2**64 - 2)
        journal.spend_seq(1, 5)
        journal.spend_seq(2, 7)
    with Journal(path) as journal:
        assert journal.spent_seqs() == {1: 2**64 - 2, 2: 7}


# --- signatures and the gate ---------------------------------------------------------------------------


def _signed_world(signer, revision=3, sec=100):

    msg = World(revision=revision, size=[4, 4, 4], cell_size=0.5)
    msg.header.stamp.sec = sec
    msg.parts = [Part(id=1, type=1, cell=[1, 1, 0], orientation=0, owner=1)]
    msg.parts[0].rotation.w = 1.0
    return signer.sign(msg, topics.WORLD)


@pytest.fixture
def keys(tmp_path):
    signing.ensure_keys(tmp_path)
    return tmp_path


def test_every_bit_of_a_signed_world_is_covered(keys):

    signer = signing.Signer(signing.GAME, keys)
    verifier = signing.Verifier(signing.GAME, keys)
    msg = _signed_world(signer)
    assert verifier.problem(msg, topics.WORLD) is None
    assert verifier.problem(msg, topics.GAME_STATE) is not None  # not replayable onto another topic
    assert signing.Verifier(signing.SIM, keys).problem(msg, topics.WORLD) is not None  # the sim's key is not the game's
    raw = bytearray(serialize_message(msg))
    flipped = 0
    for byte in range(4, len(raw)):  # past the CDR encapsulation header
        for bit in (0, 7):
            copy = bytearray(raw)
            copy[byte] ^= 1 << bit
            try:
                tampered = deserialize_message(bytes(copy), World)
            except Exception:
                continue  # the flip made bytes no reader accepts
            if tampered == msg:
                continue  # the flip hit CDR padding: the message is the same
            assert verifier.problem(tampered, topics.WORLD) is not None, (byte, bit)
            flipped += 1
    assert flipped > 100


def test_the_gate_drops_forgeries_replays_and_bad_content_with_one_warning_per_topic_per_period(keys):

    lines: list[str] = []
    gate = Gate(lines.append, keys)
    signer = signing.Signer(signing.GAME, keys)
    assert gate.admit(topics.WORLD, _signed_world(signer, revision=3, sec=100))
    assert not gate.admit(topics.WORLD, _signed_world(signer, revision=2, sec=200))  # older revision
    assert not gate.admit(topics.WORLD, _signed_world(signer, revision=3, sec=99))  # older stamp: a replay
    unsigned = _signed_world(signer, revision=4, sec=300)
    unsigned.signature = [0] * 64
    assert not gate.admit(topics.WORLD, unsigned)
    bad = _signed_world(signer, revision=5, sec=300)
    bad.parts[0].type = 99
    signer.sign(bad, topics.WORLD)
    assert not gate.admit(topics.WORLD, bad)  # signed, but an unknown part type
    assert gate.admit(topics.WORLD, _signed_world(signer, revision=4, sec=300))
    assert not gate.admit(topics.SCORES, Scores(sim_time=math.nan))
    assert gate.dropped == {topics.WORLD: 4, topics.SCORES: 1}
    assert len(lines) == 2 and topics.WORLD in lines[0] and topics.SCORES in lines[1]


def test_a_report_before_any_world_is_dropped_without_a_warning_and_one_of_the_game_is_admitted_after(keys):
    """The sim is often heard before the game's World (start-up order): no game to check it against yet."""

    lines: list[str] = []
    gate = Gate(lines.append, keys)
    scores = signing.Signer(signing.SIM, keys)
    world = _signed_world(signing.Signer(signing.GAME, keys))
    world.game_id = 7
    signing.Signer(signing.GAME, keys).sign(world, topics.WORLD)
    early = scores.sign(Scores(game_id=7), topics.SCORES)
    assert not gate.admit(topics.SCORES, early)
    assert (gate.before_world, gate.dropped, lines) == ({topics.SCORES: 1}, {}, [])
    assert gate.admit(topics.WORLD, world) and gate.admit(topics.SCORES, early)
    other = scores.sign(Scores(game_id=8), topics.SCORES)
    assert not gate.admit(topics.SCORES, other) and gate.dropped == {topics.SCORES: 1} and "another game" in lines[0]


def test_a_receiver_without_the_public_key_drops_until_the_key_appears(tmp_path):
    lines: list[str] = []
    gate = Gate(lines.append, tmp_path)
    msg = _signed_world(signing.Signer(signing.GAME, tmp_path / "elsewhere"))
    assert not gate.admit(topics.WORLD, msg) and "no public key" in lines[0]


def test_rate_limited_warnings_count_what_they_hold_back():
    now = [0.0]
    lines: list[str] = []
    warnings = RateLimitedWarnings(lines.append, period=5.0, clock=lambda: now[0])
    for _ in range(10):
        warnings.warn("a", "x")
    now[0] = 6.0
    warnings.warn("a", "x")
    assert lines == ["x", "x (9 more since the last warning)"]


# --- content checks at the receivers --------------------------------------------------------------------


def _world_msg(**fields):

    msg = World(revision=2, size=[4, 4, 4], cell_size=1.0)
    msg.parts = [Part(id=1, type=1, cell=[0, 0, 0])]
    msg.parts[0].rotation.w = 1.0
    for name, value in fields.items():
        setattr(msg, name, value)
    return msg


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"size": [1 << 20] * 3}, "grid size"),
        ({"size": [1024, 1024, 1024]}, "more than"),
        ({"cell_size": math.nan}, "cell_size"),
        ({"revision": 2**64 - 1}, "revision"),
    ],
)
def test_a_world_no_game_could_send_is_refused_before_anything_is_built(change, words):

    assert wire.check_world(_world_msg()) is None
    assert words in wire.check_world(_world_msg(**change))


def test_a_world_with_an_unknown_part_type_is_refused_and_clients_never_see_it():

    msg = _world_msg()
    msg.parts[0].type = 99
    assert "unknown type code 99" in wire.check_world(msg)


def test_a_game_config_beyond_what_receivers_build_is_refused():

    with pytest.raises(ConfigError, match="beyond"):
        GameConfig(size=(2048, 4, 4))
    with pytest.raises(ConfigError, match="beyond"):
        GameConfig(size=(1024, 1024, 8))


def test_the_flood_budget_answers_a_burst_then_a_rate_per_sender_and_overall():

    now = [0.0]
    bucket = TokenBucket(2.0, 3.0, clock=lambda: now[0])
    assert [bucket.take() for _ in range(4)] == [True, True, True, False]
    now[0] = 1.0
    assert [bucket.take() for _ in range(3)] == [True, True, False]
    guard = FloodGuard()
    answered = sum(guard.allow(7) for _ in range(1000))  # one claimed id, at once
    assert answered == 10 and guard.dropped == 990
    answered = sum(guard.allow(sender) for sender in range(100, 1100))  # many ids: the overall budget
    assert answered <= 40


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("step", 2**63),
        ("step", 2**64 - 1),
        ("sim_time", math.nan),
        ("sim_time", -1.0),
        ("frame_ms", math.inf),
        ("sph_ms", -0.5),
        ("dt", -1e-3),
        ("real_time_factor", math.nan),
        ("particles", 2**32 - 1),
        ("substeps", 2**32 - 1),
    ],
)
def test_sim_stats_a_display_cannot_hold_are_dropped_at_the_gate(field, value):
    """One unsigned SimStats with step 2**63 once ended a game: the viz took it as its Rerun step, the next
    particle frame overflowed and the bridge exited. Every field is range-checked before anyone acts on it."""

    good = SimStats(particles=900, step=4000, sim_time=12.5, frame_ms=20.0, substeps=10, dt=3e-3, real_time_factor=1.0)
    gate = Gate(lambda text: None)
    assert gate.admit(topics.SIM_STATS, good)
    setattr(good, field, value)
    assert not gate.admit(topics.SIM_STATS, good) and gate.dropped[topics.SIM_STATS] == 1


def test_an_oversized_unsigned_scores_is_refused_by_its_size_before_its_signature_is_checked(tmp_path):
    """A 10 MB forged Scores once held the game node 2.2 s while its signature was hashed."""

    class Counting:
        calls = 0

        def problem(self, msg, topic):
            Counting.calls += 1
            return "bad signature"

    gate = Gate(lambda text: None, tmp_path, verifiers={signing.GAME: Counting(), signing.SIM: Counting()})
    big = Scores(players=[PlayerScore(player=1 + i % 4) for i in range(200_000)])
    assert not gate.admit(topics.SCORES, big) and Counting.calls == 0
    assert not gate.admit(topics.SCORES, Scores()) and Counting.calls == 1  # a small one does reach it


def test_two_games_on_two_domains_of_one_host_each_pin_their_own_server_key(tmp_path, monkeypatch):
    """Two games one user runs at once (two domains, one key directory): each game's clients check the join
    answer against their own game's key, and a restarted game replaces only its own (a single file, as
    another host copies it)."""
    first, second, restarted = auth.KeyPair().public, auth.KeyPair().public, auth.KeyPair().public
    monkeypatch.setenv("ROS_DOMAIN_ID", "11")
    signing.publish_server_key(first, tmp_path)
    monkeypatch.setenv("ROS_DOMAIN_ID", "12")
    signing.publish_server_key(second, tmp_path)
    assert signing.pinned_server_key(tmp_path) == second
    monkeypatch.setenv("ROS_DOMAIN_ID", "11")
    assert signing.pinned_server_key(tmp_path) == first
    signing.publish_server_key(restarted, tmp_path)
    assert signing.pinned_server_key(tmp_path) == restarted
    monkeypatch.setenv("ROS_DOMAIN_ID", "12")
    assert signing.pinned_server_key(tmp_path) == second
    monkeypatch.setenv("ROS_DOMAIN_ID", "13")
    assert signing.pinned_server_key(tmp_path) is None  # no game of that domain: nothing to check against
    # The file's first format, one bare key, still pins every domain.
    (tmp_path / signing.SERVER_KEY_FILE).write_text(first.hex() + "\n")
    assert signing.pinned_server_key(tmp_path) == first
