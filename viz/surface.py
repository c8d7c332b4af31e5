"""The free water as a surface: a triangle mesh reconstructed from the particle cloud, and spray as drops.

Particles drawn as dots read as snow, not water. ``pysplashsurf`` (bindings of
splashsurf, a reconstruction library made for SPH) turns the cloud into the
iso-surface of its smoothed density, so a jet reads as a jet and a pool as a
body of water. A particle with too few neighbours to take part in a surface
(a drop in flight, the rain) is *spray*: it is left out of the reconstruction
and drawn as a drop of the particle's own size instead.

Pure: takes positions, returns arrays; imports neither rclpy nor rerun. The
bridge reconstructs in a child process (:class:`SurfaceProcess`): the library
holds the GIL for the whole call, which in the bridge's own process would
stall the ROS callback and lose particle frames.
"""

from __future__ import annotations

import math
import multiprocessing
import signal
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, fields

import numpy as np
import pysplashsurf

#: Equivalent-sphere radius of one particle at the simulation's default 0.05 m spacing, m:
#: (4/3)·π·r³ = spacing³, so that the particles of a block sum to the block's volume.
DEFAULT_PARTICLE_RADIUS_M = 0.05 * (3.0 / (4.0 * math.pi)) ** (1.0 / 3.0)
#: Kernel smoothing length, in particle radii (the kernel's support is twice this).
DEFAULT_SMOOTHING_LENGTH = 1.5
#: Iso level of the smoothed colour field where the surface is drawn (0..1 of rest density).
DEFAULT_ISO_LEVEL = 0.6
#: Edge of the marching-cubes grid, in particle radii: coarser is faster and lighter, finer is rounder.
DEFAULT_CUBE_SIZE = 1.5
#: A particle with fewer other particles than this around it is spray (see :func:`spray_mask`).
DEFAULT_SPRAY_NEIGHBOURS = 6
#: Most surfaces reconstructed per second; frames in between are skipped (counted, not queued).
DEFAULT_RATE_HZ = 15.0
#: The spray count uses a dense grid up to this many cells per particle (plus a floor); sparser, a sorted one.
_DENSE_CELLS_PER_PARTICLE = 200
_DENSE_CELLS_MIN = 1_000_000
#: Rest density handed to the library, kg/m³ (only the ratio to the particle mass matters).
_REST_DENSITY = 1000.0
#: One thread: the bridge shares its cores with the simulation, and splashsurf's thread pool costs more
#: CPU per surface for a wall-time gain only on idle cores (docs/viz.md, "What we tried").
_THREADED = False


@dataclass(frozen=True)
class SurfaceParams:
    """How the surface is reconstructed; every field has a ROS parameter ``surface_<field>`` of the viz node."""

    particle_radius: float = DEFAULT_PARTICLE_RADIUS_M
    smoothing_length: float = DEFAULT_SMOOTHING_LENGTH
    iso_level: float = DEFAULT_ISO_LEVEL
    cube_size: float = DEFAULT_CUBE_SIZE
    spray_neighbours: int = DEFAULT_SPRAY_NEIGHBOURS
    rate_hz: float = DEFAULT_RATE_HZ

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "spray_neighbours":
                if not (isinstance(value, int) and value >= 0):
                    raise ValueError(f"surface spray_neighbours must be a whole number >= 0, got {value!r}")
            elif not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"surface {f.name} must be a positive number, got {value!r}")
        if self.iso_level >= 1.0:
            raise ValueError(f"surface iso_level must be below 1 (of rest density), got {self.iso_level!r}")

    @property
    def support_m(self) -> float:
        """Radius within which particles see each other (the kernel's compact support), m."""
        return 2.0 * self.smoothing_length * self.particle_radius


@dataclass(frozen=True)
class WaterMesh:
    """Vertices (N, 3) float32 m, triangles (M, 3) uint32, unit vertex normals (N, 3) float32."""

    vertices: np.ndarray
    triangles: np.ndarray
    normals: np.ndarray

    @classmethod
    def empty(cls) -> WaterMesh:
        return cls(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32), np.zeros((0, 3), np.float32))


@dataclass(frozen=True)
class Surface:
    """The free water of one frame: the surface mesh, the spray drops' centres (K, 3) float32 and their
    indices in the frame's cloud (K,), so that what else the cloud says of them (their speed) can be drawn."""

    mesh: WaterMesh
    spray: np.ndarray
    spray_index: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))


def spray_mask(xyz: np.ndarray, support_m: float, min_neighbours: int) -> np.ndarray:
    """True for particles with fewer than ``min_neighbours`` others in their 3 × 3 × 3 block of grid cells.

    The grid's cells are ``support_m`` wide, so every particle within the kernel's support is counted
    (and some up to twice as far): a counting rule that costs a histogram, not a neighbour search.
    """
    n = len(xyz)
    if n == 0 or min_neighbours == 0:
        return np.zeros(n, bool)
    cell = np.floor(np.asarray(xyz, np.float64) / support_m).astype(np.int64)
    cell -= cell.min(axis=0) - 1  # every cell and its neighbours have non-negative indices
    dims = cell.max(axis=0) + 2
    key = (cell[:, 0] * dims[1] + cell[:, 1]) * dims[2] + cell[:, 2]
    offsets = [(dx * dims[1] + dy) * dims[2] + dz for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)]
    if int(np.prod(dims)) <= _DENSE_CELLS_PER_PARTICLE * n + _DENSE_CELLS_MIN:
        counts = np.bincount(key, minlength=int(np.prod(dims)))  # a dense grid: one gather per neighbour cell
        around = sum(counts[key + o] for o in offsets)
    else:  # far-flung particles: count over the occupied cells only
        keys, occupied = np.unique(key, return_counts=True)
        around = np.zeros(n, np.int64)
        for o in offsets:
            at = np.minimum(np.searchsorted(keys, key + o), len(keys) - 1)
            around += np.where(keys[at] == key + o, occupied[at], 0)
    return around - 1 < min_neighbours


def reconstruct(xyz: np.ndarray, params: SurfaceParams | None = None) -> Surface:
    """The surface of the particles at ``xyz`` (N, 3) m and the spray left out of it; empty for no particles."""
    params = params or SurfaceParams()
    xyz = np.ascontiguousarray(xyz, dtype=np.float32)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise ValueError(f"particle positions must be an (N, 3) array, got shape {xyz.shape}")
    if not np.isfinite(xyz).all():
        raise ValueError("particle positions must be finite")
    spray = spray_mask(xyz, params.support_m, params.spray_neighbours)
    body, drops, index = xyz[~spray], xyz[spray], np.flatnonzero(spray)
    if len(body) == 0:
        return Surface(WaterMesh.empty(), drops, index)
    mesh, _ = pysplashsurf.reconstruction_pipeline(
        body,
        particle_radius=params.particle_radius,
        rest_density=_REST_DENSITY,
        smoothing_length=params.smoothing_length,
        cube_size=params.cube_size,
        iso_surface_threshold=params.iso_level,
        compute_normals=True,
        multi_threading=_THREADED,
    )
    vertices = np.asarray(mesh.mesh.vertices, np.float32)
    if len(vertices) == 0:
        return Surface(WaterMesh.empty(), drops, index)
    normals = np.asarray(mesh.point_attributes["normals"], np.float32)
    triangles = np.asarray(mesh.mesh.triangles).astype(np.uint32)
    return Surface(WaterMesh(vertices, triangles, normals), drops, index)


def _leave_interrupts_to_the_parent() -> None:
    """Ctrl-C reaches the whole process group: the bridge stops, and closes the child itself."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class SurfaceProcess:
    """:func:`reconstruct` in a child process, called from one thread at a time.

    splashsurf keeps the GIL through a whole reconstruction (docs/viz.md), so in the bridge's process it
    would hold up the particle callback; waiting on a child releases it. The child is started with
    ``spawn`` (the bridge has threads; forking it is unsafe) when this is made, not at the first frame.
    """

    def __init__(self, params: SurfaceParams | None = None):
        self._params = params or SurfaceParams()
        self._pool = ProcessPoolExecutor(
            max_workers=1, mp_context=multiprocessing.get_context("spawn"), initializer=_leave_interrupts_to_the_parent
        )
        self._pool.submit(reconstruct, np.zeros((0, 3), np.float32), self._params)

    def __call__(self, xyz: np.ndarray) -> Surface:
        return self._pool.submit(reconstruct, np.ascontiguousarray(xyz, dtype=np.float32), self._params).result()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)
