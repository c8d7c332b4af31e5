"""How fast water runs through a part and how deep it runs: partly full pipe flow and free fall.

A level part is a round pipe laid at a drain's fall, its flow uniform (normal depth) by Manning's
equation, Q = (1/n) A R^(2/3) S^(1/2). With the free surface at depth d the water fills the circular
segment of central angle θ, d/D = (1 − cos(θ/2)) / 2, wetted area A = r² (θ − sin θ) / 2, wetted
perimeter P = r θ, hydraulic radius R = A / P. Relative to the pipe running full (θ = 2π):

    A/A_full = (θ − sin θ) / (2π),  R/R_full = (θ − sin θ) / θ,  Q/Q_full = A/A_full · (R/R_full)^(2/3).

Q/Q_full does not depend on n, S or D, so one function of θ gives the depth and wetted area of any
pipe at any flow. It reaches 1 at d/D ≈ 0.82 and peaks at 1.076 near d/D = 0.94: a pipe that close to
full is unstable and seals (it surcharges), so we take the rising branch up to d/D ≈ 0.82 and say a
pipe carrying its full-bore flow runs full. Hence depth and area against flow are increasing, fill =
A/A_full, and fill is exactly 1 at capacity Q_full.

The mean velocity is U = Q / A; for the game's 0.106 m drains at 2 % fall it is 1.13 m/s full and
1.0 m/s at one catcher's rain. A part whose outlet points down is a drop: the water falls freely
through it from rest, taking √(2 L / g) (0.45 s for a 1 m part). It passes at most the capacity of
the same pipe laid level: falling water runs as a film on the wall and chokes the pipe once it fills
more than about a third of the bore, which at a fall speed of a few m/s is about the level full-bore
flow.
"""

from __future__ import annotations

import math
from functools import lru_cache

#: Standard gravity, m/s².
GRAVITY = 9.81
#: Manning roughness of smooth plastic (PVC) drain pipe, s/m^(1/3).
PVC_ROUGHNESS = 0.011
#: Fall of a "level" part: 1 in 50, the usual minimum for small gravity drains.
DRAIN_FALL = 0.02
#: Inner diameter (m) of the network's drains: Manning's full-bore flow of this pipe at PVC_ROUGHNESS
#: and DRAIN_FALL is 0.0101 m³/s, the rain of 3.6 one-square-metre catchers at 10 000 mm/h.
DRAIN_BORE = 0.106
#: Bisection steps for the inverse relation: 2π / 2^60 is far below double rounding of θ.
_BISECTIONS = 60


def area_fraction(theta: float) -> float:
    """A / A_full of a circular segment of central angle ``theta`` (0..2π)."""
    return (theta - math.sin(theta)) / (2.0 * math.pi)


def depth_fraction(theta: float) -> float:
    """d / D of the free surface bounding a segment of central angle ``theta``."""
    return 0.5 * (1.0 - math.cos(0.5 * theta))


def flow_fraction(theta: float) -> float:
    """Q / Q_full by Manning at the depth of central angle ``theta`` (constant n)."""
    if theta <= 0.0:
        return 0.0
    return area_fraction(theta) * ((theta - math.sin(theta)) / theta) ** (2.0 / 3.0)


def _bisect(f, target: float, low: float, high: float) -> float:
    """θ in [low, high] with f(θ) = target, for f increasing there."""
    for _ in range(_BISECTIONS):
        mid = 0.5 * (low + high)
        if f(mid) < target:
            low = mid
        else:
            high = mid
    return 0.5 * (low + high)


#: Central angle at which Manning's partly full flow first equals the full-bore flow (d/D ≈ 0.82).
THETA_AT_CAPACITY = _bisect(flow_fraction, 1.0, math.pi, 1.5 * math.pi + 1.0)


@lru_cache(maxsize=4096)
def theta_for_flow(q: float) -> float:
    """Central angle of the normal depth at Q / Q_full = ``q``: 2π (full) at q >= 1, 0 at q <= 0."""
    if not q > 0.0:
        return 0.0
    if q >= 1.0:
        return 2.0 * math.pi
    return _bisect(flow_fraction, q, 0.0, THETA_AT_CAPACITY)


def fill_for_flow(q: float) -> float:
    """Fraction of the bore's cross-section that a flow of Q / Q_full = ``q`` fills: what a level part
    carrying that flow holds of its volume, the ``fill`` the viewer draws."""
    return area_fraction(theta_for_flow(q))


def depth_for_flow(q: float) -> float:
    """d / D of the water in a level pipe carrying Q / Q_full = ``q``."""
    return depth_fraction(theta_for_flow(q))


def manning_capacity(bore: float, roughness: float = PVC_ROUGHNESS, fall: float = DRAIN_FALL) -> float:
    """Full-bore flow (m³/s) of a round pipe of inner diameter ``bore`` m by Manning's equation."""
    area = math.pi * bore * bore / 4.0
    return area * (bore / 4.0) ** (2.0 / 3.0) * math.sqrt(fall) / roughness


def fall_time(length: float) -> float:
    """Seconds to fall ``length`` m from rest."""
    return math.sqrt(2.0 * length / GRAVITY)
