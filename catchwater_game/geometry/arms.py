"""How a part is composed of sliced-cylinder arms (each arm's quaternion q in the part, r = o·q in the world).

Each connector of a part gets one arm running from its mouth on the cell face
to the part centre. The arm's rotation q (an index into the 24 grid
orientations) takes the arm frame (mouth at −Y) into the part frame so that
−Y lands on the connector direction; its cut comes from the other connectors
(and, for a catcher, from the funnel above it) by :func:`cut_between`. Of the
four rolls about the arm axis we take the one that puts the neighbours where
the paper put them (first −X, then +X, then −Z), so the elbow's arms are the
paper's ``x`` pieces, the tee's branch its ``min(x, −x)`` piece and the
five-way's four arms its ``y = x, y = −x, y = z`` pieces.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np

from .. import orientation
from ..parts import PartType
from .sliced_cylinder import ARM_DIRECTION, Cut, cut_between

#: Where the paper puts an arm's neighbours, most preferred first (arm frame).
_NEIGHBOUR_PREFERENCE = {(-1, 0, 0): 0, (1, 0, 0): 1, (0, 0, -1): 2, (0, 0, 1): 3, (0, 1, 0): 4}


@dataclass(frozen=True)
class Arm:
    """One arm of a part: ``connector`` index, its ``direction`` (part frame), rotation ``q`` (arm → part)."""

    connector: int
    direction: tuple[int, int, int]
    q: int
    neighbours: tuple[tuple[int, int, int], ...]

    @property
    def rotation(self) -> np.ndarray:
        return orientation.matrix(self.q).astype(np.float64)

    @property
    def quaternion(self) -> tuple[float, float, float, float]:
        """q as (x, y, z, w); the arm's rotation in the world is r = o·q."""
        return orientation.quaternion(self.q)

    def cut(self, setback: float = 0.0) -> Cut:
        return cut_between(self.neighbours, setback)


def _arm_rotation(direction, others) -> tuple[int, tuple[tuple[int, int, int], ...]]:
    candidates = []
    for q in range(orientation.COUNT):
        if orientation.rotate(q, ARM_DIRECTION) != tuple(direction):
            continue
        inverse = orientation.inverse(q)
        local = tuple(orientation.rotate(inverse, d) for d in others)
        rank = tuple(sorted(_NEIGHBOUR_PREFERENCE[d] for d in local))
        candidates.append((rank, q, local))
    _, q, local = min(candidates)
    return q, local


@cache
def arms_of(part: PartType) -> tuple[Arm, ...]:
    """The arms of ``part``, one per connector, in link-table order."""
    directions = list(part.connectors)
    funnel = [part.mouth] if part.is_catcher else []
    arms = []
    for index, d in enumerate(directions):
        others = [o for j, o in enumerate(directions) if j != index] + funnel
        q, local = _arm_rotation(d, others)
        arms.append(Arm(index, tuple(d), q, local))
    return tuple(arms)
