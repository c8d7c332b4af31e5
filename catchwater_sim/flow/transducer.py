"""From particles counted at each catcher's transducer to a smooth inflow rate, without losing a drop.

The 2006 paper §3.5: "the count at each surface is averaged over time to provide a flow rate". The count is lumpy
(whole particles, each 1.25e-4 m³ at the default 0.05 m spacing), so it is smoothed with a first-order
low-pass of time constant τ. An exponential moving average of the *rate* would do the same smoothing
but create or destroy water whenever the rate changes; here the counted volume goes into a small buffer
that releases the fraction 1 − e^(−dt/τ) of what it holds each step. For a steady count the released
rate tends to it, reaching 63 % of a step change after τ (the EMA's response), and counted water that
is not yet released stays in :attr:`TransducerAverage.held`, so the ledger stays exact.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

from .model import InvalidInflow


class TransducerAverage:
    """Per catcher: counted volume (m³) in, released rate (m³/s) out; τ = 0 passes counts straight on."""

    def __init__(self, tau_s: float) -> None:
        if not (isinstance(tau_s, (int, float)) and math.isfinite(tau_s) and tau_s >= 0):
            raise ValueError(f"transducer time constant must be a finite time >= 0 s, got {tau_s!r}")
        self.tau_s = float(tau_s)
        self._held: dict[int, float] = {}

    @property
    def held(self) -> dict[int, float]:
        """Catcher id → counted water not yet passed to the network, m³."""
        return dict(self._held)

    @property
    def total_held(self) -> float:
        return math.fsum(self._held.values())

    def step(self, dt: float, counted: Mapping[int, float]) -> dict[int, float]:
        """Add this step's counted volumes (m³) and return each catcher's rate for the network (m³/s)."""
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise InvalidInflow(f"dt must be a finite positive time in s, got {dt!r}")
        for pid in sorted(counted):
            volume = counted[pid]
            if not (isinstance(volume, (int, float)) and math.isfinite(volume) and volume >= 0):
                raise InvalidInflow(f"counted volume of catcher {pid} must be finite and >= 0 m³, got {volume!r}")
            self._held[pid] = self._held.get(pid, 0.0) + float(volume)
        release = 1.0 if self.tau_s == 0 else -math.expm1(-dt / self.tau_s)
        rates = {}
        for pid in sorted(self._held):
            out = self._held[pid] * release
            self._held[pid] -= out
            rates[pid] = out / dt
        return rates

    def retain(self, catcher_ids: Iterable[int]) -> dict[int, float]:
        """Forget catchers not in ``catcher_ids`` (removed from the world); return the water they held (m³)."""
        keep = set(catcher_ids)
        dropped = {pid: self._held.pop(pid) for pid in sorted(self._held) if pid not in keep}
        return {pid: v for pid, v in dropped.items() if v > 0}
