"""A `LayeredScan` (the simulator's compact cloud) gives exactly the results of its cloud."""

from __future__ import annotations

import math

import numpy as np
import pytest
from choreo_runtime.geometry import RuntimeInputError, compose
from choreo_runtime.layered import LayeredScan
from choreo_runtime.safety import (
    SafetyConfig,
    SafetyMonitor,
    TeammateFootprint,
    crop_cloud,
)

LENGTH, WIDTH = 1.2, 0.6


def random_scan(seed: int, n_rays: int = 256) -> LayeredScan:
    """A scan of 3 height classes (2 m walls, 1 m robots, 0.5 m boxes) in 21 layers, hits
    between 0.2 and 4 m, a fifth of them missing, with layers exactly on the band's edges."""
    rng = np.random.default_rng(seed)
    ranges = rng.uniform(0.2, 4.0, (n_rays, 3))
    ranges[rng.random((n_rays, 3)) < 0.2] = np.inf
    nearest = np.minimum.accumulate(ranges, axis=1).astype(np.float32)
    nearest[np.isinf(nearest)] = np.nan
    angles = np.arange(n_rays) * (2 * math.pi / n_rays)
    points = np.empty((n_rays, 3, 2), np.float32)
    points[..., 0] = nearest * np.cos(angles).astype(np.float32)[:, None]
    points[..., 1] = nearest * np.sin(angles).astype(np.float32)[:, None]
    z = np.arange(21) * 0.1
    heights = np.array([2.0, 1.0, 0.5])
    classes = (heights[None, :] >= z[:, None] - 1e-9).sum(axis=1) - 1
    return LayeredScan(points, z.astype(np.float32), classes)


def test_the_cloud_is_ray_by_ray_layer_by_layer():
    scan = random_scan(0, n_rays=4)
    cloud = scan.cloud()
    assert cloud.shape == (4 * 21, 3) and cloud.dtype == np.float32 and len(scan) == 84
    for n in range(4):
        for j in range(21):
            x, y, z = cloud[n * 21 + j]
            np.testing.assert_array_equal([x, y], scan.points_xy[n, scan.layer_class[j]])
            assert z == scan.layer_z[j]


@pytest.mark.parametrize("seed", range(5))
def test_the_crop_is_the_full_clouds_crop_point_for_point(seed):
    scan = random_scan(seed)
    config = SafetyConfig()
    points, counts = scan.crop(config.crop_half_size_m, config.min_height_m, config.max_height_m)
    expected = crop_cloud(scan.cloud(), config)
    assert len(points) < len(expected)  # the point of it
    np.testing.assert_array_equal(np.repeat(points, counts, axis=0), expected)


@pytest.mark.parametrize("seed", range(5))
def test_safety_on_a_layered_scan_is_safety_on_its_cloud(seed):
    scan = random_scan(seed)
    pose_then, pose_now = (2.0, 3.0, 0.4), (2.05, 3.01, 0.41)
    mate = TeammateFootprint("R2", compose(pose_then, (1.4, 0.3, 0.2)), LENGTH, WIDTH)
    results = []
    for given in (scan, scan.cloud()):
        safety = SafetyMonitor(LENGTH, WIDTH, 1.0, SafetyConfig())
        report = safety.process_cloud(1.3, 1.0, given, pose_then, pose_now, [mate])
        later = safety.assess((2.1, 3.02, 0.42), 0.5, 1.4)
        results.append((report, later, safety.force((2.1, 3.02, 0.42))))
    (a, a_later, a_force), (b, b_later, b_force) = results
    assert a.safety == b.safety and a_later == b_later
    assert a_force == b_force  # bit for bit: the same points in the same order
    assert (a.n_input, a.n_teammate_masked) == (b.n_input, b.n_teammate_masked)
    assert a.n_teammate_masked > 0
    np.testing.assert_array_equal(a.points_xy, b.points_xy)


def test_a_malformed_layered_scan_is_refused_with_a_message():
    with pytest.raises(RuntimeInputError, match="float32 of shape"):
        LayeredScan(np.zeros((4, 2)), np.zeros(3, np.float32), [0, 0, 0])
    with pytest.raises(RuntimeInputError, match="heights"):
        LayeredScan(np.zeros((4, 2, 2), np.float32), np.zeros(3), [0, 0, 0])
    with pytest.raises(RuntimeInputError, match="index its 2 height classes"):
        LayeredScan(np.zeros((4, 2, 2), np.float32), np.zeros(3, np.float32), [0, 1, 2])
