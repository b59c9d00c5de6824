"""Per-episode metrics on crafted info streams, and the aggregation intervals on known counts."""

from __future__ import annotations

import math

import pytest

from risknav.evaluation.metrics import (
    EpisodeMetrics,
    EpisodeRecorder,
    aggregate,
    mean_interval,
    wilson_interval,
)


def _info(
    x: float,
    *,
    ego: bool = False,
    p_ttc: float = 0.0,
    in_range: bool = False,
    clear: float = 1.0,
    v: float = 0.2,
    w: float = 0.0,
    outcome: str = "running",
) -> dict[str, object]:
    return {
        "robot_position": (x, 0.0),
        "ego_violation": ego,
        "max_p_ttc": p_ttc,
        "obstacle_in_range": in_range,
        "min_clearance_m": clear,
        "v_mps": v,
        "w_radps": w,
        "outcome": outcome,
    }


def _crafted() -> EpisodeRecorder:
    """10 steps along +x, 0.1 m each, goal 1.0 m away; violations on known steps."""
    rec = EpisodeRecorder(_info(0.0, v=0.0, clear=0.8), goal_world=(1.0, 0.0), dt_s=0.15)
    for i in range(1, 11):
        rec.record(
            _info(
                0.1 * i,
                ego=i in (3, 4),  # k = 2
                p_ttc={3: 0.5, 5: 0.41, 6: 1.0, 7: 0.4}.get(i, 0.0),  # m = 3 (0.4 is not > 0.4)
                in_range=i in (2, 3, 4, 5, 6),  # 5 steps in range; 2 ego and 3 social violations among them
                clear=0.5 - 0.01 * i,
                v=0.005 if i in (9, 10) else 0.2,  # 2 stalled steps
                outcome="success" if i == 10 else "running",
            )
        )
    return rec


def test_scores_on_crafted_stream() -> None:
    m = _crafted().finish()
    assert m.outcome == "success"
    assert m.steps == 10
    assert m.arrival_time_s == pytest.approx(1.5)
    assert m.ego_score == pytest.approx(80.0)
    assert m.social_score == pytest.approx(70.0)
    assert m.ego_score_in_range == pytest.approx(100 * (1 - 2 / 5))
    assert m.social_score_in_range == pytest.approx(100 * (1 - 3 / 5))
    assert m.overall_score == pytest.approx(75.0)
    assert m.path_length_m == pytest.approx(1.0)
    assert m.path_efficiency == pytest.approx(1.0)
    assert m.min_clearance_m == pytest.approx(0.40)
    assert m.time_stalled_s == pytest.approx(0.30)
    assert m.mean_abs_jerk_w_radps3 == 0.0


def test_jerk_is_second_difference_of_velocity() -> None:
    rec = EpisodeRecorder(_info(0.0, v=0.0), goal_world=(5.0, 0.0), dt_s=0.5)
    for v in (0.2, 0.2, 0.2):
        rec.record(_info(0.0, v=v))
    # v = [0, 0.2, 0.2, 0.2]: second differences 0.2, 0.0 -> / dt^2 = 0.8, 0 -> mean 0.4
    assert rec.finish().mean_abs_jerk_v_mps3 == pytest.approx(0.4)


def test_failed_episode_has_no_arrival_and_running_counts_as_timeout() -> None:
    rec = EpisodeRecorder(_info(0.0), goal_world=(1.0, 0.0))
    rec.record(_info(0.05))
    m = rec.finish()
    assert m.outcome == "timeout"
    assert m.arrival_time_s is None and m.path_efficiency is None
    rec.record(_info(0.1, outcome="collision"))
    assert rec.finish().outcome == "collision"


def test_no_obstacle_in_range_scores_100_and_inf_clearance_is_none() -> None:
    rec = EpisodeRecorder(_info(0.0, clear=math.inf), goal_world=(1.0, 0.0))
    rec.record(_info(0.1, clear=math.inf, outcome="timeout"))
    m = rec.finish()
    assert m.ego_score_in_range == 100.0 and m.social_score_in_range == 100.0
    assert m.min_clearance_m is None


def test_wilson_known_values() -> None:
    lo, hi = wilson_interval(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-4) and hi == pytest.approx(0.9433, abs=1e-4)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    with pytest.raises(ValueError):
        wilson_interval(11, 10)


def test_mean_t_interval_known_values() -> None:
    mean, ci = mean_interval([1.0, 2.0, 3.0, 4.0, 5.0])
    assert mean == pytest.approx(3.0)
    assert ci is not None
    half = 2.776445 * math.sqrt(2.5) / math.sqrt(5)  # t_{0.975, 4} s / sqrt(n)
    assert ci == pytest.approx((3.0 - half, 3.0 + half), abs=1e-5)
    assert mean_interval([]) == (None, None)
    assert mean_interval([7.0]) == (7.0, None)
    assert mean_interval([0.0, 100.0], lo=0.0, hi=100.0)[1] == (0.0, 100.0)  # clipped


def _episode(outcome: str, steps: int, ego: float) -> EpisodeMetrics:
    return EpisodeMetrics(
        outcome=outcome,
        steps=steps,
        arrival_time_s=steps * 0.15 if outcome == "success" else None,
        ego_score=ego,
        social_score=100.0,
        ego_score_in_range=ego,
        social_score_in_range=100.0,
        overall_score=(ego + 100) / 2,
        path_length_m=3.0,
        path_efficiency=0.9 if outcome == "success" else None,
        min_clearance_m=0.2,
        mean_abs_jerk_v_mps3=0.0,
        mean_abs_jerk_w_radps3=0.0,
        time_stalled_s=0.0,
    )


def test_aggregate_rates_and_means() -> None:
    eps = [_episode("success", 100, 100.0)] * 8 + [
        _episode("collision", 40, 50.0),
        _episode("timeout", 1000, 90.0),
    ]
    agg = aggregate(eps)
    assert agg["success_rate"] == pytest.approx(0.8)
    assert agg["success_rate_ci95"] == pytest.approx([0.4902, 0.9433], abs=1e-4)
    assert agg["collision_rate"] == pytest.approx(0.1) and agg["timeout_rate"] == pytest.approx(0.1)
    assert agg["arrival_time_s"] == pytest.approx(15.0)  # successes only
    assert agg["arrival_time_s_ci95"] == pytest.approx([15.0, 15.0])
    assert agg["ego_score"] == pytest.approx((800 + 50 + 90) / 10)
    lo, hi = agg["ego_score_ci95"]
    assert lo < agg["ego_score"] < hi <= 100.0
    none = aggregate([_episode("collision", 10, 100.0)])
    assert none["arrival_time_s"] is None and none["arrival_time_s_ci95"] is None
