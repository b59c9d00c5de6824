"""A scripted stand-in robot for checks and benchmarks: ``python -m risknav.ros.probe GEN MODE --out F``.

It publishes LDS-01-like scans (360 beams, 0.12-3.5 m) and odometry, sends a goal, records every
``/cmd_vel`` it receives with its receipt time, and writes what it saw as JSON. It runs in its own process
so that a test process never joins the middleware itself (one participant per process, stopped by pid).

Modes (all times ``time.monotonic()`` of this process):

``drive``     drive in a walled room; stop sending scans (odometry goes on) for ``--stale-s``; send scans
              again until the robot drives again, then touch ``--marker`` and keep sending until the
              node's ``/cmd_vel`` publisher goes away (the test stops the node) or ``--hold-s`` passes.
``malformed`` drive, then four bursts of malformed scans (NaN, all inf, negative, wrong length), then
              good scans again until the robot drives.
``latency``   against a lock-step node: ``--steps`` scans, each answered before the next; the time from
              publishing a scan (and its odometry) to its command.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

N_BEAMS = 360
RANGE_MIN_M, RANGE_MAX_M = 0.12, 3.5  # a TurtleBot3 LDS-01
ROOM = [1.5] * N_BEAMS
"""Walls all round within the LDS-01's range but beyond the policy's: nothing to avoid, so it drives."""
MALFORMED: dict[str, list[float]] = {
    "nan": [math.nan] * N_BEAMS,
    "inf": [math.inf] * N_BEAMS,
    "negative": [-0.5] * N_BEAMS,
    "short": [1.0] * 17,  # a 360-beam layout with 17 ranges: wrong length
}
GOAL = (2.0, 0.0)
PUBLISH_PERIOD_S = 0.1
CONNECT_TIMEOUT_S = 120.0


class Link(ABC):
    """One middleware participant: publishers for scan, odometry and goal, a subscription to commands."""

    def __init__(self) -> None:
        self.commands: list[tuple[float, float, float]] = []
        self._event = threading.Event()

    def on_command(self, v: float, w: float) -> None:
        self.commands.append((time.monotonic(), v, w))
        self._event.set()

    def wait_until(self, ready: Callable[[], bool], timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while True:
            self._event.clear()
            if ready():
                return True
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            self._wait(min(remaining, 0.05))

    def spin(self, seconds: float) -> None:
        self.wait_until(lambda: False, seconds)

    def fill_scan(self, msg: Any, ranges: list[float], stamp_ns: int) -> Any:
        self.set_stamp(msg, stamp_ns)
        msg.header.frame_id = "base_scan"
        msg.angle_min, msg.angle_increment = 0.0, 2 * math.pi / N_BEAMS  # the LDS-01's layout, always
        msg.angle_max = msg.angle_increment * (N_BEAMS - 1)
        msg.range_min, msg.range_max = RANGE_MIN_M, RANGE_MAX_M
        msg.ranges = ranges
        return msg

    def fill_odom(self, msg: Any, stamp_ns: int) -> Any:
        self.set_stamp(msg, stamp_ns)
        msg.header.frame_id, msg.child_frame_id = "odom", "base_footprint"
        msg.pose.pose.orientation.w = 1.0
        return msg

    def fill_goal(self, msg: Any, x: float, y: float) -> Any:
        msg.header.frame_id = "odom"
        msg.pose.position.x, msg.pose.position.y = x, y
        msg.pose.orientation.w = 1.0
        return msg

    # ---------------------------------------------------------------- per generation
    @abstractmethod
    def _wait(self, timeout_s: float) -> None:
        """Block until a command arrives or ``timeout_s`` passes."""

    @abstractmethod
    def set_stamp(self, msg: Any, stamp_ns: int) -> None:
        """Stamp a message's header (each generation has its own ``Time``)."""

    @abstractmethod
    def connected(self) -> bool:
        """The node subscribes all three topics and publishes commands."""

    @abstractmethod
    def node_gone(self) -> bool:
        """No one publishes commands any more."""

    @abstractmethod
    def publish(self, ranges: list[float] | None, stamp_ns: int) -> None:
        """A scan (unless ``ranges`` is None) and odometry, both stamped ``stamp_ns``."""

    @abstractmethod
    def goal(self, x: float, y: float) -> None:
        """Send a goal in the odom frame."""

    @abstractmethod
    def close(self) -> None:
        """Leave the middleware."""


class Ros2Link(Link):
    def __init__(self) -> None:
        super().__init__()
        import rclpy
        from geometry_msgs.msg import PoseStamped, Twist
        from nav_msgs.msg import Odometry
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import LaserScan

        self.rclpy, self.types = rclpy, (LaserScan, Odometry, PoseStamped)
        rclpy.init()
        self.node = rclpy.create_node("risknav_probe")
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.scan_pub = self.node.create_publisher(LaserScan, "/scan", qos)
        self.odom_pub = self.node.create_publisher(Odometry, "/odom", qos)
        self.goal_pub = self.node.create_publisher(PoseStamped, "/goal_pose", qos)
        self.cmd_sub = self.node.create_subscription(
            Twist, "/cmd_vel", lambda t: self.on_command(t.linear.x, t.angular.z), qos
        )

    def _wait(self, timeout_s: float) -> None:
        self.rclpy.spin_once(self.node, timeout_sec=timeout_s)

    def set_stamp(self, msg: Any, stamp_ns: int) -> None:
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)

    def connected(self) -> bool:
        pubs = (self.scan_pub, self.odom_pub, self.goal_pub)
        return all(p.get_subscription_count() > 0 for p in pubs) and self.cmd_sub.get_publisher_count() > 0

    def node_gone(self) -> bool:
        return bool(self.cmd_sub.get_publisher_count() == 0)

    def publish(self, ranges: list[float] | None, stamp_ns: int) -> None:
        scan_type, odom_type, _ = self.types
        if ranges is not None:
            self.scan_pub.publish(self.fill_scan(scan_type(), ranges, stamp_ns))
        self.odom_pub.publish(self.fill_odom(odom_type(), stamp_ns))

    def goal(self, x: float, y: float) -> None:
        self.goal_pub.publish(self.fill_goal(self.types[2](), x, y))

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.try_shutdown()


class Ros1Link(Link):
    def __init__(self) -> None:
        super().__init__()
        from risknav.ros.ros1_path import prefer_debian_messages

        prefer_debian_messages()
        import rospy
        from geometry_msgs.msg import PoseStamped, Twist
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import LaserScan

        self.rospy, self.types = rospy, (LaserScan, Odometry, PoseStamped)
        rospy.init_node("risknav_probe", disable_signals=True)
        self.scan_pub = rospy.Publisher("/scan", LaserScan, queue_size=100, tcp_nodelay=True)
        self.odom_pub = rospy.Publisher("/odom", Odometry, queue_size=100, tcp_nodelay=True)
        self.goal_pub = rospy.Publisher("/goal_pose", PoseStamped, queue_size=10)
        self.cmd_sub = rospy.Subscriber(
            "/cmd_vel",
            Twist,
            lambda t: self.on_command(t.linear.x, t.angular.z),
            queue_size=100,
            tcp_nodelay=True,
        )

    def _wait(self, timeout_s: float) -> None:
        self._event.wait(timeout_s)  # rospy delivers in its own threads

    def set_stamp(self, msg: Any, stamp_ns: int) -> None:
        msg.header.stamp = self.rospy.Time(*divmod(stamp_ns, 1_000_000_000))

    def connected(self) -> bool:
        pubs = (self.scan_pub, self.odom_pub, self.goal_pub)
        return all(p.get_num_connections() > 0 for p in pubs) and self.cmd_sub.get_num_connections() > 0

    def node_gone(self) -> bool:
        return int(self.cmd_sub.get_num_connections()) == 0

    def publish(self, ranges: list[float] | None, stamp_ns: int) -> None:
        scan_type, odom_type, _ = self.types
        if ranges is not None:
            self.scan_pub.publish(self.fill_scan(scan_type(), ranges, stamp_ns))
        self.odom_pub.publish(self.fill_odom(odom_type(), stamp_ns))

    def goal(self, x: float, y: float) -> None:
        self.goal_pub.publish(self.fill_goal(self.types[2](), x, y))

    def close(self) -> None:
        self.rospy.signal_shutdown("probe done")


class Script:
    """The modes, over any :class:`Link`; ``record`` collects what the JSON reports."""

    def __init__(self, link: Link) -> None:
        self.link = link
        self.record: dict[str, Any] = {}
        self._stamp_ns = 0

    def send(self, ranges: list[float] | None) -> float:
        self._stamp_ns += int(PUBLISH_PERIOD_S * 1e9)
        self.link.publish(ranges, self._stamp_ns)
        sent = time.monotonic()
        self.link.spin(PUBLISH_PERIOD_S)
        return sent

    def start(self) -> None:
        if not self.link.wait_until(self.link.connected, CONNECT_TIMEOUT_S):
            raise TimeoutError(f"the node did not connect within {CONNECT_TIMEOUT_S:g} s")
        self.link.goal(*GOAL)
        self.link.spin(0.3)

    def drive_until_moving(self, name: str, timeout_s: float = 60.0) -> None:
        since = time.monotonic()
        while time.monotonic() - since < timeout_s:
            self.send(ROOM)
            if any(t > since and v > 0 for t, v, _ in self.link.commands):
                self.record[name] = time.monotonic()
                return
        raise TimeoutError(f"the robot did not drive within {timeout_s:g} s ({name})")

    def drive(self, stale_s: float, marker: Path | None, hold_s: float) -> None:
        self.start()
        self.drive_until_moving("moving_s")
        last_scan_s = 0.0
        for _ in range(5):
            last_scan_s = self.send(ROOM)
        self.record["last_scan_s"] = last_scan_s
        end = time.monotonic() + stale_s
        while time.monotonic() < end:  # odometry only
            self.send(None)
        self.record["scans_resumed_s"] = time.monotonic()
        self.drive_until_moving("moving_again_s")
        if marker is not None:
            marker.touch()
        end = time.monotonic() + hold_s
        while time.monotonic() < end and not self.link.node_gone():
            self.send(ROOM)
        self.record["node_gone_s"] = time.monotonic() if self.link.node_gone() else None
        self.link.spin(0.5)

    def malformed(self) -> None:
        self.start()
        self.drive_until_moving("moving_s")
        windows = {}
        for kind, ranges in MALFORMED.items():
            start = time.monotonic()
            for _ in range(5):
                self.send(ranges)
            windows[kind] = (start, time.monotonic())
        self.record["windows"] = windows
        self.drive_until_moving("moving_again_s")

    def latency(self, steps: int) -> None:
        self.start()
        latencies = []
        for i in range(steps):
            ranges = list(ROOM)
            first = (3 * i) % N_BEAMS  # an obstacle 0.4 m away, moving round the robot
            for b in range(first, first + 8):
                ranges[b % N_BEAMS] = 0.4
            count = len(self.link.commands)
            self._stamp_ns += int(PUBLISH_PERIOD_S * 1e9)
            sent = time.monotonic()
            self.link.publish(ranges, self._stamp_ns)
            if not self.link.wait_until(partial(_more_than, self.link.commands, count), 30.0):
                raise TimeoutError(f"no command for lock-step step {i} within 30 s")
            latencies.append(self.link.commands[count][0] - sent)
        self.record["latencies_s"] = latencies


def _more_than(items: list[Any], count: int) -> bool:
    return len(items) > count


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m risknav.ros.probe", description=__doc__)
    parser.add_argument("generation", choices=("ros2", "ros1"))
    parser.add_argument("mode", choices=("drive", "malformed", "latency"))
    parser.add_argument("--out", type=Path, required=True, help="write the JSON record here")
    parser.add_argument("--stale-s", type=float, default=2.0)
    parser.add_argument("--hold-s", type=float, default=60.0)
    parser.add_argument("--marker", type=Path, default=None)
    parser.add_argument("--steps", type=int, default=300)
    args = parser.parse_args(argv)
    link: Link = Ros2Link() if args.generation == "ros2" else Ros1Link()
    script = Script(link)
    try:
        if args.mode == "drive":
            script.drive(args.stale_s, args.marker, args.hold_s)
        elif args.mode == "malformed":
            script.malformed()
        else:
            script.latency(args.steps)
    except TimeoutError as exc:
        script.record["error"] = str(exc)
        print(f"probe: {exc}", file=sys.stderr)
    finally:
        script.record["commands"] = link.commands
        args.out.write_text(json.dumps(script.record), encoding="utf-8")
        link.close()
    return 1 if "error" in script.record else 0


if __name__ == "__main__":
    sys.exit(main())
