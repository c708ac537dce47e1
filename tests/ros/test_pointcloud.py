"""PointCloud2 decoding reads the message's own layout; encoding makes what decoding reads."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from choreo_ros.pointcloud import PointCloudError, cloud_to_xyz, xyz_to_cloud

FLOAT32, FLOAT64, UINT16, UINT32 = 7, 8, 4, 6


def field(name: str, offset: int, datatype: int, count: int = 1) -> SimpleNamespace:
    return SimpleNamespace(name=name, offset=offset, datatype=datatype, count=count)


def cloud(points: np.ndarray, layout: np.dtype, fields, height=1, row_pad=0, bigendian=False):
    """A PointCloud2-shaped object holding `points` (N, 3) in `layout`, rows padded by `row_pad`."""
    n = len(points)
    width = n // height
    data = np.zeros(n, dtype=layout)
    data["x"], data["y"], data["z"] = points[:, 0], points[:, 1], points[:, 2]
    rows = data.tobytes()
    step = layout.itemsize * width
    padded = b"".join(rows[i * step : (i + 1) * step] + b"\xee" * row_pad for i in range(height))
    return SimpleNamespace(
        width=width,
        height=height,
        fields=fields,
        point_step=layout.itemsize,
        row_step=step + row_pad,
        is_bigendian=bigendian,
        data=padded,
    )


OUSTER = np.dtype(
    {
        "names": ["x", "y", "z", "intensity", "t", "ring"],
        "formats": ["<f4", "<f4", "<f4", "<f4", "<u4", "<u2"],
        "offsets": [0, 4, 8, 16, 20, 24],
        "itemsize": 48,
    }
)
OUSTER_FIELDS = [
    field("x", 0, FLOAT32),
    field("y", 4, FLOAT32),
    field("z", 8, FLOAT32),
    field("intensity", 16, FLOAT32),
    field("t", 20, UINT32),
    field("ring", 24, UINT16),
]


@pytest.fixture
def points() -> np.ndarray:
    rng = np.random.default_rng(7)
    return rng.uniform(-20, 20, (128 * 16, 3)).astype(np.float32)


def test_an_ouster_like_cloud_with_extra_fields_decodes_to_its_xyz(points):
    out = cloud_to_xyz(cloud(points, OUSTER, OUSTER_FIELDS, height=16))
    assert out.dtype == np.float32 and out.shape == points.shape
    np.testing.assert_array_equal(out, points)


def test_fields_in_any_order_and_offset_are_found_by_name(points):
    layout = np.dtype(
        {"names": ["z", "x", "y"], "formats": ["<f4"] * 3, "offsets": [0, 8, 20], "itemsize": 32}
    )
    fields = [field("z", 0, FLOAT32), field("x", 8, FLOAT32), field("y", 20, FLOAT32)]
    np.testing.assert_array_equal(cloud_to_xyz(cloud(points, layout, fields)), points)


def test_big_endian_and_float64_clouds_decode(points):
    big = np.dtype(
        {"names": ["x", "y", "z"], "formats": [">f8"] * 3, "offsets": [0, 8, 16], "itemsize": 24}
    )
    fields = [field("x", 0, FLOAT64), field("y", 8, FLOAT64), field("z", 16, FLOAT64)]
    out = cloud_to_xyz(cloud(points.astype(np.float64), big, fields, bigendian=True))
    np.testing.assert_array_equal(out, points)


def test_padded_rows_of_an_organised_cloud_are_skipped(points):
    msg = cloud(points, OUSTER, OUSTER_FIELDS, height=16, row_pad=7)
    np.testing.assert_array_equal(cloud_to_xyz(msg), points)


def test_nan_points_are_kept_for_the_crop_to_drop(points):
    points[::3] = np.nan
    out = cloud_to_xyz(cloud(points, OUSTER, OUSTER_FIELDS))
    assert np.isnan(out[::3]).all() and np.isfinite(out[1::3]).all()


def test_an_empty_cloud_is_an_empty_array():
    msg = SimpleNamespace(
        width=0, height=1, fields=[], point_step=0, row_step=0, is_bigendian=False, data=b""
    )
    assert cloud_to_xyz(msg).shape == (0, 3)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda m: setattr(m, "fields", m.fields[:2]), "no field z"),
        (lambda m: setattr(m, "data", m.data[:-1]), "layout needs"),
        (lambda m: setattr(m, "row_step", 10), "row_step 10 is shorter"),
        (lambda m: setattr(m.fields[1], "offset", 46), "does not fit in point_step 48"),
        (lambda m: setattr(m.fields[2], "datatype", 42), "unknown datatype 42"),
        (lambda m: setattr(m.fields[0], "count", 3), "count 3"),
    ],
)
def test_inconsistent_layouts_are_refused_clearly(points, change, message):
    msg = cloud(points[:64], OUSTER, [SimpleNamespace(**vars(f)) for f in OUSTER_FIELDS])
    change(msg)
    with pytest.raises(PointCloudError, match=message):
        cloud_to_xyz(msg)


def test_an_encoded_cloud_decodes_to_the_same_points(ros, points):
    import rospy

    msg = xyz_to_cloud(points, "R1/base_link", rospy.Time(12, 5))
    assert msg.header.frame_id == "R1/base_link" and msg.header.stamp.secs == 12
    assert msg.point_step == 12 and msg.width == len(points) and msg.is_dense
    np.testing.assert_array_equal(cloud_to_xyz(msg), points)
    # And survives the wire: serialised and read back as a subscriber would.
    from io import BytesIO

    from sensor_msgs.msg import PointCloud2

    buffer = BytesIO()
    msg.serialize(buffer)
    received = PointCloud2().deserialize(buffer.getvalue())
    np.testing.assert_array_equal(cloud_to_xyz(received), points)
