"""Collision cone and exact time to collision between the robot disc and obstacle discs.

Relative position ``p = p_o - p_r`` and relative velocity ``u = v_r - v_o`` (SPEC 5). The robot, moving
at ``u`` relative to a still obstacle, collides when ``|p - u t| = R`` has a positive root; the smallest
positive root is the time to collision. ``|p| <= R`` (already overlapping) gives ``t = 0``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from risknav.types import FloatArray


@numba.njit(cache=True, fastmath=False)
def ttc_kernel(px: float, py: float, ux: float, uy: float, combined_radius: float) -> float:
    """Time to collision for one pair (``inf`` when ``u`` is outside the collision cone)."""
    c = px * px + py * py - combined_radius * combined_radius
    if c <= 0.0:
        return 0.0
    a = ux * ux + uy * uy
    pu = px * ux + py * uy
    if a <= 1e-18 or pu <= 0.0:
        return math.inf
    disc = pu * pu - a * c
    if disc < 0.0:
        return math.inf
    return (pu - math.sqrt(disc)) / a


@numba.njit(cache=True)
def time_to_collision_batch(
    rel_pos: FloatArray, rel_vel: FloatArray, combined_radius: FloatArray
) -> FloatArray:
    n = rel_pos.shape[0]
    out = np.empty(n)
    for i in range(n):
        out[i] = ttc_kernel(rel_pos[i, 0], rel_pos[i, 1], rel_vel[i, 0], rel_vel[i, 1], combined_radius[i])
    return out


def time_to_collision(
    relative_position: FloatArray, relative_velocity: FloatArray, combined_radius: FloatArray | float
) -> FloatArray:
    """Vectorised time to collision.

    ``relative_position`` (N, 2) is obstacle minus robot, ``relative_velocity`` (N, 2) robot minus
    obstacle, ``combined_radius`` scalar or (N,). Returns (N,) seconds, ``inf`` outside the cone.
    """
    rel_pos = np.ascontiguousarray(relative_position, dtype=np.float64).reshape(-1, 2)
    rel_vel = np.ascontiguousarray(relative_velocity, dtype=np.float64).reshape(-1, 2)
    radius = np.broadcast_to(np.asarray(combined_radius, dtype=np.float64), (rel_pos.shape[0],))
    return np.asarray(time_to_collision_batch(rel_pos, rel_vel, np.ascontiguousarray(radius)))


def in_collision_cone(
    relative_position: FloatArray, relative_velocity: FloatArray, combined_radius: FloatArray | float
) -> np.ndarray:
    """Whether each relative velocity lies in its collision cone (a finite time to collision)."""
    return np.isfinite(time_to_collision(relative_position, relative_velocity, combined_radius))
