"""SPEC 7: the paper's reward terms, local waypoints, and the terms reported in ``info``."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from risknav.config import RewardConfig
from risknav.env.crowd_nav_env import CrowdNavEnv
from risknav.env.reward import REWARD_PRESETS, PaperReward
from risknav.sim.scenario import ObstacleSpec, Scenario
from risknav.types import Pose2D

GOAL = np.array([2.0, 0.0])


ORIGIN = Pose2D(0.0, 0.0, 0.0)


def _reward(pose: Pose2D = ORIGIN, goal: np.ndarray = GOAL) -> PaperReward:
    r = PaperReward(RewardConfig())
    r.reset(pose, goal)
    return r


def _call(r: PaperReward, pose: Pose2D, collided: bool = False) -> tuple[float, dict[str, float], bool]:
    return r(pose, collided, False, False)


def _check_sum(total: float, terms: dict[str, float]) -> None:
    assert total == pytest.approx(sum(terms.values()))


def test_step_term_only_when_nothing_improves() -> None:
    r = _reward()
    total, terms, reached = _call(r, Pose2D(-0.01, 0.0, 0.0))  # moved away, heading unchanged
    assert terms["step"] == -2.0
    assert terms["distance_to_goal"] == 0.0
    assert terms["heading_to_goal"] == 0.0
    assert terms["goal"] == terms["collision"] == terms["waypoint"] == 0.0
    assert total == -2.0 and not reached
    _check_sum(total, terms)


def test_distance_progress() -> None:
    r = _reward()
    total, terms, _ = _call(r, Pose2D(0.03, 0.0, 0.0))
    assert terms["distance_to_goal"] == 1.0
    assert terms["heading_to_goal"] == 0.0  # heading error was already 0
    assert total == -1.0
    # progress is measured against the previous step, not against the start
    total, terms, _ = _call(r, Pose2D(0.02, 0.0, 0.0))
    assert terms["distance_to_goal"] == 0.0
    total, terms, _ = _call(r, Pose2D(0.025, 0.0, 0.0))
    assert terms["distance_to_goal"] == 1.0


def test_heading_progress() -> None:
    r = _reward(Pose2D(0.0, 0.0, math.pi / 2))  # goal on the right, error pi/2
    total, terms, _ = _call(r, Pose2D(0.0, 0.0, math.pi / 4))
    assert terms["heading_to_goal"] == 1.0
    assert terms["distance_to_goal"] == 0.0
    total, terms, _ = _call(r, Pose2D(0.0, 0.0, -math.pi / 8))  # error pi/8 < pi/4, other side
    assert terms["heading_to_goal"] == 1.0
    total, terms, _ = _call(r, Pose2D(0.0, 0.0, -math.pi / 2))  # error grew
    assert terms["heading_to_goal"] == 0.0
    # the error is wrapped: facing pi - 0.1 and -pi + 0.1 are equally wrong for a goal at +x
    r = _reward(Pose2D(0.0, 0.0, math.pi - 0.1))
    _, terms, _ = _call(r, Pose2D(0.0, 0.0, -math.pi + 0.1))
    assert terms["heading_to_goal"] == 0.0


def test_goal_term_within_radius() -> None:
    r = _reward(Pose2D(1.7, 0.0, 0.0))
    total, terms, reached = _call(r, Pose2D(1.79, 0.0, 0.0))  # 0.21 m: not yet
    assert not reached and terms["goal"] == 0.0
    total, terms, reached = _call(r, Pose2D(1.81, 0.0, 0.0))  # 0.19 m
    assert reached
    assert terms["goal"] == 200.0
    assert terms["collision"] == 0.0
    _check_sum(total, terms)
    # also from the side, exactly on the radius
    r = _reward(Pose2D(2.0, -0.5, math.pi / 2))
    _, terms, reached = _call(r, Pose2D(2.0, -0.2, math.pi / 2))
    assert reached and terms["goal"] == 200.0


def test_collision_term() -> None:
    r = _reward()
    total, terms, reached = _call(r, Pose2D(0.03, 0.0, 0.0), collided=True)
    assert terms["collision"] == -200.0
    assert not reached
    assert total == pytest.approx(-2.0 + 1.0 - 200.0)
    # a collision on the goal is not a success
    r = _reward(Pose2D(1.7, 0.0, 0.0))
    _, terms, reached = _call(r, Pose2D(1.9, 0.0, 0.0), collided=True)
    assert not reached and terms["goal"] == 0.0 and terms["collision"] == -200.0


def test_waypoint_placement_and_reward() -> None:
    r = _reward(Pose2D(0.0, 0.0, 0.0))
    np.testing.assert_allclose(r.waypoint, [0.6, 0.0])  # l_max along the line to the goal
    _, terms, _ = _call(r, Pose2D(0.39, 0.0, 0.0))  # 0.21 m from the waypoint
    assert terms["waypoint"] == 0.0
    total, terms, _ = _call(r, Pose2D(0.41, 0.0, 0.0))  # 0.19 m
    assert terms["waypoint"] == 200.0
    _check_sum(total, terms)
    # re-placed 0.6 m ahead of where the robot is now
    np.testing.assert_allclose(r.waypoint, [1.01, 0.0])
    _, terms, _ = _call(r, Pose2D(0.45, 0.0, 0.0))  # the old waypoint does not pay twice
    assert terms["waypoint"] == 0.0


def test_collision_step_pays_no_waypoint_bonus() -> None:
    r = _reward(Pose2D(0.0, 0.0, 0.0))
    total, terms, reached = _call(r, Pose2D(0.45, 0.0, 0.0), collided=True)  # 0.15 m from the waypoint
    assert terms["waypoint"] == 0.0 and terms["collision"] == -200.0 and not reached
    assert total == pytest.approx(-2.0 + 1.0 - 200.0)
    assert r.waypoints_reached == 0
    np.testing.assert_allclose(r.waypoint, [0.6, 0.0])  # not re-placed either
    # the same pose without the collision pays it
    total, terms, _ = _call(r, Pose2D(0.45, 0.0, 0.0))
    assert terms["waypoint"] == 200.0 and r.waypoints_reached == 1


def test_waypoint_off_axis_goal() -> None:
    goal = np.array([1.0, 1.0])
    r = _reward(Pose2D(-1.0, 1.0, 0.0), goal)
    np.testing.assert_allclose(r.waypoint, [-0.4, 1.0])
    r = _reward(Pose2D(0.0, 0.0, 0.0), goal)
    np.testing.assert_allclose(r.waypoint, np.array([1.0, 1.0]) * 0.6 / math.sqrt(2.0))
    # reached from the side (within 0.2 m, not on the line)
    _, terms, _ = _call(r, Pose2D(0.6 / math.sqrt(2.0), 0.6 / math.sqrt(2.0) - 0.15, 0.0))
    assert terms["waypoint"] == 200.0


def test_waypoint_is_the_goal_when_nearer_than_spacing() -> None:
    r = _reward(Pose2D(1.5, 0.0, 0.0))  # 0.5 m from the goal
    np.testing.assert_allclose(r.waypoint, GOAL)
    # after a waypoint is reached close to the goal, the next one is the goal itself
    r = _reward(Pose2D(0.9, 0.0, 0.0))
    np.testing.assert_allclose(r.waypoint, [1.5, 0.0])
    _, terms, _ = _call(r, Pose2D(1.45, 0.0, 0.0))  # 0.55 m from the goal
    assert terms["waypoint"] == 200.0
    np.testing.assert_allclose(r.waypoint, GOAL)


def test_custom_reward_config() -> None:
    cfg = RewardConfig(step=-1.0, distance_progress=0.5, goal=10.0, waypoint=3.0, waypoint_spacing_m=1.0)
    r = PaperReward(cfg)
    r.reset(Pose2D(0.0, 0.0, 0.0), GOAL)
    np.testing.assert_allclose(r.waypoint, [1.0, 0.0])
    total, terms, _ = r(Pose2D(0.85, 0.0, 0.0), False, False, False)
    assert terms["step"] == -1.0 and terms["distance_to_goal"] == 0.5 and terms["waypoint"] == 3.0
    _check_sum(total, terms)


# ----------------------------------------------------------------------------------- through the env
def _open_scenario(goal=(3.0, 0.0), obstacles=()) -> Scenario:  # type: ignore[no-untyped-def]
    return Scenario(
        name="open",
        time_limit_s=60.0,
        arena_width_m=8.0,
        arena_height_m=8.0,
        robot_start=(0.0, 0.0),
        robot_heading_rad=0.0,
        goal=goal,
        obstacles=tuple(obstacles),
    )


def test_env_reward_is_sum_of_terms_and_waypoints_every_0_4_m() -> None:
    env = CrowdNavEnv(_open_scenario(), perception="oracle")
    env.reset(seed=0)
    full = np.array([1.0, 0.0], dtype=np.float32)  # 0.22 m/s straight: 0.033 m per step
    waypoint_steps = []
    for step in range(1, 40):
        _, reward, term, trunc, info = env.step(full)
        terms = info["reward_terms"]
        assert reward == pytest.approx(sum(terms.values()))
        assert terms["step"] == -2.0
        assert terms["distance_to_goal"] == 1.0
        assert terms["heading_to_goal"] == 0.0
        if terms["waypoint"]:
            waypoint_steps.append(step)
        assert not (term or trunc)
    # waypoint at 0.6 m is reached at x >= 0.4 (step 13); the next one, 0.6 m beyond x = 0.429, at step 26
    assert waypoint_steps == [13, 26, 39]


def _drive_into_a_disc(reward: str = "paper") -> tuple[float, dict]:
    """Drive straight at a static disc 0.4 m ahead: the colliding step's reward and info."""
    env = CrowdNavEnv(
        _open_scenario(obstacles=[ObstacleSpec(position=(0.4, 0.0), motion="static")]),
        perception="oracle",
        reward=reward,
    )
    env.reset(seed=0)
    for _ in range(20):
        _, reward_value, term, _, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        if term:
            break
    assert info["outcome"] == "collision"
    return reward_value, info


def test_env_collision_and_goal_terms() -> None:
    fwd = np.array([1.0, 0.0], dtype=np.float32)
    reward, info = _drive_into_a_disc()
    assert info["reward_terms"]["collision"] == -200.0
    assert reward == pytest.approx(sum(info["reward_terms"].values()))

    env = CrowdNavEnv(_open_scenario(goal=(0.5, 0.0)), perception="oracle")
    env.reset(seed=0)
    for _ in range(20):
        _, reward, term, _, info = env.step(fwd)
        if term:
            break
    assert info["outcome"] == "success"
    assert info["reward_terms"]["goal"] == 200.0
    assert info["reward_terms"]["collision"] == 0.0
    assert reward == pytest.approx(sum(info["reward_terms"].values()))


def test_env_collision_on_a_waypoint_pays_no_bonus() -> None:
    # a static disc placed so that the robot touches it on the step that brings the waypoint at 0.6 m
    # within 0.2 m (step 13, x = 0.429): the step's reward is the collision, without the +200 bonus
    env = CrowdNavEnv(
        _open_scenario(obstacles=[ObstacleSpec(position=(0.57, 0.0), radius_m=0.05, motion="static")]),
        perception="oracle",
    )
    env.reset(seed=0)
    fwd = np.array([1.0, 0.0], dtype=np.float32)
    for step in range(1, 20):
        _, reward, term, _, info = env.step(fwd)
        if term:
            break
        assert info["reward_terms"]["waypoint"] == 0.0, f"waypoint reached at step {step}"
    assert step == 13 and info["outcome"] == "collision"
    pose = env.world.robot_pose
    assert math.hypot(0.6 - pose.x, pose.y) <= 0.2  # on the waypoint
    assert info["reward_terms"]["waypoint"] == 0.0 and info["reward_terms"]["collision"] == -200.0
    assert reward == pytest.approx(sum(info["reward_terms"].values()))


def test_cautious_preset_changes_the_collision_term_alone() -> None:
    paper, cautious = REWARD_PRESETS["paper"], REWARD_PRESETS["cautious"]
    assert cautious.collision == -1000.0
    assert dataclasses.replace(cautious, collision=paper.collision) == paper
    reward, info = _drive_into_a_disc("cautious")
    assert info["reward_terms"]["collision"] == -1000.0
    assert reward == pytest.approx(sum(info["reward_terms"].values()))
