"""Following a running game from outside it: progress lines while it runs, the final table and the verdict
once it is over (what ``up``, ``demo`` and ``replay`` print)."""

from __future__ import annotations

import time

from catchwater_msgs.msg import SimStats

from catchwater_game.ops.launcher import Launcher
from catchwater_game.players.client import GameClient
from catchwater_msgs_py import topics
from catchwater_msgs_py.codes import Phase

#: Seconds between progress lines.
PROGRESS_PERIOD_S = 2.0
#: Score reports the watcher keeps (10 Hz: the last minute of simulated time).
SCORES_KEPT = 600
#: Seconds the final table waits for the score report that decided the game to arrive.
DECIDING_SCORES_WAIT_S = 5.0
LITRES_PER_M3 = 1000.0
#: Seconds a launch goes on once the watcher has the deciding report, before it is stopped: the viz bridge
#: and the recorder hear the same report over DDS, and a busy bridge takes it a little later.
SETTLE_S = 1.0


class Watcher:
    """The demo's eyes: a GameClient that never joins, plus the simulation's stats."""

    def __init__(self, name: str = "demo"):
        self.client = GameClient(name, node_prefix="watch")
        self.client.watch(topics.SIM_STATS, SimStats)
        #: Scores by simulation time, so the final table is the report that decided the game (kept under
        #: the client's lock: :meth:`GameClient.listen`).
        self._scores_by_time: dict[float, object] = {}
        self._closed = False
        self._over_at: float | None = None
        self.client.listen(topics.SCORES, self._keep_scores)

    def _keep_scores(self, msg) -> None:
        self._scores_by_time[round(msg.sim_time, 6)] = msg
        while len(self._scores_by_time) > SCORES_KEPT:
            self._scores_by_time.pop(next(iter(self._scores_by_time)))

    def deciding_scores(self, timeout_s: float = DECIDING_SCORES_WAIT_S):
        """The Scores that decided the game (GameState.decided_sim_time), else the latest.

        The game's verdict and the report it judged reach the watcher on two topics, and either may come
        first; taking the latest report when the verdict wins the race would print a neighbouring report
        (one that differs in the last digit). So wait up to ``timeout_s`` for the deciding one."""

        def decided():
            state = self.client.game_state
            if state is None or state.decided_sim_time <= 0:
                return None
            return self._scores_by_time.get(round(state.decided_sim_time, 6))

        found = self.client.wait_for(decided, timeout_s)
        return found if found is not None else self.client.scores

    def over(self) -> bool:
        return self.client.is_over()

    def settled(self) -> bool:
        """Whether SETTLE_S have passed since this was first asked (once the game is over)."""
        now = time.monotonic()
        if self._over_at is None:
            self._over_at = now
        return now - self._over_at >= SETTLE_S

    def phase(self) -> int | None:
        """The game's phase now (None before the first GameState)."""
        state = self.client.game_state
        return None if state is None else state.phase

    def progress(self, elapsed_s: float) -> str:
        c = self.client
        state = c.game_state
        if state is None:
            return f"{elapsed_s:6.1f} s  waiting for the game server"
        names = c.player_names()
        whose = names.get(state.current_player, "-")
        world = c.world
        parts = len(world.parts) if world is not None else 0
        stats = c.latest(topics.SIM_STATS)
        sim = (
            "sim -"
            if stats is None
            else f"sim {stats.sim_time:5.1f} s x{stats.real_time_factor:.2f} {stats.particles} particles"
        )
        return (
            f"{elapsed_s:6.1f} s  {Phase(state.phase).name.lower():<8} turn {state.turn:<3} ({whose}'s turn)  "
            f"parts {parts:<3} {sim}  {self.score_summary()}"
        )

    def score_summary(self) -> str:
        scores = self.client.scores
        if scores is None:
            return "scores: -"
        names = self.client.player_names()
        return "scores: " + "  ".join(
            f"{names.get(p.player, p.player)} {p.volume * LITRES_PER_M3:.1f} L" for p in scores.players
        )

    def final_table(self, wait_s: float = DECIDING_SCORES_WAIT_S) -> list[str]:
        """The table of the report that decided the game (waiting up to ``wait_s`` for it) and the verdict."""
        c = self.client
        state, scores = c.game_state, self.deciding_scores(wait_s)
        names = c.player_names()
        lines = ["Final scores (litres reaching each zone; fair share = all delivered x zone's share of the ground)"]
        lines.append(f"  {'player':<16} {'volume':>9} {'fair share':>11} {'ratio':>7}")
        for p in scores.players if scores is not None else ():
            name = names.get(p.player, str(p.player))
            lines.append(
                f"  {name:<16} {p.volume * LITRES_PER_M3:9.1f} {p.fair_share * LITRES_PER_M3:11.1f} {p.ratio:7.2f}"
            )
        if state.winner:
            lines.append(f"Winner: {names.get(state.winner, state.winner)} ({state.result})")
        else:
            lines.append(f"Draw ({state.result})")
        return lines

    def close(self) -> None:
        """Close the client (once; what it last received stays readable)."""
        if not self._closed:
            self._closed = True
            self.client.close()


def watch(launcher: Launcher, watcher: Watcher, time_limit_s: float, label: str) -> int:
    """Run the launch until the game is over, a child dies or the time limit passes, printing progress
    every PROGRESS_PERIOD_S and at once when the phase changes (a short rain still gets its line)."""
    started = time.monotonic()
    next_line = started
    shown_phase = None

    def until() -> bool:
        nonlocal next_line, shown_phase
        now = time.monotonic()
        phase = watcher.phase()
        if now >= next_line or phase != shown_phase:
            launcher.say(label, watcher.progress(now - started))
            next_line = now + PROGRESS_PERIOD_S
            shown_phase = phase
        if watcher.over():
            watcher.deciding_scores()  # let the deciding report arrive while the sim still runs
            return watcher.settled()  # and reach the viz bridge and the recorder too
        return now - started > time_limit_s

    return launcher.run(until=until)
