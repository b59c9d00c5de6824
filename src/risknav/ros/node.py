"""What the nodes do, for both ROS generations: the transports in ``ros2``/``ros1`` only move messages.

:class:`NodeLogic` is the robot-side node (rate mode: a timer at ``1/dt`` acts on the latest data, the
watchdog stops the robot; lock-step: one command per complete step, see :mod:`risknav.ros.lockstep`).
:func:`run_bridge` is the simulator side, lock-step or real time.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable

from risknav.ros.bridge import GoalOut, SimBridge, StepOut
from risknav.ros.core import Command, NavigationCore, ScanInput
from risknav.ros.lockstep import GoalInput, LockstepInbox, OdomInput
from risknav.types import FloatArray

Log = Callable[[str, str], None]  # (level "info" | "warning", text)
WARNING_PERIOD_S = 2.0
"""The same warning is logged at most once per this many seconds (a bad sensor would flood the log)."""


class NodeLogic:
    def __init__(
        self,
        core: NavigationCore,
        publish_cmd: Callable[[float, float], None],
        publish_arrived: Callable[[], None],
        log: Log,
        lockstep: bool = False,
        exact_ranges: bool = False,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.core, self.publish_cmd, self.publish_arrived, self.log = core, publish_cmd, publish_arrived, log
        self.lockstep, self.clock = lockstep, clock
        self.inbox = LockstepInbox(exact_ranges) if lockstep else None
        self._last_logged: dict[str, float] = {}
        self.last_command: Command | None = None
        self.commands_sent = 0

    def warn(self, text: str | None) -> None:
        if text is None:
            return
        key = re.sub(r"[-+.\d]+", "#", text)  # one key per kind of warning, whatever its numbers
        now = self.clock()
        if now - self._last_logged.get(key, -1e9) >= WARNING_PERIOD_S:
            self._last_logged[key] = now
            self.log("warning", text)

    # ------------------------------------------------------------------------------------- callbacks
    def on_scan(self, scan: ScanInput) -> None:
        if self.inbox is not None:
            self.inbox.scans.append(scan)
            self._drain()
        else:
            self.warn(self.core.on_scan(scan, self.clock()))

    def on_odom(self, odom: OdomInput) -> None:
        if self.inbox is not None:
            self.inbox.odoms.append(odom)
            self._drain()
        else:
            c = self.core
            self.warn(c.on_odometry(odom.x_m, odom.y_m, odom.yaw_rad, odom.v_mps, odom.w_radps, self.clock()))

    def on_exact_ranges(self, ranges_m: FloatArray) -> None:
        if self.inbox is not None and self.inbox.exact_ranges:
            self.inbox.exacts.append(ranges_m)
            self._drain()

    def on_goal(self, goal: GoalInput) -> None:
        if self.inbox is not None:
            self.inbox.goals.append(goal)
            self._drain()
            return
        refused = self.core.set_goal(goal.x_m, goal.y_m, goal.frame_id)
        if refused is None:
            self.log(
                "info", f"new goal ({goal.x_m:.2f}, {goal.y_m:.2f}) m in '{self.core.settings.odom_frame}'"
            )
        self.warn(refused)

    def on_tick(self) -> None:
        """Rate mode: the control timer (every ``dt``)."""
        self._send(self.core.command(self.clock()))

    def stop(self) -> None:
        """Zero velocity (on shutdown)."""
        self.publish_cmd(0.0, 0.0)

    # --------------------------------------------------------------------------------------- helpers
    def _drain(self) -> None:
        assert self.inbox is not None
        while (step := self.inbox.next_step()) is not None:
            self.warn(step.warning)
            now = self.clock()
            if step.goal is not None:  # an episode starts: fresh tracks, its goal
                self.core.reset()
                self.warn(self.core.set_goal(step.goal.x_m, step.goal.y_m, step.goal.frame_id))
            self.warn(self.core.on_scan(step.scan, now))
            o = step.odom
            self.warn(self.core.on_odometry(o.x_m, o.y_m, o.yaw_rad, o.v_mps, o.w_radps, now))
            self._send(self.core.command(now, check_watchdog=False))

    def _send(self, command: Command) -> None:
        previous = self.last_command
        if command.status in ("stale", "malformed", "error"):
            self.warn(command.message)
        elif command.status == "arrived" and (previous is None or previous.status != "arrived"):
            self.log("info", command.message or "arrived")
            self.publish_arrived()
        self.publish_cmd(command.v_mps, command.w_radps)
        self.last_command = command
        self.commands_sent += 1


def run_bridge(
    bridge: SimBridge,
    publish_goal: Callable[[GoalOut], None],
    publish_step: Callable[[StepOut], None],
    next_command: Callable[[float], tuple[float, float] | None],
    lockstep: bool,
    command_timeout_s: float = 30.0,
) -> None:
    """Run the bridge's episodes. ``next_command(timeout_s)`` returns the oldest unread ``(v, w)`` or
    None after the timeout. Lock-step waits for one command per published step; real time steps every
    ``dt`` with the latest command (zero until one came)."""
    period_s = bridge.env.robot_cfg.dt_s
    latest = (0.0, 0.0)
    while not bridge.done:
        publish_goal(bridge.reset())
        ended = False
        while not ended:
            publish_step(bridge.observation())
            if lockstep:
                got = next_command(command_timeout_s)
                if got is None:
                    raise TimeoutError(f"no /cmd_vel within {command_timeout_s:g} s (is the node running?)")
                latest = got
            else:
                deadline = time.monotonic() + period_s
                while (remaining := deadline - time.monotonic()) > 0:
                    got = next_command(remaining)
                    latest = got if got is not None else latest
            ended = bridge.apply(*latest)
