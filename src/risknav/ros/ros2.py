"""ROS 2 transport (rclpy): the node and the simulator bridge. Imported only by ``risknav ros2 ...``."""

from __future__ import annotations

import signal
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import fields, replace
from typing import Any

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Bool, Float64MultiArray

from risknav.ros import messages as m
from risknav.ros.bridge import GoalOut, SimBridge, StepOut
from risknav.ros.core import NavigationCore, NodeSettings
from risknav.ros.node import NodeLogic, run_bridge
from risknav.ros.topics import Topics

LOCKSTEP_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def _stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _set_stamp(msg: Any, stamp_ns: int) -> Any:
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return msg


def _stop_flag() -> threading.Event:
    """SIGTERM/SIGINT set a flag instead of killing rclpy's context, so the node can still send a zero."""
    flag = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: flag.set())
    return flag


def _parameters(node: Node, settings: NodeSettings) -> NodeSettings:
    """Declare every setting as a ROS parameter (the CLI value its default) and read them back."""
    values = {
        f.name: node.declare_parameter(f.name, getattr(settings, f.name)).value for f in fields(settings)
    }
    return replace(settings, **values)


def run_node(settings: NodeSettings, topics: Topics, lockstep: bool, exact_scan_topic: str) -> int:
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = _stop_flag()
    node = Node("risknav_node")
    try:
        core = NavigationCore(_parameters(node, settings))
        core.warm_up()  # compile before subscribing: the first scan is answered at once
        cmd_pub = node.create_publisher(Twist, topics.cmd_vel, COMMAND_QOS)
        arrived_pub = node.create_publisher(Bool, topics.goal_reached, COMMAND_QOS)
        log = node.get_logger()

        def write(level: str, text: str) -> None:
            if level == "warning":  # rclpy binds a severity to each call site: one site per severity
                log.warning(text)
            else:
                log.info(text)

        logic = NodeLogic(
            core,
            lambda v, w: cmd_pub.publish(m.fill_twist(Twist(), v, w)),
            lambda: arrived_pub.publish(Bool(data=True)),
            write,
            lockstep=lockstep,
            exact_ranges=bool(exact_scan_topic),
        )
        sensor_qos = LOCKSTEP_QOS if lockstep else qos_profile_sensor_data
        node.create_subscription(
            LaserScan, topics.scan, lambda s: logic.on_scan(m.scan_input(s, _stamp_ns(s))), sensor_qos
        )
        node.create_subscription(
            Odometry, topics.odom, lambda o: logic.on_odom(m.odom_input(o, _stamp_ns(o))), sensor_qos
        )
        goal_qos = LOCKSTEP_QOS if lockstep else COMMAND_QOS
        node.create_subscription(
            PoseStamped, topics.goal, lambda g: logic.on_goal(m.goal_input(g, _stamp_ns(g))), goal_qos
        )
        if exact_scan_topic:
            node.create_subscription(
                Float64MultiArray,
                exact_scan_topic,
                lambda a: logic.on_exact_ranges(np.asarray(a.data, dtype=np.float64)),
                LOCKSTEP_QOS,
            )
        if not lockstep:
            node.create_timer(core.period_s, logic.on_tick)
        write("info", f"risknav node: {core.policy.name}, {'lock-step' if lockstep else 'real time'}")
        while not stop.is_set():
            rclpy.spin_once(node, timeout_sec=0.05)
        logic.stop()  # the watchdog's last word: stop the robot
        time.sleep(0.2)  # let the zero leave before the participant goes
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def run_sim(
    bridge: SimBridge, topics: Topics, lockstep: bool, exact_scan_topic: str, frames: tuple[str, str]
) -> None:
    """Publish the simulator's scans and odometry, step on ``/cmd_vel`` (lock-step or real time)."""
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = _stop_flag()
    node = Node("risknav_sim")
    odom_frame, base_frame = frames
    try:
        qos = LOCKSTEP_QOS if lockstep else COMMAND_QOS
        scan_pub = node.create_publisher(LaserScan, topics.scan, qos)
        odom_pub = node.create_publisher(Odometry, topics.odom, qos)
        goal_pub = node.create_publisher(PoseStamped, topics.goal, qos)
        exact_pub = (
            node.create_publisher(Float64MultiArray, exact_scan_topic, qos) if exact_scan_topic else None
        )
        commands: deque[tuple[float, float]] = deque()
        cmd_sub = node.create_subscription(
            Twist, topics.cmd_vel, lambda t: commands.append((t.linear.x, t.angular.z)), LOCKSTEP_QOS
        )
        # both modes wait for the node: the goal goes out once per episode, volatile (as RViz's, so that the
        # node's subscription matches both), and one published before discovery matched it would be lost
        pubs = [scan_pub, odom_pub, goal_pub] + ([exact_pub] if exact_pub else [])
        _wait_for(
            node,
            stop,
            lambda: all(p.get_subscription_count() > 0 for p in pubs) and cmd_sub.get_publisher_count() > 0,
        )

        def publish_goal(goal: GoalOut) -> None:
            goal_pub.publish(_set_stamp(m.fill_goal(PoseStamped(), goal, odom_frame), goal.stamp_ns))

        def publish_step(step: StepOut) -> None:
            if exact_pub is not None:
                exact_pub.publish(Float64MultiArray(data=step.scan.ranges_m.tolist()))
            scan_pub.publish(_set_stamp(m.fill_scan(LaserScan(), step, base_frame), step.stamp_ns))
            odom_pub.publish(_set_stamp(m.fill_odom(Odometry(), step, odom_frame, base_frame), step.stamp_ns))

        def next_command(timeout_s: float) -> tuple[float, float] | None:
            deadline = time.monotonic() + timeout_s
            while not commands:
                if stop.is_set():
                    raise KeyboardInterrupt
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return None
                rclpy.spin_once(node, timeout_sec=min(remaining, 0.05))
            return commands.popleft()

        run_bridge(bridge, publish_goal, publish_step, next_command, lockstep)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _wait_for(node: Node, stop: threading.Event, ready: Callable[[], bool], timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not ready():
        if stop.is_set():
            raise KeyboardInterrupt
        if time.monotonic() > deadline:
            raise TimeoutError(
                f"the node did not connect within {timeout_s:g} s (is it running, same domain?)"
            )
        rclpy.spin_once(node, timeout_sec=0.05)
