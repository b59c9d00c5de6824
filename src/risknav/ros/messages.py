"""Message fields in and out, for both ROS generations (their message classes share field names; only
``Time`` differs, so the transports pass stamps in nanoseconds)."""

from __future__ import annotations

import array
from typing import Any

import numpy as np

from risknav.ros.bridge import GoalOut, StepOut
from risknav.ros.core import ScanInput, quaternion_from_yaw, yaw_from_quaternion
from risknav.ros.lockstep import GoalInput, OdomInput


def scan_input(msg: Any, stamp_ns: int) -> ScanInput:
    return ScanInput(
        ranges_m=np.asarray(msg.ranges, dtype=np.float64),
        angle_min_rad=float(msg.angle_min),
        angle_max_rad=float(msg.angle_max),
        angle_increment_rad=float(msg.angle_increment),
        range_min_m=float(msg.range_min),
        range_max_m=float(msg.range_max),
        stamp_ns=stamp_ns,
    )


def odom_input(msg: Any, stamp_ns: int) -> OdomInput:
    p, q, t = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
    yaw = yaw_from_quaternion(float(q.x), float(q.y), float(q.z), float(q.w))
    return OdomInput(float(p.x), float(p.y), yaw, float(t.linear.x), float(t.angular.z), stamp_ns)


def goal_input(msg: Any, stamp_ns: int) -> GoalInput:
    p = msg.pose.position
    return GoalInput(float(p.x), float(p.y), str(msg.header.frame_id), stamp_ns)


def fill_scan(msg: Any, step: StepOut, frame_id: str) -> Any:
    s = step.scan
    msg.header.frame_id = frame_id
    msg.angle_min = float(s.angle_min_rad)
    msg.angle_increment = float(s.angle_increment_rad)
    msg.angle_max = float(s.angle_min_rad + (s.n_beams - 1) * s.angle_increment_rad)
    msg.range_min, msg.range_max = float(s.range_min_m), float(s.range_max_m)
    msg.ranges = array.array("f", s.ranges_m.astype(np.float32).tobytes())
    return msg


def fill_odom(msg: Any, step: StepOut, odom_frame: str, base_frame: str) -> Any:
    msg.header.frame_id, msg.child_frame_id = odom_frame, base_frame
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = step.x_m, step.y_m, 0.0
    q.x, q.y, q.z, q.w = quaternion_from_yaw(step.theta_rad)
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = step.v_mps, step.w_radps
    return msg


def fill_goal(msg: Any, goal: GoalOut, frame_id: str) -> Any:
    msg.header.frame_id = frame_id
    msg.pose.position.x, msg.pose.position.y = goal.x_m, goal.y_m
    msg.pose.orientation.w = 1.0
    return msg


def fill_twist(msg: Any, v_mps: float, w_radps: float) -> Any:
    msg.linear.x, msg.angular.z = float(v_mps), float(w_radps)
    return msg
