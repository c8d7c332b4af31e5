"""A whole game over an emulated internet: every player at home behind its own NAT, 60 ± 20 ms each way and
1 % loss on each home line, one TCP port open on the game's host (tests/wan_game.py, tests/wan_net.py).

It must end with the journal holding exactly the commands each person saw accepted, the product's bot
must have played, the viz host's recording must hold every part, the decision and the final Scores, a
person whose line was cut for 10 s must play on from the same seat, and nothing at any home may be
reachable from the internet.
"""

from __future__ import annotations

import re
import sys

import lan_game
import pytest
import wan_game
import wan_net
from machine import needs

from catchwater_game.rules.actions import Join
from catchwater_game.server.journal import Journal
from catchwater_msgs_py.codes import Phase

pytestmark = [needs("nat"), pytest.mark.multihost, pytest.mark.cpu_heavy]

#: A TCP listener at a home (what a player's machine might run) that the internet must not reach.
HOME_SERVICE_PORT = 9999


@pytest.fixture
def net(tmp_path):
    with wan_net.Internet(["game"], wan_game.HOMES, report_dir=tmp_path) as internet:
        yield internet


def test_a_game_over_the_internet_behind_nat(net, spawn, ros_env, tmp_path):
    listen = (
        f"import socket\ns = socket.create_server(('0.0.0.0', {HOME_SERVICE_PORT}))\nwhile True: s.accept()[0].close()"
    )
    home_service = spawn(net.run_in("p2", [sys.executable, "-c", listen]), name="home-service")
    played = wan_game.play(net, spawn, ros_env, tmp_path)

    with Journal(played.journal) as journal:
        actions = [a for a, _keys in journal.actions()]
        game = journal.replay().game
    assert game.phase is Phase.OVER, game.result
    ids = lan_game.player_ids(actions)
    assert sorted(ids) == sorted([*wan_game.PEOPLE, wan_game.BOT]), ids
    assert len([a for a in actions if isinstance(a, Join)]) == 3, "a player came back as a new player"

    lan_game.check_accepted(actions, played.reports, ids, game.result)
    for name in ids:
        assert lan_game.placements(actions, ids[name]), f"{name} placed nothing"
    # Back in the same seat after the cut, and playing.
    assert lan_game.placements(actions, ids["p1"], played.cut.up_at), played.cut

    lan_game.check_recording(played.recording, game, actions)

    assert played.tls[0].startswith("tls TLSv1."), played.tls  # TLS 1.2 or 1.3, the pinned certificate
    assert played.tls[1].startswith("refused") and "CERTIFICATE_VERIFY_FAILED" in played.tls[1], played.tls

    # The doctor at a home saw the port and the game through it (while the players sat down).
    assert re.search(r"Game host's port [\d.]+:7411 \(TCP\): reachable, round trip \d+\.\d ms", played.doctor), (
        played.doctor
    )
    assert re.search(r"^  /wan_gateway +on the game's host [\d.]+:7411$", played.doctor, re.M), played.doctor
    assert "The game is seen and answers" in played.doctor, played.doctor

    # No Catchwater process at home listens on anything (p2's own service aside): they only connect out.
    for home, sockets in played.listening.items():
        others = [line for line in sockets if f":{HOME_SERVICE_PORT} " not in line]
        assert not others, (home, sockets)

    # Nothing at home is reachable from the internet: not the home's own service, not the game's port.
    assert home_service.alive()
    assert net.probe("p2", "127.0.0.1", HOME_SERVICE_PORT) == "open"  # it does listen, at home
    for home in wan_game.HOMES:
        for port in (HOME_SERVICE_PORT, wan_game.PORT):
            assert net.probe("game", net.address(home), port).startswith("closed"), (home, port)
    assert net.probe("game", net.private_address("p2"), HOME_SERVICE_PORT).startswith("closed")
    assert net.probe("p1", net.address("p2"), HOME_SERVICE_PORT).startswith("closed")

    seat_s = {n: round(r["joined_at"] - played.started[n], 2) for n, r in played.reports.items()}
    seen_ms = wan_game.seen_by_others_ms(played.reports)
    cut = (played.cut.down_at - 1.0, played.cut.up_at + 3.0)
    steady_ms = wan_game.seen_by_others_ms(played.reports, skip=cut)
    rejoin = lan_game.rejoin_s(played.reports["p1"], played.cut)
    rates = {h: round(b / played.rain_s / 1e3, 1) for h, b in played.rain_bytes.items()}
    doctor_rtt = re.findall(r"round trip(?: to the game:)? (\d+\.\d) ms", played.doctor, re.I)
    print(
        f"\ndoctor at a home: TCP and join round trips (ms) {doctor_rtt}"
        f"\nover the internet: process start -> seat (s) {seat_s}; commit -> World at the other person "
        f"p50 {lan_game.percentile(seen_ms, 50):.0f} ms, p99 {lan_game.percentile(seen_ms, 99):.0f} ms "
        f"({len(seen_ms)} parts; away from the cut p50 {lan_game.percentile(steady_ms, 50):.0f} ms, "
        f"p99 {lan_game.percentile(steady_ms, 99):.0f} ms, {len(steady_ms)} parts); {played.tls[0]}; received during the {played.rain_s:.0f} s rain (kB/s) {rates}; "
        f"p1 cut {played.cut.up_at - played.cut.down_at:.1f} s, command link back {rejoin} s after; "
        f"links {played.links}; {lan_game.env_report()}"
    )
