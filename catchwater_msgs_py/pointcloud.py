"""numpy ↔ sensor_msgs/PointCloud2 without per-point Python work.

Writing packs all fields into one contiguous float32 block and hands the bytes
to the message (one copy). Reading returns numpy views straight onto the
message buffer (no copy). Every layout claim of an incoming cloud — field
offsets and types, point_step, row_step, data length — is checked first, so a
malformed cloud raises :class:`PointCloudError` instead of being read out of
bounds.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from sensor_msgs.msg import PointCloud2, PointField

from catchwater_msgs_py.stamps import header as make_header

#: PointField datatype code → numpy scalar type (sensor_msgs/PointField).
_DTYPES = {
    PointField.INT8: np.int8,
    PointField.UINT8: np.uint8,
    PointField.INT16: np.int16,
    PointField.UINT16: np.uint16,
    PointField.INT32: np.int32,
    PointField.UINT32: np.uint32,
    PointField.FLOAT32: np.float32,
    PointField.FLOAT64: np.float64,
}


class PointCloudError(ValueError):
    """The PointCloud2's declared layout disagrees with itself or its data."""


def to_pointcloud2(
    xyz: np.ndarray, fields: Mapping[str, np.ndarray] | None = None, *, header=None, stamp=0.0, frame_id: str = "world"
) -> PointCloud2:
    """Pack ``xyz`` (N, 3) and extra per-point ``fields`` (each (N,)) as float32 into an unorganised cloud."""
    xyz = np.asarray(xyz)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise PointCloudError(f"xyz must have shape (N, 3), got {xyz.shape}")
    n = xyz.shape[0]
    extra = dict(fields or {})
    names = ["x", "y", "z", *extra]
    if len(set(names)) != len(names):
        raise PointCloudError(f"duplicate field names in {names}")
    block = np.empty((n, len(names)), dtype=np.float32)
    block[:, :3] = xyz
    for col, (name, values) in enumerate(extra.items(), start=3):
        values = np.asarray(values)
        if values.shape != (n,):
            raise PointCloudError(f"field {name!r} must have shape ({n},), got {values.shape}")
        block[:, col] = values
    msg = PointCloud2()
    msg.header = header if header is not None else make_header(stamp, frame_id)
    msg.height = 1
    msg.width = n
    msg.fields = [
        PointField(name=name, offset=4 * i, datatype=PointField.FLOAT32, count=1) for i, name in enumerate(names)
    ]
    msg.is_bigendian = False
    msg.point_step = 4 * len(names)
    msg.row_step = msg.point_step * n
    msg.is_dense = True
    msg.data = block.tobytes()
    return msg


def from_pointcloud2(msg: PointCloud2) -> dict[str, np.ndarray]:
    """Field name → (height·width,) numpy view onto ``msg.data`` (read-only, no copy).

    Raises PointCloudError if any part of the declared layout is inconsistent.
    """
    n = int(msg.height) * int(msg.width)
    step = int(msg.point_step)
    if msg.is_bigendian:
        raise PointCloudError("big-endian point clouds are not supported")
    if n and step <= 0:
        raise PointCloudError(f"point_step must be positive, got {step}")
    if msg.height > 1 and int(msg.row_step) != step * int(msg.width):
        raise PointCloudError(
            f"row_step {msg.row_step} != point_step {step} × width {msg.width} (padded rows unsupported)"
        )
    if msg.height == 1 and n and int(msg.row_step) != step * n:
        raise PointCloudError(f"row_step {msg.row_step} != point_step {step} × width {n}")
    buf = memoryview(msg.data).cast("B") if not isinstance(msg.data, bytes | bytearray) else memoryview(msg.data)
    if len(buf) != n * step:
        raise PointCloudError(f"data has {len(buf)} bytes, layout needs {n} points × {step} bytes = {n * step}")
    raw = np.frombuffer(buf, dtype=np.uint8)
    out: dict[str, np.ndarray] = {}
    for f in msg.fields:
        if f.datatype not in _DTYPES:
            raise PointCloudError(f"field {f.name!r} has unknown datatype {f.datatype}")
        if f.count != 1:
            raise PointCloudError(f"field {f.name!r} has count {f.count}; only count 1 is supported")
        if f.name in out:
            raise PointCloudError(f"duplicate field {f.name!r}")
        dtype = np.dtype(_DTYPES[f.datatype])
        if f.offset < 0 or f.offset + dtype.itemsize > step:
            raise PointCloudError(
                f"field {f.name!r} at offset {f.offset} (+{dtype.itemsize} bytes) exceeds point_step {step}"
            )
        if n == 0:
            out[f.name] = np.empty(0, dtype=dtype)
            continue
        if f.offset % dtype.itemsize or step % dtype.itemsize:
            # Unaligned fields: fall back to a copy through a structured dtype.
            rec = np.dtype({"names": [f.name], "formats": [dtype], "offsets": [f.offset], "itemsize": step})
            out[f.name] = np.frombuffer(buf, dtype=rec)[f.name]
            continue
        view = np.ndarray(shape=(n,), dtype=dtype, buffer=raw, offset=f.offset, strides=(step,))
        view.setflags(write=False)
        out[f.name] = view
    return out


def xyz_of(cloud: Mapping[str, np.ndarray]) -> np.ndarray:
    """Stack the x, y, z fields of a read cloud into an (N, 3) float array (a copy)."""
    missing = [k for k in "xyz" if k not in cloud]
    if missing:
        raise PointCloudError(f"point cloud lacks field(s) {missing}")
    return np.stack([cloud["x"], cloud["y"], cloud["z"]], axis=1)
