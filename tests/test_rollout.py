"""evaluate(): the SPEC 9 object, seeding, determinism across workers, and its error paths."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from numpy.typing import NDArray

from risknav.agents.baselines import make_baseline
from risknav.agents.policy import ObservationSpec
from risknav.config import ConfigError
from risknav.evaluation.rollout import evaluate, evaluate_many
from risknav.sim.scenario import ObstacleSpec, Scenario

SPEC_KEYS = {
    "scenario",
    "policy",
    "episodes",
    "seed",
    "perception",
    "k",
    "cp",
    "success_rate",
    "collision_rate",
    "timeout_rate",
    "robot_at_fault_rate",
    "obstacle_at_fault_rate",
    "arrival_time_s",
    "ego_score",
    "social_score",
    "ego_score_in_range",
    "social_score_in_range",
    "overall_score",
    "path_length_m",
    "min_clearance_m",
    "personal_space_fraction",
    "min_pedestrian_distance_m",
    "steps_per_second",
    "per_episode",
}
FIGURES = (
    "success_rate",
    "collision_rate",
    "timeout_rate",
    "robot_at_fault_rate",
    "obstacle_at_fault_rate",
    "arrival_time_s",
    "ego_score",
    "social_score",
    "ego_score_in_range",
    "social_score_in_range",
    "overall_score",
    "path_length_m",
    "min_clearance_m",
    "personal_space_fraction",
    "min_pedestrian_distance_m",
)
EPISODE_KEYS = {
    "seed",
    "outcome",
    "steps",
    "arrival_time_s",
    "ego_score",
    "social_score",
    "collision_fault",
    "personal_space_fraction",
    "min_pedestrian_distance_m",
}


class _FixedPolicy:
    """Always the same action; a stand-in for broken or mismatched policies."""

    def __init__(self, action: tuple[float, float], size: int | None = None) -> None:
        self.name = "test:fixed"
        self.observation = ObservationSpec(k=1, perception="oracle")
        self.observation_size = size
        self._action = np.array(action, dtype=np.float32)

    def act(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        return self._action


def test_result_has_the_spec_keys_and_sane_values() -> None:
    r = evaluate("baseline:go-to-goal", "crossing-20", 3, 1_000_000, progress=False)
    assert set(r) >= SPEC_KEYS
    for key in FIGURES:
        assert f"{key}_ci95" in r
    assert r["scenario"] == "crossing-20" and r["policy"] == "baseline:go-to-goal"
    assert (r["episodes"], r["seed"], r["perception"], r["k"], r["cp"]) == (3, 1_000_000, "lidar", 1, "full")
    assert r["success_rate"] + r["collision_rate"] + r["timeout_rate"] == pytest.approx(1.0)
    assert 0.0 <= r["ego_score"] <= 100.0 and 0.0 <= r["social_score"] <= 100.0
    assert r["steps_per_second"] > 0
    assert [e["seed"] for e in r["per_episode"]] == [1_000_000, 1_000_001, 1_000_002]
    for e in r["per_episode"]:
        assert set(e) >= EPISODE_KEYS
        assert e["outcome"] in ("success", "collision", "timeout")
        assert (e["collision_fault"] in ("robot", "obstacle")) == (e["outcome"] == "collision")
        assert 0.0 <= e["personal_space_fraction"] <= 1.0
    # go-to-goal drives into the crowd: the paper layout makes it collide
    assert r["collision_rate"] > 0
    assert r["robot_at_fault_rate"] + r["obstacle_at_fault_rate"] == pytest.approx(r["collision_rate"])
    keys = list(r)
    assert keys.index("timeout_rate_ci95") < keys.index("robot_at_fault_rate") < keys.index("arrival_time_s")


def _open(obstacles: tuple[ObstacleSpec, ...]) -> Scenario:
    return Scenario(
        name="open",
        time_limit_s=60.0,
        arena_width_m=6.0,
        arena_height_m=6.0,
        robot_start=(0.0, 0.0),
        robot_heading_rad=0.0,
        goal=(2.0, 0.0),
        obstacles=obstacles,
    )


def test_pedestrian_into_stopped_robot_is_obstacle_at_fault() -> None:
    walker = ObstacleSpec(position=(-0.5, 0.0), velocity=(0.2, 0.0))
    r = evaluate(_FixedPolicy((-1.0, 0.0)), _open((walker,)), 2, 0, progress=False)
    assert (
        r["collision_rate"] == 1.0 and r["obstacle_at_fault_rate"] == 1.0 and r["robot_at_fault_rate"] == 0.0
    )
    assert r["obstacle_at_fault_rate_ci95"] == pytest.approx([0.3424, 1.0], abs=1e-4)  # Wilson, 2 of 2
    for e in r["per_episode"]:
        assert e["outcome"] == "collision" and e["collision_fault"] == "obstacle"
        # 12 steps to contact, the surface within 0.3 m of the robot centre from step 5 on
        assert e["steps"] == 12 and e["personal_space_fraction"] == pytest.approx(8 / 12)
        assert e["min_pedestrian_distance_m"] < 0.0
    assert r["personal_space_fraction_ci95"] == pytest.approx([8 / 12, 8 / 12])


def test_robot_into_static_disc_is_robot_at_fault_without_pedestrian_figures() -> None:
    clutter = ObstacleSpec(position=(0.5, 0.0), motion="static")
    r = evaluate(_FixedPolicy((1.0, 0.0)), _open((clutter,)), 1, 0, progress=False)
    assert r["robot_at_fault_rate"] == 1.0 and r["obstacle_at_fault_rate"] == 0.0
    e = r["per_episode"][0]
    assert e["collision_fault"] == "robot"
    assert e["personal_space_fraction"] == 0.0 and e["min_pedestrian_distance_m"] is None
    assert r["min_pedestrian_distance_m"] is None and r["min_pedestrian_distance_m_ci95"] is None


def test_same_seed_same_episodes_and_single_episode_rerun() -> None:
    a = evaluate("baseline:cp-avoid", "random-20", 3, 1234, progress=False, max_steps=80)
    b = evaluate("baseline:cp-avoid", "random-20", 3, 1234, progress=False, max_steps=80)
    assert a["per_episode"] == b["per_episode"]
    alone = evaluate("baseline:cp-avoid", "random-20", 1, 1236, progress=False, max_steps=80)
    assert alone["per_episode"][0] == a["per_episode"][2]
    other = evaluate("baseline:cp-avoid", "random-20", 3, 99, progress=False, max_steps=80)
    assert other["per_episode"] != a["per_episode"]


def test_workers_give_identical_results() -> None:
    kwargs = {"progress": False, "max_steps": 60}
    one = evaluate_many("baseline:cp-avoid", ["crossing-20", "ahead-20"], 4, 1_000_000, **kwargs)
    two = evaluate_many("baseline:cp-avoid", ["crossing-20", "ahead-20"], 4, 1_000_000, workers=2, **kwargs)
    for a, b in zip(one, two, strict=True):
        assert a["per_episode"] == b["per_episode"]
        assert a["success_rate"] == b["success_rate"]


def test_max_steps_caps_episodes_as_timeouts() -> None:
    r = evaluate(_FixedPolicy((-1.0, 0.0)), "crossing-20", 2, 0, progress=False, max_steps=7)
    assert [e["steps"] for e in r["per_episode"]] == [7, 7]
    assert r["timeout_rate"] == 1.0 and r["arrival_time_s"] is None
    assert r["per_episode"][0]["time_stalled_s"] == pytest.approx(7 * 0.15)


def test_perception_override_reaches_the_env() -> None:
    r = evaluate("baseline:go-to-goal", "crossing-20", 1, 0, perception="lidar", progress=False, max_steps=5)
    assert r["perception"] == "lidar"


def test_observation_size_mismatch_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="observations of size 10"):
        evaluate(_FixedPolicy((0.0, 0.0), size=10), "crossing-20", 1, 0, progress=False)


def test_nan_action_is_a_value_error_naming_the_episode() -> None:
    with pytest.raises(ValueError, match=r"seed 5, step 0: action contains NaN"):
        evaluate(_FixedPolicy((float("nan"), 0.0)), "crossing-20", 1, 5, progress=False)


def test_bad_arguments() -> None:
    with pytest.raises(ConfigError, match="episodes"):
        evaluate("baseline:go-to-goal", "crossing-20", 0, 0)
    with pytest.raises(ConfigError, match="unknown scenario"):
        evaluate("baseline:go-to-goal", "no-such-scenario", 1, 0)
    with pytest.raises(ConfigError, match="rebuilt"):
        policy = make_baseline("go-to-goal")
        policy.name = "baseline:cp-avoid"  # a name that no longer rebuilds this policy
        evaluate(policy, "crossing-20", 2, 0, workers=2, progress=False)


def test_collision_side_and_collider_speed() -> None:
    # the robot stands still (v = 0) facing +x; each walker comes at it from one side
    cases = (
        (ObstacleSpec(position=(-0.5, 0.0), velocity=(0.2, 0.0)), "back", 0.2),
        (ObstacleSpec(position=(0.0, 0.6), velocity=(0.0, -0.3)), "side", 0.3),
        (ObstacleSpec(position=(0.6, 0.05), velocity=(-0.25, 0.0)), "front", 0.25),
    )
    for walker, side, speed in cases:
        r = evaluate(_FixedPolicy((-1.0, 0.0)), _open((walker,)), 1, 0, progress=False)
        e = r["per_episode"][0]
        assert e["outcome"] == "collision" and e["collision_side"] == side, (side, e)
        assert e["collider_speed_mps"] == pytest.approx(speed)
        assert r[f"collision_from_{side}_rate"] == 1.0
        assert r["collision_by_faster_rate"] == (1.0 if speed > 0.22 else 0.0)
        assert sum(r[f"collision_from_{s}_rate"] for s in ("front", "side", "back", "wall")) == 1.0
    # driving into a standing disc: from the front, at speed 0; a success has neither figure
    r = evaluate(
        _FixedPolicy((1.0, 0.0)),
        _open((ObstacleSpec(position=(0.5, 0.0), motion="static"),)),
        1,
        0,
        progress=False,
    )
    assert (r["per_episode"][0]["collision_side"], r["per_episode"][0]["collider_speed_mps"]) == (
        "front",
        0.0,
    )
    r = evaluate(_FixedPolicy((1.0, 0.0)), _open(()), 1, 0, progress=False)
    e = r["per_episode"][0]
    assert e["outcome"] == "success" and e["collision_side"] is None and e["collider_speed_mps"] is None
    assert r["collision_by_faster_rate"] == 0.0


def test_driving_into_a_wall_is_a_wall_collision() -> None:
    walled = replace(_open(()), arena_width_m=1.0, arena_height_m=1.0, goal=(0.3, 0.3))
    r = evaluate(_FixedPolicy((1.0, 0.0)), walled, 1, 0, progress=False)
    e = r["per_episode"][0]
    assert e["outcome"] == "collision" and e["collision_side"] == "wall" and e["collider_speed_mps"] == 0.0
    assert r["collision_from_wall_rate"] == 1.0
