"""Where one part's water ends up, told before it rains: the flow network's own outlet rule followed from
that part to every way out, with the share of the water each takes.

A player placing a catcher wants to know whose ground its rain will reach. This answers it with the same
:class:`~.topology.Topology` and the same :func:`~.routing.route` the network steps with (one
implementation): the part is the only wet one, no earlier claims. Each part's water splits evenly among
its outlets, as in :mod:`.network`. Water leaving through an open connector falls from the cell beyond
it straight down its column (the jet's sideways drift is left out), onto the first part below it or the
ground; through a downward connector on the ground layer it is delivered to that column's zone owner. A
part without an outlet fills and holds its water.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

from .routing import route
from .topology import PortKind, Topology

#: Way kinds.
GROUND = "ground"  # delivered through a downward connector on the ground layer
SPILL = "spill"  # out of an open connector, falling from ``cell``
HELD = "held"  # a part with no outlet: it fills


@dataclass(frozen=True)
class Way:
    """One way out: ``share`` of the water (0..1]; ``cell`` the ground cell (k = -1) it is delivered to,
    the cell it spills from, or the part that holds it; ``owner`` the zone owner of the ground the water
    reaches (None: nobody's); ``onto`` the part a spill falls onto (0: none, it reaches the ground);
    ``parts`` the parts the water runs through on its way, the first one included."""

    kind: str
    share: float
    cell: tuple[int, int, int]
    owner: int | None
    onto: int = 0
    parts: int = 1


def ways_out(topology: Topology, source: int) -> list[Way]:
    """Every way out of the network for water entering part ``source``, the largest share first."""
    nodes = topology.nodes
    if source not in nodes:
        raise KeyError(f"part {source} is not in this network")
    routing = route(topology, [source], (), ())
    share: dict[int, float] = defaultdict(float, {source: 1.0})
    depth = {source: 1}
    found: dict[tuple, list] = {}

    def add(kind: str, s: float, cell, owner, onto: int, parts: int) -> None:
        key = (kind, cell, owner, onto)
        entry = found.setdefault(key, [0.0, 0])
        entry[0] += s
        entry[1] = max(entry[1], parts)

    for pid in routing.order:
        s = share.get(pid, 0.0)
        if s <= 0.0:
            continue
        node, outlets = nodes[pid], routing.outlets.get(pid, ())
        if not outlets:
            add(HELD, s, tuple(node.part.cell), topology.ground_owner(*node.part.cell[:2]), 0, depth[pid])
        for con in outlets:
            port, part = node.ports[con], s / len(outlets)
            if port.kind is PortKind.LINKED:
                share[port.neighbour] += part
                depth[port.neighbour] = max(depth.get(port.neighbour, 0), depth[pid] + 1)
            elif port.kind is PortKind.GROUND:
                i, j, _ = node.part.cell
                add(GROUND, part, (i, j, -1), port.owner, 0, depth[pid])
            else:
                beyond = tuple(c + d for c, d in zip(node.part.cell, port.direction, strict=True))
                add(SPILL, part, beyond, topology.ground_owner(beyond[0], beyond[1]), _below(topology, beyond),
                    depth[pid])  # fmt: skip
    ways = [Way(kind, s, cell, owner, onto, parts) for (kind, cell, owner, onto), (s, parts) in found.items()]
    return sorted(ways, key=lambda w: (-w.share, w.kind, w.cell))


def _below(topology: Topology, cell) -> int:
    """The first part at or below ``cell`` in its column (0: none, the water reaches the ground)."""
    column = {
        node.part.cell[2]: pid for pid, node in topology.nodes.items() if tuple(node.part.cell[:2]) == tuple(cell[:2])
    }
    return next((column[k] for k in range(min(cell[2], topology.world_size[2] - 1), -1, -1) if k in column), 0)
