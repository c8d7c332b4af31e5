"""A whole game across four hosts (network namespaces this test makes, on a bridge of their own, private
addresses, removed after): game + sim, viz, and one bot on each of two more (tests/lan_game.py).

One game per discovery mode: multicast (with the cloud check: 30 Hz clouds of 10 000 points during the
rain, counted on the viz host), multicast blocked with static peers (with the link faults: each player's
link down past the DDS lease), and multicast blocked with a discovery server. Each must end; the viz
host's recording must hold every part placed, the decision and the final Scores; every command the game
journaled must be one its player saw accepted, and the other way round; the sim's ledger, as recorded on
the viz host, must close exactly.
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import lan_game
import netns_support
import pytest
import viz_recording

from catchwater_game.rules.actions import Command, Join
from catchwater_game.server.journal import Journal
from catchwater_msgs_py.codes import Phase
from viz import paths

#: How exactly a Scores ledger must close (m³): float64 sums of volumes below 1 m³ (as in test_sim_node).
LEDGER_TOLERANCE = 1e-9
CLOUDS_RECEIVED = 0.99

pytestmark = [
    netns_support.needs_netns,
    pytest.mark.multihost,
]


@pytest.fixture
def lan():
    with netns_support.Lan(lan_game.HOSTS) as hosts:
        yield hosts


@pytest.mark.parametrize(
    ("mode", "faults", "clouds"),
    [("multicast", False, True), ("static_peers", True, False), ("discovery_server", False, False)],
)
def test_a_game_across_four_hosts(lan, spawn, ros_env, tmp_path, mode, faults, clouds):
    if mode != "multicast":
        lan.block_multicast()
        assert not lan.multicast_reaches("p1", "game"), "multicast still crosses the bridge"
    played = lan_game.play(lan, spawn, ros_env, tmp_path, mode, faults=faults, clouds=clouds)
    with Journal(played.journal) as journal:
        actions = [a for a, _keys in journal.actions()]
        game = journal.replay().game
    assert game.phase is Phase.OVER, game.result
    ids = lan_game.player_ids(actions)
    assert len([a for a in actions if isinstance(a, Join)]) == 2, "a player came back as a new player"

    # No accepted command lost: what the game journaled is what each player saw accepted.
    for name, report in played.reports.items():
        assert report["player"] == ids[name] and report["result"] == game.result
        journaled = {a.seq for a in actions if isinstance(a, Command) and a.player == ids[name]}
        seen = {int(seq) for seq, (accepted, *_rest) in report["results"].items() if accepted}
        assert journaled == seen, f"{name}: journaled only {journaled - seen}, seen only {seen - journaled}"
        assert lan_game.placements(actions, ids[name]), f"{name} placed nothing"

    if faults:
        for fault in played.faults:
            # Back in the same seat and playing: a part placed after the link came back (waited for in play).
            assert lan_game.placements(actions, ids[fault.host], fault.up_at), fault
        print(f"\n{mode}: rejoin after each fault (s):", [
            (f.host, round(f.up_at - f.down_at, 1), lan_game.rejoin_s(played.reports[f.host], f))
            for f in played.faults
        ])  # fmt: skip

    _check_recording(played.recording, game, actions)

    if clouds:
        published, received = lan_game.cloud_loss(played)
        sim_clouds = len(played.clouds_seen.get(lan_game.topics.PARTICLES, []))
        print(
            f"\n{mode}: clouds of {lan_game.CLOUD_POINTS} points at {played.cloud_rate_hz:.1f} Hz: "
            f"{received}/{published} received on the viz host ({1 - received / published:.2%} lost); "
            f"the simulation's own clouds received there: {sim_clouds}; {lan_game.env_report()}"
        )
        assert published >= lan_game.CLOUD_COUNT and received >= CLOUDS_RECEIVED * published


def _check_recording(recording: Path, game, actions) -> None:
    """The viz host's recording holds the whole game: every part, the decision, the final Scores' ledger."""
    parts = viz_recording.entities(recording, "Mesh3D:vertex_positions", f"{paths.PARTS}/**")
    placed = {paths.part(pid) for pid in game.world.parts}
    assert placed <= parts, f"parts missing from the recording: {sorted(placed - parts)}"
    events = viz_recording.texts(recording)
    assert sum(" placed " in line for line in events) >= len(game.world.parts), events
    assert any(game.result in line for line in events), (game.result, events[-5:])

    ledger: dict[float, dict[str, float]] = defaultdict(dict)
    for row in viz_recording.rows(recording, "Scalars:scalars", f"{paths.SIM_WATER}/**"):
        ledger[row.sim_time][row.entity.rsplit("/", 1)[1]] = float(row.value[0])
    complete = {t: terms for t, terms in ledger.items() if len(terms) == len(paths.WATER_SERIES)}
    assert complete, "no Scores in the recording"
    for t, terms in complete.items():
        rest = math.fsum(terms[k] for k in paths.LEDGER_TERMS if k != "fallen")
        assert abs(terms["fallen"] - rest) < LEDGER_TOLERANCE, (t, terms)
        assert abs(terms["lost"] - math.fsum(terms[k] for k in paths.LOSS_CAUSES)) < LEDGER_TOLERANCE, (t, terms)
    final = lan_game.final_scores(actions)
    decided = min(complete, key=lambda t: abs(t - final.sim_time))
    assert abs(decided - final.sim_time) < 1e-6 and math.isclose(complete[decided]["delivered"], final.delivered)
