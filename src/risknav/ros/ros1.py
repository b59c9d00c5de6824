"""ROS 1 transport (rospy, from Debian): the node and the simulator bridge. Imported only by
``risknav ros1 ...``; see :mod:`risknav.ros.ros1_path` for why the message packages load first."""

from __future__ import annotations

import queue
import signal
import threading
import time
from dataclasses import fields, replace
from typing import Any

import numpy as np

from risknav.ros.ros1_path import prefer_debian_messages

prefer_debian_messages()

import rospy  # noqa: E402
from geometry_msgs.msg import PoseStamped, Twist  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402
from std_msgs.msg import Bool, Float64MultiArray  # noqa: E402

from risknav.ros import messages as m  # noqa: E402
from risknav.ros.bridge import GoalOut, SimBridge, StepOut  # noqa: E402
from risknav.ros.core import NavigationCore, NodeSettings  # noqa: E402
from risknav.ros.node import NodeLogic, run_bridge  # noqa: E402
from risknav.ros.topics import Topics  # noqa: E402

QUEUE = 100


def _stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.secs) * 1_000_000_000 + int(msg.header.stamp.nsecs)


def _set_stamp(msg: Any, stamp_ns: int) -> Any:
    secs, nsecs = divmod(stamp_ns, 1_000_000_000)
    msg.header.stamp = rospy.Time(secs, nsecs)
    return msg


def _start(name: str) -> threading.Event:
    rospy.init_node(name, disable_signals=True)  # our handler: the node still sends its zero
    flag = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: flag.set())
    return flag


def run_node(settings: NodeSettings, topics: Topics, lockstep: bool, exact_scan_topic: str) -> int:
    stop = _start("risknav_node")
    values = {f.name: rospy.get_param("~" + f.name, getattr(settings, f.name)) for f in fields(settings)}
    core = NavigationCore(replace(settings, **values))
    core.warm_up()  # compile before subscribing: the first scan is answered at once
    cmd_pub = rospy.Publisher(topics.cmd_vel, Twist, queue_size=QUEUE, tcp_nodelay=True)
    arrived_pub = rospy.Publisher(topics.goal_reached, Bool, queue_size=10)
    lock = threading.Lock()  # rospy runs each subscription's callbacks in its own thread

    def write(level: str, text: str) -> None:
        if level == "warning":
            rospy.logwarn(text)
        else:
            rospy.loginfo(text)

    logic = NodeLogic(
        core,
        lambda v, w: cmd_pub.publish(m.fill_twist(Twist(), v, w)),
        lambda: arrived_pub.publish(Bool(data=True)),
        write,
        lockstep=lockstep,
        exact_ranges=bool(exact_scan_topic),
    )

    def locked(handler: Any, convert: Any) -> Any:
        def callback(msg: Any) -> None:
            with lock:
                handler(convert(msg))

        return callback

    subs = [
        rospy.Subscriber(
            topics.scan,
            LaserScan,
            locked(logic.on_scan, lambda s: m.scan_input(s, _stamp_ns(s))),
            queue_size=QUEUE,
            tcp_nodelay=True,
        ),
        rospy.Subscriber(
            topics.odom,
            Odometry,
            locked(logic.on_odom, lambda o: m.odom_input(o, _stamp_ns(o))),
            queue_size=QUEUE,
            tcp_nodelay=True,
        ),
        rospy.Subscriber(
            topics.goal,
            PoseStamped,
            locked(logic.on_goal, lambda g: m.goal_input(g, _stamp_ns(g))),
            queue_size=QUEUE,
        ),
    ]
    if exact_scan_topic:
        convert = lambda a: np.asarray(a.data, dtype=np.float64)  # noqa: E731
        subs.append(
            rospy.Subscriber(
                exact_scan_topic,
                Float64MultiArray,
                locked(logic.on_exact_ranges, convert),
                queue_size=QUEUE,
                tcp_nodelay=True,
            )
        )
    timer = None
    if not lockstep:
        timer = rospy.Timer(
            rospy.Duration.from_sec(core.period_s),
            lambda _: locked(lambda _x: logic.on_tick(), lambda x: x)(None),
        )
    write("info", f"risknav node: {core.policy.name}, {'lock-step' if lockstep else 'real time'}")
    while not stop.is_set():
        time.sleep(0.05)
    if timer is not None:
        timer.shutdown()
    with lock:
        logic.stop()
    time.sleep(0.2)
    rospy.signal_shutdown("risknav node stopped")
    return 0


def run_sim(
    bridge: SimBridge, topics: Topics, lockstep: bool, exact_scan_topic: str, frames: tuple[str, str]
) -> None:
    stop = _start("risknav_sim")
    odom_frame, base_frame = frames
    scan_pub = rospy.Publisher(topics.scan, LaserScan, queue_size=QUEUE, tcp_nodelay=True)
    odom_pub = rospy.Publisher(topics.odom, Odometry, queue_size=QUEUE, tcp_nodelay=True)
    goal_pub = rospy.Publisher(topics.goal, PoseStamped, queue_size=QUEUE)
    exact_pub = (
        rospy.Publisher(exact_scan_topic, Float64MultiArray, queue_size=QUEUE, tcp_nodelay=True)
        if exact_scan_topic
        else None
    )
    commands: queue.Queue[tuple[float, float]] = queue.Queue()
    cmd_sub = rospy.Subscriber(
        topics.cmd_vel,
        Twist,
        lambda t: commands.put((t.linear.x, t.angular.z)),
        queue_size=QUEUE,
        tcp_nodelay=True,
    )
    try:
        # both modes wait for the node: the goal goes out once per episode on a plain (unlatched) topic, as
        # RViz's does, and one published before the node is connected would be lost
        pubs = [scan_pub, odom_pub, goal_pub] + ([exact_pub] if exact_pub else [])
        deadline = time.monotonic() + 60.0
        while not (all(p.get_num_connections() > 0 for p in pubs) and cmd_sub.get_num_connections() > 0):
            if stop.is_set():
                raise KeyboardInterrupt
            if time.monotonic() > deadline:
                raise TimeoutError("the node did not connect within 60 s (is it running, same master?)")
            time.sleep(0.05)

        def publish_goal(goal: GoalOut) -> None:
            goal_pub.publish(_set_stamp(m.fill_goal(PoseStamped(), goal, odom_frame), goal.stamp_ns))

        def publish_step(step: StepOut) -> None:
            if exact_pub is not None:
                exact_pub.publish(Float64MultiArray(data=step.scan.ranges_m.tolist()))
            scan_pub.publish(_set_stamp(m.fill_scan(LaserScan(), step, base_frame), step.stamp_ns))
            odom_pub.publish(_set_stamp(m.fill_odom(Odometry(), step, odom_frame, base_frame), step.stamp_ns))

        def next_command(timeout_s: float) -> tuple[float, float] | None:
            deadline = time.monotonic() + timeout_s
            while (remaining := deadline - time.monotonic()) > 0:
                if stop.is_set():
                    raise KeyboardInterrupt
                try:
                    return commands.get(timeout=min(remaining, 0.05))
                except queue.Empty:
                    continue
            return None

        run_bridge(bridge, publish_goal, publish_step, next_command, lockstep)
    finally:
        rospy.signal_shutdown("risknav bridge done")
