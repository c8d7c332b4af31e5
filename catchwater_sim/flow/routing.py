"""Which way water runs this step: the game's outlet rule (docs/rules.md) turned into a directed graph, in bounded time.

The 2006 paper §3.5: a part with incoming flow sends it out of its downward connector if it has one, else splits
it evenly among its level connectors; connectors with incoming flow are not outlets. The rule leaves
open what makes this well defined on any graph; we decide:

- Water never flows uphill: an upward connector is never an outlet. Hence a link between a down
  connector and the up connector below it only ever carries water downwards.
- A link carries water one way only. Flow spreads from the wet parts in synchronous rounds; in each
  round every newly wet part *claims* its outlet links. A link already claimed from the far side is an
  inlet, never an outlet back. A link that both ends claim in the same round (two flows meeting head-on
  in a level pipe) is *blocked*: it carries nothing and is an outlet of neither.
- Each part claims once, so the spreading ends after at most as many rounds as there are parts.
- Claims persist from step to step while either end of the link is wet, so water draining out of a
  pipe keeps running the way it ran instead of sloshing back into the emptied part behind it (the state
  is passed in and returned).
- Fresh claims cannot close a loop (along a level claim the round number strictly increases); claims
  kept from earlier steps might, so the processing order breaks any cycle deterministically: the
  smallest remaining part id gives up its remaining incoming claims, which become blocked.

Everything iterates in sorted order, so the same inputs give the same routing.
"""

from __future__ import annotations

import heapq
from collections.abc import Iterable
from dataclasses import dataclass

from .topology import PortKind, Topology

#: (part id, connector index)
PortKey = tuple[int, int]


@dataclass(frozen=True)
class Routing:
    """``order``: every part that may carry water, upstream before downstream. ``outlets``: per part in
    ``order``, the connectors it sends water out of. ``claims``: the linked outlet ports (directed links)."""

    order: tuple[int, ...]
    outlets: dict[int, tuple[int, ...]]
    claims: frozenset[PortKey]


def route(
    topology: Topology,
    wet: Iterable[int],
    kept_claims: Iterable[PortKey],
    source_inlets: Iterable[PortKey],
) -> Routing:
    """Spread flow from the ``wet`` parts.

    ``kept_claims``: last step's claims (those with neither end wet are dropped here).
    ``source_inlets``: open connectors that take water in from outside (rain into an upward mouth).
    """
    nodes = topology.nodes
    wet_set = set(wet)
    claims = {
        key
        for key in kept_claims
        if _downstream(topology, key) is not None and (key[0] in wet_set or _downstream(topology, key)[0] in wet_set)
    }
    inlets: dict[int, set[int]] = {pid: set() for pid in nodes}
    reached = set(wet_set)
    for key in sorted(claims):
        nb, nb_con = _downstream(topology, key)
        inlets[nb].add(nb_con)
        reached.update((key[0], nb))
    for pid, con in source_inlets:
        inlets[pid].add(con)
    blocked: set[PortKey] = set()
    frontier = sorted(reached)
    while frontier:
        proposals = [
            (pid, port.connector)
            for pid in frontier
            for port in nodes[pid].outlet_candidates
            if port.kind is PortKind.LINKED
            and port.connector not in inlets[pid]
            and (pid, port.connector) not in claims
            and (pid, port.connector) not in blocked
        ]
        proposed = set(proposals)
        arrivals = set()
        for key in proposals:
            nb, nb_con = _downstream(topology, key)
            if (nb, nb_con) in proposed:
                blocked.add(key)
                continue
            claims.add(key)
            inlets[nb].add(nb_con)
            if nb not in reached:
                reached.add(nb)
                arrivals.add(nb)
        frontier = sorted(arrivals)
    order, dropped = upstream_first(
        sorted(reached), [(key[0], _downstream(topology, key)[0], key) for key in sorted(claims)]
    )
    claims -= dropped
    blocked |= dropped
    outlets = {
        pid: tuple(
            port.connector
            for port in nodes[pid].outlet_candidates
            if port.connector not in inlets[pid]
            and (pid, port.connector) not in blocked
            and (port.kind is not PortKind.LINKED or (pid, port.connector) in claims)
        )
        for pid in order
    }
    return Routing(order=tuple(order), outlets=outlets, claims=frozenset(claims))


def _downstream(topology: Topology, key: PortKey) -> tuple[int, int] | None:
    node = topology.nodes.get(key[0])
    if node is None or not 0 <= key[1] < len(node.ports):
        return None
    port = node.ports[key[1]]
    return None if port.kind is not PortKind.LINKED else (port.neighbour, port.neighbour_connector)


def upstream_first(parts: list[int], edges: list[tuple[int, int, PortKey]]) -> tuple[list[int], set[PortKey]]:
    """Topological order of ``parts`` under directed ``edges`` (upstream, downstream, port), smallest id
    first among the ready ones. Returns the order and the ports of the edges dropped to break cycles."""
    indegree = dict.fromkeys(parts, 0)
    out_edges: dict[int, list[tuple[int, PortKey]]] = {p: [] for p in parts}
    in_edges: dict[int, list[tuple[int, PortKey]]] = {p: [] for p in parts}
    for up, down, key in edges:
        indegree[down] += 1
        out_edges[up].append((down, key))
        in_edges[down].append((up, key))
    ready = [p for p in parts if indegree[p] == 0]
    heapq.heapify(ready)
    remaining = set(parts)
    dropped: set[PortKey] = set()
    order: list[int] = []
    while remaining:
        if not ready:
            victim = min(remaining)
            for up, key in in_edges[victim]:
                if up in remaining and key not in dropped:
                    dropped.add(key)
                    indegree[victim] -= 1
            heapq.heappush(ready, victim)
        part = heapq.heappop(ready)
        remaining.discard(part)
        order.append(part)
        for down, key in out_edges[part]:
            if key in dropped:
                continue
            indegree[down] -= 1
            if indegree[down] == 0:
                heapq.heappush(ready, down)
    return order, dropped
