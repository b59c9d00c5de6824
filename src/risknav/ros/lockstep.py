"""The lock-step protocol, ROS-free: how the node pairs what the bridge sends, step by step.

Per episode the bridge publishes one goal (``PoseStamped``), then per step one ``LaserScan``, one
``Odometry`` and (for an exact run) one ``Float64MultiArray`` of the float64 ranges, and waits for the
node's one ``Twist`` before it steps. Nothing of step ``n + 1`` exists before the command of step ``n``,
so the node pairs the heads of its per-topic queues (each topic keeps its order; topics do not keep order
among themselves, which is why nothing here depends on which message arrives first). The sim clock of each
episode starts at zero: a scan stamped no later than the previous one starts a new episode, and the node
waits for that episode's goal before it acts. The terminal observation is never sent, so every scan sent
is answered exactly once.

``LaserScan`` ranges are float32; the simulator's are float64, and one float32 rounding is enough to turn
an outcome (measured: one episode in 80 changed its step count). The exact array restores the simulator's
ranges after a check that they round to the scan's own, so the node computes what the in-process policy
computes.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from risknav.ros.core import ScanInput
from risknav.types import FloatArray


@dataclass(frozen=True)
class OdomInput:
    """The fields of a ``nav_msgs/Odometry`` the node uses: pose (odom frame), twist (robot frame)."""

    x_m: float
    y_m: float
    yaw_rad: float
    v_mps: float
    w_radps: float
    stamp_ns: int = 0


@dataclass(frozen=True)
class GoalInput:
    x_m: float
    y_m: float
    frame_id: str
    stamp_ns: int = 0


@dataclass(frozen=True)
class LockstepStep:
    scan: ScanInput
    odom: OdomInput
    goal: GoalInput | None  # set on an episode's first step
    warning: str | None = None


class LockstepInbox:
    """Per-topic queues; :meth:`next_step` returns a complete step once all its messages are in."""

    def __init__(self, exact_ranges: bool) -> None:
        self.exact_ranges = exact_ranges
        self.scans: deque[ScanInput] = deque()
        self.odoms: deque[OdomInput] = deque()
        self.exacts: deque[FloatArray] = deque()
        self.goals: deque[GoalInput] = deque()
        self.last_stamp_ns: int | None = None

    def next_step(self) -> LockstepStep | None:
        if not (self.scans and self.odoms) or (self.exact_ranges and not self.exacts):
            return None
        scan = self.scans[0]
        new_episode = self.last_stamp_ns is None or scan.stamp_ns <= self.last_stamp_ns
        if new_episode and not self.goals:
            return None  # the episode's goal is still on its way
        self.scans.popleft()
        odom = self.odoms.popleft()
        goal = self.goals.popleft() if new_episode else None
        self.last_stamp_ns = scan.stamp_ns
        warnings = []
        if odom.stamp_ns != scan.stamp_ns:
            warnings.append(
                f"lock-step out of order: scan at {scan.stamp_ns} ns, odometry at {odom.stamp_ns} ns"
            )
        if self.exact_ranges:
            exact = self.exacts.popleft()
            if np.array_equal(exact.astype(np.float32), scan.ranges_m.astype(np.float32), equal_nan=True):
                scan = replace(scan, ranges_m=exact)
            else:
                warnings.append("exact ranges do not round to the scan's: using the scan's float32 ranges")
        return LockstepStep(scan, odom, goal, "; ".join(warnings) or None)
