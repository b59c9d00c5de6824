"""evaluate(): the SPEC 9 object, seeding, determinism across workers, and its error paths."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from risknav.agents.baselines import make_baseline
from risknav.agents.policy import ObservationSpec
from risknav.config import ConfigError
from risknav.evaluation.rollout import evaluate, evaluate_many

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
    "arrival_time_s",
    "ego_score",
    "social_score",
    "ego_score_in_range",
    "social_score_in_range",
    "overall_score",
    "path_length_m",
    "min_clearance_m",
    "steps_per_second",
    "per_episode",
}
FIGURES = (
    "success_rate",
    "collision_rate",
    "timeout_rate",
    "arrival_time_s",
    "ego_score",
    "social_score",
    "ego_score_in_range",
    "social_score_in_range",
    "overall_score",
    "path_length_m",
    "min_clearance_m",
)
EPISODE_KEYS = {"seed", "outcome", "steps", "arrival_time_s", "ego_score", "social_score"}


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
    # go-to-goal drives into the crowd: the paper layout makes it collide
    assert r["collision_rate"] > 0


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
