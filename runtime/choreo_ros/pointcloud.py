"""sensor_msgs/PointCloud2 ↔ numpy, one `frombuffer` per cloud, never point by point.

Decoding reads the message's own layout — the x, y, z fields' offsets and types, `point_step`,
`row_step` (rows may be padded), `is_bigendian` — into a numpy structured dtype laid over the
byte buffer, and copies the three columns out into one (N, 3) float32 array in a single pass.
Decoding needs only the message's attributes, so it works on any object shaped like a
PointCloud2 (tests and benchmarks use that); encoding builds a real sensor_msgs message.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Dict

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import NDArray

# sensor_msgs/PointField datatypes → numpy type codes (without byte order).
POINTFIELD_TYPES: Dict[int, str] = {
    1: "i1",  # INT8
    2: "u1",  # UINT8
    3: "i2",  # INT16
    4: "u2",  # UINT16
    5: "i4",  # INT32
    6: "u4",  # UINT32
    7: "f4",  # FLOAT32
    8: "f8",  # FLOAT64
}
FLOAT32 = 7


class PointCloudError(ValueError):
    """A PointCloud2 whose layout cannot hold x, y, z points as it claims."""


def _layout(msg: Any) -> np.dtype:
    """The structured dtype of one point (x, y, z only, at their offsets, itemsize point_step)."""
    fields = {f.name: f for f in msg.fields}
    missing = [name for name in ("x", "y", "z") if name not in fields]
    if missing:
        raise PointCloudError(
            "PointCloud2 has no field {} (fields: {})".format(
                ", ".join(missing), ", ".join(sorted(fields)) or "none"
            )
        )
    point_step = int(msg.point_step)
    order = ">" if msg.is_bigendian else "<"
    formats = []
    offsets = []
    for name in ("x", "y", "z"):
        field = fields[name]
        code = POINTFIELD_TYPES.get(int(field.datatype))
        if code is None:
            raise PointCloudError(
                "PointCloud2 field {} has unknown datatype {}".format(name, field.datatype)
            )
        if int(field.count) > 1:
            raise PointCloudError(
                "PointCloud2 field {} has count {}, expected 1".format(name, field.count)
            )
        size = np.dtype(code).itemsize
        if int(field.offset) < 0 or int(field.offset) + size > point_step:
            raise PointCloudError(
                "PointCloud2 field {} (offset {}, {} bytes) does not fit in point_step {}".format(
                    name, field.offset, size, point_step
                )
            )
        formats.append(order + code)
        offsets.append(int(field.offset))
    return np.dtype(
        {"names": ["x", "y", "z"], "formats": formats, "offsets": offsets, "itemsize": point_step}
    )


def cloud_to_xyz(msg: Any) -> NDArray[np.float32]:
    """The points of a PointCloud2 as an (N, 3) float32 array of x, y, z (N = width × height).

    Invalid points (NaN) are kept: obstacle detection drops them in its crop. Raises
    PointCloudError when the layout is inconsistent (a field missing or outside the point,
    a buffer shorter than the rows it claims).
    """
    width, height = int(msg.width), int(msg.height)
    n = width * height
    if n == 0:
        return np.empty((0, 3), dtype=np.float32)
    dtype = _layout(msg)
    point_step = dtype.itemsize
    row_step = int(msg.row_step)
    if row_step < width * point_step:
        raise PointCloudError(
            "PointCloud2 row_step {} is shorter than width {} × point_step {}".format(
                row_step, width, point_step
            )
        )
    data = msg.data
    if isinstance(data, (list, tuple)):  # a message built in Python rather than received
        data = bytes(bytearray(data))
    needed = (height - 1) * row_step + width * point_step
    if len(data) < needed:
        raise PointCloudError(
            "PointCloud2 data holds {} bytes, its layout needs {}".format(len(data), needed)
        )
    if row_step == width * point_step or height == 1:
        points = np.frombuffer(data, dtype=dtype, count=n)
    else:
        # Padded rows: view the rows as bytes, drop the padding (one copy), then reinterpret.
        rows = np.lib.stride_tricks.as_strided(
            np.frombuffer(data, dtype=np.uint8, count=needed),
            shape=(height, width * point_step),
            strides=(row_step, 1),
        )
        points = np.ascontiguousarray(rows).view(dtype).reshape(n)
    out = np.empty((n, 3), dtype=np.float32)
    out[:, 0] = points["x"]
    out[:, 1] = points["y"]
    out[:, 2] = points["z"]
    return out


def xyz_to_cloud(points_xyz: NDArray[Any], frame_id: str, stamp: Any) -> Any:
    """A sensor_msgs/PointCloud2 (unorganised, little-endian float32 x, y, z) of (M, 3) points.

    `stamp` is a rospy.Time.
    """
    from sensor_msgs.msg import PointCloud2, PointField

    points = np.asarray(points_xyz)
    if points.ndim != 2 or points.shape[1] != 3:
        raise PointCloudError("points must have shape (M, 3), got {}".format(points.shape))
    packed = np.ascontiguousarray(points, dtype="<f4")
    msg = PointCloud2()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height = 1
    msg.width = len(packed)
    msg.fields = [
        PointField("x", 0, FLOAT32, 1),
        PointField("y", 4, FLOAT32, 1),
        PointField("z", 8, FLOAT32, 1),
    ]
    msg.is_bigendian = False
    msg.point_step = 12
    msg.row_step = 12 * len(packed)
    msg.is_dense = bool(np.isfinite(packed).all())
    msg.data = packed.tobytes()
    return msg
