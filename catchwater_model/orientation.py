"""The 24 grid-aligned orientations of a cube, as a group.

A part's orientation is one of the 24 proper rotations that map the grid onto
itself (six faces may face the viewer, then four may face up). We
hold it as an index 0–23 into a fixed table of integer rotation matrices; the
unit quaternion (ROS order x, y, z, w) is derived from the matrix. Index 0 is
the identity. Everything that is not exactly one of the 24 — a NaN, a
non-unit quaternion, a rotation a degree off the grid — is rejected with
:class:`InvalidOrientation`, never rounded to the nearest element.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence

import numpy as np

COUNT = 24
IDENTITY = 0

#: Tolerance on |q| − 1 and on the matrix entries when matching a quaternion.
QUATERNION_TOLERANCE = 1e-6


class InvalidOrientation(ValueError):
    """The value given is not one of the 24 grid-aligned orientations."""


def _all_rotations() -> np.ndarray:
    mats = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1, -1), repeat=3):
            m = np.zeros((3, 3), dtype=np.int64)
            for row, (col, s) in enumerate(zip(perm, signs, strict=True)):
                m[row, col] = s
            if round(np.linalg.det(m)) == 1:
                mats.append(m)
    # Identity first, then a stable lexicographic order of the flattened entries.
    mats.sort(key=lambda m: (not np.array_equal(m, np.eye(3, dtype=np.int64)), tuple(-m.ravel())))
    out = np.array(mats, dtype=np.int64)
    out.setflags(write=False)
    return out


#: (24, 3, 3) integer rotation matrices; ``MATRICES[i] @ v`` rotates a column vector.
MATRICES = _all_rotations()
assert MATRICES.shape == (COUNT, 3, 3)

_INDEX_OF = {m.tobytes(): i for i, m in enumerate(MATRICES)}


def _quaternion_from_matrix(m: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w) of a proper rotation matrix, sign fixed so the first nonzero of (w, x, y, z) is > 0."""
    m = m.astype(float)
    t = m[0, 0] + m[1, 1] + m[2, 2]
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        w, x, y, z = 0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        w, x, y, z = (m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        w, x, y, z = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        w, x, y, z = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s
    for c in (w, x, y, z):
        if abs(c) > 1e-12:
            if c < 0:
                w, x, y, z = -w, -x, -y, -z
            break
    return (x, y, z, w)


QUATERNIONS = tuple(_quaternion_from_matrix(m) for m in MATRICES)


def _is_int(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def check_index(index: int) -> int:
    """Return ``index`` if it names one of the 24 orientations, else raise."""
    if not _is_int(index) or not 0 <= index < COUNT:
        raise InvalidOrientation(f"orientation index must be an integer in 0..{COUNT - 1}, got {index!r}")
    return int(index)


def matrix(index: int) -> np.ndarray:
    """Integer 3×3 rotation matrix of orientation ``index`` (read-only)."""
    return MATRICES[check_index(index)]


def quaternion(index: int) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w) of orientation ``index``."""
    return QUATERNIONS[check_index(index)]


def from_matrix(m) -> int:
    """Index of an exact integer rotation matrix; raises if it is not one of the 24."""
    try:
        arr = np.asarray(m)
    except ValueError:
        raise InvalidOrientation("not a 3×3 matrix") from None
    real = np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)
    if not real or arr.shape != (3, 3) or not np.all(np.isfinite(arr)) or not np.array_equal(arr, np.round(arr)):
        raise InvalidOrientation("not a grid-aligned rotation matrix")
    key = arr.astype(np.int64).tobytes()
    if key not in _INDEX_OF:
        raise InvalidOrientation("matrix is not one of the 24 proper grid rotations")
    return _INDEX_OF[key]


def from_quaternion(q, tol: float = QUATERNION_TOLERANCE) -> int:
    """Index of a unit quaternion (x, y, z, w); q and −q are the same rotation.

    Rejects NaN/Inf, a norm further than ``tol`` from 1, and any rotation whose
    matrix is not within ``tol`` of one of the 24 grid rotations.
    """
    try:
        x, y, z, w = (float(c) for c in q)
    except (TypeError, ValueError) as exc:
        raise InvalidOrientation(f"quaternion must be 4 numbers (x, y, z, w): {exc}") from None
    if not all(math.isfinite(c) for c in (x, y, z, w)):
        raise InvalidOrientation("quaternion has a NaN or infinite component")
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if abs(norm - 1.0) > tol:
        raise InvalidOrientation(f"quaternion is not unit length (|q| = {norm:.9g})")
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    m = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    rounded = np.round(m)
    if np.max(np.abs(m - rounded)) > tol:
        raise InvalidOrientation("quaternion is not a grid-aligned rotation (not a multiple of 90° about the axes)")
    return from_matrix(rounded)


def compose(a: int, b: int) -> int:
    """Index of the rotation 'first b, then a' (matrix product A·B)."""
    return int(_COMPOSE[check_index(a), check_index(b)])


def inverse(index: int) -> int:
    """Index of the inverse rotation (the transpose)."""
    return int(_INVERSE[check_index(index)])


def quarter_turn(axis: int, turns: int = 1) -> int:
    """Index of ``turns`` × 90° right-handed about world axis 0=x, 1=y, 2=z."""
    if not _is_int(axis) or axis not in (0, 1, 2):
        raise InvalidOrientation(f"axis must be 0, 1 or 2, got {axis!r}")
    if not _is_int(turns):
        raise InvalidOrientation(f"turns must be an integer count of quarter turns, got {turns!r}")
    c = [1, 0, -1, 0][turns % 4]
    s = [0, 1, 0, -1][turns % 4]
    m = np.eye(3, dtype=np.int64)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    return from_matrix(m)


def turn(index: int, axis: int, turns: int = 1) -> int:
    """Turn a placed orientation about a *world* axis (what a player's key does)."""
    return compose(quarter_turn(axis, turns), index)


def pointing(part, wanted: Mapping[int, Sequence[int]]) -> int:
    """The first orientation that turns connector ``k`` of ``part`` to ``wanted[k]`` for every ``k``, and a
    catcher's mouth up: how a builder names a part's orientation by where its pipes go.

    ``part`` is a :class:`catchwater_model.parts.PartType` (anything with ``connectors`` and ``mouth``);
    raises :class:`InvalidOrientation` when no orientation does it.
    """
    for index in range(COUNT):
        if part.mouth is not None and rotate(index, part.mouth) != (0, 0, 1):
            continue
        if all(rotate(index, part.connectors[k]) == tuple(d) for k, d in wanted.items()):
            return index
    raise InvalidOrientation(f"no orientation of {getattr(part, 'name', part)!r} turns its connectors to {wanted}")


def rotate(index: int, vector) -> tuple[int, int, int]:
    """Rotate an integer grid vector by orientation ``index``."""
    try:
        grid = not isinstance(vector, (str, bytes)) and len(vector) == 3 and all(_is_int(c) for c in vector)
    except TypeError:
        grid = False
    if not grid:
        raise ValueError(f"a grid vector is three integers, got {vector!r}")
    v = matrix(index) @ np.asarray(vector, dtype=np.int64)
    return (int(v[0]), int(v[1]), int(v[2]))


_COMPOSE = np.array([[_INDEX_OF[(MATRICES[a] @ MATRICES[b]).tobytes()] for b in range(COUNT)] for a in range(COUNT)])
_INVERSE = np.array([_INDEX_OF[np.ascontiguousarray(MATRICES[i].T).tobytes()] for i in range(COUNT)])
