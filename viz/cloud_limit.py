"""What one publisher of particle clouds can add to a recording: points per cloud and bytes per second.

Clouds are unsigned (anyone on the domain can publish one), and a recording keeps every frame it logs.
So the bridge logs a cloud only if it has at most ``max_points`` points and the clouds logged in the last
second stay within ``bytes_per_s`` (a token bucket with one second's burst), on the wall clock: a forger's
stamps can move simulated time as fast as they like. A default game logs about 10 000 points × 16 bytes
at 15 frames a second of simulated time, 2.4 MB/s at most; the defaults leave room for five times the
particles at a lower rate, or three times the default game.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from catchwater_trust.budget import TokenBucket

#: Most points in one logged cloud: five times the sim's default particle budget.
DEFAULT_MAX_POINTS = 50_000
#: Most bytes of cloud data logged per wall-clock second (with a burst of one second's worth).
DEFAULT_BYTES_PER_S = 8_000_000


class CloudLimit:
    """:meth:`problem` says why a cloud must not be logged, and spends its bytes when it may."""

    def __init__(
        self,
        max_points: int = DEFAULT_MAX_POINTS,
        bytes_per_s: float = DEFAULT_BYTES_PER_S,
        clock: Callable[[], float] = time.monotonic,
    ):
        if not (max_points >= 1 and bytes_per_s > 0):
            raise ValueError(f"cloud limits must be positive, got {max_points!r} points, {bytes_per_s!r} B/s")
        self.max_points, self.bytes_per_s = int(max_points), float(bytes_per_s)
        self._bytes = TokenBucket(self.bytes_per_s, clock=clock)
        #: Clouds refused so far, by reason: "points" or "rate".
        self.refused = {"points": 0, "rate": 0}

    def problem(self, msg) -> str | None:
        points, size = int(msg.width) * int(msg.height), len(msg.data)
        if points > self.max_points:
            self.refused["points"] += 1
            return f"{points} points, more than the {self.max_points} a cloud may have (max_cloud_points)"
        if not self._bytes.take(size):
            self.refused["rate"] += 1
            return f"clouds beyond {self.bytes_per_s / 1e6:g} MB a second (max_cloud_bytes_per_s)"
        return None
