"""Multi-obstacle tracking: Kuhn-Munkres association, constant-velocity Kalman filter, track life cycle."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from risknav.perception import LidarPerception, MultiObstacleTracker, PerceptionConfig
from risknav.types import EgoState, Pose2D, Scan

DT = 0.15


def run_targets(
    tracker: MultiObstacleTracker,
    starts: np.ndarray,
    velocities: np.ndarray,
    steps: int,
    noise_m: float = 0.0,
    seed: int = 0,
) -> np.ndarray:
    """Feed ``steps`` steps of constant-velocity targets; return their true positions at the last step."""
    rng = np.random.default_rng(seed)
    pos = starts.copy()
    for _ in range(steps):
        pos = pos + DT * velocities
        tracker.step(pos + rng.normal(0.0, noise_m, pos.shape) if noise_m else pos)
    return pos


@pytest.mark.parametrize("velocity", [(0.04, 0.0), (-0.04, 0.04), (0.2, -0.2), (0.0, 0.0)])
def test_velocity_converges_within_a_few_steps(velocity: tuple[float, float]) -> None:
    tracker = MultiObstacleTracker(dt_s=DT)
    v = np.array([velocity])
    run_targets(tracker, np.array([[1.0, -0.5]]), v, steps=4)
    tracks = tracker.track_set()
    assert len(tracks) == 1
    assert np.linalg.norm(tracks.velocities_world[0] - v[0]) < 0.01
    run_targets(tracker, np.array([[0.0, 0.0]]) + 4 * DT * v + np.array([[1.0, -0.5]]), v, steps=6)
    assert np.linalg.norm(tracker.track_set().velocities_world[0] - v[0]) < 1e-3


def test_noisy_measurements_give_bounded_errors() -> None:
    tracker = MultiObstacleTracker(dt_s=DT)
    v = np.array([[0.1, -0.05]])
    errs_p, errs_v = [], []
    rng = np.random.default_rng(1)
    pos = np.array([[0.5, 0.5]])
    for k in range(80):
        pos = pos + DT * v
        tracker.step(pos + rng.normal(0.0, 0.005, (1, 2)), np.full(1, 0.005**2))
        if k >= 10:
            ts = tracker.track_set()
            errs_p.append(np.linalg.norm(ts.positions_world[0] - pos[0]))
            errs_v.append(np.linalg.norm(ts.velocities_world[0] - v[0]))
    assert float(np.sqrt(np.mean(np.square(errs_p)))) < 0.006
    assert float(np.sqrt(np.mean(np.square(errs_v)))) < 0.045


def test_tracks_are_confirmed_after_hits_and_deleted_after_misses() -> None:
    cfg = PerceptionConfig(confirm_hits=2, max_misses=3)
    tracker = MultiObstacleTracker(cfg, dt_s=DT)
    z = np.array([[1.0, 1.0]])
    tracker.step(z)
    assert tracker.n_tracks == 1 and len(tracker.track_set()) == 0  # tentative
    tracker.step(z)
    ts = tracker.track_set()
    assert len(ts) == 1 and ts.ids[0] == 0
    assert ts.radii_m[0] == pytest.approx(cfg.obstacle_radius_m)
    empty = np.zeros((0, 2))
    tracker.step(empty)
    tracker.step(empty)
    assert len(tracker.track_set()) == 1  # coasting through two misses
    tracker.step(empty)
    assert tracker.n_tracks == 0 and len(tracker.track_set()) == 0


def test_a_tentative_track_dies_at_its_first_miss() -> None:
    tracker = MultiObstacleTracker(dt_s=DT)
    tracker.step(np.array([[0.0, 0.0]]))
    tracker.step(np.zeros((0, 2)))
    assert tracker.n_tracks == 0


def test_coasting_tracks_can_be_hidden() -> None:
    tracker = MultiObstacleTracker(PerceptionConfig(report_coasting=False), dt_s=DT)
    for _ in range(3):
        tracker.step(np.array([[0.0, 0.0]]))
    tracker.step(np.zeros((0, 2)))
    assert tracker.n_tracks == 1 and len(tracker.track_set()) == 0


def test_crossing_targets_keep_their_identities() -> None:
    tracker = MultiObstacleTracker(dt_s=DT)
    starts = np.array([[-0.5, 0.06], [0.5, -0.06]])
    velocities = np.array([[0.2, 0.0], [-0.2, 0.0]])  # they pass 0.12 m apart
    pos = starts.copy()
    seen: dict[int, list[float]] = {}
    for _ in range(40):
        pos = pos + DT * velocities
        tracker.step(pos)
        ts = tracker.track_set()
        for tid, p in zip(ts.ids.tolist(), ts.positions_world, strict=True):
            seen.setdefault(tid, []).append(float(p[1]))
    assert sorted(seen) == [0, 1]
    for ys in seen.values():  # each identity stays on its own lane
        assert np.ptp(ys) < 0.02


def test_a_jump_beyond_the_gate_starts_a_new_track() -> None:
    tracker = MultiObstacleTracker(dt_s=DT)
    for _ in range(3):
        tracker.step(np.array([[0.0, 0.0]]))
    tracker.step(np.array([[1.0, 0.0]]))
    assert tracker.n_tracks == 2
    assert set(tracker.ids.tolist()) == {0, 1}
    assert tracker.misses.tolist() == [1, 0]


def test_reset_drops_tracks_and_restarts_ids() -> None:
    tracker = MultiObstacleTracker(dt_s=DT)
    for _ in range(3):
        tracker.step(np.array([[0.0, 0.0], [1.0, 1.0]]))
    assert len(tracker.track_set()) == 2
    tracker.reset()
    assert tracker.n_tracks == 0 and len(tracker.track_set()) == 0
    tracker.step(np.array([[2.0, 2.0]]))
    assert tracker.ids.tolist() == [0]


def test_many_tracks_grow_the_arrays() -> None:
    tracker = MultiObstacleTracker(dt_s=DT)
    grid = np.stack(np.meshgrid(np.arange(10.0), np.arange(8.0)), axis=-1).reshape(-1, 2)
    for _ in range(2):
        tracker.step(grid)
    assert len(tracker.track_set()) == 80


def test_speed_is_clipped() -> None:
    cfg = PerceptionConfig(max_speed_mps=0.3, gate_distance_m=1.0)
    tracker = MultiObstacleTracker(cfg, dt_s=DT)
    run_targets(tracker, np.zeros((1, 2)), np.array([[3.0, 0.0]]), steps=5)
    assert np.linalg.norm(tracker.velocities[0]) <= 0.3 + 1e-9


def test_non_finite_detections_are_ignored() -> None:
    tracker = MultiObstacleTracker(dt_s=DT)
    tracker.step(np.array([[np.nan, 0.0], [0.0, np.inf], [1.0, 1.0]]))
    assert tracker.n_tracks == 1
    tracker.step(np.array([[1.0, 1.0]]), np.array([np.nan]))
    assert tracker.n_tracks == 0  # the only detection was dropped: the tentative track missed
    with pytest.raises(ValueError, match="variances"):
        tracker.step(np.array([[1.0, 1.0]]), np.array([1e-4, 1e-4]))


@pytest.mark.parametrize("dt", [0.0, -0.1, math.nan, math.inf])
def test_bad_dt_is_rejected(dt: float) -> None:
    with pytest.raises(ValueError, match="dt_s"):
        MultiObstacleTracker(dt_s=dt)


# --- the pipeline on scans of one disc --------------------------------------------------------------------
def disc_scan(robot: Pose2D, centre: np.ndarray, radius: float = 0.0505, n: int = 360) -> Scan:
    """Exact ranges from ``robot`` to one disc (world frame); ``inf`` elsewhere or beyond 0.6 m."""
    ang = robot.theta + 2 * math.pi * np.arange(n) / n
    d = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    f = np.array([robot.x, robot.y]) - centre
    b = d @ f
    disc = b * b - (f @ f - radius**2)
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    r = np.where((disc >= 0) & (t > 0), t, np.inf)
    return Scan(ranges_m=np.where(r <= 0.6, r, np.inf))


def test_pipeline_tracks_a_moving_disc_from_a_moving_robot() -> None:
    perception = LidarPerception(dt_s=DT)
    v_obs = np.array([-0.1, 0.05])
    centre = np.array([0.5, 0.0])
    robot = Pose2D(0.0, 0.0, 0.3)
    for k in range(12):
        centre = centre + DT * v_obs
        robot = Pose2D(
            robot.x + DT * 0.1 * math.cos(robot.theta),
            robot.y + DT * 0.1 * math.sin(robot.theta),
            robot.theta + 0.2 * DT,
        )
        tracks = perception.update(disc_scan(robot, centre), EgoState(robot, 0.1, 0.2))
        if k == 0:
            assert len(tracks) == 0  # tentative
    assert len(tracks) == 1
    assert np.linalg.norm(tracks.positions_world[0] - centre) < 1e-3
    assert np.linalg.norm(tracks.velocities_world[0] - v_obs) < 0.005
    assert len(perception.last_detections) == 1
    perception.reset()
    assert len(perception.last_detections) == 0
    assert len(perception.update(disc_scan(robot, centre), EgoState(robot, 0.1, 0.2))) == 0


def test_pipeline_survives_bad_odometry() -> None:
    perception = LidarPerception(dt_s=DT)
    robot = Pose2D(0.0, 0.0, 0.0)
    scan = disc_scan(robot, np.array([0.3, 0.1]))
    for _ in range(3):
        perception.update(scan, EgoState(robot, 0.0, 0.0))
    tracks = perception.update(scan, EgoState(Pose2D(math.nan, 0.0, 0.0), 0.0, 0.0))
    assert len(tracks) == 1 and np.isfinite(tracks.positions_world).all()
    tracks = perception.update(scan, EgoState(Pose2D(0.0, 0.0, math.inf), 0.0, 0.0))
    assert len(tracks) == 1 and perception.tracker.misses.tolist() == [0]


def test_perception_pickles_mid_episode() -> None:
    perception = LidarPerception(dt_s=DT)
    robot = Pose2D(0.0, 0.0, 0.0)
    scan = disc_scan(robot, np.array([0.3, 0.1]))
    for _ in range(3):
        perception.update(scan, EgoState(robot, 0.0, 0.0))
    clone = pickle.loads(pickle.dumps(perception))
    a = perception.update(scan, EgoState(robot, 0.0, 0.0))
    b = clone.update(scan, EgoState(robot, 0.0, 0.0))
    np.testing.assert_array_equal(a.ids, b.ids)
    np.testing.assert_array_equal(a.positions_world, b.positions_world)
