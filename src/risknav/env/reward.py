"""The paper's reward with local waypoints (SPEC 7), every term named."""

from __future__ import annotations

import math

import numpy as np

from risknav.config import RewardConfig
from risknav.types import FloatArray, Pose2D

TERMS = ("step", "distance_to_goal", "heading_to_goal", "goal", "collision", "waypoint", "ego", "social")

REWARD_PRESETS: dict[str, RewardConfig] = {
    "paper": RewardConfig(),
    # human-awareness in the reward (Jin et al. style, constants ours): no CP in the observation
    "ego-social": RewardConfig(ego_violation=-10.0, social_violation=-5.0),
    # the paper's terms with a collision five times dearer: at gamma 0.99 waiting forever at -2 a step is
    # worth -200, the paper's collision, so the paper's reward leaves a policy indifferent between yielding
    # to a blind pedestrian and being run into by it (docs/design.md, "Reward")
    "cautious": RewardConfig(collision=-1000.0),
}


def heading_error(pose: Pose2D, target: FloatArray) -> float:
    """Absolute bearing of ``target`` in the robot frame (rad, in [0, pi])."""
    return _heading_error(pose.x, pose.y, pose.theta, float(target[0]), float(target[1]))


def _heading_error(x: float, y: float, theta: float, tx: float, ty: float) -> float:
    bearing = math.atan2(ty - y, tx - x) - theta
    return abs((bearing + math.pi) % (2 * math.pi) - math.pi)


class PaperReward:
    """``R = R_step + R_dtg + R_htg + R_goal + R_col + R_wp`` (+ optional ego/social penalties).

    A waypoint lies ``waypoint_spacing_m`` from the robot along the straight line to the goal (the goal
    itself when nearer); it is placed at reset and again each time one is reached. A step that collides
    pays no waypoint bonus.
    """

    def __init__(self, config: RewardConfig | None = None) -> None:
        self.cfg = config or RewardConfig()
        self.goal = np.zeros(2)
        self.waypoint = np.zeros(2)
        self.prev_distance = 0.0
        self.prev_heading_error = 0.0
        self.waypoints_reached = 0

    def reset(self, pose: Pose2D, goal: FloatArray) -> None:
        self.goal = np.asarray(goal, dtype=np.float64)
        self.waypoints_reached = 0
        self.prev_distance = float(np.hypot(*(self.goal - pose.position)))
        self.prev_heading_error = heading_error(pose, self.goal)
        self._place_waypoint(pose)

    def _place_waypoint(self, pose: Pose2D) -> None:
        d = self.goal - pose.position
        dist = float(np.hypot(*d))
        spacing = self.cfg.waypoint_spacing_m
        self.waypoint = self.goal.copy() if dist <= spacing else pose.position + d * (spacing / dist)

    def distance_to_goal(self, pose: Pose2D) -> float:
        return math.hypot(self.goal[0] - pose.x, self.goal[1] - pose.y)

    def __call__(
        self, pose: Pose2D, collided: bool, ego_violation: bool, social_violation: bool
    ) -> tuple[float, dict[str, float], bool]:
        """The step's reward, its named terms, and whether the goal was reached."""
        c = self.cfg
        x, y = pose.x, pose.y
        gx, gy = self.goal.tolist()
        dist = math.hypot(gx - x, gy - y)
        herr = _heading_error(x, y, pose.theta, gx, gy)
        reached = dist <= c.goal_radius_m and not collided
        terms = {
            "step": c.step,
            "distance_to_goal": c.distance_progress if dist < self.prev_distance else 0.0,
            "heading_to_goal": c.heading_progress if herr < self.prev_heading_error else 0.0,
            "goal": c.goal if reached else 0.0,
            "collision": c.collision if collided else 0.0,
            "waypoint": 0.0,
            "ego": c.ego_violation if ego_violation else 0.0,
            "social": c.social_violation if social_violation else 0.0,
        }
        # a collision step pays no waypoint bonus (it would cancel R_col on a waypoint)
        if (
            not reached
            and not collided
            and math.hypot(self.waypoint[0] - x, self.waypoint[1] - y) <= c.waypoint_radius_m
        ):
            terms["waypoint"] = c.waypoint
            self.waypoints_reached += 1
            self._place_waypoint(pose)
        self.prev_distance = dist
        self.prev_heading_error = herr
        return sum(terms.values()), terms, reached
