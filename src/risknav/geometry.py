"""Pure 2-D maths: angle wrapping, frame transforms, unicycle integration, point-segment distances."""

from __future__ import annotations

import math

import numpy as np

from risknav.types import FloatArray


def wrap_angle(angle_rad: float) -> float:
    """Wrap an angle to ``[-pi, pi)``."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def wrap_angles(angles_rad: FloatArray) -> FloatArray:
    """Vectorised :func:`wrap_angle`."""
    return np.asarray((angles_rad + np.pi) % (2.0 * np.pi) - np.pi, dtype=np.float64)


def rotation(theta_rad: float) -> FloatArray:
    c, s = math.cos(theta_rad), math.sin(theta_rad)
    return np.array([[c, -s], [s, c]], dtype=np.float64)


def world_to_robot(points_world: FloatArray, x: float, y: float, theta: float) -> FloatArray:
    """Express world-frame points ``(N, 2)`` in the frame of a robot at pose ``(x, y, theta)``."""
    c, s = math.cos(theta), math.sin(theta)
    dx = points_world[..., 0] - x
    dy = points_world[..., 1] - y
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


def vectors_world_to_robot(vectors_world: FloatArray, theta: float) -> FloatArray:
    """Rotate world-frame free vectors (velocities) into the robot frame."""
    c, s = math.cos(theta), math.sin(theta)
    vx, vy = vectors_world[..., 0], vectors_world[..., 1]
    return np.stack([c * vx + s * vy, -s * vx + c * vy], axis=-1)


def robot_to_world(points_robot: FloatArray, x: float, y: float, theta: float) -> FloatArray:
    """Express robot-frame points ``(N, 2)`` in the world frame."""
    c, s = math.cos(theta), math.sin(theta)
    px, py = points_robot[..., 0], points_robot[..., 1]
    return np.stack([x + c * px - s * py, y + s * px + c * py], axis=-1)


def integrate_unicycle(
    x: float, y: float, theta: float, v_mps: float, w_radps: float, dt_s: float
) -> tuple[float, float, float]:
    """Exact constant-``(v, w)`` arc over ``dt_s`` (a straight line when ``w`` is ~0)."""
    if abs(w_radps) < 1e-9:
        return x + v_mps * dt_s * math.cos(theta), y + v_mps * dt_s * math.sin(theta), theta
    theta_new = theta + w_radps * dt_s
    r = v_mps / w_radps
    x_new = x + r * (math.sin(theta_new) - math.sin(theta))
    y_new = y - r * (math.cos(theta_new) - math.cos(theta))
    return x_new, y_new, wrap_angle(theta_new)


def point_segment_distance(point: FloatArray, seg_start: FloatArray, seg_end: FloatArray) -> FloatArray:
    """Distance from ``point (2,)`` to each segment ``(M, 2) -> (M,)``."""
    d = seg_end - seg_start
    length_sq = np.einsum("ij,ij->i", d, d)
    t = np.einsum("ij,ij->i", point - seg_start, d) / np.maximum(length_sq, 1e-12)
    t = np.clip(t, 0.0, 1.0)
    closest = seg_start + t[:, None] * d
    return np.asarray(np.hypot(*(point - closest).T), dtype=np.float64)
