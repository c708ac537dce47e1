"""PoseHistory's nearest sample and its rate (what `RobotRuntime` places teammates with)."""

from __future__ import annotations

import math

import pytest
from choreo_runtime.geometry import PoseHistory


def test_nearest_is_the_sample_nearest_in_time_the_earlier_one_on_a_tie():
    history = PoseHistory(3.0, 0.5)
    assert history.nearest(1.0) is None
    for t in (0.0, 0.1, 0.2):
        history.add(t, (10.0 * t, 0.0, 0.0))
    assert history.nearest(-5.0) == (0.0, (0.0, 0.0, 0.0), 0)
    assert history.nearest(0.14) == (0.1, (1.0, 0.0, 0.0), 1)
    assert history.nearest(0.15 - 1e-9) == (0.1, (1.0, 0.0, 0.0), 1)
    assert history.nearest(0.17) == (0.2, (2.0, 0.0, 0.0), 2)
    assert history.nearest(9.0) == (0.2, (2.0, 0.0, 0.0), 2)


def test_the_rate_is_the_faster_of_the_two_intervals_beside_the_sample():
    radius = 0.5
    history = PoseHistory(3.0, radius)
    history.add(0.0, (0.0, 0.0, 0.0))
    assert history.rate(0) is None  # a single sample: no motion known
    history.add(0.1, (0.1, 0.0, 0.0))  # 1 m/s
    history.add(0.3, (0.1, 0.0, 0.4))  # turning on the spot: 0.5 × 0.4 / 0.2 = 1 m/s
    history.add(0.4, (0.4, 0.4, 0.4))  # 0.5 m in 0.1 s: 5 m/s
    assert history.rate(0) == pytest.approx(1.0)
    assert history.rate(1) == pytest.approx(1.0)
    assert history.rate(2) == pytest.approx(5.0)
    assert history.rate(3) == pytest.approx(5.0)
    # the index `nearest` gives is the one `rate` takes
    _, _, index = history.nearest(0.29)
    assert index == 2 and history.rate(index) == pytest.approx(math.hypot(0.3, 0.4) / 0.1)
