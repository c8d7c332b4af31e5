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

import lan_game
import netns_support
import pytest

from catchwater_game.rules.actions import Join
from catchwater_game.server.journal import Journal
from catchwater_msgs_py.codes import Phase

CLOUDS_RECEIVED = 0.99

pytestmark = [
    netns_support.needs_netns,
    pytest.mark.multihost,
    pytest.mark.cpu_heavy,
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
    lan_game.check_accepted(actions, played.reports, ids, game.result)
    for name in played.reports:
        assert lan_game.placements(actions, ids[name]), f"{name} placed nothing"

    if faults:
        for fault in played.faults:
            # Back in the same seat and playing: a part placed after the link came back (waited for in play).
            assert lan_game.placements(actions, ids[fault.host], fault.up_at), fault
        print(f"\n{mode}: rejoin after each fault (s):", [
            (f.host, round(f.up_at - f.down_at, 1), lan_game.rejoin_s(played.reports[f.host], f))
            for f in played.faults
        ])  # fmt: skip

    lan_game.check_recording(played.recording, game, actions)

    if clouds:
        published, received = lan_game.cloud_loss(played)
        sim_clouds = len(played.clouds_seen.get(lan_game.topics.PARTICLES, []))
        print(
            f"\n{mode}: clouds of {lan_game.CLOUD_POINTS} points at {played.cloud_rate_hz:.1f} Hz: "
            f"{received}/{published} received on the viz host ({1 - received / published:.2%} lost); "
            f"the simulation's own clouds received there: {sim_clouds}; {lan_game.env_report()}"
        )
        assert published >= lan_game.CLOUD_COUNT and received >= CLOUDS_RECEIVED * published
