"""Swept collision checks: robot disc vs obstacle discs and vs wall segments."""

from __future__ import annotations

import math

import numba
import numpy as np

from risknav.types import FloatArray


@numba.njit(cache=True)
def swept_disc_hit(
    r0x: float,
    r0y: float,
    r1x: float,
    r1y: float,
    obs0: FloatArray,
    obs1: FloatArray,
    radii: FloatArray,
    robot_radius: float,
) -> bool:
    """True if the robot disc touches any obstacle disc while both move linearly from 0 to 1."""
    return swept_disc_contact(r0x, r0y, r1x, r1y, obs0, obs1, radii, robot_radius) >= 0


@numba.njit(cache=True)
def swept_disc_contact(
    r0x: float,
    r0y: float,
    r1x: float,
    r1y: float,
    obs0: FloatArray,
    obs1: FloatArray,
    radii: FloatArray,
    robot_radius: float,
) -> int:
    """Index of the first obstacle disc the robot disc touches while both move linearly from 0 to 1, or
    ``-1``.

    The closest approach of the relative motion over the interval is solved in closed form, so nothing
    tunnels through however fast it moves.
    """
    for j in range(obs0.shape[0]):
        px = obs0[j, 0] - r0x
        py = obs0[j, 1] - r0y
        qx = (obs1[j, 0] - r1x) - px
        qy = (obs1[j, 1] - r1y) - py
        rr = robot_radius + radii[j]
        qq = qx * qx + qy * qy
        t = 0.0
        if qq > 1e-18:
            t = min(1.0, max(0.0, -(px * qx + py * qy) / qq))
        dx = px + t * qx
        dy = py + t * qy
        if dx * dx + dy * dy < rr * rr:
            return j
    return -1


@numba.njit(cache=True)
def disc_segment_distance(px: float, py: float, segments: FloatArray) -> float:
    """Smallest distance from point ``(px, py)`` to any segment ``(M, 4)``."""
    best = math.inf
    for j in range(segments.shape[0]):
        ax, ay = segments[j, 0], segments[j, 1]
        ex, ey = segments[j, 2] - ax, segments[j, 3] - ay
        ll = ex * ex + ey * ey
        t = ((px - ax) * ex + (py - ay) * ey) / ll if ll > 0 else 0.0
        t = min(1.0, max(0.0, t))
        dx, dy = ax + t * ex - px, ay + t * ey - py
        d = math.sqrt(dx * dx + dy * dy)
        if d < best:
            best = d
    return best


@numba.njit(cache=True)
def point_segment_distance2(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    """Squared distance from point ``p`` to the segment ``a``-``b``."""
    ex, ey = bx - ax, by - ay
    ll = ex * ex + ey * ey
    t = ((px - ax) * ex + (py - ay) * ey) / ll if ll > 0 else 0.0
    t = min(1.0, max(0.0, t))
    return (ax + t * ex - px) ** 2 + (ay + t * ey - py) ** 2


@numba.njit(cache=True)
def segment_walls_distance2(
    ax: float, ay: float, bx: float, by: float, walls: FloatArray, stop2: float = 0.0
) -> float:
    """Squared smallest distance between the segment ``a``-``b`` and any wall ``(M, 4)``: 0 where they
    cross, else the nearest of the four end-point-to-segment distances of each pair. With ``stop2 > 0``
    it only tells whether the segment keeps ``sqrt(stop2)`` off every wall: walls whose bounding box lies
    that far from the segment's are skipped, and it returns as soon as one wall is nearer."""
    best = math.inf
    reach = math.sqrt(stop2) if stop2 > 0.0 else 0.0
    lox, hix = min(ax, bx), max(ax, bx)
    loy, hiy = min(ay, by), max(ay, by)
    for j in range(walls.shape[0]):
        cx, cy, dx, dy = walls[j, 0], walls[j, 1], walls[j, 2], walls[j, 3]
        if stop2 > 0.0 and (
            min(cx, dx) - hix >= reach
            or lox - max(cx, dx) >= reach
            or min(cy, dy) - hiy >= reach
            or loy - max(cy, dy) >= reach
        ):
            continue  # its box alone keeps it that far off
        d1 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        d2 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
        d3 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
        d4 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
        if d1 * d2 < 0 and d3 * d4 < 0:
            return 0.0
        near = min(
            point_segment_distance2(cx, cy, ax, ay, bx, by),
            point_segment_distance2(dx, dy, ax, ay, bx, by),
            point_segment_distance2(ax, ay, cx, cy, dx, dy),
            point_segment_distance2(bx, by, cx, cy, dx, dy),
        )
        best = min(best, near)
        if best < stop2:
            return best
    return best


@numba.njit(cache=True)
def wall_frames(segments: FloatArray) -> FloatArray:
    """Each segment's unit direction and length ``(M, 3)`` (``0, 0, 0`` for a degenerate one): what
    :func:`slide_off_walls` needs of a wall, computed once for many discs and sub-steps."""
    out = np.zeros((segments.shape[0], 3))
    for j in range(segments.shape[0]):
        ex = segments[j, 2] - segments[j, 0]
        ey = segments[j, 3] - segments[j, 1]
        length = math.sqrt(ex * ex + ey * ey)
        if length > 0.0:
            out[j, 0] = ex / length
            out[j, 1] = ey / length
            out[j, 2] = length
    return out


@numba.njit(cache=True)
def slide_off_walls(
    previous: FloatArray,
    positions: FloatArray,
    velocities: FloatArray,
    radii: FloatArray,
    segments: FloatArray,
) -> None:
    """Keep discs on their side of every wall, in place: obstacles stop against walls and slide along.

    A disc that moved from ``previous`` to ``positions`` and came within its radius of a wall (or crossed
    it, however fast) is put back on the side it came from, touching the wall, and loses the velocity
    component into the wall. Near a segment's end the end point acts as a round corner.
    """
    _slide(previous, positions, velocities, radii, segments, wall_frames(segments))


@numba.njit(cache=True)
def _slide(
    previous: FloatArray,
    positions: FloatArray,
    velocities: FloatArray,
    radii: FloatArray,
    segments: FloatArray,
    frames: FloatArray,
) -> None:
    """:func:`slide_off_walls` with the walls' :func:`wall_frames` given."""
    for i in range(positions.shape[0]):
        r = radii[i]
        for j in range(segments.shape[0]):
            length = frames[j, 2]
            if length <= 0.0:
                continue
            ax, ay = segments[j, 0], segments[j, 1]
            tx, ty = frames[j, 0], frames[j, 1]
            nx, ny = -ty, tx
            px, py = positions[i, 0] - ax, positions[i, 1] - ay
            side0 = (previous[i, 0] - ax) * nx + (previous[i, 1] - ay) * ny
            side1 = px * nx + py * ny
            along = px * tx + py * ty
            if 0.0 <= along <= length:
                sign = 1.0 if side0 > 0.0 or (side0 == 0.0 and side1 >= 0.0) else -1.0
                depth = sign * side1  # distance on the original side (negative: crossed over)
                if depth < r:
                    positions[i, 0] += sign * nx * (r - depth)
                    positions[i, 1] += sign * ny * (r - depth)
                    vn = sign * (velocities[i, 0] * nx + velocities[i, 1] * ny)
                    if vn < 0.0:
                        velocities[i, 0] -= sign * vn * nx
                        velocities[i, 1] -= sign * vn * ny
                continue
            cx, cy = (ax, ay) if along < 0.0 else (segments[j, 2], segments[j, 3])
            dx, dy = positions[i, 0] - cx, positions[i, 1] - cy
            d = math.sqrt(dx * dx + dy * dy)
            if 1e-12 < d < r:
                ux, uy = dx / d, dy / d
                positions[i, 0] += ux * (r - d)
                positions[i, 1] += uy * (r - d)
                vn = velocities[i, 0] * ux + velocities[i, 1] * uy
                if vn < 0.0:
                    velocities[i, 0] -= vn * ux
                    velocities[i, 1] -= vn * uy


def arena_segments(width_m: float, height_m: float) -> FloatArray:
    """The four walls of a rectangle centred on the origin, ``(4, 4)``."""
    hw, hh = width_m / 2.0, height_m / 2.0
    return np.array(
        [[-hw, -hh, hw, -hh], [hw, -hh, hw, hh], [hw, hh, -hw, hh], [-hw, hh, -hw, -hh]], dtype=np.float64
    )


@numba.njit(cache=True)
def advance(
    x: float,
    y: float,
    th: float,
    v: float,
    w: float,
    h: float,
    substeps: int,
    positions: FloatArray,
    desired: FloatArray,
    radii: FloatArray,
    walls: FloatArray,
    robot_radius: float,
) -> tuple[float, float, float, int, FloatArray, FloatArray]:
    """One control period in ``substeps`` sub-steps of ``h`` seconds: the robot follows its exact arc,
    obstacles move at their desired velocity and slide on walls; every sub-step is checked swept.

    Returns the new robot pose, the first contact (``-1`` none, ``-2`` a wall, else the obstacle's index),
    and the obstacles' new positions and velocities.
    """
    n = positions.shape[0]
    pos = positions.copy()
    new_pos = np.empty_like(pos)
    vel = desired.copy()
    frames = wall_frames(walls)
    contact = -1
    for _ in range(substeps):
        for i in range(n):  # elementwise, as ``pos + desired * h`` (the same operations, no temporaries)
            vel[i, 0] = desired[i, 0]
            vel[i, 1] = desired[i, 1]
            new_pos[i, 0] = pos[i, 0] + vel[i, 0] * h
            new_pos[i, 1] = pos[i, 1] + vel[i, 1] * h
        _slide(pos, new_pos, vel, radii, walls, frames)
        if abs(w) < 1e-9:
            nx = x + v * h * math.cos(th)
            ny = y + v * h * math.sin(th)
            nth = th
        else:
            nth = th + w * h
            r = v / w
            nx = x + r * (math.sin(nth) - math.sin(th))
            ny = y - r * (math.cos(nth) - math.cos(th))
        if contact == -1:
            contact = swept_disc_contact(x, y, nx, ny, pos, new_pos, radii, robot_radius)
            if contact == -1 and disc_segment_distance(nx, ny, walls) < robot_radius:
                contact = -2
        x, y, th = nx, ny, nth
        pos, new_pos = new_pos, pos
    th = (th + math.pi) % (2.0 * math.pi) - math.pi
    return x, y, th, contact, pos, vel
