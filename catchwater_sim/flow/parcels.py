"""The water inside one part: parcels on their way to the outlet, and water waiting at it.

Plug flow: the water that enters a part during a step is one parcel, due to reach the outlet after the
part's transit time T (:meth:`catchwater_sim.flow.topology.Node.transit_time`) and, having come in spread
over the step, to leave spread over a step: its *window* is [T, T + dt] after the start of the step it
came in. A steady flow Q therefore holds exactly Q·T, the wetted area times the length. Water whose
window has passed waits at the outlet (``ready``) until the outlet may take it (capacity, back-up).
Parcels may overtake each other (a deeper flow runs faster). Every operation moves volumes only, so
nothing is created or lost; the number of parcels is bounded by :data:`MAX_PARCELS`.
"""

from __future__ import annotations

import math

#: Parcels one part keeps; beyond, a new parcel is merged into the newest (slow trickles, long transits).
MAX_PARCELS = 96


class PartWater:
    """Volumes (m³) in one part: ``parcels`` as [volume, window start, window end] in seconds from now."""

    __slots__ = ("parcels", "ready")

    def __init__(self) -> None:
        self.parcels: list[list[float]] = []
        self.ready = 0.0

    def copy(self) -> PartWater:
        other = PartWater()
        other.parcels = [list(p) for p in self.parcels]
        other.ready = self.ready
        return other

    @property
    def stored(self) -> float:
        return math.fsum([self.ready, *(p[0] for p in self.parcels)])

    def arrive(self, volume: float, start: float, end: float) -> None:
        """Add ``volume`` due at the outlet over [start, end] s from now."""
        if volume <= 0.0:
            return
        if len(self.parcels) < MAX_PARCELS:
            self.parcels.append([volume, start, end])
            return
        newest = self.parcels[-1]
        newest[1] = min(newest[1], start)
        newest[2] = max(newest[2], end)
        newest[0] += volume

    def advance(self, dt: float) -> None:
        """Let ``dt`` s pass: what reaches the outlet joins ``ready``."""
        kept = []
        for parcel in self.parcels:
            volume, start, end = parcel
            if end <= dt:
                self.ready += volume
                continue
            if start < dt:
                out = volume * (dt - start) / (end - start)
                self.ready += out
                parcel[0] = volume - out
                start = dt
            parcel[1] = start - dt
            parcel[2] = end - dt
            kept.append(parcel)
        self.parcels = kept

    def release(self, limit: float) -> float:
        """Take up to ``limit`` m³ of the water at the outlet."""
        out = min(self.ready, limit)
        self.ready -= out
        return out

    def trim(self, volume: float) -> float:
        """Remove ``volume`` m³, the newest water first; return what was removed (at most what is held)."""
        removed = 0.0
        while volume > removed and self.parcels:
            parcel = self.parcels[-1]
            take = min(parcel[0], volume - removed)
            parcel[0] -= take
            removed += take
            if parcel[0] <= 0.0:
                self.parcels.pop()
        take = min(self.ready, volume - removed)
        self.ready -= take
        return removed + take
