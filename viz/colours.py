"""Colours of everything the bridge draws, chosen once so views stay consistent.

Players get stable colours by id (their parts, zone, cursor outline and score
series share one). Particles are coloured by speed through a lookup table,
so colouring 20 000 points is one integer gather, not per-point Python.
Ghost parts are their player's colour tinted green / red for legal / illegal
(no player colour is pure green or red), and so are their open-connector arrows.
"""

from __future__ import annotations

import numpy as np

RGB = tuple[int, int, int]
RGBA = tuple[int, int, int, int]

#: Owner colours, indexed by player id (ids start at 1); no pure green or red (the ghost colours).
PLAYER_PALETTE: tuple[RGB, ...] = (
    (230, 120, 20),  # orange
    (150, 70, 200),  # purple
    (225, 190, 30),  # yellow
    (220, 60, 150),  # magenta
    (20, 160, 150),  # teal
    (150, 100, 50),  # brown
    (110, 130, 40),  # olive
    (120, 120, 130),  # slate
)
#: Parts are see-through so the water inside them shows (alpha out of 255).
PART_ALPHA = 90
INNER_ALPHA = 40
#: Ground zones are opaque pale paint (the owner's colour this far towards white): a see-through slab is sorted
#: with the see-through water by distance alone and would be drawn over water standing on it.
ZONE_PALENESS = 0.7
GHOST_ALPHA = 70
GHOST_LEGAL: RGB = (40, 200, 60)
GHOST_ILLEGAL: RGB = (230, 40, 40)
#: How far a ghost's colour is pulled from the player's towards green (legal) or red (illegal).
GHOST_LEGAL_TINT = 0.3
GHOST_ILLEGAL_TINT = 0.6
WATER: RGBA = (30, 110, 230, 200)
#: A stream from an outlet: the water's blue, opaque (a thin tube must show from across the world).
STREAM: RGBA = (40, 120, 235, 255)
#: Drops in flight: the water's blue, nearly opaque (a drop is small, a see-through one would vanish).
SPRAY: RGBA = (60, 140, 240, 230)
BOUNDS: RGB = (140, 140, 150)
#: The fair-share mark across a player's bar: dark, to show over any player colour and the light theme.
FAIR_SHARE_MARK: RGB = (40, 40, 40)

#: Particle colour ramp, slow → fast: deep blue, cyan, near white (falling rain reads as bright streaks).
SPEED_STOPS: tuple[tuple[float, RGB], ...] = (
    (0.0, (20, 70, 220)),
    (0.5, (40, 190, 240)),
    (1.0, (235, 250, 255)),
)
SLOW: RGB = SPEED_STOPS[0][1]
#: Speed at the top of the ramp, m/s: a large raindrop's terminal speed.
SPEED_FULL_SCALE_M_PER_S = 9.0
_LUT_SIZE = 256


def player_colour(player: int) -> RGB:
    return PLAYER_PALETTE[(int(player) - 1) % len(PLAYER_PALETTE)]


def with_alpha(rgb: RGB, alpha: int) -> RGBA:
    return (*rgb, alpha)


def _mix(a: RGB, b: RGB, share_of_b: float) -> RGB:
    return tuple(round(x + (y - x) * share_of_b) for x, y in zip(a, b, strict=True))


def ghost_colour(player: int, legal: bool) -> RGBA:
    """A player's ghost part: their colour, tinted green when it may be placed and red when not."""
    if legal:
        return with_alpha(_mix(player_colour(player), GHOST_LEGAL, GHOST_LEGAL_TINT), GHOST_ALPHA)
    return with_alpha(_mix(player_colour(player), GHOST_ILLEGAL, GHOST_ILLEGAL_TINT), GHOST_ALPHA)


#: A zone's collected water: the water's blue, this far towards the owner's colour (two zones' levels apart).
ZONE_WATER_TINT = 0.35
ZONE_WATER_ALPHA = 255


def zone_water_colour(player: int) -> RGBA:
    """The edges of the water standing on a player's zone: blue tinted with their colour."""
    return with_alpha(_mix(WATER[:3], player_colour(player), ZONE_WATER_TINT), ZONE_WATER_ALPHA)


def zone_colour(player: int) -> RGB:
    """The owner's colour paled towards white by :data:`ZONE_PALENESS`, opaque."""
    return _mix(player_colour(player), (255, 255, 255), ZONE_PALENESS)


def _pack(rgb: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 → (N,) uint32 0xRRGGBBAA, opaque (Rerun's packed colour layout)."""
    r, g, b = (rgb[:, i].astype(np.uint32) for i in range(3))
    return (r << 24) | (g << 16) | (b << 8) | np.uint32(0xFF)


def _ramp() -> np.ndarray:
    x = np.linspace(0.0, 1.0, _LUT_SIZE)
    stops = np.array([s for s, _ in SPEED_STOPS])
    rgb = np.stack([np.interp(x, stops, [c[i] for _, c in SPEED_STOPS]) for i in range(3)], axis=1)
    return _pack(np.rint(rgb).astype(np.uint8))


_SPEED_LUT = _ramp()


def speed_colours(speed: np.ndarray, full_scale: float = SPEED_FULL_SCALE_M_PER_S) -> np.ndarray:
    """Packed RGBA (N,) uint32 for per-particle speeds (m/s); speeds ≥ ``full_scale`` get the top colour."""
    if not full_scale > 0:
        raise ValueError(f"full_scale must be positive, got {full_scale!r}")
    index = np.asarray(speed, dtype=np.float32) * np.float32((_LUT_SIZE - 1) / full_scale)
    np.nan_to_num(index, copy=False, nan=0.0, posinf=_LUT_SIZE - 1, neginf=0.0)
    np.clip(index, 0, _LUT_SIZE - 1, out=index)
    return _SPEED_LUT[index.astype(np.intp)]
