"""``baseline:sight-mpc``: the reference planner with the true future of what is within the laser's range."""

from __future__ import annotations

import numpy as np
import pytest

from risknav.agents.baselines import make_baseline
from risknav.agents.range_mpc import RangeMPC
from risknav.agents.sight_mpc import SightMPC
from risknav.evaluation.rollout import evaluate, make_env, run_episode
from risknav.sim.scenario import ObstacleSpec
from test_range_mpc import _actions, _room  # the same open 5 m room and action log


def test_name_and_the_need_for_bind() -> None:
    p = make_baseline("sight-mpc")
    assert p.name == "baseline:sight-mpc" and isinstance(p, SightMPC) and isinstance(p, RangeMPC)
    with pytest.raises(RuntimeError, match="bind"):
        p.act(np.zeros(365, np.float32))


def test_its_prediction_is_the_true_future_where_range_mpc_goes_straight_on() -> None:
    # walkers that redraw their velocity every 0.45 s, next to a robot that stands still
    walkers = tuple(
        ObstacleSpec(position=(-1.5 + dx, dy), radius_m=0.05, motion="random", speed_mps=0.2, redraw_s=0.45)
        for dx, dy in ((0.3, 0.2), (-0.25, -0.3), (0.1, -0.35))
    )
    sight, straight = make_baseline("sight-mpc"), make_baseline("range-mpc")
    env = make_env(sight, _room(*walkers))
    env.reset(seed=3)
    sight.bind(env)  # type: ignore[attr-defined]
    straight.bind(env)  # type: ignore[attr-defined]
    world = env.world
    pos, vel = world.obstacle_positions.copy(), world.obstacle_velocities.copy()
    seen = np.ones(len(walkers), dtype=bool)
    h = sight.horizon_steps  # type: ignore[attr-defined]
    still = np.zeros((h, 2))
    future = sight._predict(seen, pos, vel, still)  # type: ignore[attr-defined]  # noqa: SLF001
    guess = straight._predict(seen, pos, vel, still)  # type: ignore[attr-defined]  # noqa: SLF001
    assert future.shape == guess.shape == (h + 1, len(walkers), 2)
    np.testing.assert_array_equal(world.obstacle_positions, pos)  # planning never moves the real world
    truth = [world.obstacle_positions.copy()]
    for _ in range(h):
        world.step(0.0, 0.0)
        truth.append(world.obstacle_positions.copy())
    np.testing.assert_array_equal(future, np.array(truth))
    assert np.abs(guess - future).max() > 0.05  # the redraws defeat a straight-on prediction


def test_an_obstacle_beyond_the_laser_range_does_not_exist_for_it() -> None:
    oncoming = ObstacleSpec(position=(1.2, 0.0), radius_m=0.2, motion="constant", velocity=(-0.3, 0.0))

    def log(steps: int, *obstacles: ObstacleSpec) -> list[tuple[float, float]]:
        return _actions(_room(*obstacles), steps, "sight-mpc")

    assert log(4, oncoming) == log(4)  # 2.5 m away: out of range
    assert log(30, oncoming) != log(30)  # in range later: it reacts


def test_dodges_a_head_on_disc_and_is_deterministic() -> None:
    pol = make_baseline("sight-mpc")
    oncoming = ObstacleSpec(position=(1.2, 0.05), radius_m=0.1, motion="constant", velocity=(-0.15, 0.0))
    assert run_episode(make_env(pol, _room(oncoming)), pol, 0).outcome == "success"
    a = evaluate("baseline:sight-mpc", "crowd-orca-unaware", episodes=2, seed=1000000, progress=False)
    b = evaluate("baseline:sight-mpc", "crowd-orca-unaware", episodes=2, seed=1000000, progress=False)
    assert [(e["outcome"], e["steps"]) for e in a["per_episode"]] == [
        (e["outcome"], e["steps"]) for e in b["per_episode"]
    ]
