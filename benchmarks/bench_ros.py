"""ROS benchmark: from a PointCloud2 publish to the `stop_front` publish it causes.

    .venv/bin/python benchmarks/bench_ros.py [--clouds N] [--rate HZ]

Starts a private rosmaster and one real `formation_member` node (robot R1 of a two-robot plan:
it waits for R2 forever, so it stands still, but it processes every cloud exactly as on a
show), publishes TF map → base_link at 20 Hz and, at 10 Hz, Ouster-like 1024 × 128 = 131,072
point clouds in the driver's 48-byte point layout (6.3 MB each) on /R1/points_filtered —
alternately with a person 0.25 m in front of the bumper and with the lane clear, so that every
cloud flips /R1/stop_front. The figure is the wall time from `publish()` of a cloud to the
arrival of the `stop_front` message it caused, in this process: serialisation, TCP, rospy's
deserialisation, numpy decoding, detection and the Bool's trip back. Median, p99 and max over
N clouds; then, for comparison, the in-process parts (decode, `RobotRuntime.on_cloud`).
Needs Debian's ROS 1 packages (scripts/setup --ros).
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import xmlrpc.client
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT / "runtime"), str(ROOT), str(ROOT / "benchmarks")]

from _machine import machine  # noqa: E402
from bench_runtime import ouster_frame  # noqa: E402

POINT_STEP = 48
OUSTER_LAYOUT = np.dtype(
    {
        "names": ["x", "y", "z", "intensity", "t", "reflectivity", "ring", "ambient", "range"],
        "formats": ["<f4", "<f4", "<f4", "<f4", "<u4", "<u2", "<u2", "<u2", "<u4"],
        "offsets": [0, 4, 8, 16, 20, 24, 26, 28, 32],
        "itemsize": POINT_STEP,
    }
)


def frames() -> tuple[np.ndarray, np.ndarray]:
    """(clear, blocked) 131,072-point frames in base_link of a sim2d robot (bumper at 0.6 m)."""
    base = ouster_frame(1024)
    x, y, z = base[:, 0], base[:, 1], base[:, 2]
    lane = (x > 0.0) & (x < 3.0) & (np.abs(y) < 0.8) & (z > 0.05) & (z < 1.6)
    clear = base.copy()
    clear[lane] = np.nan  # nothing in the front lane
    blocked = clear.copy()
    free = np.flatnonzero(np.isnan(blocked[:, 0]))[:600]
    rng = np.random.default_rng(1)
    blocked[free] = np.column_stack(
        [rng.uniform(0.85, 0.95, 600), rng.uniform(-0.2, 0.2, 600), rng.uniform(0.3, 1.2, 600)]
    )
    return clear, blocked


def cloud_message(points: np.ndarray, frame_id: str):
    """A PointCloud2 as an Ouster driver publishes it (organised 128 × 1024, 48-byte points)."""
    from sensor_msgs.msg import PointCloud2, PointField

    data = np.zeros(len(points), dtype=OUSTER_LAYOUT)
    data["x"], data["y"], data["z"] = points[:, 0], points[:, 1], points[:, 2]
    msg = PointCloud2()
    msg.header.frame_id = frame_id
    msg.height, msg.width = 128, 1024
    msg.fields = [
        PointField(name, OUSTER_LAYOUT.fields[name][1], dtype_code, 1)
        for name, dtype_code in (
            ("x", 7),
            ("y", 7),
            ("z", 7),
            ("intensity", 7),
            ("t", 6),
            ("reflectivity", 4),
            ("ring", 4),
            ("ambient", 4),
            ("range", 6),
        )
    ]
    msg.is_bigendian = False
    msg.point_step = POINT_STEP
    msg.row_step = POINT_STEP * 1024
    msg.is_dense = False
    msg.data = data.tobytes()
    return msg


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def end(proc: subprocess.Popen) -> None:
    """End a process we started (its own session) by pid: SIGINT, then SIGKILL."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def in_process(clear: np.ndarray, blocked: np.ndarray, plan_path: Path, repeats: int = 30) -> None:
    """Decode and on_cloud alone, for comparison with the end-to-end figure."""
    from choreo_ros.pointcloud import cloud_to_xyz
    from choreo_runtime.plan import load_plan
    from choreo_runtime.robot import RobotRuntime

    msg = cloud_message(blocked, "R1/base_link")
    runtime = RobotRuntime(load_plan(str(plan_path)), "R1")
    runtime.on_pose(0.0, 0.0, 0.0, 0.0)
    decode, detect = [], []
    for k in range(repeats):
        t0 = time.perf_counter()
        pts = cloud_to_xyz(msg)
        t1 = time.perf_counter()
        runtime.on_cloud(0.1 * k, 0.1 * k - 0.3, pts)
        t2 = time.perf_counter()
        decode.append(t1 - t0)
        detect.append(t2 - t1)
    print(
        f"  in process: decode {1e3 * statistics.median(decode):.2f} ms, "
        f"RobotRuntime.on_cloud {1e3 * statistics.median(detect):.2f} ms (medians of {repeats})"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--clouds", type=int, default=100)
    parser.add_argument("--rate", type=float, default=10.0)
    args = parser.parse_args()
    for exe in ("rosmaster",):
        if shutil.which(exe) is None:
            print(f"bench_ros: {exe} not found: install ROS 1 (scripts/setup --ros)")
            return 2
    from tests.ros.plans import listing_7_1

    work = Path(tempfile.mkdtemp(prefix="bench_ros-"))
    plan_path = listing_7_1(work)
    port = free_port()
    env = dict(os.environ)
    env.update(
        ROS_MASTER_URI=f"http://127.0.0.1:{port}",
        ROS_HOSTNAME="127.0.0.1",
        ROS_HOME=str(work),
        ROS_LOG_DIR=str(work / "log"),
        PATH=os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")]),
        PYTHONUNBUFFERED="1",
    )
    os.environ.update(
        {k: env[k] for k in ("ROS_MASTER_URI", "ROS_HOSTNAME", "ROS_HOME", "ROS_LOG_DIR")}
    )
    started = []
    try:
        master = subprocess.Popen(
            ["rosmaster", "--core", "-p", str(port)],
            env=env,
            start_new_session=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        started.append(master)
        proxy = xmlrpc.client.ServerProxy(env["ROS_MASTER_URI"])
        for _ in range(100):
            try:
                proxy.getPid("/bench")
                break
            except OSError:
                time.sleep(0.1)
        node_log = open(work / "node.log", "wb")  # noqa: SIM115 - the child keeps its copy
        node = subprocess.Popen(
            [
                str(ROOT / "runtime" / "nodes" / "formation_member"),
                "__name:=formation_member",
                "__ns:=/R1",
                f"_plan:={plan_path}",
                "_role:=R1",
                "_robot:=R1",
                "_sound:=log",
                f"_run_log:={work / 'R1.jsonl'}",
            ],
            env=env,
            start_new_session=True,
            stdout=subprocess.DEVNULL,
            stderr=node_log,
        )
        node_log.close()
        started.append(node)
        return measure(args, work, plan_path)
    finally:
        for proc in reversed(started):
            end(proc)
        shutil.rmtree(work, ignore_errors=True)


def measure(args: argparse.Namespace, work: Path, plan_path: Path) -> int:
    import rospy
    import tf2_ros
    from choreo_ros.frames import transform_stamped
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import Bool

    rospy.init_node("bench_ros", disable_signals=True)
    clear, blocked = frames()
    messages = {
        False: cloud_message(clear, "R1/base_link"),
        True: cloud_message(blocked, "R1/base_link"),
    }
    tf = tf2_ros.TransformBroadcaster()
    stop = threading.Event()

    def publish_pose() -> None:
        while not stop.is_set():
            tf.sendTransform(
                transform_stamped("R1/map", "R1/base_link", (0.0, 0.0, 0.0), rospy.Time.now())
            )
            time.sleep(0.05)

    threading.Thread(target=publish_pose, daemon=True).start()
    got: list[tuple[float, bool]] = []
    arrived = threading.Condition()

    def on_stop_front(msg) -> None:
        with arrived:
            got.append((time.perf_counter(), bool(msg.data)))
            arrived.notify_all()

    pub = rospy.Publisher("/R1/points_filtered", PointCloud2, queue_size=1)
    rospy.Subscriber("/R1/stop_front", Bool, on_stop_front, queue_size=10)
    deadline = time.monotonic() + 20.0
    while pub.get_num_connections() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    if pub.get_num_connections() == 0:
        print(
            "bench_ros: formation_member did not subscribe; its log:\n"
            + (work / "node.log").read_text()
        )
        return 1
    time.sleep(1.0)  # TF reaches the node
    latencies = []
    period = 1.0 / args.rate
    expected = False
    for k in range(args.clouds + 2):
        expected = not expected
        msg = messages[expected]
        msg.header.stamp = rospy.Time.now() - rospy.Duration(0.3)
        with arrived:
            seen = len(got)
        t0 = time.perf_counter()
        pub.publish(msg)
        with arrived:
            ok = arrived.wait_for(
                lambda seen=seen, expected=expected: any(v == expected for _, v in got[seen:]),
                timeout=2.0,
            )
            t1 = next((t for t, v in got[seen:] if v == expected), None)
        if not ok or t1 is None:
            print(f"bench_ros: no stop_front={expected} within 2 s of cloud {k}")
            return 1
        if k >= 2:  # the first two warm up the connection
            latencies.append(t1 - t0)
        time.sleep(max(period - (time.perf_counter() - t0), 0.0))
    stop.set()
    latencies.sort()
    median = statistics.median(latencies)
    p99 = latencies[min(len(latencies) - 1, round(0.99 * (len(latencies) - 1)))]
    print(f"machine: {machine()}")
    print(
        f"PointCloud2 publish → stop_front publish, {len(latencies)} clouds of 131,072 points "
        f"(6.3 MB) at {args.rate:g} Hz, one formation_member node:"
    )
    worst = latencies[-1]
    print(f"  median {1e3 * median:.1f} ms   p99 {1e3 * p99:.1f} ms   max {1e3 * worst:.1f} ms")
    rospy.signal_shutdown("done")
    in_process(clear, blocked, plan_path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
