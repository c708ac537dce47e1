"""The pre-show checks and the operator tool on a real master (real time, no bridge)."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import pytest

from tests.ros.conftest import roslaunch
from tests.ros.plans import listing_7_1

HERE = Path(__file__).resolve().parent


def test_network_test_obstacle_detection_and_the_operator_tool(ros_master, tmp_path):
    plan = listing_7_1(tmp_path)
    launch = roslaunch(
        ros_master, HERE / "checks.launch", {"plan": str(plan)}, tmp_path / "roslaunch.log"
    )
    out = tmp_path / "probe.json"
    try:
        launch.wait_for_nodes(3)
        probe = ros_master.start(
            [
                sys.executable,
                str(HERE / "probe.py"),
                "checks",
                "--plan",
                str(plan),
                "--out",
                str(out),
                "--wall-timeout",
                "30",
            ],
            tmp_path / "probe.log",
        )
        deadline = time.monotonic() + 60.0
        while probe.poll() is None and time.monotonic() < deadline:
            time.sleep(0.2)
        if probe.poll() is None or not out.exists():
            pytest.fail((tmp_path / "probe.log").read_text(errors="replace") + launch.tail())
    finally:
        launch.stop()
    result = json.loads(out.read_text())
    # network_test: both robots heard each other (same plan, clocks agree): all_ready.
    assert result["all_ready"], launch.tail()
    # obstacle_detection: a point 0.3 m ahead of R1's bumper raises R1's stop_front.
    assert result["stop_front"], launch.tail()
    # The operator tool sends a stamped fleet command, and says so when nobody listens.
    assert result["operator_returncode"] == 0, result["operator_output"]
    (sent,) = result["operator_received"]
    assert json.loads(sent)["command"] == "pause" and json.loads(sent)["at"] > 0
    assert result["nobody_returncode"] == 1
    assert "nobody subscribes to /R9/operator" in result["nobody_output"]
