"""ROS 2 for real: the node and the demo as subprocesses over Fast DDS, kept on loopback."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy", reason="ROS 2 not installed: pip install -e '.[ros2]'")

from geometry_msgs.msg import PoseStamped, Twist  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402

from risknav.config import EVALUATION_SEED  # noqa: E402
from risknav.evaluation.rollout import evaluate  # noqa: E402
from risknav.ros.demo import run_demo, stop_process  # noqa: E402
from risknav.ros.network import ros2_environment  # noqa: E402

pytestmark = pytest.mark.timeout(120)
PERIOD_S = 0.15
_DOMAINS = iter(range(70, 100))


@pytest.fixture
def domain() -> Iterator[int]:
    """A fresh loopback-only domain per test; the test process joins it too."""
    domain_id = next(_DOMAINS)
    saved = dict(os.environ)
    os.environ.update(ros2_environment(domain_id))
    yield domain_id
    os.environ.clear()
    os.environ.update(saved)


def _start_node(domain_id: int, log: Path, *extra: str) -> subprocess.Popen[bytes]:
    cmd = [sys.executable, "-c", "import sys; from risknav.cli import main; sys.exit(main())"]
    cmd += ["ros2", "node", "--policy", "pretrained:k1", "--scan-timeout-s", "0.5", *extra]
    return subprocess.Popen(
        cmd, env=ros2_environment(domain_id), stdout=log.open("w"), stderr=subprocess.STDOUT
    )


class Robot:
    """The test's own participant: a stand-in robot publishing scans and odometry, reading commands."""

    def __init__(self, domain_id: int) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node("robot", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.scan_pub = self.node.create_publisher(LaserScan, "/scan", qos)
        self.odom_pub = self.node.create_publisher(Odometry, "/odom", qos)
        self.goal_pub = self.node.create_publisher(PoseStamped, "/goal_pose", qos)
        self.commands: list[tuple[float, float, float]] = []
        self.node.create_subscription(
            Twist,
            "/cmd_vel",
            lambda t: self.commands.append((time.monotonic(), t.linear.x, t.angular.z)),
            qos,
        )

    def wait_connected(self, timeout_s: float = 30.0) -> None:
        deadline = time.monotonic() + timeout_s
        while self.scan_pub.get_subscription_count() == 0 or self.goal_pub.get_subscription_count() == 0:
            assert time.monotonic() < deadline, "the node never subscribed"
            self.spin(0.05)

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def publish(self, ranges: list[float], scan: bool = True) -> None:
        if scan:
            s = LaserScan()
            s.header.frame_id = "base_scan"
            s.angle_min, s.angle_increment = 0.0, 2 * math.pi / len(ranges)
            s.angle_max = s.angle_increment * (len(ranges) - 1)
            s.range_min, s.range_max = 0.12, 3.5
            s.ranges = ranges
            self.scan_pub.publish(s)
        o = Odometry()
        o.header.frame_id = "odom"
        o.pose.pose.orientation.w = 1.0
        self.odom_pub.publish(o)

    def goal(self, x: float, y: float) -> None:
        g = PoseStamped()
        g.header.frame_id = "odom"
        g.pose.position.x, g.pose.position.y = x, y
        self.goal_pub.publish(g)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


ROOM = [1.5] * 360  # walls all round within the LDS-01's 3.5 m, beyond the policy's 0.6 m


def test_node_drives_stops_on_stale_scans_and_on_sigterm(domain: int, tmp_path: Path) -> None:
    log = tmp_path / "node.log"
    node = _start_node(domain, log)
    robot = Robot(domain)
    try:
        robot.wait_connected()
        robot.goal(2.0, 0.0)
        robot.spin(0.3)
        for _ in range(15):
            robot.publish(ROOM)
            robot.spin(0.1)
        assert any(v > 0 for _, v, _ in robot.commands), robot.commands[-5:]
        last_scan_s = time.monotonic()
        for _ in range(15):  # odometry goes on, scans stop
            robot.publish(ROOM, scan=False)
            robot.spin(0.1)
        after = [(t - last_scan_s, v, w) for t, v, w in robot.commands if t > last_scan_s]
        first_zero = next(t for t, v, w in after if v == 0.0 and w == 0.0)
        assert first_zero <= 0.5 + 2 * PERIOD_S, after
        assert all(v == 0.0 and w == 0.0 for t, v, w in after if t > first_zero)
        assert stop_process(node) == 0
        robot.spin(0.3)
        assert robot.commands[-1][1:] == (0.0, 0.0)
        assert "stale" in log.read_text()
    finally:
        stop_process(node)
        robot.close()


def test_malformed_scans_give_zero_and_a_warning(domain: int, tmp_path: Path) -> None:
    log = tmp_path / "node.log"
    node = _start_node(domain, log)
    robot = Robot(domain)
    try:
        robot.wait_connected()
        robot.goal(2.0, 0.0)
        robot.spin(0.3)
        for bad in ([math.nan] * 360, [math.inf] * 360, [-0.5] * 360, [1.0] * 17):
            robot.commands.clear()
            for _ in range(4):
                robot.publish(bad)
                robot.spin(0.1)
            assert robot.commands and all(v == 0.0 and w == 0.0 for _, v, w in robot.commands[1:])
        assert node.poll() is None, "the node died on a malformed scan"
        text = log.read_text()
        assert "malformed scan" in text and "NaN or negative" in text and "no valid return" in text
    finally:
        stop_process(node)
        robot.close()


def test_demo_equals_in_process_evaluate(domain: int) -> None:
    through_ros = run_demo("ros2", "pretrained:k1", "crossing-20", 2, EVALUATION_SEED, domain_id=domain)
    in_process = evaluate("pretrained:k1", "crossing-20", 2, EVALUATION_SEED, progress=False)
    assert [(e["outcome"], e["steps"]) for e in through_ros["per_episode"]] == [
        (e["outcome"], e["steps"]) for e in in_process["per_episode"]
    ]
    assert through_ros["per_episode"] == in_process["per_episode"]  # bit for bit, every metric


def test_missing_middleware_is_one_line_exit_2() -> None:
    code = "import sys; sys.modules['rclpy'] = None; from risknav.cli import main; sys.exit(main())"
    r = subprocess.run([sys.executable, "-c", code, "ros2", "node"], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "risknav[ros2]" in r.stderr, r.stderr
