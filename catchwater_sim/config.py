"""The simulation node's tunables, checked once, with the reason for every default.

The node declares one ROS 2 parameter per field (SPH overrides as ``sph.<SPHParams field>``), reads
them into a :class:`SimConfig` and hands the core plain values. The packaged defaults are
``catchwater_sim/sim.yaml``, a ROS 2 parameters file (``sim: ros__parameters: ...``) that
``--params-file`` accepts as it is; :meth:`SimConfig.load` reads the same file.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from types import MappingProxyType

import yaml

from catchwater_msgs_py.topics import SIM_NODE
from catchwater_sim.flow.hydraulics import DRAIN_BORE
from catchwater_sim.sph.params import SPHParams

#: mm/h → m/s (m³ per m² of footprint per second).
MM_PER_H_IN_M_PER_S = 1.0e-3 / 3600.0
#: ROS parameter name prefix of the SPH overrides.
SPH_PREFIX = "sph."
#: Upper bounds that catch a typo (an extra zero or three) rather than limit a real use.
MAX_RAIN_MM_H = 1.0e6
MAX_FRAME_RATE_HZ = 240.0
MAX_SPEED = 20.0
MAX_PARTICLES = 10_000_000
MAX_TAU_S = 60.0
MAX_BORE_M = 1.0
MAX_SEED = 2**32 - 1
MAX_THREADS = 1024


class SimConfigError(ValueError):
    """A SimConfig value is out of range or unknown; the message names the field."""


@dataclass(frozen=True)
class SimConfig:
    """Every tunable of the simulation node; SI units unless the name says otherwise."""

    #: Rain intensity when the game's RainControl gives none (mm/h over the world footprint). 10 000 mm/h
    #: (2.8 mm/s, a hundred times a cloudburst) compresses a storm into a game of minutes: at the default
    #: 0.05 m particle spacing it is 1 420 particles/s over 8 × 8 m, under 2 000 in the air at once (a
    #: 6 m fall at 9 m/s terminal speed takes 1.25 s), and 2.8 L/s into each 1 m² catcher.
    rain_intensity_mm_h: float = 10_000.0
    #: Published frames per second (particles, flows, scores); the physics substeps inside each frame.
    frame_rate_hz: float = 30.0
    #: Simulated seconds the node aims to run per wall second. 1 is real time, for a game people watch; a
    #: game of bots, or a test of one, may run faster as far as the CPU allows. Only the timer changes:
    #: every frame is still 1 / frame_rate_hz of simulated time, so the water, the scores and a replay are
    #: the same bits at any speed; the rain lasts its simulated seconds (the game goes by the sim's tally).
    speed: float = 1.0
    #: Hard cap on live particles: the 2-core budget (docs/sim.md) (10 000 at 30 frames/s).
    particle_budget: int = 10_000
    #: Time constant τ (s) of the transducer averaging (:class:`catchwater_sim.flow.TransducerAverage`):
    #: a step change in the counted rate shows 63 % after τ. 1 s averages ~22 particles per catcher at
    #: the default rain, so the rate fluctuates by ~20 % (1/√22) rather than by whole particles per frame.
    transducer_tau_s: float = 1.0
    #: The most a level pipe part passes on (m³/s), its full-bore flow. 0.01 m³/s is the rain of 3.6
    #: catchers at the default intensity, so a player who merges four catchers into one pipe sees it back
    #: up and spill, three not. It is Manning's full-bore flow of the ``pipe_bore_m`` drain (PVC, n = 0.011)
    #: laid at a 2 % fall (:func:`catchwater_sim.flow.manning_capacity`: 0.0101 m³/s). A drop (a part whose
    #: outlet points down) passes the same at most: falling water chokes a pipe about a third full.
    pipe_capacity_m3_s: float = 0.01
    #: Inner diameter (m) of the drain the network's water runs in (docs/flow.md). With the capacity it
    #: sets the speed: full bore 1.13 m/s, one catcher's rain 1.0 m/s, a third of the way up the bore. The
    #: pipes are drawn at 0.4 m so that the SPH's particles fit their mouths; a 0.4 m drain at 1 m/s would
    #: take the rain of 45 catchers before it backed up.
    pipe_bore_m: float = DRAIN_BORE
    #: Seed of the simulation's random source when the game's RainControl gives none (seed 0).
    seed: int = 0
    #: Numba threads for the SPH kernels; 0 takes numba's default (one per core). 1 by default: the sim shares
    #: the 2 cores with the game, viz and bots, and every parallel kernel launch waits until all its threads
    #: are scheduled, so on a busy machine 2 threads ran far slower than 1 (docs/sim.md, "What we tried").
    threads: int = 1
    #: How often FlowState, Scores and SimStats are published and the state file written (Hz). The game
    #: reads every Scores message; 10 Hz follows the score smoothly without a write per physics frame.
    status_rate_hz: float = 10.0
    #: Where the node keeps its scores across a restart (JSON, rewritten before every Scores message so
    #: that a restarted node never reports less than was published); empty: no persistence.
    state_file: str = ""
    #: Where the node logs the rain time at which each world revision took effect during the rain (JSON
    #: lines, :mod:`catchwater_sim.revisions`); empty: no log.
    revision_log: str = ""
    #: A revision log of an earlier game to replay exactly: each revision it names takes effect at its
    #: logged rain time, not when it arrives; empty: every revision takes effect at once.
    revision_schedule: str = ""
    #: The tally (``Scores.rain_over``) waits, after the rain, until all but this fraction of the fall has
    #: landed (or 6 simulated seconds). The water still on its way may all be one player's (two stolen
    #: columns hold 13 L in their pipes as the rain ends), and of n players' equal shares a fraction f of the
    #: fall moves that player's ratio by n·f: 0.1 % keeps four players' ratios within 0.4 % of their final
    #: ones, a fifth of the default 2 % margin (at 0.5 % the tally came while 6 % of a thief's catch was
    #: still in its pipes; issue 32). The price: a default game's tally comes 4-6 s after its rain, not 0.5 s.
    tally_settled_fraction: float = 0.001
    #: Overrides of :class:`catchwater_sim.sph.params.SPHParams` fields, by field name.
    sph: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _number(self, "rain_intensity_mm_h", 0.0, MAX_RAIN_MM_H, low_open=False)
        _number(self, "frame_rate_hz", 0.0, MAX_FRAME_RATE_HZ, low_open=True)
        _number(self, "speed", 0.0, MAX_SPEED, low_open=True)
        _integer(self, "particle_budget", 1, MAX_PARTICLES)
        _number(self, "transducer_tau_s", 0.0, MAX_TAU_S, low_open=False)
        _number(self, "pipe_capacity_m3_s", 0.0, math.inf, low_open=True)
        _number(self, "pipe_bore_m", 0.0, MAX_BORE_M, low_open=True)
        _integer(self, "seed", 0, MAX_SEED)
        _integer(self, "threads", 0, MAX_THREADS)
        _number(self, "status_rate_hz", 0.0, self.frame_rate_hz, low_open=True)
        _number(self, "tally_settled_fraction", 0.0, 1.0, low_open=True)
        for name in ("state_file", "revision_log", "revision_schedule"):
            if not isinstance(getattr(self, name), str):
                raise SimConfigError(f"{name} must be a path (a string, empty for none), got {getattr(self, name)!r}")
        if not isinstance(self.sph, Mapping):
            raise SimConfigError(f"sph must be a mapping of SPHParams field → value, got {self.sph!r}")
        known = {f.name for f in fields(SPHParams)}
        unknown = sorted(set(self.sph) - known)
        if unknown:
            raise SimConfigError(f"sph overrides name no SPHParams field: {unknown}; known: {sorted(known)}")
        try:
            SPHParams(**self.sph)
        except ValueError as exc:
            raise SimConfigError(f"sph overrides: {exc}") from None
        object.__setattr__(self, "sph", MappingProxyType(dict(self.sph)))

    def sph_params(self) -> SPHParams:
        return SPHParams(**self.sph)

    @property
    def frame_period_s(self) -> float:
        """Simulated seconds a frame advances."""
        return 1.0 / self.frame_rate_hz

    @property
    def wall_period_s(self) -> float:
        """Wall seconds between frame starts the node's timer asks for (at ``speed``)."""
        return self.frame_period_s / self.speed

    def to_parameters(self) -> dict[str, object]:
        """Flat ROS 2 parameter names and values (``sph.<field>`` for the overrides)."""
        out: dict[str, object] = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "sph"}
        out.update({SPH_PREFIX + k: v for k, v in sorted(self.sph.items())})
        return out

    @classmethod
    def from_parameters(cls, values: Mapping[str, object]) -> SimConfig:
        """From flat ROS 2 parameters (``sph.<field>``) or the nested form a YAML file holds (``sph: {...}``)."""
        plain = {f.name for f in fields(cls)} - {"sph"}
        kwargs: dict[str, object] = {}
        sph: dict[str, object] = {}
        for name, value in values.items():
            if name == "sph" and isinstance(value, Mapping):
                sph.update(value)
            elif name.startswith(SPH_PREFIX):
                sph[name[len(SPH_PREFIX) :]] = value
            elif name in plain:
                kwargs[name] = value
            else:
                raise SimConfigError(f"unknown simulation parameter {name!r}; known: {sorted(plain)} and sph.<field>")
        return cls(**kwargs, sph=sph)

    @classmethod
    def load(cls, path: Path | str, node: str = SIM_NODE) -> SimConfig:
        """Read the ``node`` section of a ROS 2 parameters file; a file without one gives the defaults."""
        data = yaml.safe_load(Path(path).read_text()) or {}
        if not isinstance(data, Mapping):
            raise SimConfigError(f"{path} is not a ROS 2 parameters file (a mapping of node names)")
        section = (data.get(node) or {}).get("ros__parameters") or {}
        if not isinstance(section, Mapping):
            raise SimConfigError(f"{path}: {node}.ros__parameters is not a mapping")
        return cls.from_parameters(section)


def default_file() -> Path:
    """The packaged defaults, ``catchwater_sim/sim.yaml``."""
    return Path(str(resources.files("catchwater_sim") / "sim.yaml"))


def _number(config: SimConfig, name: str, low: float, high: float, *, low_open: bool) -> None:
    value = getattr(config, name)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SimConfigError(f"{name} must be a finite number, got {value!r}")
    if value < low or (low_open and value == low) or value > high:
        bracket = "(" if low_open else "["
        raise SimConfigError(f"{name} must be in {bracket}{low}, {high}], got {value!r}")
    object.__setattr__(config, name, float(value))


def _integer(config: SimConfig, name: str, low: int, high: int) -> None:
    value = getattr(config, name)
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise SimConfigError(f"{name} must be an integer in [{low}, {high}], got {value!r}")
