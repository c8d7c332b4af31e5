"""The pipe flow network (docs/flow.md): pure Python, no ROS, no SPH.

The SPH counts the water crossing each catcher's transducer and the rain falling into open upward
connectors; this network carries it from part to part and says where it leaves: re-emitted as
particles at open connectors and over full catchers' rims, or delivered to a zone's owner through a
downward connector on the ground layer. The rules, and what we decided where the rule is silent:

- Outlets (:mod:`.routing`): down first, else an even split among the level connectors; connectors
  with incoming flow, upward connectors and blocked (head-on) links are never outlets; a link carries
  water one way only; found in bounded time on any graph, loops of level pipes included.
- Transport (:mod:`.network`, :mod:`.parcels`): water takes each part's transit time to run through it,
  partly full pipe flow by Manning's equation along a level part and free fall down a drop
  (:mod:`.hydraulics`); a part holds at most its pipe volume and passes at most its capacity (the
  full-bore flow); beyond that water backs up part by part to the sources and overflows the catcher
  rim. A part with no outlet fills. The fill of a level part is the wetted fraction of its bore at the
  flow's normal depth (:func:`fill_for_flow`), what the viewer draws.
- Transducer counts become rates through :class:`TransducerAverage`, a low-pass that holds, never loses.
- Volume is conserved exactly every step (:attr:`FlowResult.ledger_residual`), results are
  deterministic (sorted iteration), and :meth:`FlowNetwork.rebuild` carries the water of parts that
  survive a world revision and returns that of removed ones as :class:`Release`.
"""

from .hydraulics import depth_for_flow, fill_for_flow, manning_capacity
from .model import (
    RIM,
    Emission,
    FlowParams,
    FlowResult,
    InvalidInflow,
    InvalidNetwork,
    PartFlowState,
    Release,
    full_bore_velocity,
)
from .network import FlowNetwork
from .transducer import TransducerAverage

__all__ = [
    "RIM",
    "Emission",
    "FlowNetwork",
    "FlowParams",
    "FlowResult",
    "InvalidInflow",
    "InvalidNetwork",
    "PartFlowState",
    "Release",
    "TransducerAverage",
    "depth_for_flow",
    "fill_for_flow",
    "full_bore_velocity",
    "manning_capacity",
]
