"""ROS messages out of the game: the rules' state → World, GameState, RainControl, Cursors, CommandResult.

Pure conversions (no node, no clock): the game node stamps, signs and publishes what these build. A
state message is built whole and compared with the last one sent, so what counts as "changed" is the
message itself, not a key kept beside it.
"""

from __future__ import annotations

from catchwater_msgs.msg import (
    CommandResult,
    Cursor,
    Cursors,
    GameEvent,
    GameState,
    Link,
    Part,
    Player,
    RainControl,
    World,
    Zone,
)

from catchwater_game.rules.game import Game
from catchwater_model import orientation
from catchwater_model.world import PlacedPart
from catchwater_model.world import Zone as GroundZone
from catchwater_msgs_py import stamps
from catchwater_msgs_py.codes import NO_SEAT, Phase, ResultCode
from catchwater_msgs_py.convert import quaternion_msg

#: The zone a player without ground (a spectator) is shown with.
NO_ZONE = GroundZone(0, (0, 0), (0, 0))


def seat(value: int | None) -> int:
    """A seat as the messages carry it: spectators (no seat) show ``Player.NO_SEAT``."""
    return NO_SEAT if value is None else value


def zone(z: GroundZone | None) -> Zone:
    z = NO_ZONE if z is None else z
    return Zone(owner=z.owner, min_cell=list(z.min_cell), max_cell=list(z.max_cell))


def _links(links) -> list[Link]:
    return [Link(part_a=a, connector_a=ca, part_b=b, connector_b=cb) for a, ca, b, cb in links]


def part(p: PlacedPart) -> Part:
    return Part(
        id=p.id,
        type=p.type.code,
        cell=list(p.cell),
        orientation=p.orientation,
        rotation=quaternion_msg(orientation.quaternion(p.orientation)),
        owner=p.owner,
    )


def world_of(revision: int, size, cell_size: float, parts, links, zones) -> World:
    """The World of one revision's placed parts, links and ground zones (unstamped), parts in id order."""
    msg = World(revision=revision, size=list(size), cell_size=cell_size)
    msg.parts = [part(p) for p in sorted(parts, key=lambda p: p.id)]
    msg.links = _links(links)
    msg.zones = [zone(z) for z in zones]
    return msg


def world(game: Game, size, cell_size: float) -> World:
    """The World of ``game``'s current revision (unstamped). Its zones are the ground's division once building
    has started; in the lobby the division changes with every join, and a simulation scoring on it would
    publish fair shares of zones that are not the game's, so the lobby's World has none."""
    zones = world_zones(game)
    return world_of(game.world_revision, size, cell_size, game.world.parts.values(), game.world.links(), zones)


def world_zones(game: Game) -> list:
    """The zones World carries: the seated players' once building has started, none in the lobby."""
    return [] if game.phase is Phase.LOBBY else game.zones()


def game_state(game: Game) -> GameState:
    """The GameState of ``game`` (unstamped): every field the clients read, the turn deadline included."""
    msg = GameState(
        phase=int(game.phase),
        players=[
            Player(
                id=p.id,
                name=p.name,
                seat=seat(p.seat),
                zone=zone(p.zone),
                active=p.active,
                undos=p.undos,
                ready=p.ready,
            )
            for p in game.players
        ],
        seat_order=list(game.seat_order),
        current_player=game.current_player,
        turn=game.turn,
        raining=game.raining,
        winner=game.winner,
        draw=game.draw,
        margin=game.margin,
        world_revision=game.world_revision,
        result=game.result,
        decided_sim_time=game.decided_sim_time,
        max_players=game.config.max_players,
        story=[GameEvent(index=t.index, player=t.player, part=t.part, text=t.text) for t in game.story],
    )
    deadline = game.lobby_deadline if game.phase is Phase.LOBBY else game.turn_deadline
    if deadline is not None:
        msg.turn_deadline = stamps.to_time(deadline)
    return msg


def rain(raining: bool, intensity_mm_per_h: float, duration_s: float, seed: int, world_revision: int) -> RainControl:
    """The RainControl for the rain as it stands (unstamped: the stamp names the rain, see the node)."""
    return RainControl(
        raining=raining,
        intensity_mm_per_h=intensity_mm_per_h,
        duration_s=duration_s,
        seed=seed,
        world_revision=world_revision,
    )


def cursors(views) -> Cursors:
    """Every player's ghost, with its legality and the links it would make (unstamped)."""
    return Cursors(
        cursors=[
            Cursor(
                player=v.player,
                part_type=v.part_type,
                cell=list(v.cell),
                orientation=v.orientation,
                mode=int(v.mode),
                legal=v.legal,
                reason=v.reason,
                links=_links(v.links),
            )
            for v in views
        ]
    )


def command_result(cmd, code: ResultCode, reason: str, world_revision: int, part_id: int = 0) -> CommandResult:
    """The answer to command ``cmd`` (unstamped)."""
    return CommandResult(
        player=cmd.player,
        seq=cmd.seq,
        kind=cmd.kind,
        accepted=code == ResultCode.OK,
        code=int(code),
        reason=reason,
        world_revision=world_revision,
        part_id=part_id,
    )
