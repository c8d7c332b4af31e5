"""Plain data of the flow network: its tunables and what one step returns.

It is built from the world's own placed parts, links and zones (:mod:`catchwater_model.world`).

Every volume is in m³, every rate in m³/s, every position in metres in the
world frame (REP-103, ground at z = 0), every time in seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .hydraulics import DRAIN_BORE, DRAIN_FALL, GRAVITY, PVC_ROUGHNESS, manning_capacity

Vec3i = tuple[int, int, int]
Vec3 = tuple[float, float, float]

#: ``Emission.connector`` of water overflowing a catcher's rim (it is not a connector).
RIM = -1

#: Length of one arm, from the cell centre to the cell face, in cell edges.
ARM_LENGTH_CELLS = 0.5
#: A part that holds less than this fraction of its volume and receives nothing is dry: the flow
#: directions of its links are forgotten once the part at their other end is dry too.
DRY_FILL = 1e-6


class InvalidNetwork(ValueError):
    """The parts, links, zones or world size do not describe a network the game allows."""


class InvalidInflow(ValueError):
    """A step's time step or inflow rates are not usable (unknown part, wrong connector, negative, NaN)."""


def full_bore_velocity(radius: float) -> float:
    """A jet's speed scale (m/s) out of a pipe of ``radius`` m: the critical velocity √(g·D), Froude number 1.

    The simulation re-emits open-ended pipes' water as particles at least this fast (1.98 m/s for the
    0.2 m pipes as drawn).
    """
    return math.sqrt(GRAVITY * 2.0 * radius)


@dataclass(frozen=True)
class FlowParams:
    """Tunables of the network (:mod:`.hydraulics` says what they mean for the water).

    ``bore``: inner diameter (m) of the pipe the water runs in; ``None`` takes each part's drawn bore.
    ``capacity``: full-bore flow of a level part, m³/s; ``None`` takes Manning's for the bore at
    ``roughness`` (Manning n) and ``fall`` (slope of a level part). ``cell_size``: cell edge, m.
    ``dry_fill``: see :data:`DRY_FILL`.
    """

    capacity: float | None = None
    cell_size: float = 1.0
    dry_fill: float = DRY_FILL
    bore: float | None = DRAIN_BORE
    roughness: float = PVC_ROUGHNESS
    fall: float = DRAIN_FALL

    def __post_init__(self) -> None:
        if self.capacity is not None and not (math.isfinite(self.capacity) and self.capacity > 0):
            raise ValueError(f"capacity must be a finite positive rate in m³/s or None, got {self.capacity!r}")
        if self.bore is not None and not (math.isfinite(self.bore) and self.bore > 0):
            raise ValueError(f"bore must be a finite positive diameter in m or None, got {self.bore!r}")
        for name in ("cell_size", "roughness", "fall"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and positive, got {value!r}")
        if not (math.isfinite(self.dry_fill) and 0 <= self.dry_fill < 1):
            raise ValueError(f"dry_fill must be a fraction in [0, 1), got {self.dry_fill!r}")

    def bore_for(self, radius: float) -> float:
        """Inner diameter (m) of the water's pipe in a part drawn with ``radius`` (cell units)."""
        return 2.0 * radius * self.cell_size if self.bore is None else self.bore

    def capacity_for(self, bore: float) -> float:
        """Full-bore flow (m³/s) of a level part of inner diameter ``bore`` m."""
        return manning_capacity(bore, self.roughness, self.fall) if self.capacity is None else self.capacity


@dataclass(frozen=True)
class Emission:
    """Water the simulation must re-emit as particles during this step.

    ``connector`` is the connector it leaves by, or :data:`RIM` for a catcher's overflow; ``position``
    is the mouth's centre on the cell face (or the rim's centre), ``direction`` the outward unit vector.
    ``volume`` = ``rate`` × dt.
    """

    part_id: int
    connector: int
    position: Vec3
    direction: Vec3
    rate: float
    volume: float


@dataclass(frozen=True)
class Release:
    """Water held by a part that a new world revision removed: re-emit it at ``position`` (its cell centre)."""

    part_id: int
    position: Vec3
    volume: float


@dataclass(frozen=True)
class PartFlowState:
    """One part after a step (the fields of ``catchwater_msgs/PartFlow``).

    ``inflow``: rate that entered and stayed (from linked parts, its transducer and rain in its open
    mouths), after anything that backed up was refused. ``outflow``: rate out of each connector, in link
    table order (0 for connectors that are not outlets). ``fill``: stored / volume, 0..1; for a level
    part carrying a steady flow it is the wetted fraction of the bore, :func:`.hydraulics.fill_for_flow`.
    ``transducer_rate`` echoes the step's input; ``emission_rate`` sums this part's emissions.
    """

    part_id: int
    inflow: float
    outflow: tuple[float, ...]
    fill: float
    stored: float
    transducer_rate: float
    emission_rate: float


@dataclass(frozen=True)
class FlowResult:
    """Everything one step did. The ledger is exact up to rounding:
    ``volume_in == (stored_after - stored_before) + volume_delivered + volume_emitted``.
    """

    dt: float
    parts: tuple[PartFlowState, ...]
    emissions: tuple[Emission, ...]
    #: m³ delivered to each zone owner's ground this step (owners with nothing delivered are absent).
    delivered: dict[int, float]
    #: m³ delivered to ground cells that no zone covers.
    delivered_unowned: float
    volume_in: float
    volume_delivered: float
    volume_emitted: float
    stored_before: float
    stored_after: float

    def part(self, part_id: int) -> PartFlowState:
        for state in self.parts:
            if state.part_id == part_id:
                return state
        raise KeyError(f"no part {part_id} in this flow result")

    @property
    def ledger_residual(self) -> float:
        """volume in − (Δstored + delivered + emitted), m³: zero but for rounding."""
        return self.volume_in - (self.stored_after - self.stored_before) - self.volume_delivered - self.volume_emitted
