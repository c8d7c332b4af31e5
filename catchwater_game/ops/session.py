"""What ``catchwater up``, ``catchwater demo`` and ``catchwater replay`` start and watch.

``up`` starts the three nodes (game, sim, viz) with :class:`~catchwater_game.ops.launcher.Launcher`
(and any bots) and runs one game: when it is over it prints the final table and the winner,
stops everything (the viz bridge closes the recording) and leaves the parameters, the journal
and the recording in ``runs/<timestamp>/``; ``--keep`` then starts a new game in a new folder
(the servers start afresh: players join it again). ``demo`` adds two bots, one of which calls
the rain, shows the game's progress while it runs, stops everything once there is a
winner or a draw (or the time limit passes), prints the final scores and
leaves the recording (``game.rrd``, viz ``--save``) and the journal
(``journal.sqlite``, game parameter ``journal_path``) in ``runs/<timestamp>/``.
``replay`` runs the game node on a recorded journal (parameter
``replay_journal``) with the simulation and viz, to the same end.

Every node gets the same parameters file (``--ros-args --params-file``): a
ROS 2 parameters file is keyed by node name, so one file can hold the
``game``, ``sim`` and ``viz`` sections.
"""

from __future__ import annotations

import argparse
import os
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

from catchwater_game.ops.launcher import (
    Launcher,
    ProcessSpec,
    discovery_server_spec,
    entry_point,
    ros_args,
    starts_discovery_server,
)
from catchwater_game.ops.params import demo_params_file, merged_params, write_params
from catchwater_game.ops.watcher import Watcher, watch
from catchwater_game.players.bots import STRATEGIES
from catchwater_msgs_py import topics, wan
from catchwater_trust import signing
from viz import rrd_files, view_flags

#: A game must end within this many seconds of wall time, or the demo gives up.
DEFAULT_TIME_LIMIT_S = 300.0
#: Seconds the bots and the watcher wait for the game server to come up.
SERVER_TIMEOUT_S = 60.0
DEFAULT_RUNS_DIR = Path("runs")
DEFAULT_STRATEGIES = ("greedy", "random")
#: The first bot asks for rain after this many parts (a few catchers stand when it starts).
DEFAULT_RAIN_AFTER = 10
#: What `up --web` says after the game: it keeps the viewer up (and the idle nodes) for the spectators.
LINGER_NOTE = "the game is over; the web viewer keeps showing it until Ctrl-C"
RECORDING_NAME = "game.rrd"
#: The bag of every topic (``catchwater record``) beside the recording.
BAG_NAME = "bag"
JOURNAL_NAME = "journal.sqlite"
PARAMS_NAME = "params.yaml"
#: Seconds a demo bot waits on its turn before placing, so that a person can follow the game.
DEFAULT_THINK_S = 0.5
#: Parts each demo bot builds: enough for a few catchers with their pipes, few enough that the simulation
#: (which rebuilds its walls on every new world) spends the rain simulating water, not rebuilding.
DEFAULT_MAX_PARTS = 20
SIM_STATE_NAME = "sim-state.json"
#: The internet gateway's name in the launch (``up --wan``).
WAN_GATEWAY_NAME = "wan"
#: The rain time each world revision took effect at (the sim's ``revision_log``): a replay's schedule.
REVISIONS_NAME = "revisions.jsonl"
#: Runs started within one second get numbered folders, up to this many.
MAX_SAME_SECOND_RUNS = 100
#: Exit status when the game reached no result within the time limit.
EXIT_TIMED_OUT = 3


def add_launch_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--params", type=Path, default=None, help="ROS 2 parameters YAML for the nodes (game, sim, viz)")
    p.add_argument("--no-viz", action="store_true", help="do not start the viz bridge")
    p.add_argument("--save", type=Path, default=None, help="viz: record to this .rrd")
    p.add_argument("--web", action="store_true", help="viz: serve the web viewer on loopback")
    p.add_argument("--spawn", action="store_true", help="viz: open the native Rerun viewer")
    p.add_argument("--connect", default=None, metavar="URL", help="viz: stream to a running Rerun server")


def add_demo_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--runs-dir", type=Path, default=DEFAULT_RUNS_DIR, help="where runs/<timestamp>/ is made")
    p.add_argument("--time-limit", type=float, default=DEFAULT_TIME_LIMIT_S, help="seconds before giving up")
    p.add_argument(
        "--strategies",
        nargs=2,
        default=list(DEFAULT_STRATEGIES),
        choices=sorted(STRATEGIES),
        metavar=("FIRST", "SECOND"),
        help=f"the two bots' strategies, of {sorted(STRATEGIES)} (the first calls the rain)",
    )
    p.add_argument(
        "--rain-after", type=int, default=DEFAULT_RAIN_AFTER, help="the first bot calls the rain after N parts"
    )
    p.add_argument("--seed", type=int, default=1, help="seed of the bots' choices")
    p.add_argument("--think", type=float, default=DEFAULT_THINK_S, help="seconds each bot waits before placing")
    p.add_argument("--max-parts", type=int, default=DEFAULT_MAX_PARTS, help="parts each bot builds, then it waits")
    p.add_argument("--headless", action="store_true", help="never open the viewer, even with a display")
    p.add_argument("--build-in-rain", action="store_true", help="the bots go on building while it rains")


def _viz_flags(args) -> list[str]:
    """The viz node's output flags from the launch's arguments."""
    flags: list[str] = []
    if args.save is not None:
        flags += ["--save", str(args.save)]
    if args.web:
        flags.append("--web")
    if args.spawn:
        flags.append("--spawn")
    if args.connect:
        flags += ["--connect", args.connect]
    return flags


def node_specs(args, params: Path) -> list[ProcessSpec]:
    """game, sim and (unless --no-viz) viz, all with the same parameters file."""
    host = ["--multi-host"] if args.multi_host else []
    game = entry_point("catchwater-game", "catchwater_game.server.node", *host, *ros_args(params))
    sim = entry_point("catchwater-sim", "catchwater_sim.node", *host, *ros_args(params))
    # A crashed node comes back and picks up its state (journal, state file); the viewer bridge reopens
    # its recording, and a game goes on without it if it keeps failing (it only shows the game).
    specs = [
        ProcessSpec(topics.GAME_NODE, game, restart=True, spare=True),
        ProcessSpec(topics.SIM_NODE, sim, restart=True, spare=True),
    ]
    if not args.no_viz:
        viz = [*_viz_flags(args), *host, *ros_args(params)]
        viz_argv = entry_point("catchwater-viz", "viz.node", *viz)
        specs.append(ProcessSpec(topics.VIZ_NODE, viz_argv, restart=True, optional=True, spare=True, stop_stage=1))
    return specs


@dataclass(frozen=True)
class BotOptions:
    """How one bot of a launch plays."""

    name: str
    strategy: str
    seed: int
    think_s: float = 0.0
    rain_after: int | None = None
    max_parts: int | None = None
    build_in_rain: bool = False
    #: The game goes on if this bot cannot sit down or dies (``up``'s bots; the demo needs both of its own).
    optional: bool = False


def wan_gateway_spec(port: int, public_address: str | None) -> ProcessSpec:
    """The internet gateway (catchwater_game/ops/wan_gateway.py) on TCP ``port``: started again when it dies,
    and stopped with the listeners, after the game and the simulation, so their last words go out too."""
    overrides = {"port": port, **({"public_address": public_address} if public_address else {})}
    argv = entry_point("catchwater-wan-gateway", "catchwater_game.ops.wan_gateway", *ros_args(None, **overrides))
    return ProcessSpec(WAN_GATEWAY_NAME, argv, restart=True, stop_stage=1)


def bot_spec(bot: BotOptions, state_dir: Path, multi_host: bool) -> ProcessSpec:
    """``catchwater bot ...`` as a child that may finish (it exits 0 when the game is over)."""
    argv = ["bot", "--name", bot.name, "--strategy", bot.strategy, "--seed", str(bot.seed)]
    argv += ["--state-dir", str(state_dir), "--join-timeout", str(SERVER_TIMEOUT_S), "--think", str(bot.think_s)]
    if bot.rain_after is not None:
        argv += ["--rain-after", str(bot.rain_after)]
    if bot.max_parts is not None:
        argv += ["--max-parts", str(bot.max_parts)]
    if not bot.build_in_rain:
        argv.append("--no-build-in-rain")
    if multi_host:
        argv.append("--multi-host")
    argv = entry_point("catchwater", "catchwater_game.ops.cli", *argv)
    return ProcessSpec(bot.name, argv, may_exit=True, optional=bot.optional, restart=True)


def _launcher(args) -> Launcher:
    """The launch's Launcher; first in it, with ``--discovery-server`` alone, the discovery server the
    others (and other hosts) use, so it is stopped last."""
    launcher = Launcher(multi_host=args.multi_host)
    launcher.warn_of_strays()
    if starts_discovery_server(args):
        launcher.start(discovery_server_spec(args.discovery_port))
        launcher.say(
            "discovery",
            f"other hosts join with --discovery-server THIS_HOST:{args.discovery_port} (this host's addresses: "
            "catchwater doctor)",
        )
    return launcher


def _signing_keys(launcher: Launcher, label: str) -> None:
    """Create the game's and the sim's signing keys before anything starts, so every receiver finds them."""
    folder = signing.ensure_keys()
    launcher.say(label, f"signing keys: {folder} (other hosts need game.pub and sim.pub: docs/security.md)")


def recorder_spec(output: Path, multi_host: bool) -> ProcessSpec:
    """``catchwater record --output OUTPUT``: every topic into a bag; started first, so stopped last."""
    argv = ["record", "--output", str(output), *(["--multi-host"] if multi_host else [])]
    return ProcessSpec("record", entry_point("catchwater", "catchwater_game.ops.cli", *argv), stop_stage=1)


def _new_bag_dir(parent: Path) -> Path:
    """``parent/bag``, or ``bag-2``, ``bag-3``, ... when an earlier bag is there."""
    for n in range(1, MAX_SAME_SECOND_RUNS + 1):
        candidate = parent / (BAG_NAME if n == 1 else f"{BAG_NAME}-{n}")
        if not candidate.exists():
            return candidate
    raise SystemExit(f"catchwater: {parent} already holds {MAX_SAME_SECOND_RUNS} bags")


def up(args) -> int:
    """Start game, sim and viz (and any --bot NAME:STRATEGY) and run one game to its end (see the module
    docstring); with ``--keep``, start the next game in a new run folder after each one that ended."""
    bots = []
    for index, entry in enumerate(args.bot):
        name, _, strategy = entry.partition(":")
        if strategy not in STRATEGIES:
            raise SystemExit(f"catchwater: --bot {entry!r}: the strategy must be one of {sorted(STRATEGIES)}")
        rain_after = getattr(args, "bot_rain_after", None)
        think = getattr(args, "bot_think", DEFAULT_THINK_S)
        bots.append(BotOptions(name, strategy, index, think, rain_after, build_in_rain=False, optional=True))
    save, games = args.save, 0
    while True:
        games += 1
        run_dir = _new_run_dir(args.runs_dir)
        args.save = _nth_recording(save, games) if save is not None else run_dir / RECORDING_NAME
        status, launcher, over = _up_game(args, bots, run_dir)
        finish_recording(launcher, "up", Path(args.save))
        files = (run_dir / PARAMS_NAME, run_dir / JOURNAL_NAME, Path(args.save))
        written = [p.name if p.parent == run_dir else str(p) for p in files if p.exists()]
        launcher.say("up", f"the game's files are in {run_dir}/: {', '.join(written)}")
        if not over:
            return status
        if Path(args.save).exists():  # none with --no-viz
            launcher.say("up", f"open the recording: catchwater view {args.save}")
        if not getattr(args, "keep", False) or status != 0:
            return status
        launcher.say("up", "--keep: a new game starts; players join it again with `catchwater play --name NAME`")


def _nth_recording(save: Path, n: int) -> Path:
    """``--save X.rrd`` for game ``n`` of a ``--keep`` session: X.rrd, then X-2.rrd, ..."""
    return save if n == 1 else save.with_name(f"{save.stem}-{n}{save.suffix}")


def _up_game(args, bots: list[BotOptions], run_dir: Path) -> tuple[int, Launcher, bool]:
    """One game of ``up`` into ``run_dir``: the exit status, the launcher, and whether the game ended."""
    game = {"journal_path": str((run_dir / JOURNAL_NAME).resolve())}
    sim = {"state_file": str((run_dir / SIM_STATE_NAME).resolve())}
    # One recording id per game: a viz bridge restarted after a crash adds to the same recording.
    viz = {"recording_id": f"catchwater-{run_dir.name}"}
    merged = merged_params(args.params, {topics.GAME_NODE: game, topics.SIM_NODE: sim, topics.VIZ_NODE: viz})
    rules = merged[topics.GAME_NODE]["ros__parameters"]
    expected = len(bots) + max(0, getattr(args, "players", 0))
    seats = int(rules.get("max_players", expected))
    if expected > seats:
        raise SystemExit(f"catchwater: {expected} players expected but the table has {seats} seats (max_players)")
    # The all-ready start waits for everyone this launch expects; the start delay still starts a game
    # whose bot could not sit down.
    rules["expected_players"] = max(int(rules.get("expected_players", 0)), expected)
    # Room in the live server's buffer for every seat's board (a late spectator gets the whole board).
    viz_params = merged[topics.VIZ_NODE]["ros__parameters"]
    viz_params.setdefault("server_memory_limit", view_flags.server_memory_limit(seats))
    params = write_params(merged, run_dir / PARAMS_NAME)
    launcher = _launcher(args)
    _signing_keys(launcher, "up")
    launcher.say("up", f"this game's parameters, journal and recording go to {run_dir}/")
    if getattr(args, "record", False):
        # Beside the .rrd (in the run folder unless --save put it elsewhere).
        bag_dir = _new_bag_dir(Path(args.save).parent if args.save else run_dir)
        launcher.say("up", f"recording every topic to {bag_dir}/")
        launcher.start(recorder_spec(bag_dir, args.multi_host))
    specs = [*node_specs(args, params), *(bot_spec(bot, run_dir / "state", args.multi_host) for bot in bots)]
    if getattr(args, "wan", None) is not None:
        specs.append(wan_gateway_spec(args.wan, args.wan_address))
        where = args.wan_address or "THIS_HOST"
        launcher.say(
            "wan", f"players join over the internet with --wan {where}:{args.wan} (forward TCP port {args.wan})"
        )
        # The gateway makes the certificate there on its first start (catchwater_trust/wan_tls.py).
        need = f"{wan.TLS_CERTIFICATE_NAME}, game.pub, sim.pub and game-x25519.pub"
        launcher.say("wan", f"each needs {need} from {signing.key_dir()}/")
    watcher = Watcher("up")
    launcher.on_stop(watcher.close)
    try:
        for spec in specs:
            launcher.start(spec)
        lingers = bool(getattr(args, "web", False)) and not getattr(args, "keep", False)
        told = []

        def until() -> bool:
            if not watcher.over():
                return False
            watcher.deciding_scores()  # let the report that decided it arrive while the simulation still runs
            if not lingers:
                return watcher.settled()  # and reach the viz bridge and the recorder too
            if not told:  # a spectator in the browser still sees the end: the viewer stays up
                told.append(True)
                for line in watcher.final_table(wait_s=0.0):
                    launcher.say("up", line)
                launcher.say("up", LINGER_NOTE)
            return False

        status = launcher.run(until=until)
        over = watcher.over()
        if over and not told:
            for line in watcher.final_table(wait_s=0.0):
                launcher.say("up", line)
        return status, launcher, over
    finally:
        watcher.close()


def _play(launcher: Launcher, specs, time_limit_s: float, label: str) -> int:
    """Start ``specs`` in order, watch the game to its end and print the final table; the exit status."""
    watcher = Watcher()
    launcher.on_stop(watcher.close)
    try:
        for spec in specs:
            launcher.start(spec)
        return _finish(launcher, watcher, watch(launcher, watcher, time_limit_s, label), time_limit_s, label)
    finally:
        watcher.close()


def _finish(launcher: Launcher, watcher: Watcher, status: int, time_limit_s: float, label: str) -> int:
    """Print the final table if the game ended; the demo's exit status."""
    if watcher.over():
        for line in watcher.final_table(wait_s=0.0):
            launcher.say(label, line)
        return status
    if status == 0 and not launcher.interrupted:
        launcher.say(label, f"error: no winner or draw within {time_limit_s:.0f} s")
        return EXIT_TIMED_OUT
    return status


def finish_recording(launcher: Launcher, label: str, recording: Path) -> None:
    """Finish the compaction of ``recording`` if the viz bridge was stopped in the middle of it: a long game's
    compaction can outlast the launcher's stop grace (viz.rrd_files.recover_file)."""
    note = rrd_files.recover_file(recording)
    if note:
        launcher.say(label, note)


def _new_run_dir(runs: Path, suffix: str = "") -> Path:
    """``runs/<timestamp><suffix>/``, made now (a second one within the same second gets ``-2``, ...)."""
    stem = datetime.now().strftime("%Y%m%d-%H%M%S") + suffix
    for attempt in range(1, MAX_SAME_SECOND_RUNS + 1):
        run_dir = runs / (stem if attempt == 1 else f"{stem}-{attempt}")
        try:
            run_dir.mkdir(parents=True)
            return run_dir
        except FileExistsError:
            continue
    raise SystemExit(f"catchwater: {runs} already holds {MAX_SAME_SECOND_RUNS} runs named {stem}")


def demo(args) -> int:
    """Two bots play a whole recorded game (see the module docstring)."""
    run_dir = _new_run_dir(args.runs_dir)
    recording, journal = run_dir / RECORDING_NAME, run_dir / JOURNAL_NAME
    game = {"journal_path": str(journal.resolve())}
    sim = {
        "state_file": str((run_dir / SIM_STATE_NAME).resolve()),
        "revision_log": str((run_dir / REVISIONS_NAME).resolve()),
    }
    user = args.params if args.params is not None else demo_params_file()
    params = write_params(merged_params(user, {topics.GAME_NODE: game, topics.SIM_NODE: sim}), run_dir / PARAMS_NAME)
    args.save = recording = args.save or recording
    if os.environ.get("DISPLAY") and not args.headless:
        args.spawn = True
    first, second = args.strategies
    in_rain = getattr(args, "build_in_rain", False)
    bots = [
        BotOptions(f"{first}-1", first, args.seed + 1, args.think, args.rain_after, args.max_parts, in_rain),
        BotOptions(f"{second}-2", second, args.seed + 2, args.think, max_parts=args.max_parts, build_in_rain=in_rain),
    ]
    label = "demo"
    launcher = _launcher(args)
    _signing_keys(launcher, label)
    launcher.say(label, f"recording to {run_dir}/")
    bag_dir = run_dir / BAG_NAME
    specs = [
        recorder_spec(bag_dir, args.multi_host),
        *node_specs(args, params),
        *(bot_spec(bot, run_dir / "state", args.multi_host) for bot in bots),
    ]
    status = _play(launcher, specs, args.time_limit, label)
    finish_recording(launcher, label, recording)
    for path in (recording, journal, bag_dir):
        launcher.say(label, f"{'wrote' if path.exists() else 'MISSING'} {path}")
    launcher.say(label, f"open the recording: catchwater view {recording}")
    launcher.say(label, f"or in a browser:    catchwater view {recording} --web")
    launcher.say(label, f"the topics (a rosbag2 MCAP bag): catchwater bag play {bag_dir}")
    return status


def replay(args) -> int:
    """Re-run a recorded game from its journal with the simulation and viz, and print its result.

    The parameters are the recorded run's (``params.yaml`` beside the journal) unless ``--params``
    is given. The replayed game is itself journaled, to ``runs/<timestamp>-replay/`` with its
    recording (or the ``--save`` path), so the two can be compared.
    """
    if not args.journal.is_file():
        raise SystemExit(f"catchwater: journal {args.journal} does not exist")
    run_dir = _new_run_dir(args.runs_dir, "-replay")
    if args.save is None:
        args.save = run_dir / RECORDING_NAME
    recorded = args.journal.parent / PARAMS_NAME
    source = args.params if args.params is not None or not recorded.is_file() else recorded
    game = {"replay_journal": str(args.journal.resolve()), "journal_path": str((run_dir / JOURNAL_NAME).resolve())}
    sim = {
        "state_file": str((run_dir / SIM_STATE_NAME).resolve()),
        "revision_log": str((run_dir / REVISIONS_NAME).resolve()),
    }
    schedule = args.journal.parent / REVISIONS_NAME
    # The recorded game's revision switches, so parts placed in its rain land at the same rain time.
    sim["revision_schedule"] = str(schedule.resolve()) if schedule.is_file() else ""
    overrides = {topics.GAME_NODE: game, topics.SIM_NODE: sim}
    params = write_params(merged_params(source, overrides), run_dir / PARAMS_NAME)
    label = "replay"
    launcher = _launcher(args)
    _signing_keys(launcher, label)
    launcher.say(label, f"replaying {args.journal} into {run_dir}/")
    specs = [recorder_spec(run_dir / BAG_NAME, args.multi_host), *node_specs(args, params)]
    status = _play(launcher, specs, args.time_limit, label)
    finish_recording(launcher, label, Path(args.save))
    launcher.say(label, f"open the recording: catchwater view {args.save}")
    return status
