"""A whole reduced game on four hosts (tests/netns_support.py), with faults and clouds: the one scenario that
tests/test_lan_game.py checks and bench/bench_multihost.py measures.

Hosts: ``game`` runs the game server and the simulation, ``viz`` the viz bridge (recording to a file), ``p1``
and ``p2`` one greedy bot each (tests/peers/lan_bot.py, which writes down every answer it got and when).
Discovery modes, each by the flags every Catchwater process takes: ``multicast`` (``--multi-host``),
``static_peers`` (multicast blocked, ``--peers`` with every host's address) and ``discovery_server``
(multicast blocked, the discovery server ``catchwater up --discovery-server`` would start, on the game
host; ``--discovery-server`` with its address everywhere). Every host's kernel allows the 4 MiB socket
buffers the multi-host profile asks (the sysctl its warning names).

Faults: once p1 has placed a part its link goes down for 5 s (building); once it has placed again after
that and the rain has started, p2's link goes down for 12 s (raining: the simulation takes the parts p1
places meanwhile); then the game must go on with both. Both outages outlast the multi-host profile's
4 s DDS lease. While a bot is away the other plays alone (the away rule passes the missing player's
turns at once), so with faults the bots take more parts and think longer, the rain lasts longer than
p2's outage (the simulation is never faster than real time) and no early win can end the game first.

Clouds: during the rain a source on the game host publishes 30 Hz clouds of 10 000 points shaped like the
particles (the real simulation does not reach that on two shared cores), and a sink on the viz host counts
those and the simulation's own particle clouds by header stamp.
"""

from __future__ import annotations

import json
import math
import os
import sqlite3
import sys
import time
from collections import defaultdict
from contextlib import closing
from dataclasses import dataclass, field
from pathlib import Path

import netns_support
import viz_recording
from ros_fixtures import python_module, wait_until
from viz_support import stop_viz

from catchwater_game.ops import launcher
from catchwater_game.rules.actions import Command, Join, ScoreReport, action_from_dict
from catchwater_game.rules.config import GameConfig
from catchwater_game.rules.game import Game
from catchwater_msgs_py import topics
from catchwater_msgs_py.codes import CommandKind, Phase
from viz import paths

PEERS = Path(__file__).parent / "peers"
HOSTS = ["game", "viz", "p1", "p2"]
BOTS = ("p1", "p2")
MODES = ("multicast", "static_peers", "discovery_server")
DISCOVERY_PORT = 11811

#: The reduced game: a small world, short rain, few parts; both bots must ask for the rain.
GAME = {
    "size": "[4,4,3]",
    "min_players": 2,
    "max_players": 2,
    "turn_timeout_s": 5.0,
    "rain_rule": "all",
    "rain_duration_s": 8.0,
    "score_wait_s": 90.0,
    "min_delivered_m3": 0.02,
    "rain_intensity_mm_per_h": 10000.0,
}
GAME_WITH_FAULTS = {**GAME, "rain_duration_s": 24.0, "margin": 100.0}
SIM = {"particle_budget": 1500, "threads": 1}
#: Each bot asks for the rain after this many parts and stops building after that many, thinking this long (s).
BOT_PLAN = {"rain_after": 5, "max_parts": 7, "think_s": 0.1}
BOT_PLAN_WITH_FAULTS = {"rain_after": 3, "max_parts": 14, "think_s": 0.5}
FAULTS = (("p1", 5.0), ("p2", 12.0))
#: The clouds of the cloud check: the simulation's particle layout (x, y, z, speed: 16 bytes a point).
CLOUD_TOPIC = f"{topics.NAMESPACE}/cloud_check"
CLOUD_POINTS, CLOUD_RATE_HZ, CLOUD_COUNT = 10_000, 30.0, 240
#: How exactly a Scores ledger must close (m³): float64 sums of volumes below 1 m³ (as in test_sim_node).
LEDGER_TOLERANCE = 1e-9
#: Deadlines, generous for a shared two-core machine.
PLACE_AFTER_FAULT_S = 90.0
GAME_S = 300.0


@dataclass
class Fault:
    host: str
    down_at: float
    up_at: float


@dataclass
class Played:
    mode: str
    journal: Path
    recording: Path
    reports: dict[str, dict] = field(default_factory=dict)
    faults: list[Fault] = field(default_factory=list)
    #: Stamps published by the source, and received on the viz host per topic.
    clouds_sent: list[float] = field(default_factory=list)
    clouds_seen: dict[str, list[float]] = field(default_factory=dict)
    cloud_rate_hz: float = 0.0
    wall_s: float = 0.0


def journal_actions(path: Path) -> list:
    """The game's journal so far, read-only (the game node may be writing it)."""
    if not path.exists():
        return []
    try:
        with closing(sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=5)) as db:
            rows = db.execute("SELECT body FROM actions ORDER BY row").fetchall()
    except sqlite3.OperationalError:
        return []
    return [action_from_dict(json.loads(body)) for (body,) in rows]


def journal_phase(path: Path) -> Phase | None:
    """The game's phase now, by its own rules: the journal (read-only) replayed on a Game of its stored
    config. None before the game has written its config. Whatever started the rain (every player asked, a
    round without a part, the build-turn cap), the replay is in RAINING from then on."""
    if not path.exists():
        return None
    try:
        with closing(sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=5)) as db:
            row = db.execute("SELECT value FROM meta WHERE key = 'config'").fetchone()
    except sqlite3.OperationalError:
        return None
    if row is None:
        return None
    game = Game(GameConfig.from_dict(json.loads(row[0])))
    for action in journal_actions(path):
        game.apply(action)
    return game.phase


def player_ids(actions) -> dict[str, int]:
    """Name → player id: ids are given in join order from 1, and only accepted joins are journaled."""
    return {a.name: i + 1 for i, a in enumerate(a for a in actions if isinstance(a, Join))}


def placements(actions, player: int, after: float = 0.0) -> list[Command]:
    return [
        a
        for a in actions
        if isinstance(a, Command) and a.player == player and a.kind == CommandKind.PLACE and a.now > after
    ]


def final_scores(actions) -> ScoreReport | None:
    reports = [a for a in actions if isinstance(a, ScoreReport)]
    return reports[-1] if reports else None


def mode_flags(lan: netns_support.Lan, mode: str) -> list[str]:
    """The command-line flags every process takes for ``mode`` (the product's own: node_main, env)."""
    if mode == "static_peers":
        return ["--multi-host", "--peers", ",".join(lan.address(h) for h in HOSTS)]
    if mode == "discovery_server":
        return ["--multi-host", "--discovery-server", f"{lan.address('game')}:{DISCOVERY_PORT}"]
    if mode == "multicast":
        return ["--multi-host"]
    raise ValueError(f"unknown discovery mode {mode!r}; choose one of {MODES}")


def _params(values: dict) -> list[str]:
    return [item for k, v in values.items() for item in ("-p", f"{k}:={v}")]


def play(lan, start, base_env: dict[str, str], tmp: Path, mode: str, *, faults: bool, clouds: bool) -> Played:
    """Run one game to its end on ``lan`` (``start(argv, name=, env=)`` starts a process, e.g. the spawn
    fixture); the journal, the recording, the bots' reports and the fault and cloud figures."""
    began = time.time()
    played = Played(mode, tmp / "journal.sqlite", tmp / "game.rrd")
    env, flags = dict(base_env), mode_flags(lan, mode)
    if mode != "multicast":
        lan.block_multicast()
    if mode == "discovery_server":
        server = launcher.discovery_server_spec(DISCOVERY_PORT)  # as `catchwater up --discovery-server` starts it
        start(lan.run_in("game", list(server.argv)), name="discovery-server", env={**env, **server.extra_env})

    def node(host: str, module: str, name: str, *args: str):
        return start(lan.run_in(host, python_module(module, *flags, *args)), name=name, env=env)

    def peer(host: str, script: str, name: str, *args: str):
        return start(lan.run_in(host, [sys.executable, str(PEERS / script), *args, *flags]), name=name, env=env)

    game = GAME_WITH_FAULTS if faults else GAME
    node(
        "game", "catchwater_game.server.node", "game", "--ros-args", *_params({**game, "journal_path": played.journal})
    )
    node("game", "catchwater_sim.node", "sim", "--ros-args", *_params(SIM))
    viz = node("viz", "viz", "viz", "--save", str(played.recording))
    sink = source = None
    sink_report, source_report = tmp / "sink.json", tmp / "source.json"
    if clouds:
        sink = peer("viz", "cloud_sink.py", "cloud-sink", str(sink_report), CLOUD_TOPIC, topics.PARTICLES)
        source = peer("game", "cloud_source.py", "cloud-source", CLOUD_TOPIC, str(CLOUD_POINTS), str(CLOUD_RATE_HZ),
                      str(CLOUD_COUNT), str(source_report))  # fmt: skip
    bots = {}
    plan = BOT_PLAN_WITH_FAULTS if faults else BOT_PLAN
    for seed, name in enumerate(BOTS, start=1):
        bots[name] = peer(name, "lan_bot.py", name, name, str(tmp / "keys"), str(tmp / f"{name}.json"), str(seed),
                          *(str(plan[k]) for k in ("rain_after", "max_parts", "think_s")))  # fmt: skip

    if faults:
        played.faults = _faults(lan, played.journal, bots)
    for name, bot in bots.items():
        assert bot.wait_exit(GAME_S) == 0, f"{name}:\n{bot.output()[-4000:]}"
        played.reports[name] = json.loads((tmp / f"{name}.json").read_text())
    if source is not None:
        assert source.wait_exit(60) == 0, source.output()[-3000:]
        report = json.loads(source_report.read_text())
        played.clouds_sent, played.cloud_rate_hz = report["stamps"], report["rate_hz"]
        try:  # the last clouds may still be on their way: wait for them a little, then count what came
            wait_until(lambda: len(_read_json(sink_report).get(CLOUD_TOPIC, [])) >= CLOUD_COUNT, 5.0, "the clouds")
        except AssertionError:
            pass
        sink.stop()
        played.clouds_seen = _read_json(sink_report)
    stop_viz(viz)  # SIGINT: the bridge closes the recording
    played.wall_s = time.time() - began
    return played


def _read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}


def _faults(lan, journal: Path, bots) -> list[Fault]:
    """p1's link down once it has placed a part; p2's once p1 has placed again and the rain has started."""
    done = []
    for host, down_s in FAULTS:
        after = done[-1].up_at if done else 0.0
        if done:
            wait_until(lambda: raining(journal_actions(journal)), GAME_S, "the rain (both bots asked for it)")
        _wait_placed(journal, host, after, bots[host].log_path)
        down_at = time.time()
        lan.link_down(host)
        time.sleep(down_s)  # the fault's length: a deliberate wait, not a synchronisation
        lan.link_up(host)
        done.append(Fault(host, down_at, time.time()))
        _wait_placed(journal, host, done[-1].up_at, bots[host].log_path)
    return done


def raining(actions) -> bool:
    """Whether every seated bot has asked for the rain (rain_rule ``all``: then it rains)."""
    asked = {a.player for a in actions if isinstance(a, Command) and a.kind == CommandKind.REQUEST_RAIN}
    return len(asked) == len(BOTS)


def _wait_placed(journal: Path, name: str, after: float, log: Path) -> None:
    """Wait until the journal holds a part placed by player ``name`` later than ``after``."""
    player = wait_until(lambda: player_ids(journal_actions(journal)).get(name), PLACE_AFTER_FAULT_S, f"{name} seated")
    wait_until(
        lambda: placements(journal_actions(journal), player, after),
        PLACE_AFTER_FAULT_S,
        f"a part placed by {name} after {after:.1f} (log {log})",
    )


# --- figures -----------------------------------------------------------------


def commit_to_world_ms(report: dict) -> list[float]:
    """For each accepted PLACE: from sending it to the World holding it arriving back on the bot's host, ms."""
    worlds = report["worlds"]
    out = []
    for seq, (accepted, _code, part_id, revision) in report["results"].items():
        sent = report["sent"].get(seq)
        if not accepted or part_id == 0 or sent is None:
            continue
        arrived = [t for rev, t in worlds if rev >= revision and t >= sent]
        if arrived:
            out.append((min(arrived) - sent) * 1e3)
    return out


def rejoin_s(report: dict, fault: Fault) -> float | None:
    """From the link coming back to the bot's client matching the server again (None: it never lost it)."""
    lost = [t for t, up in report["links"] if not up and fault.down_at <= t <= fault.up_at + 1.0]
    back = [t for t, up in report["links"] if up and t >= fault.up_at]
    if not lost:
        return None
    return (min(back) - fault.up_at) if back else float("inf")


def cloud_loss(played: Played) -> tuple[int, int]:
    """(published, received on the viz host) of the source's clouds."""
    sent = set(played.clouds_sent)
    return len(sent), len(sent & set(played.clouds_seen.get(CLOUD_TOPIC, [])))


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    if not ordered:
        return float("nan")
    return ordered[min(len(ordered) - 1, int(round(q / 100 * (len(ordered) - 1))))]


def env_report() -> str:
    return f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}"


def check_recording(recording: Path, game, actions) -> None:
    """The viz host's recording holds the whole game: every part, the decision, the final Scores' ledger."""
    parts = viz_recording.entities(recording, "Mesh3D:vertex_positions", f"{paths.PARTS}/**")
    placed = {paths.part(pid) for pid in game.world.parts}
    assert placed <= parts, f"parts missing from the recording: {sorted(placed - parts)}"
    events = viz_recording.texts(recording)
    assert sum(" placed " in line for line in events) >= len(game.world.parts), events
    # The decision: the game panel's text tells the result line (the event log only "NAME wins").
    panel = viz_recording.panel_texts(recording)
    assert any(game.result in text for text in panel), (game.result, panel[-1:])

    ledger: dict[float, dict[str, float]] = defaultdict(dict)
    for row in viz_recording.rows(recording, "Scalars:scalars", f"{paths.SIM_WATER}/**"):
        ledger[row.sim_time][row.entity.rsplit("/", 1)[1]] = float(row.value[0])
    complete = {t: terms for t, terms in ledger.items() if len(terms) == len(paths.WATER_SERIES)}
    assert complete, "no Scores in the recording"
    for t, terms in complete.items():
        rest = math.fsum(terms[k] for k in paths.LEDGER_TERMS if k != "fallen")
        assert abs(terms["fallen"] - rest) < LEDGER_TOLERANCE, (t, terms)
        assert abs(terms["lost"] - math.fsum(terms[k] for k in paths.LOSS_CAUSES)) < LEDGER_TOLERANCE, (t, terms)
    final = final_scores(actions)
    decided = min(complete, key=lambda t: abs(t - final.sim_time))
    assert abs(decided - final.sim_time) < 1e-6 and math.isclose(complete[decided]["delivered"], final.delivered)


def check_accepted(actions, reports: dict[str, dict], ids: dict[str, int], result: str) -> None:
    """No accepted command lost: what the game journaled for each reporting player is what it saw accepted."""
    for name, report in reports.items():
        assert report["player"] == ids[name] and report["result"] == result
        journaled = {a.seq for a in actions if isinstance(a, Command) and a.player == ids[name]}
        seen = {int(seq) for seq, (accepted, *_rest) in report["results"].items() if accepted}
        assert journaled == seen, f"{name}: journaled only {journaled - seen}, seen only {seen - journaled}"
