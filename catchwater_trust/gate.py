"""The receiving side of the trust boundary: is this message the rightful node's, well formed and fresh?

Every node and client that acts on the game's state passes each message
through one :class:`Gate` before it keeps it: the signature of the node that
owns the topic (:data:`catchwater_trust.signing.SIGNER_OF`), the content
checks of :mod:`catchwater_trust.wire`, and — for the latched state — that it
is not older than the one already held (a recorded, validly signed World or
GameState replayed later would otherwise turn the game back). A refused
message is dropped with a warning naming the topic, at most one per topic
every :data:`WARN_PERIOD_S` (with a count of what was dropped since), so a
flood of forgeries cannot flood the log either. A report that comes before any
World is only the start-up order (the sim was heard first): it is dropped
too, but counted apart and not warned of.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from catchwater_msgs_py import topics
from catchwater_trust import signing, wire

WARN_PERIOD_S = 5.0
#: topic → content check.
CHECKS: dict[str, Callable[[object], str | None]] = {
    topics.WORLD: wire.check_world,
    topics.GAME_STATE: wire.check_game_state,
    topics.RAIN: wire.check_rain,
    topics.COMMAND_RESULT: wire.check_command_result,
    topics.SCORES: wire.check_scores,
    topics.FLOWS: wire.check_flow_state,
    topics.CURSORS: wire.check_cursors,
    topics.SIM_STATS: wire.check_sim_stats,
}
#: Latched state: a message stamped before the last one accepted is a replay.
MONOTONIC = frozenset({topics.WORLD, topics.GAME_STATE, topics.RAIN})
#: The simulation's reports: they must name the game being played (World.game_id), so a signed report
#: captured in another game is a replay. (A game has one rain, so this covers an earlier rain too.)
BOUND_TO_GAME = frozenset({topics.SCORES, topics.FLOWS})
#: Why a report is dropped before any World came: the usual start-up order, so no warning.
BEFORE_WORLD = "no World yet, so no game this report could belong to"


class RateLimitedWarnings:
    """At most one line per key every ``period`` s; the next line says how many were held back."""

    def __init__(self, emit: Callable[[str], None], period: float = WARN_PERIOD_S, clock=time.monotonic):
        self._emit, self._period, self._clock = emit, period, clock
        self._next: dict[str, float] = {}
        self._held: dict[str, int] = {}

    def warn(self, key: str, text: str) -> None:
        now = self._clock()
        if now < self._next.get(key, 0.0):
            self._held[key] = self._held.get(key, 0) + 1
            return
        held = self._held.pop(key, 0)
        self._emit(text + (f" ({held} more since the last warning)" if held else ""))
        self._next[key] = now + self._period


class Gate:
    """Admits a received message when it passes every check; see the module docstring."""

    def __init__(self, warn: Callable[[str], None], directory: Path | None = None, verifiers=None):
        self.warnings = RateLimitedWarnings(warn)
        self._verifiers = verifiers or {role: signing.Verifier(role, directory) for role in signing.ROLES}
        self._last_stamp: dict[str, tuple[int, int]] = {}
        self._last_revision = 0
        #: The game the reports must belong to: from the newest World admitted, or bound by the game node.
        self.game_id: int | None = None
        self._bound = False
        #: Messages dropped so far, by topic (tests and benchmarks read it); reports before any World apart.
        self.dropped: dict[str, int] = {}
        self.before_world: dict[str, int] = {}

    def problem(self, topic: str, msg) -> str | None:
        """Why ``msg`` on ``topic`` must be dropped, or None (nothing is remembered: see :meth:`admit`)."""
        # Content first: its limits (counts, lengths) are checked before anything whose cost grows with the
        # message, so an oversized forgery is refused without hashing megabytes for its signature.
        check = CHECKS.get(topic)
        if check is not None and (why := check(msg)):
            return why
        role = signing.SIGNER_OF.get(topic)
        if role is not None and (why := self._verifiers[role].problem(msg, topic)):
            return why
        if topic in MONOTONIC:
            stamp = (int(msg.header.stamp.sec), int(msg.header.stamp.nanosec))
            if stamp < self._last_stamp.get(topic, (0, 0)):
                return "stamped before the one already held (a replay)"
        if topic == topics.WORLD and msg.revision < self._last_revision:
            return f"revision {msg.revision} is older than the {self._last_revision} already held"
        if topic in BOUND_TO_GAME:
            if self.game_id is None:
                return BEFORE_WORLD
            if msg.game_id != self.game_id:
                return f"it belongs to another game (game id {msg.game_id}, this game's {self.game_id}): a replay"
        return None

    def bind_game(self, game_id: int) -> None:
        """Accept reports of this game only (the game node, which publishes World and reads no World)."""
        self.game_id, self._bound = int(game_id), True

    def admit(self, topic: str, msg) -> bool:
        """True to act on ``msg``; False after a rate-limited warning naming the topic and the reason."""
        try:
            why = self.problem(topic, msg)
        except (AttributeError, TypeError, ValueError, OverflowError) as exc:
            why = f"unreadable: {type(exc).__name__}: {exc}"
        if why is BEFORE_WORLD:
            self.before_world[topic] = self.before_world.get(topic, 0) + 1
            return False
        if why is not None:
            self.dropped[topic] = self.dropped.get(topic, 0) + 1
            self.warnings.warn(topic, f"dropped a message on {topic}: {why}")
            return False
        if topic in MONOTONIC:
            self._last_stamp[topic] = (int(msg.header.stamp.sec), int(msg.header.stamp.nanosec))
        if topic == topics.WORLD:
            self._last_revision = int(msg.revision)
            if not self._bound and msg.game_id != self.game_id:
                self.game_id = int(msg.game_id)  # a new game (up --keep): its reports from now on
        return True
