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

#: Parcels one part keeps; beyond, a new parcel is merged into the newest (slow trickles, long transits).
MAX_PARCELS = 96


class PartWater:
    """Volumes (m³) in one part: ``parcels`` as [volume, window start, window end] in seconds of the
    part's own ``clock``, ``ready`` at the outlet, and their running total ``stored`` (exactly what was
    added minus what was taken, so the network's ledger closes on it)."""

    __slots__ = ("clock", "parcels", "ready", "stored")

    def __init__(self) -> None:
        self.clock = 0.0
        self.parcels: list[list[float]] = []
        self.ready = 0.0
        self.stored = 0.0

    def add_ready(self, volume: float) -> None:
        """Water put back at the outlet (it was refused downstream)."""
        self.ready += volume
        self.stored += volume

    def arrive(self, volume: float, start: float, end: float) -> None:
        """Add ``volume`` due at the outlet over [start, end] s from now."""
        if volume <= 0.0:
            return
        self.stored += volume
        start += self.clock
        end += self.clock
        if len(self.parcels) < MAX_PARCELS:
            self.parcels.append([volume, start, end])
            return
        newest = self.parcels[-1]
        newest[1] = min(newest[1], start)
        newest[2] = max(newest[2], end)
        newest[0] += volume

    def advance(self, dt: float) -> None:
        """Let ``dt`` s pass: what reaches the outlet joins ``ready``."""
        horizon = self.clock + dt
        done = False
        for parcel in self.parcels:
            volume, start, end = parcel
            if start >= horizon:
                continue
            if end <= horizon:
                self.ready += volume
                parcel[0] = 0.0
                done = True
                continue
            out = volume * (horizon - start) / (end - start)
            self.ready += out
            parcel[0] = volume - out
            parcel[1] = horizon
        if done:
            self.parcels = [p for p in self.parcels if p[0] > 0.0]
        self.clock = horizon

    def release(self, limit: float) -> float:
        """Take up to ``limit`` m³ of the water at the outlet."""
        out = min(self.ready, limit)
        self.ready -= out
        self._take(out)
        return out

    def _take(self, volume: float) -> None:
        self.stored -= volume
        if not self.parcels and self.ready <= 0.0:
            self.ready = self.stored = 0.0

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
        self._take(removed + take)
        return removed + take
