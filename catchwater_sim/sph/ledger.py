"""Exact accounting of every particle, as integer counts (volumes are counts × particle volume).

emitted = alive + Σ absorbed + Σ delivered + out_of_bounds + refused holds
after every step: ``emitted`` counts every particle an emitter (or
:meth:`Fluid.add_particles`) asked for, and ``refused`` those the particle
budget turned away, so no particle is dropped unrecorded.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Ledger:
    """A snapshot of the particle accounts, in particles."""

    emitted: int
    alive: int
    #: sink id → particles that sink removed.
    absorbed: dict[int, int] = field(default_factory=dict)
    #: ground zone id → particles that reached the ground there.
    delivered: dict[int, int] = field(default_factory=dict)
    #: Particles that left the world box.
    out_of_bounds: int = 0
    #: Particles not emitted because the particle budget was full.
    refused: int = 0

    @property
    def lost(self) -> int:
        """Particles that reached no sink and no zone: out of bounds plus refused."""
        return self.out_of_bounds + self.refused

    @property
    def imbalance(self) -> int:
        """emitted − (alive + absorbed + delivered + lost); 0 in an exact ledger."""
        return self.emitted - (self.alive + sum(self.absorbed.values()) + sum(self.delivered.values()) + self.lost)


@dataclass
class Accounts:
    """The running totals behind :class:`Ledger` (mutable, owned by the fluid)."""

    emitted: int = 0
    out_of_bounds: int = 0
    refused: int = 0
    absorbed: Counter = field(default_factory=Counter)
    delivered: Counter = field(default_factory=Counter)
    #: Per sink / zone, not yet taken (:meth:`Fluid.take_sink_counts`, :meth:`Fluid.take_zone_counts`).
    untaken_sinks: Counter = field(default_factory=Counter)
    untaken_zones: Counter = field(default_factory=Counter)

    def snapshot(self, alive: int) -> Ledger:
        return Ledger(
            emitted=self.emitted,
            alive=alive,
            absorbed=dict(sorted(self.absorbed.items())),
            delivered=dict(sorted(self.delivered.items())),
            out_of_bounds=self.out_of_bounds,
            refused=self.refused,
        )
