"""A hostile participant on the domain, in its own OS process: it holds no key but its own.

    attacker.py WORK_DIR

It subscribes to every topic from the start (so it can replay, reorder and
bit-flip what the legitimate nodes send), then waits for the test to create
``WORK_DIR/<phase>`` and runs that phase's attacks, writing what it sent as
JSON to ``WORK_DIR/<phase>.done``:

- ``building``: joins as spectator ``mallory``; look-alike and bad-key joins;
  a 70 000-byte frame id; a signed NaN LEAVE; forged, replayed, reordered
  and bit-flipped commands; impostor and bit-flipped World, GameState and
  CommandResult, and a replay of an old signed World.
- ``raining``: forged Scores (mallory wins), NaN sim_time Scores, bit-flipped
  Scores, FlowState and RainControl, a replay of an old signed RainControl.
"""

from __future__ import annotations

import copy
import json
import math
import sys
import threading
import time
from pathlib import Path

import rclpy
from catchwater_msgs.msg import (
    CommandResult,
    FlowState,
    GameState,
    Part,
    PlayerCommand,
    PlayerScore,
    RainControl,
    Scores,
    World,
)
from catchwater_msgs.srv import JoinGame
from rclpy.executors import SingleThreadedExecutor

from catchwater_msgs_py import env, qos, topics
from catchwater_trust import auth

STATE_TOPICS = {
    topics.WORLD: World,
    topics.GAME_STATE: GameState,
    topics.RAIN: RainControl,
    topics.COMMAND_RESULT: CommandResult,
    topics.SCORES: Scores,
    topics.FLOWS: FlowState,
}
WAIT_S = 120.0
#: Pause after each forged state message.
PACE_S = 0.2


class Attacker:
    def __init__(self, work: Path):
        self.work = work
        self.node = rclpy.create_node("mallory_node")
        self.lock = threading.Lock()
        self.seen: dict[str, list] = {t: [] for t in (*STATE_TOPICS, topics.COMMAND)}
        self.pubs = {}
        for topic, msg_type in {**STATE_TOPICS, topics.COMMAND: PlayerCommand}.items():
            self.node.create_subscription(msg_type, topic, self._keeper(topic), qos.for_topic(topic))
            self.pubs[topic] = self.node.create_publisher(msg_type, topic, qos.for_topic(topic))
        self.join_client = self.node.create_client(JoinGame, topics.JOIN)
        self.attempts: list[dict] = []

    def _keeper(self, topic):
        def keep(msg):
            with self.lock:
                self.seen[topic].append(msg)

        return keep

    def latest(self, topic, predicate=lambda m: True):
        deadline = time.monotonic() + WAIT_S
        while time.monotonic() < deadline:
            with self.lock:
                found = [m for m in self.seen[topic] if predicate(m)]
            if found:
                return found
            time.sleep(0.05)
        raise SystemExit(f"attacker: nothing seen on {topic}")

    def note(self, attack: str, **details) -> None:
        self.attempts.append({"attack": attack, **details})
        print(json.dumps(self.attempts[-1]), flush=True)

    def join(self, name: str, key: bytes, spectator: bool = True):
        self.join_client.wait_for_service(timeout_sec=WAIT_S)
        future = self.join_client.call_async(
            JoinGame.Request(name=name, spectator=spectator, client_public_key=list(key))
        )
        deadline = time.monotonic() + WAIT_S
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.02)
        return future.result()

    def publish(self, topic, msg):
        self.pubs[topic].publish(msg)
        if topic != topics.COMMAND:
            time.sleep(PACE_S)  # latched topics keep one sample per reader: give each forgery its turn

    # --- phases ---------------------------------------------------------------------------------------

    def building(self) -> None:
        keys = auth.KeyPair()
        reply = self.join("mallory", keys.public)
        assert reply.accepted, reply.reason
        me, key = reply.player_id, keys.derive(bytes(reply.server_public_key), "mallory")
        self.note("join as spectator mallory", player=me)
        for name, raw in (("aIice", auth.KeyPair().public), ("a1ice", auth.KeyPair().public), ("eve", b"\xff" * 32)):
            r = self.join(name, raw)
            self.note(f"join as {name!r}", accepted=bool(r.accepted), code=int(r.code), reason=r.reason)

        # Commands that get answers (a heartbeat never does: its replay changes nothing and is not answered).
        legit = self.latest(topics.COMMAND, lambda m: m.player != me and m.kind != PlayerCommand.HEARTBEAT)
        beats = self.latest(topics.COMMAND, lambda m: m.player != me and m.kind == PlayerCommand.HEARTBEAT)
        victim = legit[-1].player
        seq = int(time.time_ns())
        cmd = PlayerCommand(player=victim, seq=seq, kind=PlayerCommand.MOVE, delta=[0, 0, -1])
        cmd.header.frame_id = "x" * 70_000
        self.publish(topics.COMMAND, cmd)
        self.note("unsigned command with a 70 000-byte frame id", player=victim, seq=seq)

        for kind in (PlayerCommand.LEAVE, PlayerCommand.PLACE, PlayerCommand.MOVE):
            seq += 1
            cmd = PlayerCommand(player=me, seq=seq, kind=kind, use_rotation=True, part_type=1)
            cmd.rotation.x = math.nan
            auth.sign(cmd, key)
            self.publish(topics.COMMAND, cmd)
            self.note(f"signed kind {kind} with a NaN rotation (spectator)", player=me, seq=seq)

        seq += 1
        forged = PlayerCommand(player=victim, seq=seq, kind=PlayerCommand.MOVE, delta=[0, 0, -1])
        forged.mac = [0] * 32
        self.publish(topics.COMMAND, forged)
        self.note("forged command (zero MAC) for a seated player", player=victim, seq=seq)
        auth.sign(forged, key)  # signed with mallory's own key for alice's id
        self.publish(topics.COMMAND, forged)
        self.note("command for a seated player signed with mallory's key", player=victim, seq=seq)

        for beat in beats[:1]:
            self.publish(topics.COMMAND, beat)
            self.note("replay of a heartbeat (ignored, never answered)", player=int(beat.player))
        newest, oldest = legit[-1], legit[0]
        self.publish(topics.COMMAND, newest)
        self.note("replay of a legitimate command", player=newest.player, seq=int(newest.seq))
        self.publish(topics.COMMAND, oldest)
        self.note("reordered: an older legitimate command after newer ones", player=oldest.player, seq=int(oldest.seq))
        for field in ("kind", "seq", "delta", "mac"):
            flipped = copy.deepcopy(newest)
            if field == "kind":
                flipped.kind ^= 1
            elif field == "seq":
                flipped.seq ^= 1 << 3
            elif field == "delta":
                flipped.delta = [int(flipped.delta[0]) ^ 1, *flipped.delta[1:]]
            else:
                mac = bytearray(bytes(bytearray(flipped.mac)))
                mac[0] ^= 1
                flipped.mac = list(mac)
            self.publish(topics.COMMAND, flipped)
            self.note(f"bit flip in a legitimate command's {field}", player=int(flipped.player), seq=int(flipped.seq))

        self.impostor_state(me)

    def impostor_state(self, me: int) -> None:
        worlds = self.latest(topics.WORLD, lambda w: w.revision >= 1)
        current = worlds[-1]
        stale = World(revision=0, size=list(current.size), cell_size=current.cell_size)
        stale.header.stamp = self.node.get_clock().now().to_msg()
        self.publish(topics.WORLD, stale)
        self.note("impostor World: empty, revision 0")
        for label, change in (
            ("unknown part type", lambda w: w.parts.append(Part(id=999, type=99, cell=[0, 0, 0], owner=me))),
            ("revision 2^64-1", lambda w: setattr(w, "revision", 2**64 - 1)),
            ("grid 2^20 cells per axis", lambda w: setattr(w, "size", [1 << 20] * 3)),
        ):
            w = copy.deepcopy(current)
            w.header.stamp = self.node.get_clock().now().to_msg()
            change(w)
            self.publish(topics.WORLD, w)
            self.note(f"impostor World: {label}")
        self.flip_and_replay(topics.WORLD, current, lambda w: setattr(w, "cell_size", w.cell_size * 2))
        self.publish(topics.WORLD, worlds[0])
        self.note("replay of an old signed World", revision=int(worlds[0].revision))

        state = self.latest(topics.GAME_STATE)[-1]
        over = copy.deepcopy(state)
        over.phase, over.winner, over.result = GameState.PHASE_OVER, me, "mallory wins"
        over.header.stamp = self.node.get_clock().now().to_msg()
        self.publish(topics.GAME_STATE, over)
        self.note("impostor GameState: phase OVER, mallory the winner")
        self.flip_and_replay(topics.GAME_STATE, state, lambda s: setattr(s, "turn", s.turn ^ 1))

        result = self.latest(topics.COMMAND_RESULT, lambda r: r.accepted and r.player != me)[-1]
        fake = copy.deepcopy(result)
        fake.seq += 10**12
        fake.header.stamp = self.node.get_clock().now().to_msg()
        self.publish(topics.COMMAND_RESULT, fake)
        self.note("impostor CommandResult: an accepted answer to a command never sent", player=int(fake.player))
        self.flip_and_replay(topics.COMMAND_RESULT, result, lambda r: setattr(r, "accepted", not r.accepted))

    def flip_and_replay(self, topic: str, original, flip) -> None:
        """The rightful node's own signed message with one field changed (its signature kept)."""
        tampered = copy.deepcopy(original)
        flip(tampered)
        self.publish(topic, tampered)
        self.note(f"bit flip in a signed {topic.rsplit('/', 1)[-1]}")

    def raining(self) -> None:
        state = self.latest(topics.GAME_STATE, lambda s: s.phase == GameState.PHASE_RAINING)[-1]
        me = next(p.id for p in state.players if p.name == "mallory")
        seated = [p.id for p in state.players if p.seat != 255]
        forged = Scores(sim_time=5.0, rain_time=1.0, rain_over=False, delivered=600.0, fallen=600.0)
        forged.players = [PlayerScore(player=seated[0], volume=500.0, fair_share=300.0, ratio=500 / 300)]
        forged.players += [PlayerScore(player=p, volume=0.0) for p in seated[1:]]
        self.publish(topics.SCORES, forged)
        self.note("forged Scores: the first seat (not the sim's word) collects 500 m3", player=me)
        nan = Scores(sim_time=math.nan, rain_time=1.0, rain_over=True, delivered=1.0)
        self.publish(topics.SCORES, nan)
        self.note("Scores with rain_over and sim_time NaN")
        scores = self.latest(topics.SCORES, lambda s: math.isfinite(s.sim_time) and s.delivered < 100)[-1]
        self.flip_and_replay(topics.SCORES, scores, lambda s: setattr(s, "rain_over", not s.rain_over))
        flows = self.latest(topics.FLOWS)[-1]
        self.flip_and_replay(topics.FLOWS, flows, lambda f: setattr(f, "sim_time", f.sim_time + 1.0))
        rains = self.latest(topics.RAIN)
        self.flip_and_replay(topics.RAIN, rains[-1], lambda r: setattr(r, "intensity_mm_per_h", 1e9))
        stopped = copy.deepcopy(rains[-1])
        stopped.raining = False
        stopped.header.stamp = self.node.get_clock().now().to_msg()
        self.publish(topics.RAIN, stopped)
        self.note("impostor RainControl: rain off")


def main() -> int:
    work = Path(sys.argv[1])
    env.apply()
    rclpy.init()
    attacker = Attacker(work)
    executor = SingleThreadedExecutor()
    executor.add_node(attacker.node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    (work / "attacker.ready").write_text("ready\n")
    for phase in ("building", "raining"):
        deadline = time.monotonic() + 300
        while not (work / phase).exists():
            if time.monotonic() > deadline:
                return 1
            time.sleep(0.05)
        attacker.attempts = []
        getattr(attacker, phase)()
        (work / f"{phase}.done").write_text(json.dumps(attacker.attempts))
    rclpy.try_shutdown()  # wakes the spinning thread: it returns before the interpreter exits
    spinner.join(timeout=10)
    return 0


if __name__ == "__main__":
    sys.exit(main())
