"""Planar poses ↔ transforms, and the `plan_origin` argument."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from choreo_ros.frames import (
    parse_pose,
    pose_from_transform,
    quaternion_from_yaw,
    rotation_matrix,
    yaw_from_quaternion,
)


@pytest.mark.parametrize("yaw", [0.0, 0.3, -2.0, math.pi - 1e-9, -math.pi + 1e-9])
def test_yaw_survives_the_quaternion(yaw):
    assert yaw_from_quaternion(*quaternion_from_yaw(yaw)) == pytest.approx(yaw)


def transform(x, y, z, yaw):
    qx, qy, qz, qw = quaternion_from_yaw(yaw)
    return SimpleNamespace(
        translation=SimpleNamespace(x=x, y=y, z=z),
        rotation=SimpleNamespace(x=qx, y=qy, z=qz, w=qw),
    )


def test_a_transform_gives_its_planar_pose_and_maps_points():
    tf = transform(1.0, -2.0, 0.4, math.pi / 2)
    assert pose_from_transform(tf) == pytest.approx((1.0, -2.0, math.pi / 2))
    r, t = rotation_matrix(tf)
    points = np.array([[1.0, 0.0, 0.0], [0.0, 2.0, 1.0]], dtype=np.float32)
    np.testing.assert_allclose(points @ r.T + t, [[1.0, -1.0, 0.4], [-1.0, -2.0, 1.4]], atol=1e-6)


def test_plan_origin_is_three_numbers():
    assert parse_pose("1.5 -2 0.5") == (1.5, -2.0, 0.5)
    assert parse_pose("1.5, -2, 0.5") == (1.5, -2.0, 0.5)
    assert parse_pose([1, 2, 3]) == (1.0, 2.0, 3.0)
    for bad in ("1 2", "1 2 x", "1 2 nan", "1 2 3 4"):
        with pytest.raises(ValueError, match="plan_origin must be"):
            parse_pose(bad)
