"""The simulator as a stand-in robot, ROS-free: what the bridge publishes and how a command steps it.

``risknav ros2 sim`` / ``ros1 sim`` wrap a :class:`SimBridge` in a node. The bridge builds the env the
policy expects (its observation settings, as ``risknav evaluate`` does) and reads only the policy's
settings from it, never its actions: those come over ``/cmd_vel``. Episode ``i`` resets with seed
``seed + i`` and the metrics are recorded as in :func:`risknav.evaluation.rollout.run_episode`, so the
JSON it writes is the one ``risknav evaluate`` writes for the same commands.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from risknav.agents.policy import load_policy
from risknav.evaluation.metrics import EpisodeMetrics, EpisodeRecorder
from risknav.evaluation.rollout import _result as evaluation_result
from risknav.evaluation.rollout import make_env
from risknav.types import Scan


@dataclass(frozen=True)
class StepOut:
    """One step's sensor data: the scan (robot frame) and odometry (odom = the world frame here)."""

    stamp_ns: int
    scan: Scan
    x_m: float
    y_m: float
    theta_rad: float
    v_mps: float
    w_radps: float


@dataclass(frozen=True)
class GoalOut:
    stamp_ns: int
    x_m: float
    y_m: float


class SimBridge:
    """Seeded episodes of one scenario, driven by external ``(v, w)`` commands."""

    def __init__(
        self, policy: str, scenario: str, episodes: int, seed: int, max_steps: int | None = None
    ) -> None:
        self.policy = load_policy(policy)
        self.env = make_env(self.policy, scenario)
        self.episodes, self.seed, self.max_steps = episodes, seed, max_steps
        self.index = -1
        self.step = 0
        self.results: list[EpisodeMetrics] = []
        self._recorder: EpisodeRecorder | None = None
        self._period_ns = round(self.env.robot_cfg.dt_s * 1e9)
        self._start_s = time.perf_counter()
        self.wall_s = 0.0

    @property
    def done(self) -> bool:
        return len(self.results) >= self.episodes

    @property
    def limit(self) -> int:
        limit = self.env.max_steps
        return limit if self.max_steps is None else min(limit, self.max_steps)

    def reset(self) -> GoalOut:
        """Start the next episode; its sim clock (the stamps) starts at zero."""
        self.index += 1
        _, info = self.env.reset(seed=self.seed + self.index)
        self._recorder = EpisodeRecorder(info, self.env.world.goal, self.env.robot_cfg.dt_s)
        self.step = 0
        goal = self.env.world.goal
        return GoalOut(0, float(goal[0]), float(goal[1]))

    def observation(self) -> StepOut:
        scan = self.env.last_scan
        assert scan is not None, "reset() first"
        w = self.env.world
        p = w.robot_pose
        return StepOut(self.step * self._period_ns, scan, p.x, p.y, p.theta, w.robot_v, w.robot_w)

    def apply(self, v_mps: float, w_radps: float) -> bool:
        """Step with a command; True when the episode ended (then call :meth:`reset` unless done)."""
        assert self._recorder is not None, "reset() first"
        try:
            _, _, terminated, truncated, info = self.env.step_command(v_mps, w_radps)
        except ValueError as exc:
            raise ValueError(f"episode seed {self.seed + self.index}, step {self.step}: {exc}") from None
        self.step += 1
        self._recorder.record(info)
        if terminated or truncated or self.step >= self.limit:
            self.results.append(self._recorder.finish())
            self._recorder = None
            self.wall_s = time.perf_counter() - self._start_s
            return True
        return False

    def result(self) -> dict[str, Any]:
        """The ``risknav evaluate`` JSON of the finished episodes."""
        env_kwargs = dict(self.policy.observation.env_kwargs())
        env_kwargs["perception"] = self.env.perception_name
        return evaluation_result(
            self.policy, self.env.scenario, env_kwargs, self.seed, self.results, self.wall_s, self.max_steps
        )
