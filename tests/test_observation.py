"""SPEC 6: the observation vector (scan, goal, own velocity, top-K risk slots)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from risknav.config import ObservationConfig
from risknav.env.crowd_nav_env import CrowdNavEnv
from risknav.env.observation import ObservationBuilder
from risknav.risk import collision_probability
from risknav.types import EgoState, Pose2D, Scan, TrackSet

L_MIN, L_MAX = 0.105, 0.6
V_SCALE = 0.5  # ObservationConfig.obstacle_velocity_scale_mps default
GOAL_SCALE = 5.0


def _builder(k: int = 1, cp: str = "full", sectors: int = 360) -> ObservationBuilder:
    return ObservationBuilder(ObservationConfig(k=k, cp=cp, scan_sectors=sectors))


def _tracks(positions, velocities, radius=0.05) -> TrackSet:  # type: ignore[no-untyped-def]
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    return TrackSet(
        ids=np.arange(p.shape[0], dtype=np.int64),
        positions_world=p,
        velocities_world=np.asarray(velocities, dtype=np.float64).reshape(-1, 2),
        radii_m=np.full(p.shape[0], radius),
    )


def _empty_scan() -> Scan:
    return Scan(ranges_m=np.full(360, np.inf))


def _ego(x=0.0, y=0.0, th=0.0, v=0.0, w=0.0) -> EgoState:  # type: ignore[no-untyped-def]
    return EgoState(pose=Pose2D(x, y, th), v_mps=v, w_radps=w)


def _slots(obs: np.ndarray, k: int, sectors: int = 360) -> np.ndarray:
    return obs[sectors + 5 :].reshape(k, 6)


# -------------------------------------------------------------------------------------------- layout
@pytest.mark.parametrize("k", [1, 4, 8, 12, 16])
def test_size_and_layout(k: int) -> None:
    b = _builder(k)
    assert b.size == 360 + 5 + 6 * k
    obs, _ = b.build(_empty_scan(), _ego(), np.array([1.0, 0.0]), TrackSet.empty())
    assert obs.shape == (360 + 5 + 6 * k,)
    assert obs.dtype == np.float32
    assert b.low.shape == b.high.shape == obs.shape
    env = CrowdNavEnv("crossing-4-slow", k=k, perception="oracle")
    assert env.observation_space.shape == (360 + 5 + 6 * k,)
    assert env.observation_space.dtype == np.float32


def test_sector_count_changes_the_layout() -> None:
    b = _builder(k=4, sectors=36)
    assert b.size == 36 + 5 + 24
    with pytest.raises(ValueError):
        _builder(sectors=7)  # does not divide 360


# ---------------------------------------------------------------------------------------------- scan
def test_scan_slice_clipped_and_normalised() -> None:
    ranges = np.full(360, 0.3)
    ranges[0] = np.nan
    ranges[1] = np.inf
    ranges[2] = 0.0
    ranges[3] = -0.2
    ranges[4] = 0.05  # below l_min
    ranges[5] = 0.9  # above l_max
    ranges[6] = L_MAX
    ranges[7] = L_MIN
    ranges[8] = -np.inf
    obs, _ = _builder().build(Scan(ranges_m=ranges), _ego(), np.array([1.0, 0.0]), TrackSet.empty())
    scan = obs[:360]
    assert not np.any(np.isnan(obs))
    np.testing.assert_allclose(scan[[0, 1, 2, 3, 8]], 1.0)
    assert scan[4] == pytest.approx(L_MIN / L_MAX)
    assert scan[5] == 1.0 and scan[6] == 1.0
    assert scan[7] == pytest.approx(L_MIN / L_MAX)
    np.testing.assert_allclose(scan[9:], 0.3 / L_MAX, rtol=1e-6)
    assert np.all((scan >= 0) & (scan <= 1))


def test_scan_input_not_modified() -> None:
    ranges = np.array([np.nan, np.inf, 0.0, 0.2] * 90)
    copy = ranges.copy()
    _builder().build(Scan(ranges_m=ranges), _ego(), np.array([1.0, 0.0]), TrackSet.empty())
    np.testing.assert_array_equal(ranges, copy)


def test_min_pooled_sectors() -> None:
    ranges = np.full(360, np.inf)
    ranges[95] = 0.2  # sector 9 of 36 (beams 90-99)
    ranges[359] = 0.4  # last sector
    ranges[10:20] = np.linspace(0.3, 0.5, 10)  # sector 1: its minimum is 0.3
    ranges[25] = np.nan  # invalid beams do not lower a sector
    obs, _ = _builder(sectors=36).build(Scan(ranges_m=ranges), _ego(), np.array([1.0, 0.0]), TrackSet.empty())
    scan = obs[:36]
    assert scan[9] == pytest.approx(0.2 / L_MAX)
    assert scan[35] == pytest.approx(0.4 / L_MAX)
    assert scan[1] == pytest.approx(0.3 / L_MAX)
    others = np.delete(scan, [1, 9, 35])
    np.testing.assert_array_equal(others, 1.0)
    # pooling matches the minimum of the full-resolution slice
    full, _ = _builder().build(Scan(ranges_m=ranges), _ego(), np.array([1.0, 0.0]), TrackSet.empty())
    np.testing.assert_allclose(scan, full[:360].reshape(36, 10).min(axis=1))


# ---------------------------------------------------------------------------------------------- goal
@pytest.mark.parametrize(
    ("goal", "dist", "sin", "cos"),
    [
        ((1.0, 3.0), 2.0, 0.0, 1.0),  # straight ahead (robot faces +y)
        ((-1.0, 1.0), 2.0, 1.0, 0.0),  # on the left
        ((3.0, 1.0), 2.0, -1.0, 0.0),  # on the right
        ((1.0, 0.0), 1.0, 0.0, -1.0),  # behind
        ((2.0, 2.0), math.sqrt(2), math.sin(-math.pi / 4), math.cos(math.pi / 4)),  # ahead-right
        ((1.0, 20.0), 19.0, 0.0, 1.0),  # far: distance saturates
    ],
)
def test_goal_distance_and_bearing(goal: tuple[float, float], dist: float, sin: float, cos: float) -> None:
    obs, _ = _builder().build(_empty_scan(), _ego(1.0, 1.0, math.pi / 2), np.array(goal), TrackSet.empty())
    assert obs[360] == pytest.approx(min(1.0, dist / GOAL_SCALE), abs=1e-6)
    assert obs[361] == pytest.approx(sin, abs=1e-6)
    assert obs[362] == pytest.approx(cos, abs=1e-6)


def test_own_velocity() -> None:
    obs, _ = _builder().build(_empty_scan(), _ego(v=0.11, w=-1.0), np.array([1.0, 0.0]), TrackSet.empty())
    assert obs[363] == pytest.approx(0.5)
    assert obs[364] == pytest.approx(-0.5)
    obs, _ = _builder().build(_empty_scan(), _ego(v=0.22, w=2.0), np.array([1.0, 0.0]), TrackSet.empty())
    assert obs[363] == pytest.approx(1.0) and obs[364] == pytest.approx(1.0)


# ------------------------------------------------------------------------------------------- top-K
def _risky_tracks() -> tuple[EgoState, TrackSet]:
    """Robot at the origin moving +x at 0.2 m/s; four obstacles of distinct risk."""
    ego = _ego(v=0.2)
    tracks = _tracks(
        [[0.5, 0.0], [0.0, 0.4], [0.3, 0.0], [-0.45, 0.1]],
        [[-0.1, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]],
    )
    return ego, tracks


def _cp(ego: EgoState, tracks: TrackSet, alpha: float = 0.5) -> np.ndarray:
    return collision_probability(
        ego.pose.position,
        ego.velocity_world,
        tracks.positions_world,
        tracks.velocities_world,
        tracks.radii_m,
        alpha=alpha,
    ).cp


def test_top_k_slots_cp_descending_and_empty_slots() -> None:
    ego, tracks = _risky_tracks()
    cp = _cp(ego, tracks)
    assert len(set(cp.round(9))) == 4  # distinct, so the order is unambiguous
    order = np.argsort(-cp)
    b = _builder(k=8)
    obs, topk = b.build(_empty_scan(), ego, np.array([2.0, 0.0]), tracks)
    slots = _slots(obs, 8)
    np.testing.assert_array_equal(topk.indices, order)
    np.testing.assert_allclose(slots[:4, 4], cp[order], rtol=1e-6)
    assert np.all(np.diff(slots[:4, 4]) <= 0)
    np.testing.assert_array_equal(slots[:4, 5], 1.0)
    np.testing.assert_array_equal(slots[4:], 0.0)  # empty slots: zeros with valid = 0
    # each filled slot's position is its own track's
    for slot, idx in zip(slots[:4], order, strict=True):
        assert slot[0] * L_MAX == pytest.approx(tracks.positions_world[idx, 0], abs=1e-6)
        assert slot[1] * L_MAX == pytest.approx(tracks.positions_world[idx, 1], abs=1e-6)


def test_k1_keeps_the_most_dangerous() -> None:
    ego, tracks = _risky_tracks()
    cp = _cp(ego, tracks)
    obs, topk = _builder(k=1).build(_empty_scan(), ego, np.array([2.0, 0.0]), tracks)
    best = int(np.argmax(cp))
    assert list(topk.indices) == [best]
    slot = _slots(obs, 1)[0]
    assert slot[4] == pytest.approx(cp.max(), rel=1e-6)
    assert slot[0] == pytest.approx(tracks.positions_world[best, 0] / L_MAX, abs=1e-6)


def test_no_tracks_all_slots_empty() -> None:
    obs, topk = _builder(k=4).build(_empty_scan(), _ego(), np.array([1.0, 0.0]), TrackSet.empty())
    np.testing.assert_array_equal(obs[365:], 0.0)
    assert topk.indices.shape == (0,)


def test_cp_none_ranks_by_distance_with_zero_cp() -> None:
    ego, tracks = _risky_tracks()
    dist = np.hypot(*tracks.positions_world.T) - tracks.radii_m
    obs, topk = _builder(k=4, cp="none").build(_empty_scan(), ego, np.array([2.0, 0.0]), tracks)
    slots = _slots(obs, 4)
    np.testing.assert_array_equal(topk.indices, np.argsort(dist))
    np.testing.assert_array_equal(slots[:, 4], 0.0)
    np.testing.assert_array_equal(slots[:, 5], 1.0)
    # and it differs from the CP ranking for these tracks
    assert list(np.argsort(dist)) != list(np.argsort(-_cp(ego, tracks)))


def test_cp_ttc_uses_alpha_one() -> None:
    ego, tracks = _risky_tracks()
    res = collision_probability(
        ego.pose.position,
        ego.velocity_world,
        tracks.positions_world,
        tracks.velocities_world,
        tracks.radii_m,
        alpha=1.0,
    )
    obs, topk = _builder(k=4, cp="ttc").build(_empty_scan(), ego, np.array([2.0, 0.0]), tracks)
    slots = _slots(obs, 4)
    np.testing.assert_allclose(slots[:, 4], res.p_ttc[topk.indices], rtol=1e-6)
    np.testing.assert_allclose(slots[:, 4], np.sort(res.p_ttc)[::-1], rtol=1e-6)
    assert ObservationConfig(cp="ttc").effective_alpha == 1.0


def test_relative_position_and_velocity_in_robot_frame() -> None:
    # robot at (1, 1) facing +y at 0.2 m/s; obstacle at (0.7, 1.2) moving (0.1, 0)
    ego = _ego(1.0, 1.0, math.pi / 2, v=0.2)
    tracks = _tracks([[0.7, 1.2]], [[0.1, 0.0]])
    obs, _ = _builder(k=1).build(_empty_scan(), ego, np.array([0.0, 0.0]), tracks)
    x, y, vx, vy, cp, valid = _slots(obs, 1)[0]
    # world offset (-0.3, 0.2): 0.2 m ahead, 0.3 m to the left
    assert x == pytest.approx(0.2 / L_MAX, abs=1e-6)
    assert y == pytest.approx(0.3 / L_MAX, abs=1e-6)
    # relative world velocity (0.1, -0.2): 0.2 m/s backwards, 0.1 m/s to the right
    assert vx == pytest.approx(-0.2 / V_SCALE, abs=1e-6)
    assert vy == pytest.approx(-0.1 / V_SCALE, abs=1e-6)
    assert cp == pytest.approx(_cp(ego, tracks)[0], rel=1e-6)
    assert valid == 1.0


def test_slot_values_clipped() -> None:
    tracks = _tracks([[5.0, -5.0]], [[3.0, 3.0]])
    obs, _ = _builder(k=1).build(_empty_scan(), _ego(), np.array([1.0, 0.0]), tracks)
    x, y, vx, vy, _, _ = _slots(obs, 1)[0]
    assert (x, y, vx, vy) == (1.5, -1.5, 1.5, 1.5)


# ---------------------------------------------------------------------------------- bounds and env
def test_builder_output_within_bounds_on_random_inputs() -> None:
    rng = np.random.default_rng(0)
    b = _builder(k=4)
    for _ in range(50):
        ranges = rng.uniform(-0.1, 1.0, 360)
        ranges[rng.random(360) < 0.1] = np.nan
        ranges[rng.random(360) < 0.1] = np.inf
        n = int(rng.integers(0, 7))
        tracks = _tracks(rng.uniform(-1, 1, (n, 2)), rng.uniform(-0.5, 0.5, (n, 2)), 0.05)
        ego = _ego(*rng.uniform(-1, 1, 2), rng.uniform(-4, 4), rng.uniform(0, 0.22), rng.uniform(-2, 2))
        obs, _ = b.build(Scan(ranges_m=ranges), ego, rng.uniform(-3, 3, 2), tracks)
        assert np.all(np.isfinite(obs))
        assert np.all(obs >= b.low) and np.all(obs <= b.high)


@pytest.mark.parametrize("k", [1, 16])
@pytest.mark.parametrize("cp", ["full", "none"])
def test_env_observation_inside_space(k: int, cp: str) -> None:
    env = CrowdNavEnv("train", k=k, cp=cp, perception="oracle")
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    seen_valid = 0.0
    for _ in range(60):
        assert env.observation_space.contains(obs), "observation outside observation_space"
        obs, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        seen_valid += float(obs[365 + 5])
        if term or trunc:
            obs, _ = env.reset(seed=int(rng.integers(1000)))
    assert seen_valid > 0  # some slot was filled along the way


# ------------------------------------------------------------------------------ other scan layouts
def test_scan_with_angle_min_minus_pi_is_resampled() -> None:
    # many lasers report angle_min = -pi: their beam 180 points straight ahead
    inc = 2 * math.pi / 360
    ranges = np.full(360, np.inf)
    ranges[180] = 0.2  # ahead
    ranges[270] = 0.3  # left (-pi + 270 deg = +90 deg)
    obs, _ = _builder().build(
        Scan(ranges_m=ranges, angle_min_rad=-math.pi, angle_increment_rad=inc),
        _ego(),
        np.array([1.0, 0.0]),
        TrackSet.empty(),
    )
    assert obs[0] == pytest.approx(0.2 / L_MAX)
    assert obs[90] == pytest.approx(0.3 / L_MAX)
    assert np.count_nonzero(obs[:360] < 1.0) == 2


def test_scan_with_more_beams_is_resampled() -> None:
    inc = 2 * math.pi / 720
    ranges = np.full(720, 0.5)
    ranges[180] = 0.2  # 90 degrees
    obs, _ = _builder().build(
        Scan(ranges_m=ranges, angle_increment_rad=inc), _ego(), np.array([1.0, 0.0]), TrackSet.empty()
    )
    assert obs[90] == pytest.approx(0.2 / L_MAX)
    np.testing.assert_allclose(np.delete(obs[:360], 90), 0.5 / L_MAX, rtol=1e-6)


def test_full_circle_scan_with_small_angle_offset_keeps_beam_zero() -> None:
    inc = 2 * math.pi / 360
    ranges = np.full(360, 0.3)
    obs, _ = _builder().build(
        Scan(ranges_m=ranges, angle_min_rad=0.4 * inc, angle_increment_rad=inc),
        _ego(),
        np.array([1.0, 0.0]),
        TrackSet.empty(),
    )
    np.testing.assert_allclose(obs[:360], 0.3 / L_MAX, rtol=1e-6)
