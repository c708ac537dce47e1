"""ROS test fixtures: ROS availability, a private ROS master per test, roslaunch runs that are
always cleaned up.

Without ROS (Debian's python3-rospy, rosmaster, roslaunch, the message packages and tf2_ros)
the tests that need it skip, saying what is missing. In CI (`CI=true`) a missing ROS is a
failure, and so is any skip under tests/ros: a CI run that skipped its ROS tests has not
tested the robots' runtime.

Every process a test starts runs in its own session and is ended by its pid when the test
ends, however it ends: rosmaster, roslaunch, the nodes roslaunch started (their pids read
from its output, because roslaunch gives each node a session of its own), and the probe.
Nothing here touches the environment of the pytest process: the ROS variables (master URI,
ROS_HOME, log dir, package path) go only to the processes the tests start.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import xmlrpc.client
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from tests.processes import is_running

ROOT = Path(__file__).resolve().parents[2]
RUNTIME = ROOT / "runtime"
ROS_MODULES = (
    "rospy",
    "rosgraph",
    "roslaunch",
    "std_msgs.msg",
    "geometry_msgs.msg",
    "sensor_msgs.msg",
    "rosgraph_msgs.msg",
    "tf2_ros",
)
ROS_EXECUTABLES = ("rosmaster", "roslaunch")
DEBIAN_PACKAGES = (
    "python3-rospy python3-rosmaster python3-roslaunch python3-std-msgs python3-geometry-msgs "
    "python3-sensor-msgs python3-tf2-ros"
)


def in_ci() -> bool:
    """Whether this is a CI run (the CI sets CI=true)."""
    return os.environ.get("CI", "").strip().lower() == "true"


def ros_missing() -> str | None:
    """Why ROS cannot be used here (None if it can)."""
    missing = []
    for module in ROS_MODULES:
        try:
            importlib.import_module(module)
        except Exception as exc:  # an install broken in any way counts as missing
            missing.append(f"{module} ({type(exc).__name__}: {exc})")
    for exe in ROS_EXECUTABLES:
        if shutil.which(exe) is None:
            missing.append(f"executable {exe}")
    if not missing:
        return None
    return (
        "ROS 1 is not usable: missing " + "; ".join(missing) + f" (apt install {DEBIAN_PACKAGES})"
    )


def require_ros() -> None:
    """Skip (locally) or fail (in CI) the calling test when ROS is missing."""
    reason = ros_missing()
    if reason is None:
        return
    if in_ci():
        pytest.fail(f"CI=true: {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="session")
def ros() -> None:
    """ROS 1 is installed (else skip; in CI, fail)."""
    require_ros()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]):  # type: ignore[no-untyped-def]
    """In CI, a skipped test under tests/ros is reported as failed."""
    outcome = yield
    report = outcome.get_result()
    if report.skipped and in_ci() and Path(str(item.fspath)).is_relative_to(Path(__file__).parent):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        report.outcome = "failed"
        report.longrepr = f"CI=true: a ROS test may not skip ({reason})"


# --- processes ---------------------------------------------------------------------------


def free_port() -> int:
    """A TCP port nobody listens on right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def end_process(pid: int, first: int = signal.SIGINT, grace_s: float = 8.0) -> None:
    """End the process `pid` (and its process group if it leads one): `first`, then SIGKILL."""

    def alive() -> bool:
        # A zombie is dead for this purpose; reap it first if it is our child.
        with contextlib.suppress(ChildProcessError):
            os.waitpid(pid, os.WNOHANG)
        return is_running(pid)

    if not alive():
        return
    try:
        os.kill(pid, first)
    except ProcessLookupError:
        return
    deadline = time.monotonic() + grace_s
    while alive() and time.monotonic() < deadline:
        time.sleep(0.05)
    if alive():
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(pid, signal.SIGKILL)  # it and anything it left in its session
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.kill(pid, signal.SIGKILL)


@dataclass
class RosEnv:
    """A running private ROS master and the environment for processes that use it."""

    env: dict[str, str]
    uri: str
    home: Path
    pids: list[int] = field(default_factory=list)
    """Every process started against this master, ended when the test ends."""

    def start(self, args: list[str], log: Path) -> subprocess.Popen[bytes]:
        """Start `args` in a session of its own, output to `log`; ended with the test."""
        with open(log, "wb") as handle:
            proc = subprocess.Popen(
                args,
                env=self.env,
                stdout=handle,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
            )
        self.pids.append(proc.pid)
        return proc

    def master(self) -> xmlrpc.client.ServerProxy:
        return xmlrpc.client.ServerProxy(self.uri)

    def use_sim_time(self) -> None:
        """Set /use_sim_time before any node starts (a node reads it once, at its start)."""
        self.master().setParam("/pytest", "/use_sim_time", True)


def _wait_for_master(env: RosEnv, proc: subprocess.Popen[bytes], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"rosmaster exited with {proc.returncode}")
        try:
            code, _, _ = env.master().getPid("/pytest")
            if code == 1:
                return
        except OSError:
            pass
        time.sleep(0.1)
    raise RuntimeError(f"rosmaster did not answer at {env.uri} within {timeout_s} s")


@pytest.fixture
def ros_master(ros: None, tmp_path: Path) -> Iterator[RosEnv]:
    """A private rosmaster on a free port; everything started against it is ended afterwards."""
    port = free_port()
    home = tmp_path / "ros_home"
    home.mkdir()
    env = dict(os.environ)
    env.update(
        ROS_MASTER_URI=f"http://127.0.0.1:{port}",
        ROS_HOSTNAME="127.0.0.1",
        ROS_HOME=str(home),
        ROS_LOG_DIR=str(home / "log"),
        ROS_PACKAGE_PATH=str(RUNTIME),
        # The nodes' `#!/usr/bin/env python3` must find this interpreter (numpy, choreolang).
        PATH=os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")]),
        PYTHONPATH=os.pathsep.join([str(RUNTIME), str(ROOT)]),
        PYTHONUNBUFFERED="1",
    )
    env.pop("ROS_IP", None)
    ros_env = RosEnv(env, env["ROS_MASTER_URI"], home)
    proc = ros_env.start(["rosmaster", "--core", "-p", str(port)], tmp_path / "rosmaster.log")
    try:
        _wait_for_master(ros_env, proc, 15.0)
        yield ros_env
    finally:
        # Newest first: nodes, then roslaunch, the master last.
        for pid in reversed(ros_env.pids):
            end_process(pid)


_STARTED = re.compile(rb"process\[([^\]]+)\]: started with pid \[(\d+)\]")


@dataclass
class Launch:
    """A roslaunch run: its process, its output file and the nodes it started."""

    proc: subprocess.Popen[bytes]
    log: Path
    env: RosEnv

    def node_pids(self) -> dict[str, int]:
        """Node name → pid, as roslaunch reported them."""
        text = self.log.read_bytes() if self.log.exists() else b""
        return {m.group(1).decode(): int(m.group(2)) for m in _STARTED.finditer(text)}

    def wait_for_nodes(self, count: int, timeout_s: float = 30.0) -> None:
        """Until roslaunch has started `count` nodes (RuntimeError if it dies or times out)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            pids = self.node_pids()
            for pid in pids.values():
                if pid not in self.env.pids:
                    self.env.pids.append(pid)
            if len(pids) >= count:
                return
            if self.proc.poll() is not None:
                break
            time.sleep(0.1)
        raise RuntimeError(
            f"roslaunch started {len(self.node_pids())} of {count} nodes:\n{self.tail()}"
        )

    def stop(self) -> None:
        """End roslaunch (it ends its nodes), then any node still alive, by pid."""
        for pid in self.node_pids().values():
            if pid not in self.env.pids:
                self.env.pids.append(pid)
        end_process(self.proc.pid, signal.SIGINT, 15.0)
        for pid in self.node_pids().values():
            end_process(pid, signal.SIGTERM, 3.0)

    def tail(self, lines: int = 60) -> str:
        """The end of roslaunch's output and of every node's log, for a failure message."""
        parts = []
        if self.log.exists():
            parts.append(
                "--- roslaunch\n"
                + "\n".join(self.log.read_text(errors="replace").splitlines()[-lines:])
            )
        logs = sorted((self.env.home / "log").glob("**/*.log"))
        for path in logs:
            if path.name.startswith(("roslaunch", "master")):
                continue
            text = path.read_text(errors="replace").splitlines()[-15:]
            parts.append(f"--- {path.name}\n" + "\n".join(text))
        return "\n".join(parts)


def roslaunch(env: RosEnv, launch_file: Path, args: dict[str, str], log: Path) -> Launch:
    """Start `roslaunch launch_file` with `args` against `env`'s master."""
    argv = ["roslaunch", "--skip-log-check", str(launch_file)]
    argv += [f"{key}:={value}" for key, value in args.items()]
    return Launch(env.start(argv, log), log, env)
