"""SPEC 7 and 9: the Gymnasium environment (API conformance, determinism, episode ends, bad input)."""

from __future__ import annotations

import math
import pickle
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import risknav  # noqa: F401  (registers the ids)
from risknav.config import ConfigError
from risknav.env import ENV_ID, CrowdNavEnv
from risknav.env.crowd_nav_env import PERSONAL_SPACE_M, _ground_truth_kernel, pedestrian_clearance
from risknav.risk.probability import ground_truth_risk
from risknav.sim.scenario import ObstacleSpec, Scenario
from risknav.sim.scenarios import registered_names

FORWARD = np.array([1.0, 0.0], dtype=np.float32)  # 0.22 m/s straight
STOP = np.array([-1.0, 0.0], dtype=np.float32)


def _open(goal=(2.0, 0.0), obstacles=(), start=(0.0, 0.0), heading=0.0, time_limit=60.0):  # type: ignore[no-untyped-def]
    return Scenario(
        name="open",
        time_limit_s=time_limit,
        arena_width_m=6.0,
        arena_height_m=6.0,
        robot_start=start,
        robot_heading_rad=heading,
        goal=goal,
        obstacles=tuple(obstacles),
    )


def _rollout(env: gym.Env[Any, Any], seed: int, n: int = 60, action_seed: int = 0) -> list[Any]:
    rng = np.random.default_rng(action_seed)
    obs, info = env.reset(seed=seed)
    out: list[Any] = [(obs.copy(), info)]
    for _ in range(n):
        action = rng.uniform(-1, 1, 2).astype(np.float32)
        obs, reward, term, trunc, info = env.step(action)
        out.append((obs.copy(), reward, term, trunc, info))
        if term or trunc:
            obs, info = env.reset()
            out.append((obs.copy(), info))
    return out


def _assert_same(a: list[Any], b: list[Any]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1:] == y[1:]


# ---------------------------------------------------------------------------------- API conformance
@pytest.mark.parametrize("name", registered_names())
def test_check_env_every_registered_scenario(name: str) -> None:
    env = CrowdNavEnv(name, k=4, perception="oracle")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a checker warning is a failure
        check_env(env, skip_render_check=True)


@pytest.mark.parametrize("perception", ["oracle", "lidar"])
def test_check_env_through_make(perception: str) -> None:
    env = gym.make(ENV_ID, scenario="crossing-20", k=1, cp="full", perception=perception)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)  # render included: rgb_array frames


def test_gymnasium_make() -> None:
    assert ENV_ID == "risknav/CrowdNav-v0"
    assert ENV_ID in gym.registry
    env = gym.make("risknav/CrowdNav-v0", scenario="crossing-20", k=1, cp="full", perception="oracle")
    assert isinstance(env.unwrapped, CrowdNavEnv)
    assert env.unwrapped.scenario.name == "crossing-20"
    obs, info = env.reset(seed=1)
    assert obs.shape == (360 + 5 + 6,) and obs.dtype == np.float32
    assert info["outcome"] == "running"
    obs, reward, term, trunc, info = env.step(env.action_space.sample())
    assert isinstance(reward, float)
    assert env.observation_space.contains(obs)
    assert set(info["reward_terms"]) >= {
        "step",
        "distance_to_goal",
        "heading_to_goal",
        "goal",
        "collision",
        "waypoint",
    }
    env.close()


def test_spaces() -> None:
    env = CrowdNavEnv("crossing-4-fast", k=8, cp="ttc", perception="oracle")
    assert env.action_space.shape == (2,)
    np.testing.assert_array_equal(env.action_space.low, -1.0)
    np.testing.assert_array_equal(env.action_space.high, 1.0)
    assert env.observation_space.shape == (360 + 5 + 48,)
    # action mapping (SPEC 1 limits)
    assert env.action_to_command(np.array([-1.0, 0.0])) == (0.0, 0.0)
    assert env.action_to_command(np.array([1.0, 1.0])) == pytest.approx((0.22, 2.0))
    assert env.action_to_command(np.array([0.0, -0.5])) == pytest.approx((0.11, -1.0))
    assert env.action_to_command(np.array([5.0, -5.0])) == pytest.approx((0.22, -2.0))  # clipped


def test_default_perception_is_the_scan_pipeline() -> None:
    assert CrowdNavEnv("crossing-20").perception_name == "lidar"


def test_bad_constructor_arguments() -> None:
    with pytest.raises(ConfigError):
        CrowdNavEnv("no-such-scenario")
    with pytest.raises(ConfigError):
        CrowdNavEnv("crossing-20", perception="x-ray")
    with pytest.raises(ConfigError):
        CrowdNavEnv("crossing-20", k=3)
    with pytest.raises(ConfigError):
        CrowdNavEnv("crossing-20", cp="half")


# ------------------------------------------------------------------------------------- determinism
@pytest.mark.parametrize("scenario", ["train", "random-20", "crossing-20"])
def test_same_seed_identical_rollouts(scenario: str) -> None:
    a = _rollout(CrowdNavEnv(scenario, k=4, perception="oracle"), seed=11)
    b = _rollout(CrowdNavEnv(scenario, k=4, perception="oracle"), seed=11)
    _assert_same(a, b)


def test_same_seed_identical_rollouts_through_make() -> None:
    a = _rollout(gym.make(ENV_ID, scenario="train", perception="oracle"), seed=5, n=30)
    b = _rollout(gym.make(ENV_ID, scenario="train", perception="oracle"), seed=5, n=30)
    _assert_same(a, b)


def test_reset_with_same_seed_repeats() -> None:
    env = CrowdNavEnv("train", perception="oracle")
    first = _rollout(env, seed=3, n=20)
    again = _rollout(env, seed=3, n=20)
    _assert_same(first, again)


@pytest.mark.parametrize("scenario", ["train", "crossing-20"])
def test_different_seeds_differ(scenario: str) -> None:
    a = CrowdNavEnv(scenario, perception="oracle")
    b = CrowdNavEnv(scenario, perception="oracle")
    oa, _ = a.reset(seed=1)
    ob, _ = b.reset(seed=2)
    assert not np.array_equal(a.world.obstacle_positions, b.world.obstacle_positions)
    assert a.world.robot_pose != b.world.robot_pose
    ra, rb = _rollout(a, seed=1, n=10), _rollout(b, seed=2, n=10)
    assert any(not np.array_equal(x[0], y[0]) for x, y in zip(ra, rb, strict=False))


def test_env_pickles_and_continues_identically() -> None:
    env = CrowdNavEnv("train", k=4, perception="oracle")
    env.reset(seed=9)
    rng = np.random.default_rng(1)
    for _ in range(5):
        _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        assert not (term or trunc)
    clone = pickle.loads(pickle.dumps(env))
    actions = rng.uniform(-1, 1, (40, 2)).astype(np.float32)
    for a in actions:
        o1, r1, t1, tr1, i1 = env.step(a)
        o2, r2, t2, tr2, i2 = clone.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert (r1, t1, tr1, i1) == (r2, t2, tr2, i2)
        if t1 or tr1:
            s = int(rng.integers(1000))
            np.testing.assert_array_equal(env.reset(seed=s)[0], clone.reset(seed=s)[0])


# ------------------------------------------------------------------------------------ episode ends
def test_collision_with_obstacle_ends_episode() -> None:
    env = CrowdNavEnv(
        _open(obstacles=[ObstacleSpec(position=(0.5, 0.0), motion="static")]), perception="oracle"
    )
    env.reset(seed=0)
    # contact when the robot centre is 0.1555 m from the obstacle centre: x = 0.3445, step 11
    steps = 0
    for _ in range(30):
        _, _, term, trunc, info = env.step(FORWARD)
        steps += 1
        if term:
            break
    assert steps == 11
    assert term and not trunc
    assert info["outcome"] == "collision"
    assert env.outcome.value == "collision"


def test_collision_with_wall_ends_episode() -> None:
    env = CrowdNavEnv(_open(start=(2.7, 0.0), goal=(-2.0, 0.0), heading=0.0), perception="oracle")
    env.reset(seed=0)
    for _ in range(30):
        _, _, term, trunc, info = env.step(FORWARD)
        if term or trunc:
            break
    assert term and not trunc
    assert info["outcome"] == "collision"


def test_moving_obstacle_hits_standing_robot() -> None:
    # the crowd is non-cooperative: it runs into a robot that stands still
    env = CrowdNavEnv(
        _open(obstacles=[ObstacleSpec(position=(-0.5, 0.0), velocity=(0.2, 0.0))]), perception="oracle"
    )
    env.reset(seed=0)
    for _ in range(30):
        _, _, term, _, info = env.step(STOP)
        if term:
            break
    assert info["outcome"] == "collision"


def test_reaching_goal_is_success() -> None:
    env = CrowdNavEnv(_open(goal=(0.5, 0.0)), perception="oracle")
    env.reset(seed=0)
    # within 0.2 m once x >= 0.3: step 10 (0.33 m)
    steps = 0
    for _ in range(30):
        _, reward, term, trunc, info = env.step(FORWARD)
        steps += 1
        if term or trunc:
            break
    assert steps == 10
    assert term and not trunc
    assert info["outcome"] == "success"
    assert info["distance_to_goal_m"] <= 0.2
    assert reward >= 200.0 - 2.0


def test_time_limit_truncates_with_timeout() -> None:
    env = CrowdNavEnv(_open(), perception="oracle", time_limit_s=1.5)  # 10 steps
    assert env.max_steps == 10
    env.reset(seed=0)
    for step in range(1, 11):
        _, _, term, trunc, info = env.step(STOP)
        assert not term
        assert trunc == (step == 10)
    assert info["outcome"] == "timeout"
    assert info["time_s"] == pytest.approx(1.5)
    # the registered tests run 1000 steps
    assert CrowdNavEnv("crossing-20", perception="oracle").max_steps == 1000


def test_step_after_end_raises_until_reset() -> None:
    env = CrowdNavEnv(_open(), perception="oracle", time_limit_s=0.3)
    env.reset(seed=0)
    env.step(STOP)
    _, _, _, trunc, _ = env.step(STOP)
    assert trunc
    with pytest.raises(RuntimeError, match="reset"):
        env.step(STOP)
    env.reset(seed=1)
    env.step(STOP)  # fine again


# ---------------------------------------------------------------- SPEC 8: fault and personal space
ROBOT_R = 0.105
PED_R = 0.0505


def _run_until_end(env: CrowdNavEnv, action: np.ndarray, n: int = 60) -> list[dict[str, Any]]:
    infos = [env.reset(seed=0)[1]]
    for _ in range(n):
        _, _, term, trunc, info = env.step(action)
        infos.append(info)
        if term or trunc:
            break
    return infos


def test_robot_driving_into_static_disc_is_robot_at_fault() -> None:
    env = CrowdNavEnv(
        _open(obstacles=[ObstacleSpec(position=(0.5, 0.0), motion="static")]), perception="oracle"
    )
    infos = _run_until_end(env, FORWARD)
    last = infos[-1]
    assert last["outcome"] == "collision"
    assert last["contact_index"] == 0 and last["collision_robot_at_fault"] is True
    # static clutter is no pedestrian: no personal-space step, no pedestrian distance
    assert not any(i["personal_space_violation"] for i in infos)
    assert all(i["min_pedestrian_distance_m"] == math.inf for i in infos)
    # the attribution keys appear on the colliding step only
    assert all("contact_index" not in i and "collision_robot_at_fault" not in i for i in infos[:-1])


def test_wall_hit_is_robot_at_fault() -> None:
    env = CrowdNavEnv(_open(start=(2.7, 0.0), goal=(-2.0, 0.0), heading=0.0), perception="oracle")
    last = _run_until_end(env, FORWARD)[-1]
    assert last["outcome"] == "collision"
    assert last["contact_index"] == -2 and last["collision_robot_at_fault"] is True


def test_pedestrian_walking_into_stopped_robot_is_obstacle_at_fault() -> None:
    env = CrowdNavEnv(
        _open(obstacles=[ObstacleSpec(position=(-0.5, 0.0), velocity=(0.2, 0.0))]), perception="oracle"
    )
    infos = _run_until_end(env, STOP)
    last = infos[-1]
    assert last["outcome"] == "collision"
    assert last["contact_index"] == 0 and last["collision_robot_at_fault"] is False
    # 0.03 m per step: the surface (0.4495 m from the robot centre at reset) enters 0.3 m at step 5,
    # contact (centres 0.1555 m apart) comes in step 12
    assert len(infos) == 13
    assert [i["personal_space_violation"] for i in infos] == [k >= 5 for k in range(13)]
    for k, info in enumerate(infos[:-1]):
        assert info["min_pedestrian_distance_m"] == pytest.approx(0.5 - 0.03 * k - PED_R - ROBOT_R)
    assert last["min_pedestrian_distance_m"] < 0  # the discs overlap at contact


def test_min_pedestrian_distance_is_the_analytic_gap_in_a_static_layout() -> None:
    obstacles = [
        ObstacleSpec(position=(0.3, 0.0), motion="static"),  # nearest disc, but clutter
        ObstacleSpec(position=(1.0, 0.5), velocity=(0.0, 0.0)),  # a standing pedestrian
        ObstacleSpec(position=(-0.9, -0.9), velocity=(0.0, 0.0)),  # farther
    ]
    env = CrowdNavEnv(_open(obstacles=obstacles), perception="oracle", time_limit_s=0.75)
    infos = _run_until_end(env, STOP)
    assert len(infos) == 6 and infos[-1]["outcome"] == "timeout"
    gap = math.hypot(1.0, 0.5) - PED_R - ROBOT_R
    for info in infos:
        assert info["min_pedestrian_distance_m"] == pytest.approx(gap, abs=1e-12)
        assert info["min_clearance_m"] == pytest.approx(0.3 - PED_R)
        assert not info["personal_space_violation"]
    # a pedestrian whose surface lies 0.2495 m from the robot centre is inside the 0.3 m personal space
    near = CrowdNavEnv(
        _open(obstacles=[ObstacleSpec(position=(0.0, -0.3), velocity=(0.0, 0.0))]), perception="oracle"
    )
    info = near.reset(seed=0)[1]
    assert info["personal_space_violation"]
    assert info["min_pedestrian_distance_m"] == pytest.approx(0.3 - PED_R - ROBOT_R, abs=1e-12)


def test_pedestrian_clearance_skips_inactive_and_static_obstacles() -> None:
    pos = np.array([[0.2, 0.0], [0.5, 0.0], [0.0, 0.9], [3.0, 4.0]])
    radii = np.full(4, 0.05)
    active = np.array([True, False, True, True])
    pedestrian = np.array([False, True, True, True])
    assert pedestrian_clearance(0.0, 0.0, pos, radii, active, pedestrian) == pytest.approx(0.85)
    none = np.zeros(4, dtype=bool)
    assert pedestrian_clearance(0.0, 0.0, pos, radii, none, pedestrian) == math.inf
    assert pedestrian_clearance(0.0, 0.0, pos[:0], radii[:0], active[:0], pedestrian[:0]) == math.inf
    assert PERSONAL_SPACE_M == 0.3


# --------------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("bad", [[math.nan, 0.0], [0.0, math.nan], [math.inf, 0.0], [0.0, -math.inf]])
def test_nan_action_raises(bad: list[float]) -> None:
    env = CrowdNavEnv("crossing-20", perception="oracle")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array(bad, dtype=np.float32))


@pytest.mark.parametrize(
    "bad",
    [np.zeros(3), np.zeros((1, 2)), np.zeros(1), np.float32(0.5)],
    ids=["len3", "row", "len1", "scalar"],
)
def test_wrong_shape_action_raises(bad: np.ndarray) -> None:
    env = CrowdNavEnv("crossing-20", perception="oracle")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(bad)


def test_bad_action_through_make() -> None:
    env = gym.make(ENV_ID, scenario="crossing-20", perception="oracle")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([math.nan, 0.0], dtype=np.float32))


# -------------------------------------------------------------------------------------- vector env
def test_sync_vector_env_steps() -> None:
    envs = gym.make_vec(
        ENV_ID, num_envs=2, vectorization_mode="sync", scenario="train", k=4, perception="oracle"
    )
    obs, infos = envs.reset(seed=[1, 2])
    assert obs.shape == (2, 360 + 5 + 24)
    assert not np.array_equal(obs[0], obs[1])
    for _ in range(20):
        obs, rewards, terms, truncs, infos = envs.step(envs.action_space.sample())
        assert obs.shape == (2, 360 + 5 + 24)
        assert rewards.shape == (2,) and terms.shape == (2,) and truncs.shape == (2,)
        assert np.all(np.isfinite(obs))
    envs.close()


def test_ground_truth_kernel_is_its_two_parts() -> None:
    """The step's one ground-truth call gives exactly what the two functions it fuses give."""
    rng = np.random.default_rng(5)
    for n in (0, 1, 7, 25):
        pos = rng.uniform(-2, 2, (n, 2))
        vel = rng.uniform(-0.3, 0.3, (n, 2))
        radii = rng.uniform(0.03, 0.25, n)
        active = rng.random(n) < 0.8
        ped = rng.random(n) < 0.6
        x, y, th, v = *rng.uniform(-1, 1, 2), float(rng.uniform(-3, 3)), float(rng.uniform(0, 0.22))
        got = _ground_truth_kernel(x, y, th, v, pos, vel, radii, active, ped, 0.105, 0.15)
        clearance, p_ttc = ground_truth_risk(
            x, y, v * math.cos(th), v * math.sin(th), pos, vel, radii, 0.105, 0.15
        )
        assert got == (clearance, p_ttc, pedestrian_clearance(x, y, pos, radii, active, ped))
