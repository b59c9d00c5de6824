"""The scan-to-tracks pipeline under noise, dropout, invalid beams, walls at any angle and close passes.

Synthetic worlds only (a tiny ray caster below): these tests do not depend on the simulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from risknav.perception import LidarPerception
from risknav.types import EgoState, Pose2D, Scan, TrackSet

R_OBS = 0.0505
DT = 0.15


def cast(
    pose: Pose2D, centres: np.ndarray, walls: np.ndarray, n: int = 360, range_max: float = 0.6
) -> np.ndarray:
    """Noise-free ranges from ``pose`` against discs ``(N, 2)`` and segments ``(S, 2, 2)``; ``inf`` = none."""
    ang = pose.theta + 2 * math.pi * np.arange(n) / n
    d = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    o = np.array([pose.x, pose.y])
    best = np.full(n, np.inf)
    if len(centres):
        f = o - centres
        b = d @ f.T
        disc = b * b - ((f * f).sum(axis=1) - R_OBS**2)
        t = -b - np.sqrt(np.maximum(disc, 0.0))
        best = np.minimum(best, np.where((disc >= 0) & (t > 0), t, np.inf).min(axis=1))
    if len(walls):
        a, e = walls[:, 0] - o, walls[:, 1] - walls[:, 0]
        den = d[:, :1] * e[None, :, 1] - d[:, 1:] * e[None, :, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (a[None, :, 0] * e[None, :, 1] - a[None, :, 1] * e[None, :, 0]) / den
            u = (a[None, :, 0] * d[:, 1:] - a[None, :, 1] * d[:, :1]) / den
        ok = (np.abs(den) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1)
        best = np.minimum(best, np.where(ok, t, np.inf).min(axis=1))
    best[best > range_max] = np.inf
    return best


def corrupt(
    ranges: np.ndarray, rng: np.random.Generator, noise: float, dropout: float, junk: float
) -> np.ndarray:
    """Gaussian range noise, dropped beams (``inf``) and junk beams (``nan``, ``0``, negative)."""
    out = ranges.copy()
    finite = np.isfinite(out)
    out[finite] += rng.normal(0.0, noise, int(finite.sum()))
    out[out > 0.6] = np.inf
    out[rng.random(out.size) < dropout] = np.inf
    bad = rng.random(out.size) < junk
    out[bad] = rng.choice(np.array([np.nan, 0.0, -0.3]), int(bad.sum()))
    return out


def rotated_room(side: float, angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    h = side / 2
    corners = np.array([[-h, -h], [h, -h], [h, h], [-h, h]]) @ np.array([[c, s], [-s, c]])
    return np.array([[corners[i], corners[(i + 1) % 4]] for i in range(4)])


@dataclass
class Tally:
    visible: int = 0
    visible_hit: int = 0
    tracks: int = 0
    tracks_hit: int = 0
    sq_pos: float = 0.0
    sq_vel: float = 0.0
    matched: int = 0

    def add(
        self, tracks: TrackSet, pos: np.ndarray, vel: np.ndarray, pose: Pose2D, clean: np.ndarray
    ) -> None:
        assert np.isfinite(tracks.positions_world).all() and np.isfinite(tracks.velocities_world).all()
        assert tracks.positions_world.shape == (len(tracks), 2) and tracks.radii_m.shape == (len(tracks),)
        o = np.array([pose.x, pose.y])
        ang = pose.theta + 2 * math.pi * np.arange(clean.size) / clean.size
        ends = o + np.where(np.isfinite(clean), clean, 0.0)[:, None] * np.stack([np.cos(ang), np.sin(ang)], 1)
        on = (np.abs(np.linalg.norm(ends[:, None] - pos[None], axis=2) - R_OBS) < 1e-6).sum(axis=0)
        visible = (on >= 3) & (np.linalg.norm(pos - o, axis=1) - R_OBS <= 0.5)
        hit_true = np.zeros(len(pos), dtype=bool)
        if len(tracks) and len(pos):
            cost = np.linalg.norm(tracks.positions_world[:, None] - pos[None], axis=2)
            rows, cols = linear_sum_assignment(np.where(cost < 0.1, cost, 1e6))
            keep = cost[rows, cols] < 0.1
            rows, cols = rows[keep], cols[keep]
            hit_true[cols] = True
            self.tracks_hit += len(rows)
            self.matched += len(rows)
            self.sq_pos += float(np.sum((tracks.positions_world[rows] - pos[cols]) ** 2))
            self.sq_vel += float(np.sum((tracks.velocities_world[rows] - vel[cols]) ** 2))
        self.tracks += len(tracks)
        self.visible += int(visible.sum())
        self.visible_hit += int((visible & hit_true).sum())

    @property
    def recall(self) -> float:
        return self.visible_hit / max(self.visible, 1)

    @property
    def precision(self) -> float:
        return self.tracks_hit / max(self.tracks, 1)

    @property
    def pos_rmse(self) -> float:
        return math.sqrt(self.sq_pos / max(self.matched, 1))

    @property
    def vel_rmse(self) -> float:
        return math.sqrt(self.sq_vel / max(self.matched, 1))


def crowd_run(
    noise: float, dropout: float, junk: float, room_deg: float, steps: int = 260, seed: int = 7
) -> Tally:
    """A robot circling in a rotated room among 12 discs bouncing off its walls."""
    rng = np.random.default_rng(seed)
    rot = math.radians(room_deg)
    side = 2.8
    walls = rotated_room(side, rot)
    to_room = np.array([[math.cos(rot), math.sin(rot)], [-math.sin(rot), math.cos(rot)]])
    pos_room = rng.uniform(-1.3, 1.3, (12, 2))
    vel_room = rng.uniform(-0.12, 0.12, (12, 2))
    perception = LidarPerception(dt_s=DT)
    tally = Tally()
    lim = side / 2 - R_OBS
    for k in range(steps):
        pos_room = pos_room + DT * vel_room
        out = np.abs(pos_room) > lim
        vel_room = np.where(out, -vel_room, vel_room)
        pos_room = np.clip(pos_room, -lim, lim)
        phase = 0.25 * DT * k
        pose = Pose2D(
            1.0 * math.cos(phase), 1.0 * math.sin(phase), phase + math.pi / 2 + 0.3 * math.sin(0.5 * k)
        )
        pos, vel = pos_room @ to_room, vel_room @ to_room  # room frame -> world frame
        near = np.linalg.norm(pos - [pose.x, pose.y], axis=1) < 0.2  # inside the robot: not a fair test
        clean = cast(pose, pos, walls)
        scan = Scan(ranges_m=corrupt(clean, rng, noise, dropout, junk) if noise or dropout or junk else clean)
        tracks = perception.update(scan, EgoState(pose, 0.25, 0.25))
        if k >= 3 and not near.any():
            tally.add(tracks, pos, vel, pose, clean)
    return tally


@pytest.mark.parametrize("room_deg", [0.0, 30.0])
def test_clean_crowd_in_a_room_is_tracked_accurately(room_deg: float) -> None:
    t = crowd_run(0.0, 0.0, 0.0, room_deg)
    assert t.visible > 150
    assert t.recall >= 0.95
    assert t.precision >= 0.97
    assert t.pos_rmse < 0.005
    assert t.vel_rmse < 0.03


@pytest.mark.parametrize("room_deg", [0.0, 30.0])
def test_noisy_scans_with_dropout_and_junk_beams_give_bounded_errors(room_deg: float) -> None:
    t = crowd_run(0.01, 0.05, 0.01, room_deg)
    assert t.visible > 150
    assert t.recall >= 0.93
    assert t.precision >= 0.95
    assert t.pos_rmse < 0.012
    assert t.vel_rmse < 0.04


def test_empty_scans_give_no_tracks_and_end_existing_ones() -> None:
    perception = LidarPerception(dt_s=DT)
    pose = Pose2D(0.0, 0.0, 0.0)
    ego = EgoState(pose, 0.0, 0.0)
    empty = Scan(ranges_m=np.full(360, np.inf))
    assert len(perception.update(empty, ego)) == 0
    scan = Scan(ranges_m=cast(pose, np.array([[0.3, 0.2]]), np.zeros((0, 2, 2))))
    for _ in range(3):
        tracks = perception.update(scan, ego)
    assert len(tracks) == 1
    lengths = [len(perception.update(empty, ego)) for _ in range(4)]
    assert lengths == [1, 1, 0, 0]
    for junk in (np.full(360, np.nan), np.zeros(360), np.zeros(0), np.full(360, -1.0)):
        assert len(perception.update(Scan(ranges_m=junk), ego)) == 0


@pytest.mark.parametrize("room_deg", [0.0, 30.0])
def test_obstacles_touching_walls_are_tracked_and_walls_are_not(room_deg: float) -> None:
    rng = np.random.default_rng(2)
    rot = math.radians(room_deg)
    walls = rotated_room(1.7, rot)
    to_room = np.array([[math.cos(rot), math.sin(rot)], [-math.sin(rot), math.cos(rot)]])
    # three discs resting against the walls, one in a corner
    pos = np.array([[0.85 - R_OBS, 0.2], [-0.3, -0.85 + R_OBS], [0.85 - R_OBS, 0.85 - R_OBS]]) @ to_room
    perception = LidarPerception(dt_s=DT)
    hits = misses = stray = 0
    for k in range(120):
        a = 2 * math.pi * k / 120
        p_room = np.array([0.62 * math.cos(a), 0.62 * math.sin(a)]) @ to_room
        pose = Pose2D(float(p_room[0]), float(p_room[1]), a + math.pi / 2)
        clean = cast(pose, pos, walls)
        tracks = perception.update(
            Scan(ranges_m=corrupt(clean, rng, 0.01, 0.05, 0.0)), EgoState(pose, 0.2, 0.36)
        )
        d = (
            np.linalg.norm(tracks.positions_world[:, None] - pos[None], axis=2)
            if len(tracks)
            else np.zeros((0, 3))
        )
        stray += int((d.min(axis=1) > 0.1).sum()) if len(tracks) else 0
        seen = np.linalg.norm(pos - [pose.x, pose.y], axis=1) - R_OBS < 0.5
        for j in np.flatnonzero(seen):
            if k >= 3 and len(tracks) and d[:, j].min() < 0.03:
                hits += 1
            elif k >= 3:
                misses += 1
    assert hits > 50
    assert hits / (hits + misses) >= 0.85
    assert stray <= 3  # walls (and the corner) make no tracks


def test_two_obstacles_passing_close_are_both_tracked() -> None:
    rng = np.random.default_rng(5)
    perception = LidarPerception(dt_s=DT)
    pose = Pose2D(0.0, 0.0, 0.0)
    start = np.array([[0.25, -0.3], [0.55, 0.3]])
    vel = np.array([[0.0, 0.1], [0.0, -0.1]])  # lanes 0.3 m apart in depth, then side by side
    both = 0
    ids: set[int] = set()
    for k in range(40):
        pos = start + DT * (k + 1) * vel
        clean = cast(pose, pos, np.zeros((0, 2, 2)))
        tracks = perception.update(
            Scan(ranges_m=corrupt(clean, rng, 0.005, 0.0, 0.0)), EgoState(pose, 0.0, 0.0)
        )
        assert np.isfinite(tracks.positions_world).all() and np.isfinite(tracks.velocities_world).all()
        if len(tracks):
            d = np.linalg.norm(tracks.positions_world[:, None] - pos[None], axis=2)
            both += int((d.min(axis=0) < 0.03).all())
            ids.update(tracks.ids.tolist())
    assert both >= 30  # all but start-up and the steps where one hides the other
    # the same two discs, side by side at 0.11 m (nearly touching), moving together
    perception.reset()
    for k in range(20):
        pos = np.array([[0.4, -0.055], [0.4, 0.055]]) + DT * k * np.array([0.0, 0.05])
        tracks = perception.update(
            Scan(ranges_m=cast(pose, pos, np.zeros((0, 2, 2)))), EgoState(pose, 0.0, 0.0)
        )
    assert len(tracks) == 2
    d = np.linalg.norm(tracks.positions_world[:, None] - pos[None], axis=2)
    assert (d.min(axis=0) < 0.01).all()
    assert np.abs(tracks.velocities_world - [0.0, 0.05]).max() < 0.02


@pytest.mark.parametrize("wall_deg", [30.0, 120.0])
def test_a_noisy_wall_at_an_angle_makes_no_tracks(wall_deg: float) -> None:
    rng = np.random.default_rng(11)
    perception = LidarPerception(dt_s=DT)
    u = np.array([math.cos(math.radians(wall_deg)), math.sin(math.radians(wall_deg))])
    n = np.array([-u[1], u[0]])
    confirmed = 0
    for k in range(80):
        dist = 0.15 + 0.45 * (k % 40) / 40  # sweep from near to the range limit
        foot = dist * n
        wall = np.array([[foot - 3 * u, foot + 3 * u]])
        pose = Pose2D(0.0, 0.0, 0.05 * k)
        clean = cast(pose, np.zeros((0, 2)), wall)
        confirmed += len(
            perception.update(Scan(ranges_m=corrupt(clean, rng, 0.01, 0.05, 0.0)), EgoState(pose, 0.0, 0.3))
        )
    assert confirmed <= 2
