"""A whole game over an emulated internet (tests/wan_net.py): what tests/test_wan_game.py checks and
bench/bench_wan.py measures (there also at the default particle budget).

The game's host is on the public side and runs the real ``catchwater up --wan PORT`` (game, sim and the
internet gateway; its own viz off). Four homes, each behind its own NAT router with no port forwarded, on
a home line of 60 ± 20 ms each way and 1 % loss: ``p1`` and ``p2`` play at a person's pace
(tests/peers/lan_bot.py, which writes down every answer it got), ``p3`` is the product's own bot
(``catchwater bot --wan``), and ``viz`` records the game with ``python -m viz --wan ... --save``. Once p1
has placed a part its line is cut for 10 s; then it must place again from the same seat.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import lan_game
import wan_net
import yaml
from ros_fixtures import python_module, wait_until
from viz_support import stop_viz

from catchwater_game.ops.launcher import entry_point
from catchwater_msgs_py.codes import Phase
from catchwater_msgs_py.key_dir import key_dir
from catchwater_msgs_py.wan import TLS_CERTIFICATE_NAME

HOMES = ["p1", "p2", "p3", "viz"]
PEOPLE = ("p1", "p2")
BOT = "p3"
PORT = 7411
#: The reduced game of the LAN test, for three players; p1's cut comes while it builds.
GAME = {**lan_game.GAME, "size": [6, 4, 3], "min_players": 3, "max_players": 3, "rain_duration_s": 4.0}
SIM = {**lan_game.SIM}
#: (think s, rain after, max parts): people think a second or so before each part. p2 and the bot build on
#: well past p1's cut, so the building (and p1's chance to play again) outlasts it.
PEOPLE_PLAN = {"p1": (1.0, 4, 8), "p2": (0.6, 4, 10)}
CUT_S = 10.0
GAME_S = 360.0


@dataclass
class WanPlayed:
    journal: Path
    recording: Path
    reports: dict[str, dict] = field(default_factory=dict)
    started: dict[str, float] = field(default_factory=dict)
    cut: lan_game.Fault | None = None
    #: Bytes each home's interface received during the rain, and the rain's length (s).
    rain_bytes: dict[str, int] = field(default_factory=dict)
    rain_s: float = 0.0
    links: dict[str, dict] = field(default_factory=dict)
    up_output: str = ""
    doctor: str = ""
    #: TLS handshakes with the port: trusting the game host's certificate, and trusting the usual authorities.
    tls: tuple[str, str] = ("", "")
    listening: dict[str, list[str]] = field(default_factory=dict)


def _params_file(tmp: Path, sim: dict) -> Path:
    path = tmp / "wan-game.yaml"
    path.write_text(yaml.safe_dump({"game": {"ros__parameters": GAME}, "sim": {"ros__parameters": sim}}))
    return path


def play(net: wan_net.Internet, start, env: dict[str, str], tmp: Path, sim: dict | None = None) -> WanPlayed:
    """One game to its end over ``net`` (``start(argv, name=, env=)``, e.g. the spawn fixture); ``sim``: the
    simulation's parameters instead of SIM (the bench's particle budget)."""
    runs = tmp / "runs"
    remote = f"{net.address('game')}:{PORT}"
    up_argv = entry_point("catchwater", "catchwater_game.ops.cli", "up", "--wan", str(PORT), "--no-viz",
                          "--players", "3", "--params", str(_params_file(tmp, sim or SIM)), "--runs-dir", str(runs))  # fmt: skip
    up = start(net.run_in("game", up_argv), name="up", env=env)
    journal = wait_until(lambda: _journal_path(runs), 60, "the run folder")
    played = WanPlayed(journal, tmp / "remote.rrd")
    wait_until(lambda: net.probe("viz", net.address("game"), PORT) == "open", 60, "the gateway's port")
    # The port speaks TLS with the game host's own certificate (the one the players copied), and only that.
    certificate = key_dir() / TLS_CERTIFICATE_NAME
    played.tls = (net.tls_probe("viz", net.address("game"), PORT, certificate),
                  net.tls_probe("viz", net.address("game"), PORT, None))  # fmt: skip
    # From a home, while the players sit down: the port's reach and the game through the gateway.
    doctor = start(net.run_in("viz", python_module("catchwater_game.ops.cli", "doctor", "--wan", remote, "--wait", "60")),
                   name="doctor", env=env)  # fmt: skip
    viz = start(net.run_in("viz", python_module("viz", "--wan", remote, "--save", str(played.recording))), name="viz",
                env=env)  # fmt: skip
    players = {}
    for seed, name in enumerate(PEOPLE, start=1):
        think, rain_after, max_parts = PEOPLE_PLAN[name]
        argv = [sys.executable, str(lan_game.PEERS / "lan_bot.py"), name, str(tmp / "keys"), str(tmp / f"{name}.json"),
                str(seed), str(rain_after), str(max_parts), str(think), "--wan", remote]  # fmt: skip
        played.started[name] = time.time()
        players[name] = start(net.run_in(name, argv), name=name, env=env)
    bot_argv = entry_point("catchwater", "catchwater_game.ops.cli", "bot", "--name", BOT, "--wan", remote,
                           "--state-dir", str(tmp / "keys"), "--think", "0.3", "--rain-after", "3", "--max-parts", "8",
                           "--no-build-in-rain", "--join-timeout", "120")  # fmt: skip
    played.started[BOT] = time.time()
    players[BOT] = start(net.run_in(BOT, bot_argv), name=BOT, env=env)

    assert doctor.wait_exit(120) == 0, doctor.output()
    played.doctor = doctor.output()

    # p1's line cut for 10 s once it has placed a part, while it builds.
    lan_game._wait_placed(played.journal, "p1", 0.0, players["p1"].log_path)
    down_at = time.time()
    net.cut("p1")
    time.sleep(CUT_S)  # the cut's length: a deliberate wait, not a synchronisation
    net.mend("p1")
    played.cut = lan_game.Fault("p1", down_at, time.time())
    lan_game._wait_placed(played.journal, "p1", played.cut.up_at, players["p1"].log_path)

    # Every home's processes are up and playing: what listens at home (nothing of Catchwater's may).
    played.listening = {h: net.listening(h) for h in HOMES}
    wait_until(lambda: _raining(played.journal), GAME_S, "the rain")
    rain_from, before = time.time(), {h: net.received_bytes(h) for h in HOMES}
    wait_until(lambda: _over(played.journal), GAME_S, "the game's end")
    played.rain_s = time.time() - rain_from
    played.rain_bytes = {h: net.received_bytes(h) - before[h] for h in HOMES}

    for name, proc in players.items():
        assert proc.wait_exit(120) == 0, f"{name}:\n{proc.output()[-4000:]}"
    for name in PEOPLE:
        played.reports[name] = lan_game._read_json(tmp / f"{name}.json")
    assert up.wait_exit(120) == 0, up.output()[-6000:]
    played.up_output = up.output()
    stop_viz(viz)  # SIGINT: the bridge closes the recording
    played.links = {h: net.link_counts(h) for h in HOMES}
    return played


def _journal_path(runs: Path) -> Path | None:
    """The run folder's journal path once the folder exists (the game node creates the file a moment later)."""
    folders = sorted(p for p in runs.glob("*") if p.is_dir()) if runs.exists() else []
    return folders[0] / "journal.sqlite" if folders else None


def _raining(journal: Path) -> bool:
    """The rain has started (all three asked, or the rules started it: a round without a part)."""
    return lan_game.journal_phase(journal) in (Phase.RAINING, Phase.OVER)


def _over(journal: Path) -> bool:
    return lan_game.final_scores(lan_game.journal_actions(journal)) is not None


def seen_by_others_ms(reports: dict[str, dict], skip: tuple[float, float] | None = None) -> list[float]:
    """For each accepted PLACE of one person: from sending it to the World holding it arriving at the other
    (``skip``: leave out what was sent in that interval of wall time, e.g. a cut line's)."""
    out = []
    for name, report in reports.items():
        for other, seen in reports.items():
            if other == name:
                continue
            for seq, (accepted, _code, part_id, revision) in report["results"].items():
                sent = report["sent"].get(seq)
                if not accepted or part_id == 0 or sent is None or (skip and skip[0] <= sent <= skip[1]):
                    continue
                arrived = [t for rev, t in seen["worlds"] if rev >= revision and t >= sent]
                if arrived:
                    out.append((min(arrived) - sent) * 1e3)
    return out
