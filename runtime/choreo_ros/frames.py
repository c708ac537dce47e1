"""Planar poses ↔ ROS transforms and quaternions (the robots drive in 2D: thesis §4.2)."""

from __future__ import annotations

import math
from typing import Any, Sequence, Tuple

Pose = Tuple[float, float, float]


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """The rotation about z (rad) of a quaternion (the heading of a robot on a plane)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quaternion_from_yaw(yaw_rad: float) -> Tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by `yaw_rad` about z."""
    half = 0.5 * yaw_rad
    return 0.0, 0.0, math.sin(half), math.cos(half)


def pose_from_transform(transform: Any) -> Pose:
    """(x, y, yaw) of a geometry_msgs/Transform."""
    t = transform.translation
    q = transform.rotation
    return float(t.x), float(t.y), yaw_from_quaternion(q.x, q.y, q.z, q.w)


def transform_stamped(parent: str, child: str, pose: Sequence[float], stamp: Any) -> Any:
    """A geometry_msgs/TransformStamped placing `child` at planar `pose` in `parent`."""
    from geometry_msgs.msg import TransformStamped

    msg = TransformStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = parent
    msg.child_frame_id = child
    msg.transform.translation.x = float(pose[0])
    msg.transform.translation.y = float(pose[1])
    msg.transform.translation.z = 0.0
    qx, qy, qz, qw = quaternion_from_yaw(float(pose[2]))
    msg.transform.rotation.x = qx
    msg.transform.rotation.y = qy
    msg.transform.rotation.z = qz
    msg.transform.rotation.w = qw
    return msg


def rotation_matrix(transform: Any) -> Tuple[Any, Any]:
    """(R, t): the 3 × 3 rotation and translation of a geometry_msgs/Transform, as numpy, so
    that points in the child frame map to the parent frame as ``points @ R.T + t``."""
    import numpy as np

    q = transform.rotation
    x, y, z, w = q.x, q.y, q.z, q.w
    norm = math.sqrt(x * x + y * y + z * z + w * w) or 1.0
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ],
        dtype=np.float32,
    )
    tr = transform.translation
    return r, np.array([tr.x, tr.y, tr.z], dtype=np.float32)


def parse_pose(text: Any, what: str = "plan_origin") -> Pose:
    """A planar pose from "x y yaw" (metres, metres, radians; commas allowed) or a list of three
    numbers; ValueError saying what is wrong otherwise."""
    parts = list(text) if isinstance(text, (list, tuple)) else str(text).replace(",", " ").split()
    if len(parts) != 3:
        raise ValueError(
            '{} must be three numbers "x y yaw" (m, m, rad), got {!r}'.format(what, text)
        )
    try:
        values = tuple(float(p) for p in parts)
    except (TypeError, ValueError):
        raise ValueError(
            '{} must be three numbers "x y yaw" (m, m, rad), got {!r}'.format(what, text)
        ) from None
    if not all(math.isfinite(v) for v in values):
        raise ValueError("{} must be finite, got {!r}".format(what, text))
    return values[0], values[1], values[2]
