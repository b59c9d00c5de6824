"""Scan segmentation and classification on synthetic scans (a tiny ray caster below, no simulator)."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from risknav.perception import (
    BEAM_INVALID,
    BEAM_OBSTACLE,
    BEAM_WALL,
    PerceptionConfig,
    segment_scan,
)
from risknav.types import Scan

R_OBS = 0.0505
NO_WALLS = np.zeros((0, 2, 2))


# --- a tiny ray caster: beams from a pose against discs and wall segments (world frame) --------------
def cast(
    pose: tuple[float, float, float],
    centres: object = (),
    walls: object = NO_WALLS,
    *,
    radius: float = R_OBS,
    n: int = 360,
    angle_min: float = 0.0,
    increment: float | None = None,
    range_max: float = 0.6,
) -> Scan:
    """A noise-free scan: beam ``i`` at ``angle_min + i * increment`` (robot frame); ``inf`` = no return."""
    inc = 2 * math.pi / n if increment is None else increment
    x, y, th = pose
    ang = th + angle_min + inc * np.arange(n)
    d = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    best = np.full(n, np.inf)
    c = np.asarray(centres, dtype=float).reshape(-1, 2)
    if len(c):
        f = np.array([x, y]) - c
        b = d @ f.T
        disc = b * b - ((f * f).sum(axis=1) - radius**2)
        t = -b - np.sqrt(np.maximum(disc, 0.0))
        best = np.minimum(best, np.where((disc >= 0) & (t > 0), t, np.inf).min(axis=1))
    seg = np.asarray(walls, dtype=float).reshape(-1, 2, 2)
    if len(seg):
        a, e = seg[:, 0] - np.array([x, y]), seg[:, 1] - seg[:, 0]
        den = d[:, :1] * e[None, :, 1] - d[:, 1:] * e[None, :, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (a[None, :, 0] * e[None, :, 1] - a[None, :, 1] * e[None, :, 0]) / den
            u = (a[None, :, 0] * d[:, 1:] - a[None, :, 1] * d[:, :1]) / den
        ok = (np.abs(den) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1)
        best = np.minimum(best, np.where(ok, t, np.inf).min(axis=1))
    best[best > range_max] = np.inf
    return Scan(ranges_m=best, angle_min_rad=angle_min, angle_increment_rad=inc, range_max_m=range_max)


def wall_through(point: tuple[float, float], angle_rad: float, half_length: float = 3.0) -> np.ndarray:
    """A straight wall through ``point`` along direction ``angle_rad``."""
    u = np.array([math.cos(angle_rad), math.sin(angle_rad)])
    p = np.asarray(point, dtype=float)
    return np.array([[p - half_length * u, p + half_length * u]])


def polar(r: float, bearing_deg: float) -> tuple[float, float]:
    b = math.radians(bearing_deg)
    return (r * math.cos(b), r * math.sin(b))


# --- single obstacles -----------------------------------------------------------------------------------
@pytest.mark.parametrize("centre_range", [0.18, 0.3, 0.45, 0.6])
@pytest.mark.parametrize("bearing_deg", [0.0, 0.4, 37.0, 179.5, 271.0, 359.6])
def test_single_obstacle_centre_is_found_exactly(centre_range: float, bearing_deg: float) -> None:
    c = polar(centre_range, bearing_deg)
    det = segment_scan(cast((0, 0, 0), [c]))
    assert len(det) == 1
    assert np.linalg.norm(det.centres_robot[0] - c) < 1e-4  # the centre, not the surface
    assert det.n_points[0] >= 3
    assert np.isfinite(det.fit_rms_m).all()


def test_centre_lies_one_radius_behind_the_nearest_return() -> None:
    scan = cast((0, 0, 0), [(0.35, 0.0)])
    det = segment_scan(scan)
    nearest = float(np.min(scan.ranges_m))
    assert nearest == pytest.approx(0.35 - R_OBS, abs=1e-6)
    assert np.hypot(*det.centres_robot[0]) == pytest.approx(nearest + R_OBS, abs=1e-4)


def test_world_pose_does_not_matter_robot_frame_output() -> None:
    c_robot = np.array([0.3, 0.1])
    pose = (1.2, -0.7, 2.1)
    cth, sth = math.cos(pose[2]), math.sin(pose[2])
    c_world = np.array(
        [pose[0] + cth * c_robot[0] - sth * c_robot[1], pose[1] + sth * c_robot[0] + cth * c_robot[1]]
    )
    det = segment_scan(cast(pose, [c_world]))
    assert len(det) == 1
    np.testing.assert_allclose(det.centres_robot[0], c_robot, atol=1e-4)


def test_obstacle_across_the_seam_is_one_detection() -> None:
    det = segment_scan(cast((0, 0, 0), [(0.3, 0.0)]))  # beams 35x..359 and 0..x
    assert len(det) == 1
    assert det.first_beam[0] > det.last_beam[0]  # straddles beam 0
    assert det.n_points[0] >= 10


def test_several_obstacles_each_detected_once() -> None:
    centres = [polar(0.3, 10), polar(0.45, 80), polar(0.25, 200), polar(0.5, 300)]
    det = segment_scan(cast((0, 0, 0), centres))
    assert len(det) == 4
    for c in centres:
        assert np.min(np.linalg.norm(det.centres_robot - c, axis=1)) < 1e-4


def test_partly_occluded_obstacle_is_still_centred() -> None:
    near, far = polar(0.25, 0.0), polar(0.45, 9.0)  # the near disc hides part of the far one
    det = segment_scan(cast((0, 0, 0), [near, far]))
    assert len(det) == 2
    for c in (near, far):
        assert np.min(np.linalg.norm(det.centres_robot - c, axis=1)) < 2e-3


# --- walls at any orientation -------------------------------------------------------------------------
@pytest.mark.parametrize("wall_deg", [0.0, 17.0, 30.0, 45.0, 77.0, 90.0, 135.0])
@pytest.mark.parametrize("distance", [0.15, 0.3, 0.5, 0.58])
def test_straight_walls_at_any_orientation_are_not_obstacles(wall_deg: float, distance: float) -> None:
    normal = math.radians(wall_deg + 90.0)
    foot = (distance * math.cos(normal), distance * math.sin(normal))
    det = segment_scan(cast((0, 0, 0), walls=wall_through(foot, math.radians(wall_deg))))
    assert len(det) == 0
    labels = det.beam_labels
    assert not np.any(labels == BEAM_OBSTACLE)
    if distance <= 0.5:
        assert np.mean(labels[labels != BEAM_INVALID] == BEAM_WALL) > 0.9
        assert det.walls_robot.shape[0] >= 1


@pytest.mark.parametrize("rotation_deg", [0.0, 30.0, 62.0])
def test_room_corner_is_not_an_obstacle(rotation_deg: float) -> None:
    rot = math.radians(rotation_deg)
    corner = np.array([0.3 * math.cos(rot + 0.8), 0.3 * math.sin(rot + 0.8)])
    # two half-walls meeting at a right angle, seen from inside the room
    u1, u2 = np.array([math.cos(rot), math.sin(rot)]), np.array([-math.sin(rot), math.cos(rot)])
    walls = np.array([[corner, corner - 3 * u1], [corner, corner - 3 * u2]])
    det = segment_scan(cast((0, 0, 0), walls=walls))
    assert len(det) == 0


def test_short_wall_piece_at_the_range_limit_is_not_an_obstacle() -> None:
    for perp in (0.57, 0.585, 0.595, 0.597, 0.599):
        det = segment_scan(cast((0, 0, 0), walls=wall_through((perp, 0.0), math.pi / 2)))
        assert len(det) == 0, perp


# --- obstacles against walls and against each other ------------------------------------------------------
@pytest.mark.parametrize("wall_deg", [0.0, 30.0, 55.0, 90.0])
@pytest.mark.parametrize("gap", [0.0, 0.01, 0.04])
def test_obstacle_touching_a_wall_is_detected_and_the_wall_is_not(wall_deg: float, gap: float) -> None:
    normal = math.radians(wall_deg + 90.0)
    n_vec = np.array([math.cos(normal), math.sin(normal)])
    wall_foot = 0.45 * n_vec
    centre = wall_foot - (R_OBS + gap) * n_vec + 0.05 * np.array([-n_vec[1], n_vec[0]])
    det = segment_scan(cast((0, 0, 0), [centre], wall_through(tuple(wall_foot), math.radians(wall_deg))))
    assert len(det) == 1
    assert np.linalg.norm(det.centres_robot[0] - centre) < 5e-3


@pytest.mark.parametrize("separation", [0.07, 0.102, 0.111, 0.13, 0.2])
@pytest.mark.parametrize("axis_deg", [60.0, 90.0])
def test_two_obstacles_side_by_side_are_two_detections(separation: float, axis_deg: float) -> None:
    a = math.radians(axis_deg)
    half = 0.5 * separation * np.array([math.cos(a), math.sin(a)])
    mid = np.array([0.4, 0.0])
    centres = np.array([mid - half, mid + half])
    det = segment_scan(cast((0, 0, 0), centres))
    assert len(det) == 2
    for c in centres:
        assert np.min(np.linalg.norm(det.centres_robot - c, axis=1)) < 0.01


# --- other scan geometries ------------------------------------------------------------------------------
def test_other_beam_counts_and_partial_field_of_view() -> None:
    c = polar(0.35, 20.0)
    for n in (180, 720, 1440):
        det = segment_scan(cast((0, 0, 0), [c], n=n))
        assert len(det) == 1 and np.linalg.norm(det.centres_robot[0] - c) < 1e-4, n
    # a 270 degree scanner starting at -135 degrees: no seam to merge across
    inc = math.radians(270.0) / 540
    det = segment_scan(
        cast((0, 0, 0), [c, polar(0.3, -134.0)], n=541, angle_min=-math.radians(135), increment=inc)
    )
    assert len(det) == 2
    # clockwise beam order
    det = segment_scan(cast((0, 0, 0), [c], n=360, increment=-2 * math.pi / 360))
    assert len(det) == 1 and np.linalg.norm(det.centres_robot[0] - c) < 1e-4


def test_a_dropped_beam_inside_an_obstacle_does_not_split_it() -> None:
    scan = cast((0, 0, 0), [polar(0.4, 90.0)])
    hits = np.flatnonzero(np.isfinite(scan.ranges_m))
    for bad in (np.inf, np.nan, 0.0, -1.0):
        ranges = scan.ranges_m.copy()
        ranges[hits[len(hits) // 2]] = bad
        det = segment_scan(Scan(ranges_m=ranges))
        assert len(det) == 1, bad
        assert np.linalg.norm(det.centres_robot[0] - polar(0.4, 90.0)) < 1e-3


# --- bad input --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "ranges",
    [
        np.full(360, np.inf),
        np.full(360, np.nan),
        np.zeros(360),
        np.full(360, -1.0),
        np.zeros(0),
        np.full((2, 180), 0.3),
        np.array([0.3]),
        np.full(360, 0.05),  # all below the minimum range
    ],
)
def test_degenerate_ranges_give_no_detection(ranges: np.ndarray) -> None:
    det = segment_scan(Scan(ranges_m=ranges))
    assert len(det) == 0
    assert det.centres_robot.shape == (0, 2)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"angle_increment_rad": math.nan},
        {"angle_increment_rad": 0.0},
        {"angle_min_rad": math.inf},
        {"range_max_m": math.nan},
        {"range_max_m": 0.0},
        {"range_min_m": math.nan},
    ],
)
def test_malformed_scan_fields_give_no_detection(kwargs: dict[str, float]) -> None:
    ranges = cast((0, 0, 0), [(0.3, 0.1)]).ranges_m
    det = segment_scan(Scan(ranges_m=ranges, **kwargs))  # type: ignore[arg-type]
    assert len(det) == 0


def test_non_array_ranges_are_accepted_or_rejected_safely() -> None:
    ranges = cast((0, 0, 0), [(0.3, 0.1)]).ranges_m
    assert len(segment_scan(Scan(ranges_m=list(ranges)))) == 1  # type: ignore[arg-type]
    assert len(segment_scan(Scan(ranges_m=np.array(["a", "b"])))) == 0
    assert len(segment_scan(Scan(ranges_m=ranges.astype(np.float32)))) == 1  # type: ignore[arg-type]


def test_random_garbage_never_raises_and_stays_finite() -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        ranges = rng.uniform(-0.2, 0.8, 360)
        ranges[rng.random(360) < 0.2] = np.nan
        ranges[rng.random(360) < 0.2] = np.inf
        det = segment_scan(Scan(ranges_m=ranges))
        assert np.isfinite(det.centres_robot).all()
        assert det.beam_labels.shape == (360,)


# --- configuration ----------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("obstacle_radius_m", -0.05),
        ("obstacle_radius_m", math.nan),
        ("gate_distance_m", 0.0),
        ("range_noise_std_m", -0.01),
        ("breakpoint_lambda_rad", 2.0),
        ("min_points", 1),
        ("confirm_hits", 0),
        ("max_misses", 2.5),
        ("max_gap_beams", True),
        ("acceleration_std_mps2", math.inf),
        ("gate_distance_m", "0.1"),
        ("report_coasting", 1),
    ],
)
def test_config_rejects_bad_values_naming_the_field(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        PerceptionConfig(**{field: value})  # type: ignore[arg-type]


def test_config_defaults_are_consistent() -> None:
    cfg = PerceptionConfig()
    assert cfg.obstacle_radius_m == pytest.approx(0.0505)
    assert cfg.max_obstacle_chord_m > 2 * cfg.obstacle_radius_m


def test_radius_from_config_is_used_for_the_centre() -> None:
    big = 0.1
    det = segment_scan(cast((0, 0, 0), [(0.4, 0.0)], radius=big), PerceptionConfig(obstacle_radius_m=big))
    assert len(det) == 1 and np.linalg.norm(det.centres_robot[0] - (0.4, 0.0)) < 1e-4


# --- layer rule -------------------------------------------------------------------------------------------
def test_perception_imports_neither_sim_nor_env() -> None:
    package = Path(__file__).resolve().parents[1] / "src" / "risknav" / "perception"
    allowed = {"risknav.types", "risknav.geometry", "risknav.config"}
    for path in package.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                if name.startswith("risknav") and not name.startswith("risknav.perception"):
                    assert name in allowed, f"{path.name} imports {name}"
