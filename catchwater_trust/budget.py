"""The one rate limit every receiver applies to what the network may make it do: a token bucket.

The game node answers refused commands and joins within buckets of answers, the viz bridge logs clouds
within a bucket of bytes, the recorder writes each topic within one (docs/security.md, "Floods and limits").
"""

from __future__ import annotations

import time
from collections.abc import Callable


class TokenBucket:
    """``rate`` tokens a second, at most ``burst`` held (default: one second's worth), full at the start;
    :meth:`take` spends ``amount`` when that many are there and counts the refusals in :attr:`refused`."""

    def __init__(self, rate: float, burst: float | None = None, clock: Callable[[], float] = time.monotonic):
        self.rate = float(rate)
        self.burst = float(rate if burst is None else burst)
        self._clock = clock
        self._tokens, self._at = self.burst, clock()
        self.refused = 0

    def take(self, amount: float = 1.0) -> bool:
        now = self._clock()
        self._tokens = min(self.burst, self._tokens + (now - self._at) * self.rate)
        self._at = now
        if self._tokens < amount:
            self.refused += 1
            return False
        self._tokens -= amount
        return True
