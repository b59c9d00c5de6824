"""Topic names the node and the bridge agree on (CLI options; ROS remapping works as usual too)."""

from __future__ import annotations

from dataclasses import dataclass

EXACT_SCAN_TOPIC = "/risknav/scan_ranges_f64"
"""Lock-step only: the simulator's float64 ranges beside each float32 ``LaserScan`` (see lockstep)."""


@dataclass(frozen=True)
class Topics:
    scan: str = "/scan"
    odom: str = "/odom"
    goal: str = "/goal_pose"
    cmd_vel: str = "/cmd_vel"
    goal_reached: str = "/risknav/goal_reached"
