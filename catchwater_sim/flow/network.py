"""The time-stepped flow network: water carried part to part as plug flow, routed by :mod:`.routing`.

Each part holds at most its volume V_max (bore cross-section × arm length) and passes water on after
its transit time (:meth:`.topology.Node.transit_time`: partly full pipe flow along a level part, free
fall down a drop), at most its capacity per second; :mod:`.parcels` keeps the water on its way. So a
level part carrying a steady flow Q below capacity holds the wetted area of its normal depth along its
length (fill = :func:`.hydraulics.fill_for_flow`), and one at capacity is full. One step of length dt:

1. Routing (:func:`.routing.route`) from the wet parts gives each part its outlets and an upstream-first
   order.
2. Downstream pass, upstream first: a part's inflow is its sources (transducer, rain in open upward
   mouths) plus what its upstream parts sent; it enters as a parcel due at the outlet after the transit
   time. What reached the outlet leaves, at most capacity × dt, split evenly among the outlets: into
   linked parts, out of open connectors (emitted as particles) or down onto the ground (delivered to
   the zone's owner). The rest waits at the outlet; what would take the part beyond V_max *backs up*.
   A part with no outlet simply fills.
3. Back-up pass, downstream first: water a part refused is first offered to its sender's other outlets
   that refused nothing (open ends and ground take all, linked parts up to their free volume, so a full
   dead-end branch diverts flow to the open ones); what remains waits at the sender's outlet, and what
   the sender cannot hold it refuses in turn, to each of its contributors in proportion to what they
   sent this step. A catcher's transducer and an open mouth that are refused re-emit the water: over the
   catcher's rim (:data:`.model.RIM`) or out of the mouth.

Every volume moved is taken from one place and put in another, so the ledger is exact but for rounding.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Mapping

import numpy as np

from catchwater_model.world import Link, PlacedPart, Zone

from .model import (
    RIM,
    Emission,
    FlowParams,
    FlowResult,
    InvalidInflow,
    PartFlowState,
    Release,
    Vec3,
)
from .parcels import PartWater
from .routing import PortKey, route
from .topology import Node, PortKind, Slope, Topology

#: The source key of a catcher's transducer in a part's list of sources (connectors are >= 0).
_TRANSDUCER = RIM


def _is_int(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def _rate(value, what: str) -> float:
    try:
        rate = float(value)
    except (TypeError, ValueError):
        raise InvalidInflow(f"{what} must be a number in m³/s, got {value!r}") from None
    if not math.isfinite(rate) or rate < 0:
        raise InvalidInflow(f"{what} must be finite and >= 0 m³/s, got {rate!r}")
    return rate


class FlowNetwork:
    """The pipe network of one game: built from a world revision, stepped every frame, rebuilt on change."""

    def __init__(
        self,
        parts: Iterable[PlacedPart],
        links: Iterable[Link],
        world_size,
        zones: Iterable[Zone] = (),
        params: FlowParams | None = None,
    ) -> None:
        self.params = params or FlowParams()
        self.topology = Topology(parts, links, world_size, zones, self.params)
        self._water: dict[int, PartWater] = {pid: PartWater() for pid in self.topology.nodes}
        self._claims: frozenset[PortKey] = frozenset()

    @property
    def stored(self) -> dict[int, float]:
        """Part id → water held, m³."""
        return {pid: water.stored for pid, water in self._water.items()}

    @property
    def total_stored(self) -> float:
        return math.fsum(self.stored.values())

    def rebuild(
        self, parts: Iterable[PlacedPart], links: Iterable[Link], zones: Iterable[Zone] | None = None
    ) -> tuple[Release, ...]:
        """Switch to a new world revision. Parts that still stand (the same placed part)
        keep their water and flow directions; the water of every other old part is returned to be
        re-emitted. On invalid input nothing changes."""
        old = self.topology
        new = Topology(parts, links, old.world_size, old.zones if zones is None else zones, self.params)
        kept = {pid for pid, node in new.nodes.items() if pid in old.nodes and old.nodes[pid].part == node.part}
        stored = self.stored
        releases = tuple(
            Release(pid, node.centre, stored[pid])
            for pid, node in old.nodes.items()
            if pid not in kept and stored[pid] > 0
        )
        self._claims = frozenset(
            (pid, con)
            for pid, con in self._claims
            if pid in kept and old.nodes[pid].ports[con] == new.nodes[pid].ports[con]
        )
        self._water = {pid: self._water[pid] if pid in kept else PartWater() for pid in new.nodes}
        self.topology = new
        return releases

    def _sources(self, transducer_inflows, mouth_inflows) -> dict[int, list[tuple[int, float]]]:
        nodes = self.topology.nodes
        sources: dict[int, list[tuple[int, float]]] = defaultdict(list)
        for pid in transducer_inflows:
            if not _is_int(pid):
                raise InvalidInflow(f"transducer inflows are keyed by catcher id, got key {pid!r}")
        for key in mouth_inflows:
            if not (isinstance(key, tuple) and len(key) == 2 and all(_is_int(x) for x in key)):
                raise InvalidInflow(f"mouth inflows are keyed by (part id, connector), got key {key!r}")
        for pid in sorted(transducer_inflows):
            node = nodes.get(pid)
            if node is None or not node.part_type.is_catcher:
                raise InvalidInflow(f"transducer inflow for part {pid!r}, which is not a catcher in this world")
            sources[pid].append((_TRANSDUCER, _rate(transducer_inflows[pid], f"transducer rate of part {pid}")))
        for key in sorted(mouth_inflows):
            pid, con = key
            node = nodes.get(pid)
            port = node.ports[con] if node is not None and 0 <= con < len(node.ports) else None
            if port is None or port.kind is not PortKind.OPEN or port.slope is not Slope.UP:
                raise InvalidInflow(f"mouth inflow at {key!r}, which is not an open upward connector in this world")
            sources[pid].append((con, _rate(mouth_inflows[key], f"mouth rate at {key}")))
        return sources

    def step(
        self,
        dt: float,
        transducer_inflows: Mapping[int, float] | None = None,
        mouth_inflows: Mapping[PortKey, float] | None = None,
    ) -> FlowResult:
        """Advance by ``dt`` s with the given inflow rates (m³/s): per catcher id, and per (part id,
        connector) of open upward mouths."""
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise InvalidInflow(f"dt must be a finite positive time in s, got {dt!r}")
        dt = float(dt)
        nodes = self.topology.nodes
        rates = self._sources(transducer_inflows or {}, mouth_inflows or {})
        sources = {pid: [(code, rate * dt) for code, rate in entries] for pid, entries in rates.items()}
        stored = self.stored
        stored_before = math.fsum(stored.values())
        wet = [
            pid
            for pid, node in nodes.items()
            if stored[pid] > self.params.dry_fill * node.volume or any(v > 0 for _, v in sources.get(pid, ()))
        ]
        mouths = [(pid, code) for pid, entries in sources.items() for code, vol in entries if code >= 0 and vol > 0]
        routing = route(self.topology, wet, self._claims, mouths)
        self._claims = routing.claims
        step = _Step(nodes, routing.order, routing.outlets, sources, self._water, dt)
        step.downstream_pass()
        step.backup_pass()
        return step.result(self.topology, self.stored, stored_before, rates)


class _Step:
    """The volumes of one step (m³), kept per part and per port while the two passes move them."""

    def __init__(self, nodes: dict[int, Node], order, outlets, sources, water: Mapping[int, PartWater], dt: float):
        self.nodes = nodes
        self.order = order
        self.outlets = outlets
        self.sources = sources
        self.dt = dt
        self.water = {pid: water[pid] for pid in order}  # changed in place: nothing below refuses input
        self.received: dict[int, float] = dict.fromkeys(order, 0.0)
        self.excess: dict[int, float] = dict.fromkeys(order, 0.0)
        self.sent: dict[PortKey, float] = {}
        self.refused: dict[PortKey, float] = {}
        self.senders: dict[int, list[PortKey]] = {pid: [] for pid in order}
        self.accepted: dict[int, float] = dict.fromkeys(order, 0.0)
        self.overflow: dict[PortKey, float] = {}

    def downstream_pass(self) -> None:
        for pid in self.order:
            node = self.nodes[pid]
            inflow = self.received[pid] + math.fsum(v for _, v in self.sources.get(pid, ()))
            self.accepted[pid] = inflow
            water = self.water[pid]
            transit = node.transit_time(inflow / self.dt)
            water.arrive(inflow, transit, transit + self.dt)
            water.advance(self.dt)
            outlets = self.outlets[pid]
            out = water.release(node.capacity * self.dt if outlets else 0.0)
            self.excess[pid] = water.trim(max(0.0, water.stored - node.volume))
            share = out / len(outlets) if outlets else 0.0
            for con in outlets:
                self._send(pid, con, share)

    def _send(self, pid: int, con: int, volume: float) -> None:
        key = (pid, con)
        self.sent[key] = self.sent.get(key, 0.0) + volume
        port = self.nodes[pid].ports[con]
        if port.kind is PortKind.LINKED:
            if port.neighbour not in self.received:
                raise AssertionError(f"routing sent water from {key} to part {port.neighbour} outside its order")
            self.received[port.neighbour] += volume
            if key not in self.senders[port.neighbour]:
                self.senders[port.neighbour].append(key)

    def _room(self, pid: int, con: int) -> float:
        port = self.nodes[pid].ports[con]
        if port.kind is not PortKind.LINKED:
            return math.inf
        return self.nodes[port.neighbour].volume - self.water[port.neighbour].stored

    def _divert(self, pid: int, volume: float) -> float:
        """Offer ``volume`` refused downstream to the outlets that refused nothing; return what is left."""
        free = [c for c in self.outlets[pid] if self.refused.get((pid, c), 0.0) == 0.0 and self._room(pid, c) > 0]
        while volume > 0 and free:
            share = volume / len(free)
            still_free = []
            for con in free:
                give = min(share, self._room(pid, con))
                self._send(pid, con, give)
                port = self.nodes[pid].ports[con]
                if port.kind is PortKind.LINKED:
                    self._arrive_late(port.neighbour, give)
                    self.accepted[port.neighbour] += give
                volume -= give
                if give == share:
                    still_free.append(con)
            if still_free == free:
                break
            free = still_free
        return max(volume, 0.0)

    def _arrive_late(self, pid: int, volume: float) -> None:
        """Water diverted into ``pid`` after its downstream pass: it came in during this step."""
        transit = self.nodes[pid].transit_time((self.accepted[pid] + volume) / self.dt)
        self.water[pid].arrive(volume, max(0.0, transit - self.dt), transit)

    def backup_pass(self) -> None:
        for pid in reversed(self.order):
            node = self.nodes[pid]
            water = self.water[pid]
            refused = math.fsum(self.refused.get((pid, c), 0.0) for c in self.outlets[pid])
            if refused > 0:
                water.add_ready(self._divert(pid, refused))
            excess = self.excess[pid] + water.trim(max(0.0, water.stored - node.volume))
            if excess <= 0:
                continue
            inflow = self.accepted[pid]
            fraction = min(1.0, excess / inflow) if inflow > 0 else 0.0
            for key in self.senders[pid]:
                back = self.sent[key] * fraction
                self.sent[key] -= back
                self.refused[key] = self.refused.get(key, 0.0) + back
            for code, vol in self.sources.get(pid, ()):
                if vol > 0:
                    self.overflow[(pid, code)] = self.overflow.get((pid, code), 0.0) + vol * fraction
            self.accepted[pid] -= inflow * fraction

    def result(self, topology: Topology, stored_after: Mapping[int, float], stored_before: float, rates) -> FlowResult:
        dt = self.dt
        emissions: list[Emission] = []
        delivered: dict[int, float] = {}
        unowned = 0.0
        for (pid, con), vol in sorted(self.sent.items()):
            port = self.nodes[pid].ports[con]
            if vol <= 0 or port.kind is PortKind.LINKED:
                continue
            if port.kind is PortKind.GROUND:
                if port.owner is None:
                    unowned += vol
                else:
                    delivered[port.owner] = delivered.get(port.owner, 0.0) + vol
            else:
                emissions.append(Emission(pid, con, port.position, _float3(port.direction), vol / dt, vol))
        for (pid, code), vol in sorted(self.overflow.items()):
            node = self.nodes[pid]
            if code == _TRANSDUCER:
                position, direction = node.rim, node.rim_direction
            else:
                position, direction = node.ports[code].position, node.ports[code].direction
            emissions.append(Emission(pid, code, position, _float3(direction), vol / dt, vol))
        emitted_by: dict[int, float] = defaultdict(float)
        for e in emissions:
            emitted_by[e.part_id] += e.volume
        states = []
        for pid, node in topology.nodes.items():
            stored = stored_after[pid]
            if pid in self.accepted:
                outflow = tuple(max(self.sent.get((pid, c), 0.0), 0.0) / dt for c in range(len(node.ports)))
                transducer = sum(r for code, r in rates.get(pid, ()) if code == _TRANSDUCER)
                inflow = self.accepted[pid] / dt
            else:
                outflow, transducer, inflow = (0.0,) * len(node.ports), 0.0, 0.0
            fill = min(1.0, stored / node.volume)
            states.append(PartFlowState(pid, inflow, outflow, fill, stored, transducer, emitted_by[pid] / dt))
        volume_in = math.fsum(v for entries in self.sources.values() for _, v in entries)
        return FlowResult(
            dt=dt,
            parts=tuple(states),
            emissions=tuple(emissions),
            delivered=delivered,
            delivered_unowned=unowned,
            volume_in=volume_in,
            volume_delivered=math.fsum(delivered.values()) + unowned,
            volume_emitted=math.fsum(e.volume for e in emissions),
            stored_before=stored_before,
            stored_after=math.fsum(s.stored for s in states),
        )


def _float3(v) -> Vec3:
    return (float(v[0]), float(v[1]), float(v[2]))
