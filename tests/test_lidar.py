"""SPEC 0/2: the simulated laser (ray casting against discs and wall segments, noise, dropout)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from risknav.sim.collision import arena_segments
from risknav.sim.lidar import apply_noise, beam_angles, cast_rays

N = 360
ANGLES = beam_angles(N)
NO_SEGMENTS = np.zeros((0, 4))
NO_CIRCLES = np.zeros((0, 3))


def _cast(x, y, th, segments=NO_SEGMENTS, circles=NO_CIRCLES, range_max=0.6):  # type: ignore[no-untyped-def]
    return cast_rays(
        float(x),
        float(y),
        float(th),
        ANGLES,
        np.ascontiguousarray(segments, dtype=np.float64),
        np.ascontiguousarray(circles, dtype=np.float64),
        float(range_max),
    )


def test_beam_angles_convention() -> None:
    assert ANGLES.shape == (N,)
    assert ANGLES[0] == 0.0
    assert ANGLES[90] == pytest.approx(math.pi / 2)
    assert ANGLES[180] == pytest.approx(math.pi)
    np.testing.assert_allclose(np.diff(ANGLES), 2 * math.pi / N)
    np.testing.assert_allclose(beam_angles(8), np.arange(8) * math.pi / 4)


def test_single_disc_range_and_angular_width() -> None:
    d, r = 0.4, 0.05
    ranges = _cast(0, 0, 0, circles=[[d, 0.0, r]])
    assert ranges[0] == pytest.approx(d - r, abs=1e-12)
    # analytic range of beam i: first root of the ray with the circle
    for i in (1, 2, 3, 357, 358, 359):
        a = ANGLES[i]
        b = d * math.cos(a)
        disc = b * b - (d * d - r * r)
        if disc >= 0:
            assert ranges[i] == pytest.approx(b - math.sqrt(disc), abs=1e-12)
    # beams within the half-angle asin(r / d) hit, the rest do not
    half = math.asin(r / d)
    rel = np.abs((ANGLES + math.pi) % (2 * math.pi) - math.pi)
    hit = np.isfinite(ranges)
    np.testing.assert_array_equal(hit, rel < half)
    assert int(hit.sum()) == 2 * int(math.floor(math.degrees(half))) + 1


def test_disc_in_world_with_rotated_robot() -> None:
    # robot at (1, 1) facing -y; the disc at (1, 0.5) is straight ahead
    ranges = _cast(1.0, 1.0, -math.pi / 2, circles=[[1.0, 0.5, 0.1]])
    assert ranges[0] == pytest.approx(0.4, abs=1e-12)
    assert np.isinf(ranges[180])


def test_counter_clockwise_left_is_beam_90() -> None:
    # robot facing +x; an obstacle on its left (+y) is hit by beam 90, on its right by beam 270
    left = _cast(0, 0, 0, circles=[[0.0, 0.3, 0.05]])
    assert left[90] == pytest.approx(0.25, abs=1e-12)
    assert np.isinf(left[270]) and np.isinf(left[0])
    right = _cast(0, 0, 0, circles=[[0.0, -0.3, 0.05]])
    assert right[270] == pytest.approx(0.25, abs=1e-12)
    assert np.isinf(right[90])
    # robot facing +y: the obstacle at -x is on its left
    rotated = _cast(0, 0, math.pi / 2, circles=[[-0.3, 0.0, 0.05]])
    assert rotated[90] == pytest.approx(0.25, abs=1e-12)
    behind = _cast(0, 0, math.pi / 2, circles=[[0.0, -0.3, 0.05]])
    assert behind[180] == pytest.approx(0.25, abs=1e-12)


def test_wall_at_known_distance() -> None:
    # a long vertical wall 0.5 m in front of the robot
    wall = [[0.5, -5.0, 0.5, 5.0]]
    ranges = _cast(0, 0, 0, segments=wall)
    assert ranges[0] == pytest.approx(0.5, abs=1e-12)
    for i in (10, 20, 30, 350, 340):
        expected = 0.5 / math.cos(ANGLES[i])
        assert ranges[i] == pytest.approx(expected, abs=1e-12)
    # beyond acos(0.5 / 0.6) the wall is out of range
    cutoff = math.degrees(math.acos(0.5 / 0.6))
    rel = np.degrees(np.abs((ANGLES + math.pi) % (2 * math.pi) - math.pi))
    np.testing.assert_array_equal(np.isfinite(ranges), rel < cutoff)
    # the same wall traversed the other way round
    np.testing.assert_allclose(_cast(0, 0, 0, segments=[[0.5, 5.0, 0.5, -5.0]]), ranges)


def test_arena_walls_inside_a_small_room() -> None:
    # a 1 x 1 m room: every beam hits a wall within sqrt(0.5) < 0.8 m
    walls = arena_segments(1.0, 1.0)
    ranges = _cast(0, 0, 0.3, segments=walls, range_max=0.8)
    assert np.all(np.isfinite(ranges))
    assert ranges.min() == pytest.approx(0.5, abs=1e-3)
    # from the centre, a beam at world angle phi hits at 0.5 / max(|cos|, |sin|)
    phi = 0.3 + ANGLES
    np.testing.assert_allclose(ranges, 0.5 / np.maximum(np.abs(np.cos(phi)), np.abs(np.sin(phi))), atol=1e-12)


def test_no_hit_is_inf_beyond_range_max() -> None:
    empty = _cast(0, 0, 0)
    assert empty.shape == (N,)
    assert np.all(np.isinf(empty)) and np.all(empty > 0)
    far_disc = _cast(0, 0, 0, circles=[[0.7, 0.0, 0.05]])  # surface at 0.65 > 0.6
    assert np.all(np.isinf(far_disc))
    just_in = _cast(0, 0, 0, circles=[[0.64, 0.0, 0.05]])  # surface at 0.59
    assert just_in[0] == pytest.approx(0.59)
    finite = just_in[np.isfinite(just_in)]
    assert np.all(finite <= 0.6)
    far_wall = _cast(0, 0, 0, segments=[[0.61, -1, 0.61, 1]])
    assert np.all(np.isinf(far_wall))


def test_occlusion_nearer_disc_hides_farther() -> None:
    near, far = [0.2, 0.0, 0.05], [0.4, 0.0, 0.05]
    both = _cast(0, 0, 0, circles=[far, near])
    assert both[0] == pytest.approx(0.15, abs=1e-12)
    only_far = _cast(0, 0, 0, circles=[far])
    assert only_far[0] == pytest.approx(0.35, abs=1e-12)
    # every beam sees the nearer of the two
    np.testing.assert_array_equal(both, np.fmin(_cast(0, 0, 0, circles=[near]), only_far))
    # a wall behind an obstacle is hidden too
    with_wall = _cast(0, 0, 0, circles=[near], segments=[[0.5, -1, 0.5, 1]])
    assert with_wall[0] == pytest.approx(0.15, abs=1e-12)
    assert with_wall[30] == pytest.approx(0.5 / math.cos(math.radians(30)), abs=1e-12)


def test_disc_behind_the_robot_is_not_seen_ahead() -> None:
    ranges = _cast(0, 0, 0, circles=[[-0.3, 0.0, 0.05]])
    assert np.isinf(ranges[0])
    assert ranges[180] == pytest.approx(0.25, abs=1e-12)


def test_sensor_inside_disc_reads_zero() -> None:
    ranges = _cast(0, 0, 0, circles=[[0.01, 0.0, 0.05]])
    assert np.all(ranges == 0.0)


def test_noise_and_dropout_seeded_and_in_range() -> None:
    base = _cast(0, 0, 0, segments=arena_segments(0.9, 0.9), circles=[[0.25, 0.1, 0.05]])
    assert np.isfinite(base).sum() > 100 and np.isinf(base).sum() > 0
    a = apply_noise(base, np.random.default_rng(42), 0.05, 0.2, 0.6)
    b = apply_noise(base, np.random.default_rng(42), 0.05, 0.2, 0.6)
    c = apply_noise(base, np.random.default_rng(43), 0.05, 0.2, 0.6)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    for out in (a, c):
        finite = out[np.isfinite(out)]
        assert not np.any(np.isnan(out))
        assert np.all(finite >= 0.0) and np.all(finite <= 0.6)
        # positive infinities only: ROS "no return"
        assert np.all(out[~np.isfinite(out)] == np.inf)
        # beams with no return stay without a return
        assert np.all(np.isinf(out[np.isinf(base)]))
    # the input is not modified in place
    np.testing.assert_array_equal(
        base, _cast(0, 0, 0, segments=arena_segments(0.9, 0.9), circles=[[0.25, 0.1, 0.05]])
    )


def test_noise_statistics_and_dropout_rate() -> None:
    base = np.full(20000, 0.3)
    noisy = apply_noise(base, np.random.default_rng(0), 0.01, 0.0, 0.6)
    assert np.all(np.isfinite(noisy))
    assert abs(noisy.mean() - 0.3) < 1e-3
    assert noisy.std() == pytest.approx(0.01, rel=0.05)
    dropped = apply_noise(base, np.random.default_rng(0), 0.0, 0.25, 0.6)
    assert np.isinf(dropped).mean() == pytest.approx(0.25, abs=0.02)
    np.testing.assert_array_equal(dropped[np.isfinite(dropped)], 0.3)
    # off by default: no change at all
    np.testing.assert_array_equal(apply_noise(base, np.random.default_rng(0), 0.0, 0.0, 0.6), base)


def test_world_scan_noise_follows_episode_seed() -> None:
    from risknav.config import LidarConfig
    from risknav.sim.scenarios import get_scenario
    from risknav.sim.world import World

    def scans(seed: int) -> list[np.ndarray]:
        w = World(get_scenario("paper-train"), lidar=LidarConfig(noise_std_m=0.02, dropout=0.1))
        w.spawn(np.random.default_rng(seed))
        out = []
        for _ in range(3):
            out.append(w.scan().ranges_m)
            w.step(0.1, 0.0)
        return out

    a, b, c = scans(5), scans(5), scans(6)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))
    for x in a:
        assert x.shape == (360,)
        assert np.all(x[np.isfinite(x)] <= 0.6) and not np.any(np.isnan(x))


def _every_beam(x, y, theta, angles, segments, circles, range_max):  # type: ignore[no-untyped-def]
    """Reference: every beam against every disc and segment, no culling (numpy, slow and plain)."""
    out = np.full(angles.shape[0], np.inf)
    for i, a in enumerate(angles):
        dx, dy = math.cos(theta + a), math.sin(theta + a)
        best = range_max
        hit = False
        for cx, cy, r in circles:
            ox, oy = cx - x, cy - y
            b, c = ox * dx + oy * dy, ox * ox + oy * oy - r * r
            if c <= 0.0:
                best, hit = 0.0, True
            elif b > 0.0 and b * b - c >= 0.0 and b - math.sqrt(b * b - c) < best:
                best, hit = b - math.sqrt(b * b - c), True
        for x0, y0, x1, y1 in segments:
            ax, ay, ex, ey = x0 - x, y0 - y, x1 - x0, y1 - y0
            den = dx * ey - dy * ex
            if abs(den) < 1e-12:
                continue
            t, s = (ax * ey - ay * ex) / den, (ax * dy - ay * dx) / den
            if t >= 0.0 and 0.0 <= s <= 1.0 and t < best:
                best, hit = t, True
        if hit:
            out[i] = best
    return out


@pytest.mark.parametrize("n_beams, range_max", [(360, 0.6), (90, 0.6), (720, 3.5)])
def test_skipping_beams_that_see_nothing_changes_no_range(n_beams: int, range_max: float) -> None:
    """The angular windows only skip beams that cannot hit: every range equals the every-beam reference
    to the bit, also with the sensor inside a disc or on a wall's line."""
    rng = np.random.default_rng(n_beams)
    angles = beam_angles(n_beams)
    for trial in range(300):
        x, y, theta = *rng.uniform(-1.5, 1.5, 2), rng.uniform(-7.0, 7.0)
        nc = int(rng.integers(0, 20))
        circles = np.c_[rng.uniform(-2, 2, (nc, 2)), rng.uniform(0.02, 0.3, nc)]
        ns = int(rng.integers(0, 6))
        segments = rng.uniform(-2, 2, (ns, 4))
        if nc and trial % 5 == 0:
            circles[0, :2] = (x + 0.01, y)  # the sensor inside a disc
        if ns and trial % 7 == 0:
            segments[0] = (x - 1.0, y, x + 1.0, y)  # the sensor on a wall's line
        got = cast_rays(x, y, theta, angles, segments, circles, range_max)
        want = _every_beam(x, y, theta, angles, segments, circles, range_max)
        assert np.array_equal(got, want), trial
