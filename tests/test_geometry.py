"""Pure 2-D maths: angle wrapping, frame transforms, exact unicycle arcs, point-segment distances."""

from __future__ import annotations

import math

import numpy as np
import pytest

from risknav.geometry import (
    integrate_unicycle,
    point_segment_distance,
    robot_to_world,
    rotation,
    vectors_world_to_robot,
    world_to_robot,
    wrap_angle,
    wrap_angles,
)


# ------------------------------------------------------------------------------------------ wrap_angle
@pytest.mark.parametrize(
    ("angle", "expected"),
    [
        (0.0, 0.0),
        (math.pi / 2, math.pi / 2),
        (-math.pi / 2, -math.pi / 2),
        (math.pi, -math.pi),  # the half-open interval [-pi, pi)
        (-math.pi, -math.pi),
        (3 * math.pi / 2, -math.pi / 2),
        (-3 * math.pi / 2, math.pi / 2),
        (2 * math.pi, 0.0),
        (7.0, 7.0 - 2 * math.pi),
        (-7.0, -7.0 + 2 * math.pi),
        (100.0, 100.0 - 32 * math.pi),
    ],
)
def test_wrap_angle_known_values(angle: float, expected: float) -> None:
    assert wrap_angle(angle) == pytest.approx(expected, abs=1e-12)


def test_wrap_angle_range_and_equivalence() -> None:
    rng = np.random.default_rng(1)
    for a in rng.uniform(-50, 50, 500):
        w = wrap_angle(float(a))
        assert -math.pi <= w < math.pi
        # same direction
        assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-9)
        assert math.sin(w) == pytest.approx(math.sin(a), abs=1e-9)


def test_wrap_angles_matches_scalar() -> None:
    rng = np.random.default_rng(2)
    a = rng.uniform(-30, 30, 200)
    out = wrap_angles(a)
    assert out.shape == a.shape
    np.testing.assert_allclose(out, [wrap_angle(float(x)) for x in a], atol=1e-12)
    assert np.all((out >= -math.pi) & (out < math.pi))


# ------------------------------------------------------------------------------------ frame transforms
def test_rotation_matrix() -> None:
    r = rotation(math.pi / 2)
    np.testing.assert_allclose(r @ np.array([1.0, 0.0]), [0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(r @ r.T, np.eye(2), atol=1e-12)


def test_world_to_robot_hand_case() -> None:
    # robot at (1, 2) facing +y: a point one metre further along +y is straight ahead,
    # a point at -x of the robot is on its left
    pts = np.array([[1.0, 3.0], [0.0, 2.0], [2.0, 2.0], [1.0, 1.0]])
    out = world_to_robot(pts, 1.0, 2.0, math.pi / 2)
    np.testing.assert_allclose(out, [[1.0, 0.0], [0.0, 1.0], [0.0, -1.0], [-1.0, 0.0]], atol=1e-12)


def test_robot_to_world_hand_case() -> None:
    out = robot_to_world(np.array([[1.0, 0.0], [0.0, 1.0]]), -1.0, 0.5, math.pi)
    np.testing.assert_allclose(out, [[-2.0, 0.5], [-1.0, -0.5]], atol=1e-12)


def test_frame_round_trip() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        x, y = rng.uniform(-3, 3, 2)
        th = rng.uniform(-4, 4)
        pts = rng.uniform(-5, 5, (17, 2))
        there = world_to_robot(pts, x, y, th)
        back = robot_to_world(there, x, y, th)
        np.testing.assert_allclose(back, pts, atol=1e-12)
        np.testing.assert_allclose(world_to_robot(robot_to_world(pts, x, y, th), x, y, th), pts, atol=1e-12)
        # distances from the robot are preserved
        np.testing.assert_allclose(np.hypot(*there.T), np.hypot(pts[:, 0] - x, pts[:, 1] - y), atol=1e-12)


def test_vectors_world_to_robot_is_pure_rotation() -> None:
    rng = np.random.default_rng(4)
    vecs = rng.normal(size=(10, 2))
    th = 0.7
    out = vectors_world_to_robot(vecs, th)
    # a free vector does not depend on the robot's position: equals the difference of two points
    a = world_to_robot(vecs, 5.0, -3.0, th)
    b = world_to_robot(np.zeros((1, 2)), 5.0, -3.0, th)
    np.testing.assert_allclose(out, a - b, atol=1e-12)
    np.testing.assert_allclose(out, vecs @ rotation(th), atol=1e-12)
    # velocity straight along the heading is pure forward speed
    np.testing.assert_allclose(
        vectors_world_to_robot(np.array([math.cos(th), math.sin(th)]), th), [1.0, 0.0], atol=1e-12
    )


# --------------------------------------------------------------------------------------------- unicycle
def _integrate_numerically(x, y, th, v, w, dt, n=20000):  # type: ignore[no-untyped-def]
    """Midpoint (RK2) integration of the unicycle, fine enough to check the closed form."""
    h = dt / n
    for _ in range(n):
        thm = th + 0.5 * h * w
        x += h * v * math.cos(thm)
        y += h * v * math.sin(thm)
        th += h * w
    return x, y, th


@pytest.mark.parametrize(
    ("v", "w", "dt"),
    [
        (0.22, 2.0, 0.15),
        (0.22, -2.0, 0.15),
        (0.1, 0.5, 1.0),
        (0.2, -1.3, 3.0),
        (0.0, 1.0, 0.5),
        (0.15, 1e-6, 0.3),
    ],
)
def test_unicycle_arc_matches_fine_integration(v: float, w: float, dt: float) -> None:
    x0, y0, th0 = 0.3, -0.7, 2.9
    x, y, th = integrate_unicycle(x0, y0, th0, v, w, dt)
    xn, yn, thn = _integrate_numerically(x0, y0, th0, v, w, dt)
    assert x == pytest.approx(xn, abs=1e-9)
    assert y == pytest.approx(yn, abs=1e-9)
    assert wrap_angle(th - thn) == pytest.approx(0.0, abs=1e-9)
    assert -math.pi <= th < math.pi


def test_unicycle_straight_line_and_full_circle() -> None:
    x, y, th = integrate_unicycle(1.0, 2.0, math.pi / 2, 0.2, 0.0, 2.0)
    assert (x, y, th) == pytest.approx((1.0, 2.4, math.pi / 2))
    # a full turn comes back to the start
    w = 1.0
    x, y, th = integrate_unicycle(0.5, 0.5, 0.0, 0.3, w, 2 * math.pi / w)
    assert (x, y) == pytest.approx((0.5, 0.5), abs=1e-12)
    # half a turn reaches the opposite side of the circle of radius v / w (turning left)
    x, y, th = integrate_unicycle(0.0, 0.0, 0.0, 0.3, w, math.pi / w)
    assert (x, y) == pytest.approx((0.0, 0.6), abs=1e-12)
    assert abs(th) == pytest.approx(math.pi)


def test_unicycle_continuous_near_zero_turn_rate() -> None:
    straight = integrate_unicycle(0.0, 0.0, 0.4, 0.2, 0.0, 0.15)
    tiny = integrate_unicycle(0.0, 0.0, 0.4, 0.2, 1e-8, 0.15)
    small = integrate_unicycle(0.0, 0.0, 0.4, 0.2, 1e-7, 0.15)
    np.testing.assert_allclose(tiny, straight, atol=1e-9)
    np.testing.assert_allclose(small, straight, atol=1e-8)


# ------------------------------------------------------------------------------ point-segment distance
def test_point_segment_distance_cases() -> None:
    starts = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [2.0, 2.0], [1.0, 1.0]])
    ends = np.array([[2.0, 0.0], [2.0, 0.0], [2.0, 0.0], [2.0, 2.0], [-1.0, 1.0]])
    # interior projection, before the start, after the end, degenerate segment, reversed orientation
    points = [np.array([1.0, 0.5]), np.array([-3.0, 4.0]), np.array([5.0, -4.0])]
    d0 = point_segment_distance(points[0], starts, ends)
    np.testing.assert_allclose(d0, [0.5, 0.5, 0.5, math.hypot(1.0, 1.5), 0.5], atol=1e-12)
    d1 = point_segment_distance(points[1], starts, ends)
    np.testing.assert_allclose(d1[:3], [5.0, 5.0, 5.0], atol=1e-12)
    assert d1[3] == pytest.approx(math.hypot(5.0, 2.0))
    assert d1[4] == pytest.approx(math.hypot(2.0, 3.0))
    d2 = point_segment_distance(points[2], starts, ends)
    np.testing.assert_allclose(d2[:3], [5.0, 5.0, 5.0], atol=1e-12)


def test_point_segment_distance_random_vs_brute_force() -> None:
    rng = np.random.default_rng(5)
    a = rng.uniform(-2, 2, (40, 2))
    b = rng.uniform(-2, 2, (40, 2))
    ts = np.linspace(0.0, 1.0, 20001)
    for p in rng.uniform(-3, 3, (10, 2)):
        d = point_segment_distance(p, a, b)
        assert d.shape == (40,)
        for i in range(40):
            samples = a[i] + ts[:, None] * (b[i] - a[i])
            brute = np.hypot(*(samples - p).T).min()
            assert d[i] == pytest.approx(brute, abs=1e-4)
            assert d[i] <= brute + 1e-12
