"""``baseline:range-mpc``: the reference planner held to the laser's range (0.6 m)."""

from __future__ import annotations

import numpy as np
import pytest

from risknav.agents.baselines import make_baseline
from risknav.agents.range_mpc import RangeMPC
from risknav.evaluation.rollout import evaluate, make_env, run_episode
from risknav.sim.scenario import ObstacleSpec, Scenario


def _room(*obstacles: ObstacleSpec) -> Scenario:
    return Scenario(
        name="room",
        time_limit_s=40.0,
        arena_width_m=5.0,
        arena_height_m=5.0,
        robot_start=(-1.5, 0.0),
        robot_heading_rad=0.0,
        goal=(1.5, 0.0),
        jitter_position_m=0.0,
        jitter_heading_rad=0.0,
        obstacles=tuple(obstacles),
    )


def _actions(scenario: Scenario, steps: int, planner: str = "range-mpc") -> list[tuple[float, float]]:
    pol = make_baseline(planner)
    env = make_env(pol, scenario)
    obs, _ = env.reset(seed=0)
    pol.bind(env)  # type: ignore[attr-defined]
    out = []
    for _ in range(steps):
        action = pol.act(obs)
        out.append((float(action[0]), float(action[1])))
        obs, *_ = env.step(action)
    return out


def test_name_and_the_need_for_bind() -> None:
    p = make_baseline("range-mpc")
    assert p.name == "baseline:range-mpc" and isinstance(p, RangeMPC)
    with pytest.raises(RuntimeError, match="bind"):
        p.act(np.zeros(365, np.float32))


def test_an_obstacle_beyond_the_laser_range_does_not_exist_for_it() -> None:
    # a disc 2.5 m ahead, coming head on at 0.3 m/s: out of range for the first steps
    oncoming = ObstacleSpec(position=(1.2, 0.0), radius_m=0.2, motion="constant", velocity=(-0.3, 0.0))
    empty = _actions(_room(), 4)
    assert _actions(_room(oncoming), 4) == empty
    pol = make_baseline("range-mpc")
    env = make_env(pol, _room(oncoming))
    obs, _ = env.reset(seed=0)
    pol.bind(env)  # type: ignore[attr-defined]
    seen = []
    for _ in range(30):
        pose = pol._pose(env.world)  # type: ignore[attr-defined]  # noqa: SLF001
        gap = float(np.hypot(*(env.world.obstacle_positions[0] - pose[:2]))) - 0.2
        seen.append((gap <= 0.6, bool(pol._seen(pose)[0][0])))  # type: ignore[attr-defined]  # noqa: SLF001
        obs, *_ = env.step(pol.act(obs))
    assert all(a == b for a, b in seen) and seen[0] == (False, False) and (True, True) in seen
    # once it is in range it does react: the commands part from the empty room's
    assert _actions(_room(oncoming), 30) != _actions(_room(), 30)


def test_goes_around_a_static_disc_and_dodges_a_head_on_disc() -> None:
    pol = make_baseline("range-mpc")
    disc = ObstacleSpec(position=(0.0, 0.0), radius_m=0.25, motion="static")
    m = run_episode(make_env(pol, _room(disc)), pol, 0)
    assert m.outcome == "success" and m.min_clearance_m is not None and m.min_clearance_m > 0.105
    blind = make_baseline("go-to-goal")
    oncoming = ObstacleSpec(position=(1.2, 0.05), radius_m=0.1, motion="constant", velocity=(-0.15, 0.0))
    assert run_episode(make_env(blind, _room(oncoming)), blind, 0).outcome == "collision"
    assert run_episode(make_env(pol, _room(oncoming)), pol, 0).outcome == "success"


def test_the_same_seed_gives_the_same_episodes() -> None:
    a = evaluate("baseline:range-mpc", "corridor-unaware", episodes=2, seed=1000000)
    b = evaluate("baseline:range-mpc", "corridor-unaware", episodes=2, seed=1000000)
    assert [(e["outcome"], e["steps"]) for e in a["per_episode"]] == [
        (e["outcome"], e["steps"]) for e in b["per_episode"]
    ]
