"""``catchwater``: the umbrella command (play, bot, up, demo, replay, record, bag, view, doctor, gallery).

Each subcommand is a thin shell: argument parsing here, the work in
:mod:`~catchwater_game.players.keyboard`, :mod:`~catchwater_game.players.bots`,
:mod:`~catchwater_game.ops.launcher` and :mod:`~catchwater_game.ops.session`. Every
subcommand that talks ROS sets the project's environment
(:func:`catchwater_msgs_py.env.apply`) before anything initialises rclpy.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import sys
from pathlib import Path

from catchwater_bag import bag, recorder
from catchwater_bag import player as bag_player
from catchwater_bag.bag import BagError, find_mcap
from catchwater_game.ops import doctor, session
from catchwater_game.ops.launcher import START_DISCOVERY_SERVER, run_foreground
from catchwater_game.players import bots, keyboard
from catchwater_game.players.client import ClientError, GameClient, JoinRefused
from catchwater_msgs_py import env as cw_env
from catchwater_msgs_py import wan as cw_wan
from catchwater_msgs_py.codes import JoinCode
from viz import view_flags

#: Exit statuses (besides 0 = done and the launcher's EXIT_CHILD_DIED = 1).
EXIT_REFUSED = 2
EXIT_INTERRUPTED = 130
#: curses reads this before it starts; the default (1 s) makes Esc feel broken.
ESCAPE_DELAY_MS = "25"


def _add_common(p: argparse.ArgumentParser, *, launches: bool = False) -> None:
    """--multi-host and the discovery choices (docs/players.md); ``launches``: the command can start a server."""
    p.add_argument("--multi-host", action="store_true", help="discover peers on the network, not only this machine")
    p.add_argument(
        "--peers",
        metavar="HOST,HOST,...",
        default=None,
        help="find the other hosts at these addresses, without multicast (implies --multi-host)",
    )
    if launches:
        p.add_argument(
            "--discovery-server",
            nargs="?",
            const=START_DISCOVERY_SERVER,
            default=None,
            metavar="HOST[:PORT]",
            help="alone: start a Fast DDS discovery server beside the game and use it; with HOST[:PORT]: use that "
            "server (implies --multi-host)",
        )
        p.add_argument(
            "--discovery-port",
            type=int,
            default=cw_env.DEFAULT_DISCOVERY_SERVER_PORT,
            metavar="PORT",
            help="UDP port of the discovery server that --discovery-server alone starts",
        )
        p.add_argument(
            "--wan",
            type=_wan_port,
            default=None,
            metavar="PORT",
            help="also let players in over the internet: a gateway listens on this one TCP port (forward it to "
            "this host); they join with --wan THIS_HOST:PORT (docs/players.md)",
        )
        p.add_argument(
            "--wan-address",
            default=None,
            metavar="IP",
            help="with --wan behind a router that forwards the port: the public address players reach",
        )
    else:
        p.add_argument(
            "--discovery-server",
            default=None,
            metavar="HOST[:PORT]",
            help="find the other hosts through the Fast DDS discovery server there (port 11811 unless given; "
            "implies --multi-host)",
        )
        p.add_argument(
            "--wan",
            default=None,
            metavar="HOST:PORT",
            help="play over the internet: connect out to the game host's gateway (`catchwater up --wan PORT` there)",
        )


def _wan_port(text: str) -> int:
    try:
        return cw_wan.parse_port(text)
    except cw_wan.WanAddressError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _apply_environment(parser: argparse.ArgumentParser, args) -> None:
    """The project's ROS 2 environment from the flags; a bad address is a usage error that changes nothing."""
    server = getattr(args, "discovery_server", None)
    if server == START_DISCOVERY_SERVER:
        if not 1 <= args.discovery_port <= 65535:
            parser.error(f"--discovery-port {args.discovery_port} is outside 1-65535")
        server = f"{cw_env.LOCAL_SERVER_ADDRESS}:{args.discovery_port}"
    # A launch's --wan is the port its gateway listens on (its own nodes stay as they are); anyone else's
    # is the gateway to connect to.
    launches = hasattr(args, "wan_address")
    remote = None if launches else getattr(args, "wan", None)
    if launches and args.wan_address is not None and args.wan is None:
        parser.error("--wan-address needs --wan PORT")
    try:
        # None, not False: then CATCHWATER_DDS_PROFILE=multihost in the environment is honoured too.
        cw_env.apply(
            multi_host=True if getattr(args, "multi_host", False) else None,
            peers=getattr(args, "peers", None),
            discovery_server=server,
            wan=remote,
        )
    except cw_env.AddressError as exc:
        parser.error(str(exc))
    if server is not None or getattr(args, "peers", None) is not None:
        args.multi_host = True  # what the launchers pass on to their children


def _add_player(p: argparse.ArgumentParser) -> None:
    p.add_argument("--name", required=True, help="player name: 1-32 letters, digits, '_' or '-'")
    p.add_argument(
        "--state-dir", type=Path, default=None, help="where player keys are kept (rejoin gets the seat back)"
    )
    _add_common(p)


def _stop_on_signals() -> None:
    """Make SIGINT, SIGTERM and SIGHUP (a closed terminal) raise KeyboardInterrupt, so the player leaves its
    loop and closes cleanly.

    Set explicitly because a process started in the background by a shell inherits SIGINT ignored, and
    the client's private rclpy context installs no handler of its own.
    """

    def interrupt(signum, _frame):
        raise KeyboardInterrupt(signal.Signals(signum).name)

    signal.signal(signal.SIGINT, interrupt)
    signal.signal(signal.SIGTERM, interrupt)
    signal.signal(signal.SIGHUP, interrupt)


def _close_quietly(client) -> None:
    """Close the client; a second stop signal while it closes must not turn a clean exit into a traceback."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    client.close()


def _join(client, timeout: float, command: str):
    """The seat, or None after saying on stderr why the server refused or did not answer."""
    try:
        return client.join(timeout)
    except ClientError as exc:
        print(f"catchwater {command}: {exc}", file=sys.stderr)
        late = isinstance(exc, JoinRefused) and exc.code in (JoinCode.GAME_STARTED, JoinCode.TABLE_FULL)
        if late and command == "play" and not client.spectator:
            print(f"  a spectator's seat is free: catchwater play --name {client.name} --spectator", file=sys.stderr)
        return None


def _cmd_play(args) -> int:
    os.environ.setdefault("ESCDELAY", ESCAPE_DELAY_MS)
    _stop_on_signals()
    client = GameClient(args.name, spectator=args.spectator, state_dir=args.state_dir)
    try:
        seat = _join(client, args.join_timeout, "play")
        if seat is None:
            return EXIT_REFUSED
        print(f"joined as player {seat.player_id}, seat {seat.seat}")
        log = _stderr_to_log(client.keys.directory / "logs" / f"play-{args.name}.log")
        keyboard.play(client)
        print(f"left the game; the client's diagnostics are in {log}")
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    finally:
        _close_quietly(client)
    return 0


def _stderr_to_log(path: Path) -> Path:
    """Send this process's stderr (DDS and rclpy diagnostics) to ``path``, so it cannot scribble on the UI."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o600)
    os.dup2(fd, sys.stderr.fileno())
    os.close(fd)
    return path


def _cmd_bot(args) -> int:
    def log(line: str) -> None:
        print(f"{args.name}: {line}", flush=True)

    _stop_on_signals()
    client = GameClient(args.name, state_dir=args.state_dir, node_prefix="bot")
    try:
        seat = _join(client, args.join_timeout, "bot")
        if seat is None:
            return EXIT_REFUSED
        log(f"joined as player {seat.player_id}, seat {seat.seat}, zone {seat.zone.min_cell}-{seat.zone.max_cell}")
        rng = random.Random(args.seed)
        strategy = bots.STRATEGIES[args.strategy]
        player = bots.BotPlayer(
            client,
            strategy,
            rng,
            rain_after=args.rain_after,
            think_s=args.think,
            max_parts=args.max_parts,
            build_in_rain=not args.no_build_in_rain,
            log=log,
        )
        final = player.play()
        if final is not None:
            log(f"game over after {player.placed} parts: {final.result}")
    except KeyboardInterrupt:
        return 0
    finally:
        _close_quietly(client)
    return 0


def _cmd_up(args) -> int:
    return session.up(args)


def _cmd_demo(args) -> int:
    return session.demo(args)


def _cmd_replay(args) -> int:
    return session.replay(args)


def _cmd_view(args) -> int:
    target = args.file
    if target.is_dir() or target.suffix == ".mcap":  # a bag: Rerun opens its MCAP file directly
        try:
            target = find_mcap(target)
        except BagError as exc:
            print(f"catchwater view: {exc}", file=sys.stderr)
            return EXIT_REFUSED
    # In its own group, stopped as one with this command: the viewer it starts (rerun --serve-web) too.
    return run_foreground([sys.executable, "-m", "viz", "view", str(target), *view_flags.view_argv(args)])


def _cmd_record(args) -> int:
    argv = [] if args.output is None else ["--output", str(args.output)]
    return recorder.main(argv + (["--multi-host"] if args.multi_host else []))


def _cmd_bag(args) -> int:
    if args.bag_command == "play":
        argv = [str(args.bag), "--rate", str(args.rate), "--start-delay", str(args.start_delay)]
        return bag_player.main(argv + (["--multi-host"] if args.multi_host else []))
    try:
        counts = bag.recover(args.damaged, args.output)
    except bag.BagError as exc:
        print(f"catchwater bag recover: {exc}", file=sys.stderr)
        return EXIT_REFUSED
    print(f"recovered {sum(counts.values())} messages on {len(counts)} topics into {args.output}/")
    return 0


def _cmd_doctor(args) -> int:
    try:
        return doctor.run(args)
    except ValueError as exc:
        print(f"catchwater doctor: {exc}", file=sys.stderr)
        return EXIT_REFUSED


def _cmd_gallery(args) -> int:
    return run_foreground([sys.executable, "-m", "viz.gallery", *args.rest])


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="catchwater", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("play", help="join the game and play from the keyboard (terminal UI)")
    _add_player(p)
    p.add_argument("--spectator", action="store_true", help="watch without a seat")
    p.add_argument("--join-timeout", type=float, default=30.0, help="seconds to wait for the game server")
    p.set_defaults(func=_cmd_play)

    p = sub.add_parser("bot", help="join the game as a scripted player")
    _add_player(p)
    p.add_argument("--strategy", choices=sorted(bots.STRATEGIES), default="greedy")
    p.add_argument("--seed", type=int, default=None, help="seed of the bot's random choices")
    p.add_argument("--rain-after", type=int, default=None, metavar="N", help="ask for rain after placing N parts")
    p.add_argument("--think", type=float, default=0.0, metavar="S", help="seconds to wait on each turn before placing")
    p.add_argument("--max-parts", type=int, default=None, metavar="N", help="stop building after N parts")
    p.add_argument("--no-build-in-rain", action="store_true", help="stop building once it rains")
    p.add_argument("--join-timeout", type=float, default=30.0, help="seconds to wait for the game server")
    p.set_defaults(func=_cmd_bot)

    p = sub.add_parser("up", help="start the game server, simulation and viz bridge")
    session.add_launch_args(p)
    _add_common(p, launches=True)
    p.add_argument("--bot", action="append", default=[], metavar="NAME:STRATEGY", help="also start a bot (repeatable)")
    p.add_argument(
        "--bot-rain-after", type=int, default=None, metavar="N", help="each bot asks for rain after placing N parts"
    )
    p.add_argument(
        "--bot-think",
        type=float,
        default=session.DEFAULT_THINK_S,
        metavar="S",
        help="seconds each bot waits before placing",
    )
    p.add_argument(
        "--players",
        type=int,
        default=0,
        metavar="N",
        help="people expected to sit down besides the bots: building waits for them (or the start delay)",
    )
    p.add_argument(
        "--runs-dir", type=Path, default=session.DEFAULT_RUNS_DIR, help="where runs/<timestamp>/ of each game is made"
    )
    p.add_argument(
        "--keep", action="store_true", help="after a game, start a new one (new run folder) instead of stopping"
    )
    p.add_argument("--record", action="store_true", help="also record every topic to a bag (runs/<time>/bag)")
    p.set_defaults(func=_cmd_up)

    p = sub.add_parser("demo", help="a whole game between two bots, recorded to runs/<timestamp>/")
    session.add_launch_args(p)
    session.add_demo_args(p)
    _add_common(p, launches=True)
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("replay", help="re-run a recorded game from its journal")
    p.add_argument("journal", type=Path, help="journal.sqlite of a finished game")
    session.add_launch_args(p)
    _add_common(p, launches=True)
    p.add_argument("--time-limit", type=float, default=session.DEFAULT_TIME_LIMIT_S, help="seconds before giving up")
    p.add_argument(
        "--runs-dir", type=Path, default=session.DEFAULT_RUNS_DIR, help="where runs/<timestamp>-replay/ is made"
    )
    p.set_defaults(func=_cmd_replay)

    p = sub.add_parser("record", help="record every /catchwater topic to a rosbag2-compatible MCAP bag")
    p.add_argument("--output", type=Path, default=None, help="bag directory to create (default runs/<time>/bag)")
    _add_common(p)
    p.set_defaults(func=_cmd_record)

    p = sub.add_parser("bag", help="play a recorded bag onto the topics, or recover a killed recorder's bag")
    bag_sub = p.add_subparsers(dest="bag_command", required=True)
    q = bag_sub.add_parser("play", help="re-publish a bag with its original timing")
    q.add_argument("bag", type=Path, help="bag directory (or its .mcap file)")
    q.add_argument("--rate", type=float, default=1.0, help="playback speed (2: twice as fast)")
    q.add_argument("--start-delay", type=float, default=1.0, help="seconds for subscribers to match first")
    _add_common(q)
    q = bag_sub.add_parser("recover", help="make a complete bag from the file of a recorder that was killed")
    q.add_argument("damaged", type=Path, help="the killed recorder's bag directory or .mcap file")
    q.add_argument("output", type=Path, help="new bag directory to write")
    p.set_defaults(func=_cmd_bag)

    p = sub.add_parser("view", help="open a recording (.rrd) or a bag in the Rerun viewer")
    p.add_argument("file", type=Path, help="a .rrd recording, or a bag (its folder or its .mcap file)")
    view_flags.add_view_arguments(p, multi_host=False)
    p.set_defaults(func=_cmd_view)

    p = sub.add_parser("doctor", help="what this host sees of the game, and what to do when it sees nothing")
    _add_common(p)
    doctor.add_arguments(p)
    p.set_defaults(func=_cmd_doctor)

    p = sub.add_parser("gallery", help="show every part's geometry (flags go to the gallery)")
    p.set_defaults(func=_cmd_gallery, passes_on=True)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, rest = parser.parse_known_args(argv)
    if rest and not getattr(args, "passes_on", False):
        parser.error(f"unrecognized arguments: {' '.join(rest)}")
    args.rest = rest
    _apply_environment(parser, args)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
