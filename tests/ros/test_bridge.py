"""The simulator bridge's inputs: the robots mapping and the obstacle messages."""

from __future__ import annotations

import json

import numpy as np
import pytest


@pytest.fixture
def bridge(ros):
    from choreo_ros import sim_bridge

    return sim_bridge


def test_robots_default_to_their_roles_and_map_to_names(bridge):
    assert bridge.parse_robots("", ("R1", "R2")) == [("R1", "R1"), ("R2", "R2")]
    assert bridge.parse_robots("R1=husky1, R2=tradr", ("R1", "R2")) == [
        ("R1", "husky1"),
        ("R2", "tradr"),
    ]
    with pytest.raises(bridge.BridgeError, match="'R3=x' must be ROLE=NAME"):
        bridge.parse_robots("R3=x", ("R1", "R2"))
    with pytest.raises(ValueError, match="robot name 'a-b'"):
        bridge.parse_robots("R1=a-b", ("R1", "R2"))


def test_obstacles_are_boxes_or_polygons_in_the_world_frame(bridge):
    shapes = bridge.parse_obstacles(
        json.dumps(
            [
                {"name": "person", "box": [2.0, 1.0, 1.5707963267948966, 0.4, 0.6], "height": 1.8},
                {"polygon": [[0, 0], [1, 0], [1, 1]]},
            ]
        )
    )
    (name, box, height), (name2, triangle, height2) = shapes
    assert (name, height, name2, height2) == ("person", 1.8, "obstacle1", 1.0)
    # A box turned by 90°: its length lies along y.
    np.testing.assert_allclose(box.min(axis=0), [1.7, 0.8], atol=1e-9)
    np.testing.assert_allclose(box.max(axis=0), [2.3, 1.2], atol=1e-9)
    assert triangle.shape == (3, 2)
    assert bridge.parse_obstacles("[]") == []


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("{", "not JSON"),
        ('{"box": [1, 2, 3, 4, 5]}', "must be a JSON list"),
        ('[{"box": [1, 2]}]', r'needs "box"'),
        ('[{"polygon": [[0, 0], [1, 1]]}]', "polygon of ≥ 3 points"),
    ],
)
def test_bad_obstacle_messages_are_refused_with_the_reason(bridge, text, message):
    with pytest.raises(bridge.BridgeError, match=message):
        bridge.parse_obstacles(text)
