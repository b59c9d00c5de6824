"""``orca``: optimal reciprocal collision avoidance (SPEC 3.6), an own numba implementation.

After van den Berg, Guy, Lin and Manocha, *Reciprocal n-body collision avoidance* (ISRR 2011). Each
control period every pedestrian of this model

1. takes the preferred velocity of its :class:`~risknav.sim.crowd.waypoints.WaypointPlan` (straight at the
   current waypoint at ``speed_mps``);
2. builds one ORCA half-plane per neighbour disc (the ``max_neighbors`` nearest whose centres are within
   ``neighbor_dist_m``): the truncated velocity obstacle ``VO^tau`` of the pair (a cone cut off by the disc
   ``D(p / tau, r / tau)``), the smallest change ``u`` that takes the relative velocity of the last period
   out of it (or onto its boundary), and the half-plane ``(v - (v_last + w u)) . n >= 0`` with ``n`` the
   outward normal at ``v_rel + u`` and ``w`` the share of the avoidance this pedestrian takes;
   discs already overlapping use the velocity obstacle of one control period ``dt`` instead of ``tau``;
3. adds one half-plane per wall segment within reach (see below), and
4. picks the velocity nearest the preferred one (turned a little clockwise where it is blocked, see
   :class:`OrcaParams`) inside all half-planes and the disc of radius
   ``max_speed_factor * speed_mps`` with the paper's incremental 2-D linear program; when that is
   infeasible, the 3-D program: minimise the largest violation of the disc half-planes, keeping the wall
   half-planes hard.

Responsibility ``w``: ``0.5`` between two pedestrians of this model (both run ORCA on the same state), ``1``
for every other active disc (scripted, replayed, static or driven by another model: they do not
cooperate) and for the robot. ``robot_awareness`` ``a`` scales how much the robot changes a pedestrian's
velocity: with ``v_1`` the ORCA velocity that avoids the robot (like any non-cooperating disc of its
radius) and ``v_0`` the one that ignores it, the pedestrian takes ``v_0 + a (v_1 - v_0)``. ``a = 1``
avoids the robot fully, ``a = 0`` does not see it (the paper's non-cooperative case), ``a = 0.5`` makes
half of each dodge (and may touch a robot that does not dodge itself). Both are feasible for everyone
else, so the blend is too. (Scaling the responsibility instead would not grade: ORCA re-solves each
period from the last velocity, so any share ``> 0`` adds up to a full dodge within a few periods.)

Walls are static obstacles, one per segment, with the shorter horizon ``obstacle_time_horizon_s`` and
full responsibility: the velocity obstacle of a segment is the exact one of the capsule (the segment
widened by the pedestrian's radius), truncated at the horizon; the half-plane supports it at the
boundary point nearest the current velocity, as for discs. That is RVO2's line for a two-vertex
obstacle (checked in the tests); RVO2 in addition drops lines of polygon edges that earlier obstacle
lines already cover, which this model does not (at corners it is a little more cautious). Walls out of
reach within the horizon at full speed are left out; a pedestrian touching a wall may not move deeper.

All work per update is one numba kernel over the pedestrians; the model's state is numpy arrays and the
plan, so it deep-copies, and it draws no random numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from risknav.sim.crowd.base import CrowdModel, CrowdState, IntArray
from risknav.sim.crowd.waypoints import WaypointPlan, _advance, _preferred
from risknav.types import FloatArray

_EPS = 1e-9


@dataclass(frozen=True)
class OrcaParams:
    """ORCA settings shared by all pedestrians of one model (SI units).

    ``time_horizon_s`` and ``max_neighbors`` follow the ORCA settings of CrowdNav (Chen et al. 2019,
    *Crowd-robot interaction*: 5 s, 10 neighbours); ``max_speed_factor`` 1.3 is the maximal speed of
    Helbing, Farkas and Vicsek (2000, *Simulating dynamical features of escape panic*: ``v_max = 1.3 v0``);
    ``neighbor_dist_m`` 3 m covers everything a pedestrian could meet within the horizon at these speeds
    in the usual arenas; ``safety_margin_m`` keeps a small gap beyond touching (the world's collision test
    counts touching discs). ``symmetry_break_rad``: a pedestrian whose preferred velocity is blocked
    (violates a half-plane) aims that much clockwise of it, a keep-right preference. Plain ORCA stalls in
    symmetric encounters (head-on on one line, a disc right on the path, a homogeneous circle: RVO2 jams
    there too, and its examples perturb the preferred velocity at random against it); the turn resolves
    them without touching free walking. ``0`` gives plain ORCA.
    """

    time_horizon_s: float = 5.0
    obstacle_time_horizon_s: float = 2.0
    neighbor_dist_m: float = 3.0
    max_neighbors: int = 10
    max_speed_factor: float = 1.3
    safety_margin_m: float = 0.02
    symmetry_break_rad: float = 0.2

    def __post_init__(self) -> None:
        if not self.time_horizon_s > 0 or not self.obstacle_time_horizon_s > 0:
            raise ValueError("ORCA time horizons must be > 0")
        if not self.neighbor_dist_m >= 0 or self.max_neighbors < 0:
            raise ValueError("ORCA neighbour distance and count must be >= 0")
        if not self.max_speed_factor >= 1.0:
            raise ValueError("ORCA max_speed_factor must be >= 1")
        if not self.safety_margin_m >= 0:
            raise ValueError("ORCA safety_margin_m must be >= 0")
        if not abs(self.symmetry_break_rad) <= 0.5:
            raise ValueError("ORCA symmetry_break_rad must be within [-0.5, 0.5]")


# --------------------------------------------------------------------------------------------- kernels
# A half-plane is a row (nx, ny, b) of a (K, 3) array: unit normal n, feasible where v . n >= b.


@numba.njit(cache=True)
def orca_half_plane(
    px: float,
    py: float,
    vx: float,
    vy: float,
    r: float,
    tau: float,
    dt: float,
    own_vx: float,
    own_vy: float,
    share: float,
    out: FloatArray,
) -> None:
    """The ORCA half-plane of one pair into ``out = (nx, ny, b)``: ``p`` the neighbour's position relative
    to the pedestrian, ``v`` the relative velocity (own minus neighbour's), ``r`` the combined radius,
    ``own_v`` the pedestrian's velocity, ``share`` its responsibility (0.5 reciprocal, 1 alone)."""
    dist_sq = px * px + py * py
    r_sq = r * r
    if dist_sq > r_sq:
        # truncated cone: w runs from the cut-off centre p / tau to the relative velocity
        wx = vx - px / tau
        wy = vy - py / tau
        w_sq = wx * wx + wy * wy
        wp = wx * px + wy * py
        if wp < 0.0 and wp * wp > r_sq * w_sq:
            # nearest boundary point on the cut-off arc
            w_len = math.sqrt(w_sq)
            nx = wx / w_len
            ny = wy / w_len
            ux = (r / tau - w_len) * nx
            uy = (r / tau - w_len) * ny
        else:
            # nearest boundary point on a leg: the tangents from the origin to D(p, r)
            leg = math.sqrt(dist_sq - r_sq)
            if px * wy - py * wx > 0.0:  # left of p: the counter-clockwise leg
                dx = (px * leg - py * r) / dist_sq
                dy = (px * r + py * leg) / dist_sq
                nx = -dy
                ny = dx
            else:  # the clockwise leg
                dx = (px * leg + py * r) / dist_sq
                dy = (-px * r + py * leg) / dist_sq
                nx = dy
                ny = -dx
            along = vx * dx + vy * dy
            ux = along * dx - vx
            uy = along * dy - vy
    else:
        # overlapping: leave the velocity obstacle of one control period
        wx = vx - px / dt
        wy = vy - py / dt
        w_len = math.sqrt(wx * wx + wy * wy)
        if w_len > _EPS:
            nx = wx / w_len
            ny = wy / w_len
        else:
            d = math.sqrt(dist_sq)
            if d > _EPS:
                nx = -px / d
                ny = -py / d
            else:
                nx = 1.0
                ny = 0.0
        ux = (r / dt - w_len) * nx
        uy = (r / dt - w_len) * ny
    out[0] = nx
    out[1] = ny
    out[2] = (own_vx + share * ux) * nx + (own_vy + share * uy) * ny


@numba.njit(cache=True)
def _nearer(qx: float, qy: float, px: float, py: float, nx: float, ny: float, best: FloatArray) -> None:
    """Keep boundary point ``p`` (outward normal ``n``) in ``best = (d^2, px, py, nx, ny)`` if nearer."""
    d_sq = (qx - px) * (qx - px) + (qy - py) * (qy - py)
    if d_sq < best[0]:
        best[0] = d_sq
        best[1] = px
        best[2] = py
        best[3] = nx
        best[4] = ny


@numba.njit(cache=True)
def wall_half_plane(
    ax: float,
    ay: float,
    bx: float,
    by: float,
    r: float,
    tau: float,
    qx: float,
    qy: float,
    out: FloatArray,
) -> None:
    """The ORCA half-plane ``out[:3] = (nx, ny, b)`` of a wall segment ``a b`` (relative to the
    pedestrian, farther than ``r`` from it) that the pedestrian avoids alone, ``q`` its velocity
    (``out`` has room for 5, scratch).

    The velocity obstacle is ``{s x : x in C / tau, s >= 1}`` with ``C`` the capsule of radius ``r``
    around the segment: convex, bounded by the front of ``C / tau`` (the part whose outward normal faces
    the origin) and the two tangent rays from the origin. The half-plane supports it at the boundary
    point nearest ``q`` (``v_opt + u`` with full responsibility), so it excludes the whole obstacle."""
    it = 1.0 / tau
    ax *= it
    ay *= it
    bx *= it
    by *= it
    r *= it
    ex = bx - ax
    ey = by - ay
    e_len = math.sqrt(ex * ex + ey * ey)
    best = out
    best[0] = np.inf
    best[1:5] = 0.0
    # the tangent rays: of the end circles' tangents, the outermost on each side
    lx = ly = lcx = lcy = 0.0  # left tangent point and its circle's centre
    rx = ry = rcx = rcy = 0.0
    for k in range(2):
        cx = ax if k == 0 else bx
        cy = ay if k == 0 else by
        c_sq = cx * cx + cy * cy
        leg = math.sqrt(max(c_sq - r * r, 0.0))
        f = leg / c_sq
        tlx = f * (cx * leg - cy * r)
        tly = f * (cy * leg + cx * r)
        trx = f * (cx * leg + cy * r)
        try_ = f * (cy * leg - cx * r)
        if k == 0 or lx * tly - ly * tlx > 0.0:
            lx, ly, lcx, lcy = tlx, tly, cx, cy
        if k == 0 or rx * try_ - ry * trx < 0.0:
            rx, ry, rcx, rcy = trx, try_, cx, cy
    for k in range(2):
        tx = lx if k == 0 else rx
        ty = ly if k == 0 else ry
        cx = lcx if k == 0 else rcx
        cy = lcy if k == 0 else rcy
        t_sq = tx * tx + ty * ty
        s = max(1.0, (qx * tx + qy * ty) / t_sq) if t_sq > 0.0 else 1.0
        _nearer(qx, qy, s * tx, s * ty, (tx - cx) / r, (ty - cy) / r, best)
    # the front: end-cap arcs (each on its own half circle) and the sides, where they face the origin
    for k in range(2):
        cx = ax if k == 0 else bx
        cy = ay if k == 0 else by
        ux = qx - cx
        uy = qy - cy
        u_len = math.sqrt(ux * ux + uy * uy)
        if u_len <= _EPS or (k == 1 and e_len <= _EPS):
            continue
        ux /= u_len
        uy /= u_len
        own_half = e_len <= _EPS or (ux * ex + uy * ey <= 0.0 if k == 0 else ux * ex + uy * ey >= 0.0)
        if own_half and ux * cx + uy * cy + r <= 0.0:
            _nearer(qx, qy, cx + r * ux, cy + r * uy, ux, uy, best)
    if e_len > _EPS:
        mx = -ey / e_len
        my = ex / e_len
        for sign in (1.0, -1.0):
            nx = sign * mx
            ny = sign * my
            if nx * ax + ny * ay + r <= 0.0:
                px = ax + r * nx
                py = ay + r * ny
                t = min(max(((qx - px) * ex + (qy - py) * ey) / (e_len * e_len), 0.0), 1.0)
                _nearer(qx, qy, px + t * ex, py + t * ey, nx, ny, best)
    nx, ny, b = best[3], best[4], best[1] * best[3] + best[2] * best[4]
    out[0] = nx
    out[1] = ny
    out[2] = b


@numba.njit(cache=True)
def _lp1(
    lines: FloatArray,
    k: int,
    radius: float,
    ox: float,
    oy: float,
    direction_opt: bool,
    result: FloatArray,
) -> bool:
    """Best point on the boundary of half-plane ``k`` inside the speed disc and half-planes ``0..k-1``."""
    nx, ny, b = lines[k, 0], lines[k, 1], lines[k, 2]
    if b > radius:
        return False
    # the line is P + t d with P = b n (closest to the origin) and d = n turned clockwise
    half = math.sqrt(max(radius * radius - b * b, 0.0))
    t_lo = -half
    t_hi = half
    dx = ny
    dy = -nx
    for j in range(k):
        mx, my, bj = lines[j, 0], lines[j, 1], lines[j, 2]
        denom = dx * mx + dy * my
        num = bj - b * (nx * mx + ny * my)
        if abs(denom) <= 1e-9:
            if num > 1e-12:  # parallel and P already violates j: empty
                return False
            continue
        t = num / denom
        if denom > 0.0:
            t_lo = max(t_lo, t)
        else:
            t_hi = min(t_hi, t)
        if t_lo > t_hi:
            return False
    along = ox * dx + oy * dy
    # farthest along o, or nearest to o
    t = (t_hi if along > 0.0 else t_lo) if direction_opt else min(max(along, t_lo), t_hi)
    result[0] = b * nx + t * dx
    result[1] = b * ny + t * dy
    return True


@numba.njit(cache=True)
def _lp2(
    lines: FloatArray,
    n_lines: int,
    radius: float,
    ox: float,
    oy: float,
    direction_opt: bool,
    result: FloatArray,
) -> int:
    """Incremental 2-D LP: nearest to ``o`` (or farthest along the unit ``o``) in the disc and the first
    ``n_lines`` half-planes. Returns ``n_lines`` on success, else the half-plane where it failed (``result``
    then holds the optimum of the half-planes before it)."""
    if direction_opt:
        result[0] = ox * radius
        result[1] = oy * radius
    else:
        o_sq = ox * ox + oy * oy
        if o_sq > radius * radius:
            s = radius / math.sqrt(o_sq)
            result[0] = ox * s
            result[1] = oy * s
        else:
            result[0] = ox
            result[1] = oy
    for k in range(n_lines):
        if result[0] * lines[k, 0] + result[1] * lines[k, 1] < lines[k, 2]:
            keep0, keep1 = result[0], result[1]
            if not _lp1(lines, k, radius, ox, oy, direction_opt, result):
                result[0] = keep0
                result[1] = keep1
                return k
    return n_lines


@numba.njit(cache=True)
def _lp3(
    lines: FloatArray,
    n_lines: int,
    n_hard: int,
    begin: int,
    radius: float,
    result: FloatArray,
    proj: FloatArray,
    scratch: FloatArray,
) -> None:
    """The 3-D program when the 2-D one is empty: minimise the largest violation ``b - v . n`` of the soft
    half-planes ``n_hard..n_lines-1`` keeping the hard ones ``0..n_hard-1``; incremental from ``begin``.

    With half-plane ``i`` the most violated, a soft ``j`` violated no more than ``i`` is the half-plane
    ``v . (n_j - n_i) >= b_j - b_i``; maximising ``v . n_i`` over those is a 2-D program again."""
    worst = 0.0
    for i in range(begin, n_lines):
        nix, niy, bi = lines[i, 0], lines[i, 1], lines[i, 2]
        if bi - (result[0] * nix + result[1] * niy) <= worst:
            continue
        count = 0
        for j in range(n_hard):
            proj[count, 0] = lines[j, 0]
            proj[count, 1] = lines[j, 1]
            proj[count, 2] = lines[j, 2]
            count += 1
        for j in range(n_hard, i):
            mx = lines[j, 0] - nix
            my = lines[j, 1] - niy
            m = math.sqrt(mx * mx + my * my)
            if m <= 1e-9:  # same normal: never violated more than i
                continue
            proj[count, 0] = mx / m
            proj[count, 1] = my / m
            proj[count, 2] = (lines[j, 2] - bi) / m
            count += 1
        scratch[0] = result[0]
        scratch[1] = result[1]
        if _lp2(proj, count, radius, nix, niy, True, result) < count:
            # only rounding can make this fail: the last result is feasible for it
            result[0] = scratch[0]
            result[1] = scratch[1]
        worst = bi - (result[0] * nix + result[1] * niy)


@numba.njit(cache=True)
def _solve(
    lines: FloatArray,
    n_lines: int,
    n_hard: int,
    radius: float,
    ox: float,
    oy: float,
    result: FloatArray,
    proj: FloatArray,
    scratch: FloatArray,
) -> None:
    """The velocity nearest ``o`` within the speed disc and the half-planes (2-D program), or, where
    they leave nothing, the least violation of the soft ones (3-D program)."""
    fail = _lp2(lines, n_lines, radius, ox, oy, False, result)
    if fail < n_lines:
        _lp3(lines, n_lines, n_hard, fail, radius, result, proj, scratch)


@numba.njit(cache=True)
def orca_velocities(
    own: IntArray,
    positions: FloatArray,
    velocities: FloatArray,
    radii: FloatArray,
    active: NDArray[np.bool_],
    preferred: FloatArray,
    max_speed: FloatArray,
    awareness: FloatArray,
    robot: FloatArray,
    walls: FloatArray,
    params: FloatArray,
    out: FloatArray,
) -> None:
    """New velocities of the obstacles ``own (n,)`` into their rows of ``out (N, 2)``.

    ``robot = (x, y, vx, vy, radius)``; ``params = (tau, tau_obstacle, neighbour distance,
    max neighbours, safety margin, dt, cos, sin)``: a blocked preferred velocity is turned by the angle
    of ``(cos, sin)`` (``(1, 0)``: plain ORCA)."""
    n = own.shape[0]
    n_all = positions.shape[0]
    n_walls = walls.shape[0]
    tau = params[0]
    tau_obs = params[1]
    reach_sq = params[2] * params[2]
    max_nb = int(params[3])
    margin = params[4]
    dt = params[5]
    turn_c = params[6]
    turn_s = params[7]
    rank = np.full(n_all, -1, np.int64)  # row in own, or -1 for a non-cooperating disc
    for a in range(n):
        rank[own[a]] = a
    cap = max_nb + n_walls
    lines = np.empty((cap, 3))
    proj = np.empty((cap, 3))
    scratch = np.empty(2)
    nb_id = np.empty(max(max_nb, 1), np.int64)  # n_all stands for the robot
    nb_d = np.empty(max(max_nb, 1))
    line = np.empty(5)
    result = np.empty(2)
    for a in range(n):
        i = own[a]
        xa = positions[i, 0]
        ya = positions[i, 1]
        vxa = velocities[i, 0]
        vya = velocities[i, 1]
        ra = radii[i]
        vmax = max_speed[a]
        # walls: hard half-planes, the pedestrian alone avoids them
        count = 0
        for w in range(n_walls):
            x0 = walls[w, 0] - xa
            y0 = walls[w, 1] - ya
            ex = walls[w, 2] - walls[w, 0]
            ey = walls[w, 3] - walls[w, 1]
            e_sq = ex * ex + ey * ey
            s = 0.0
            if e_sq > 0.0:
                s = min(max(-(x0 * ex + y0 * ey) / e_sq, 0.0), 1.0)
            cx = x0 + s * ex
            cy = y0 + s * ey
            d = math.sqrt(cx * cx + cy * cy)
            r = ra + margin
            if d <= _EPS or d - r > tau_obs * vmax:  # out of reach within the horizon: never binding
                continue
            if d <= r:  # touching or overlapping: do not move any deeper
                lines[count, 0] = -cx / d
                lines[count, 1] = -cy / d
                lines[count, 2] = 0.0
            else:
                wall_half_plane(x0, y0, x0 + ex, y0 + ey, r, tau_obs, vxa, vya, line)
                lines[count, 0] = line[0]
                lines[count, 1] = line[1]
                lines[count, 2] = line[2]
            count += 1
        n_hard = count
        # neighbours: the max_nb nearest within reach, nearest first (ties: lower index first)
        found = 0
        limit = reach_sq
        for j in range(n_all + 1):
            if j < n_all:
                if j == i or not active[j]:
                    continue
                dx = positions[j, 0] - xa
                dy = positions[j, 1] - ya
            else:
                if awareness[a] <= 0.0:
                    continue
                dx = robot[0] - xa
                dy = robot[1] - ya
            d_sq = dx * dx + dy * dy
            if d_sq >= limit or max_nb == 0:
                continue
            k = found if found < max_nb else max_nb - 1
            while k > 0 and nb_d[k - 1] > d_sq:
                nb_d[k] = nb_d[k - 1]
                nb_id[k] = nb_id[k - 1]
                k -= 1
            nb_d[k] = d_sq
            nb_id[k] = j
            if found < max_nb:
                found += 1
            if found == max_nb:
                limit = nb_d[max_nb - 1]
        sees_robot = False
        for q in range(found):
            j = nb_id[q]
            if j == n_all:  # the robot: its half-plane goes last (see below)
                sees_robot = True
                continue
            share = 0.5 if rank[j] >= 0 else 1.0
            orca_half_plane(
                positions[j, 0] - xa,
                positions[j, 1] - ya,
                vxa - velocities[j, 0],
                vya - velocities[j, 1],
                ra + radii[j] + margin,
                tau,
                dt,
                vxa,
                vya,
                share,
                line,
            )
            lines[count, 0] = line[0]
            lines[count, 1] = line[1]
            lines[count, 2] = line[2]
            count += 1
        if sees_robot:
            orca_half_plane(
                robot[0] - xa,
                robot[1] - ya,
                vxa - robot[2],
                vya - robot[3],
                ra + robot[4] + margin,
                tau,
                dt,
                vxa,
                vya,
                1.0,
                line,
            )
            lines[count, 0] = line[0]
            lines[count, 1] = line[1]
            lines[count, 2] = line[2]
            count += 1
        ox = preferred[a, 0]
        oy = preferred[a, 1]
        if turn_s != 0.0:
            # where the preferred velocity (within the speed disc) is not free, aim a little to the
            # right of it: breaks exactly symmetric encounters, leaves free walking untouched
            o_len = math.sqrt(ox * ox + oy * oy)
            s = vmax / o_len if o_len > vmax else 1.0
            for k in range(count):
                if s * (ox * lines[k, 0] + oy * lines[k, 1]) < lines[k, 2]:
                    ox, oy = turn_c * ox - turn_s * oy, turn_s * ox + turn_c * oy
                    break
        _solve(lines, count, n_hard, vmax, ox, oy, result, proj, scratch)
        aware = awareness[a]
        if sees_robot and aware < 1.0:
            # partly aware: only that fraction of the change the robot causes
            wx = result[0]
            wy = result[1]
            _solve(lines, count - 1, n_hard, vmax, ox, oy, result, proj, scratch)
            result[0] += aware * (wx - result[0])
            result[1] += aware * (wy - result[1])
        out[i, 0] = result[0]
        out[i, 1] = result[1]


# ------------------------------------------------------------------------------------------------ model


@numba.njit(cache=True)
def _orca_step(
    own: IntArray,
    positions: FloatArray,
    velocities: FloatArray,
    radii: FloatArray,
    active: NDArray[np.bool_],
    points: FloatArray,
    count: IntArray,
    on_arrival: IntArray,
    tolerance: FloatArray,
    current: IntArray,
    stopped: NDArray[np.bool_],
    waiting: NDArray[np.bool_],
    speed: FloatArray,
    max_speed: FloatArray,
    awareness: FloatArray,
    robot: FloatArray,
    walls: FloatArray,
    params: FloatArray,
    out: FloatArray,
) -> bool:
    """One update of the pedestrians ``own``: move on along the waypoints, then the preferred velocities
    and ORCA into ``out``. Returns False, with only the waypoints advanced, when someone waits to respawn
    (the caller places them, then finishes the update)."""
    n = own.shape[0]
    pos = np.empty((n, 2))
    for a in range(n):
        pos[a, 0] = positions[own[a], 0]
        pos[a, 1] = positions[own[a], 1]
    _advance(points, count, on_arrival, tolerance, current, stopped, waiting, pos)
    for a in range(n):
        if waiting[a]:
            return False
    preferred = _preferred(points, count, on_arrival, current, stopped, waiting, pos, speed, params[5])
    orca_velocities(
        own, positions, velocities, radii, active, preferred, max_speed, awareness, robot, walls, params, out
    )
    return True


class OrcaCrowd(CrowdModel):
    """Goal-seeking pedestrians avoiding each other reciprocally, and everyone else alone (ORCA)."""

    name = "orca"

    def __init__(
        self,
        indices: IntArray,
        speed_mps: FloatArray,
        awareness: FloatArray,
        plan: WaypointPlan,
        params: OrcaParams | None = None,
    ) -> None:
        super().__init__(indices)
        n = self.indices.size
        self.speed = np.asarray(speed_mps, dtype=np.float64).reshape(n)
        self.awareness = np.clip(np.asarray(awareness, dtype=np.float64).reshape(n), 0.0, 1.0)
        if len(plan) != n:
            raise ValueError("the waypoint plan must cover every ORCA pedestrian")
        self.plan = plan
        self.params = params if params is not None else OrcaParams()
        p = self.params
        self.max_speed = self.speed * p.max_speed_factor
        self._params = np.array(
            [
                p.time_horizon_s,
                p.obstacle_time_horizon_s,
                p.neighbor_dist_m,
                p.max_neighbors,
                p.safety_margin_m,
                0.0,
                math.cos(p.symmetry_break_rad),
                -math.sin(p.symmetry_break_rad),  # clockwise
            ]
        )
        self._robot = np.zeros(5)

    def reset(self, state: CrowdState, rng: np.random.Generator, velocities: FloatArray) -> None:
        pos = state.positions[self.indices]
        self.plan.reset(pos)
        velocities[self.indices] = self.plan.preferred_velocity(pos, self.speed, state.dt_s)

    def update(self, state: CrowdState, rng: np.random.Generator, desired: FloatArray) -> None:
        if self.indices.size == 0:
            return
        idx = self.indices
        plan = self.plan
        robot = self._robot
        robot[0:2] = state.robot_position
        robot[2:4] = state.robot_velocity
        robot[4] = state.robot_radius_m
        self._params[5] = state.dt_s
        # waypoints, preferred velocities and ORCA in one compiled call (each call into numba costs
        # microseconds of argument checks); it stops after the waypoints when someone waits to respawn
        if _orca_step(
            idx,
            state.positions,
            state.velocities,
            state.radii,
            state.active,
            plan.points,
            plan.count,
            plan.on_arrival,
            plan.tolerance,
            plan.current,
            plan.stopped,
            plan.waiting,
            self.speed,
            self.max_speed,
            self.awareness,
            robot,
            state.walls,
            self._params,
            desired,
        ):
            return
        # a contiguous block of rows is read (and respawns written) through a view: no copies
        pos = state.positions[self.rows]
        vel = self._respawn(state, pos)
        preferred = plan.preferred_velocity(pos, self.speed, state.dt_s)
        orca_velocities(
            idx,
            state.positions,
            vel,
            state.radii,
            state.active,
            preferred,
            self.max_speed,
            self.awareness,
            robot,
            state.walls,
            self._params,
            desired,
        )

    def _respawn(self, state: CrowdState, pos: FloatArray) -> FloatArray:
        """Put waiting pedestrians back at their starts when clear (of the robot and every active disc but
        the waiting ones); they restart from rest. Returns the velocities the kernel should use."""
        idx = self.indices
        others_mask = state.active.copy()
        others_mask[idx[self.plan.waiting]] = False
        rows = self.plan.respawn(
            pos,
            state.radii[idx],
            state.positions[others_mask],
            state.radii[others_mask],
            state.robot_position.reshape(2),
            float(state.robot_radius_m),
        )
        if rows.size == 0:
            return state.velocities
        state.positions[idx[rows]] = pos[rows]
        vel = state.velocities.copy()
        vel[idx[rows]] = 0.0
        return vel
