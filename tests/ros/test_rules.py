"""The ROS shell keeps to the robots' rules: Python 3.8, and only ROS, numpy and the runtime.

These checks need no ROS installation: they read the source.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

from tests.conftest import ROOT
from tests.test_runtime_rules import imported_top_levels, vermin_3_8

RUNTIME = ROOT / "runtime"
SHELL = RUNTIME / "choreo_ros"
NODES = sorted((RUNTIME / "nodes").iterdir())
ROS_PACKAGES = {
    "rospy",
    "rosgraph",
    "roslaunch",
    "tf2_ros",
    "std_msgs",
    "geometry_msgs",
    "sensor_msgs",
    "rosgraph_msgs",
    "sound_play",
}
DEV_ONLY = {"sim_bridge.py": {"choreolang"}}
"""The simulator bridge is a development tool: it alone may use the toolchain."""


def test_the_ros_shell_and_nodes_need_at_most_python_3_8() -> None:
    done = vermin_3_8(str(SHELL), str(RUNTIME / "setup.py"), *map(str, NODES))
    assert done.returncode == 0, done.stdout + done.stderr
    # vermin looked at the extension-less node scripts too, not only at the .py files.
    analysed = int(done.stdout.split("Analyzing ")[1].split(" files")[0])
    assert analysed == len(list(SHELL.glob("*.py"))) + 1 + len(NODES)


def test_the_ros_shell_imports_only_ros_numpy_and_the_runtime() -> None:
    allowed = (
        set(sys.stdlib_module_names) | ROS_PACKAGES | {"numpy", "choreo_runtime", "choreo_ros"}
    )
    offenders = {}
    for path in [*sorted(SHELL.glob("*.py")), *NODES]:
        foreign = imported_top_levels(path) - allowed - DEV_ONLY.get(path.name, set())
        if foreign:
            offenders[path.name] = sorted(foreign)
    assert offenders == {}


def imported_modules(path: Path) -> set[str]:
    """Every module `path` imports, relative ones as ".name"."""
    tree = ast.parse(path.read_text("utf-8"))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            names.add("." * node.level + (node.module or ""))
    return names


def test_no_robot_node_imports_the_simulator_bridge() -> None:
    for path in [*sorted(SHELL.glob("*.py")), *NODES]:
        if path.name in ("sim_bridge.py", "sim_bridge"):
            continue
        modules = imported_modules(path)
        assert not modules & {".sim_bridge", "choreo_ros.sim_bridge"}, path.name
        assert not any(m.split(".")[0] == "choreolang" for m in modules), path.name
