"""``baseline:oracle-mpc``: a privileged sampling-based model-predictive controller (a reference, not a
policy a robot could run).

It ignores its observation. Bound to the environment (:meth:`OracleMPC.bind`, called by the evaluator
after every reset) it reads the true world and plans on copies of it (:meth:`World.clone`), so it sees
the crowd's true future, random redraws and reactions to the robot included, without touching the
environment's state or its random generator. Each control step:

1. **Prediction.** The crowd is predicted along the *nominal* plan (the previous plan shifted by one
   step, extended by one goal-seeking command) by stepping a clone with its commands. Because clones are
   exact, the previous step's rollout already holds this prediction: only the one extension step is
   simulated, unless the world did not evolve as predicted (then the nominal is rolled out afresh).
2. **Guide.** A cost-to-go field over the arena (Dijkstra on a grid, exact Euclidean distance where the
   goal is in clear sight) routes around walls and slow or standing discs; it is rebuilt only when
   those discs have moved on. It gives the terminal cost and the direction the goal-seeking tails take.
3. **Screening.** Several hundred candidate command sequences (one or two segments: a constant ``(v, w)``
   from a grid for ``n1`` steps, then a guide-seeking or a straight tail) are rolled out in a numba
   kernel against the predicted obstacles, with swept robot-disc checks against the obstacles and walls,
   and scored: time to the goal within the horizon, else the horizon plus the cost to go at full speed,
   the turn onto the guide, the way still to go along the horizon, a clearance penalty and a penalty
   for ending where an obstacle is about to run into the robot.
4. **Verification.** Candidates that look better than the nominal are stepped on clones with their own
   commands, in order of their screening cost (a reactive crowd reacts to each candidate differently),
   and rescored on their true outcome. The best verified plan is kept; its first command is executed.

Every command is quantised through the action mapping before it is simulated, so the clone executes
bit for bit what the environment will. See ``docs/baselines.md`` for the parameters.
"""

from __future__ import annotations

import heapq
import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numba
import numpy as np
from numpy.typing import NDArray

from risknav.agents.baselines import _Baseline, _to_action
from risknav.config import RewardConfig
from risknav.sim.collision import disc_segment_distance, point_segment_distance2, segment_walls_distance2
from risknav.types import FloatArray

if TYPE_CHECKING:
    from risknav.env.crowd_nav_env import CrowdNavEnv
    from risknav.sim.world import World

COLLISION_COST = 1000.0  # plus (H - step of contact): a later contact is less bad
# the kernel's parameter vector
(
    P_DT,
    P_VMAX,
    P_WMAX,
    P_ROBOT_R,
    P_GOAL_R,
    P_DETECT,
    P_HIT_MARGIN,
    P_CLEAR,
    P_WALL_CLEAR,
    P_W_CLEAR,
    P_W_TURN,
    P_W_TTC,
    P_T_SAFE,
    P_W_RUN,
) = range(14)
N_PARAMS = 14
# the 16 grid moves of the guide's Dijkstra (the 8 neighbours and the knight's moves)
_MOVES = np.array(
    [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)]
    + [(1, 2), (2, 1), (-1, 2), (-2, 1), (1, -2), (2, -1), (-1, -2), (-2, -1)],
    dtype=np.int64,
)


@numba.njit(cache=True)
def _quantise(v: float, w: float, v_max: float, w_max: float) -> tuple[float, float]:
    """The command the environment executes for the float32 action that encodes ``(v, w)``."""
    a0 = min(1.0, max(-1.0, float(np.float32(2.0 * min(1.0, max(0.0, v / v_max)) - 1.0))))
    a1 = min(1.0, max(-1.0, float(np.float32(min(1.0, max(-1.0, w / w_max))))))
    return (a0 + 1.0) * 0.5 * v_max, a1 * w_max


@numba.njit(cache=True)
def _seek(lx: float, ly: float, v_max: float, w_max: float) -> tuple[float, float]:
    """Turn toward the direction ``(lx, ly)`` (robot frame); full speed along it, turning in place
    beyond 60 degrees (quantised). The go-to-goal baseline's rule."""
    b = math.atan2(ly, lx)
    w = min(w_max, max(-w_max, 2.5 * b))
    v = v_max * max(0.0, 1.0 - abs(b) / (math.pi / 3.0))
    return _quantise(v, w, v_max, w_max)


# ------------------------------------------------------------------------------------------ the guide
@numba.njit(cache=True)
def _sight(
    ax: float,
    ay: float,
    bx: float,
    by: float,
    walls: FloatArray,
    wall_inflate: float,
    discs: FloatArray,
    disc_inflate: float,
) -> bool:
    """True if the segment a-b keeps ``wall_inflate`` from every wall and ``r + disc_inflate`` from every
    disc."""
    if segment_walls_distance2(ax, ay, bx, by, walls) < wall_inflate * wall_inflate:
        return False
    for k in range(discs.shape[0]):
        r = discs[k, 2] + disc_inflate
        if point_segment_distance2(discs[k, 0], discs[k, 1], ax, ay, bx, by) < r * r:
            return False
    return True


@numba.njit(cache=True)
def _build_guide(
    goal: FloatArray,
    grid: FloatArray,
    nx: int,
    ny: int,
    walls: FloatArray,
    discs: FloatArray,
    p: FloatArray,
    blocked_cost: float,
    moves: NDArray[np.int64],
) -> tuple[FloatArray, FloatArray]:
    """Cost to go to the goal around walls and slow discs (``(ny, nx)``, in metres at full speed), and
    per cell the unit direction to follow and a flag (``(ny, nx, 3)``; flag 1: the goal is in clear
    straight sight, 0: free, -1: blocked).

    Travel costs what the screen charges for it: each metre ``1 + w_clear x`` the clearance shortfall
    penalty of the place (so a tight gap costs what squeezing through it would), and ``blocked_cost``
    per metre where the robot would touch a wall or a disc (the field stays finite and falls away from
    them). Cells whose straight way to the goal keeps full clearance, and free cells within the goal
    radius, get the exact Euclidean distance and seed a Dijkstra over 16 moves that fills in the rest;
    their direction is the goal's, the others' the move to the neighbour the path continues from.
    """
    x0, y0, res = grid[0], grid[1], grid[2]
    gx, gy = goal[0], goal[1]
    robot_r, clear, wall_clear, goal_r = p[P_ROBOT_R], p[P_CLEAR], p[P_WALL_CLEAR], p[P_GOAL_R]
    weight = np.ones((ny, nx))
    for iy in range(ny):
        cy = y0 + iy * res
        for ix in range(nx):
            cx = x0 + ix * res
            wall = disc_segment_distance(cx, cy, walls) - robot_r
            pen = 0.0
            touch = wall < 0.0
            if wall < wall_clear:
                pen += ((wall_clear - wall) / wall_clear) ** 2
            for k in range(discs.shape[0]):
                gap = math.hypot(cx - discs[k, 0], cy - discs[k, 1]) - robot_r - discs[k, 2]
                touch = touch or gap < 0.0
                if gap < clear:
                    pen += ((clear - gap) / clear) ** 2
            weight[iy, ix] = blocked_cost if touch else 1.0 + p[P_W_CLEAR] * pen
    field = np.full((ny, nx), np.inf)
    guide = np.zeros((ny, nx, 3))
    heap = [(0.0, 0, 0)]
    heap.pop()
    for iy in range(ny):
        cy = y0 + iy * res
        for ix in range(nx):
            cx = x0 + ix * res
            if weight[iy, ix] >= blocked_cost:
                guide[iy, ix, 2] = -1.0
            elif math.hypot(gx - cx, gy - cy) <= goal_r or (
                weight[iy, ix] == 1.0
                and _sight(cx, cy, gx, gy, walls, robot_r + wall_clear, discs, robot_r + clear)
            ):  # in the goal's disc (someone may stand on its centre), or in clear sight of it
                dist = math.hypot(gx - cx, gy - cy)
                field[iy, ix] = dist
                if dist > 1e-9:
                    guide[iy, ix, 0], guide[iy, ix, 1] = (gx - cx) / dist, (gy - cy) / dist
                guide[iy, ix, 2] = 1.0
                heap.append((dist, iy, ix))
    if not heap:  # the goal sees no free cell (a disc stands on it): start from its cell
        sx = min(nx - 1, max(0, int(round((gx - x0) / res))))
        sy = min(ny - 1, max(0, int(round((gy - y0) / res))))
        field[sy, sx] = math.hypot(x0 + sx * res - gx, y0 + sy * res - gy)
        heap.append((field[sy, sx], sy, sx))
    heapq.heapify(heap)
    while heap:
        d, iy, ix = heapq.heappop(heap)
        if d > field[iy, ix]:
            continue
        for m in range(moves.shape[0]):
            jx, jy = ix + moves[m, 0], iy + moves[m, 1]
            if jx < 0 or jy < 0 or jx >= nx or jy >= ny:
                continue
            step = res * math.sqrt(float(moves[m, 0] ** 2 + moves[m, 1] ** 2))
            step *= 0.5 * (weight[iy, ix] + weight[jy, jx])
            if d + step < field[jy, jx]:
                field[jy, jx] = d + step
                heapq.heappush(heap, (d + step, jy, jx))
    for iy in range(ny):
        for ix in range(nx):
            if guide[iy, ix, 2] > 0.5:
                continue
            # downhill: toward the neighbour whose distance plus the move is least
            best, bx, by = field[iy, ix], 0.0, 0.0
            for m in range(moves.shape[0]):
                jx, jy = ix + moves[m, 0], iy + moves[m, 1]
                if jx < 0 or jy < 0 or jx >= nx or jy >= ny:
                    continue
                length = res * math.sqrt(float(moves[m, 0] ** 2 + moves[m, 1] ** 2))
                if field[jy, jx] + length < best - 1e-12:
                    best, bx, by = field[jy, jx] + length, moves[m, 0] * res, moves[m, 1] * res
            if bx == 0.0 and by == 0.0:  # nothing lower around (the goal's own cell): head for the goal
                bx, by = gx - x0 - ix * res, gy - y0 - iy * res
            norm = max(1e-12, math.hypot(bx, by))
            guide[iy, ix, 0], guide[iy, ix, 1] = bx / norm, by / norm
    return field, guide


@numba.njit(cache=True)
def _direction(
    x: float, y: float, gx: float, gy: float, guide: FloatArray, grid: FloatArray
) -> tuple[float, float]:
    """The direction to follow from ``(x, y)``: at the goal where it is in sight, else the guide's."""
    ix = min(guide.shape[1] - 1, max(0, int(round((x - grid[0]) / grid[2]))))
    iy = min(guide.shape[0] - 1, max(0, int(round((y - grid[1]) / grid[2]))))
    if guide[iy, ix, 2] > 0.5:
        return gx - x, gy - y
    return guide[iy, ix, 0], guide[iy, ix, 1]


@numba.njit(cache=True)
def _distance_to_go(
    x: float, y: float, gx: float, gy: float, field: FloatArray, guide: FloatArray, grid: FloatArray
) -> float:
    """Path length to the goal: exact where the goal is in sight, else the least of a nearby free cell's
    distance plus the straight way to it (blocked cells only when no free one is near)."""
    res = grid[2]
    ny, nx = field.shape
    ix = min(nx - 1, max(0, int(round((x - grid[0]) / res))))
    iy = min(ny - 1, max(0, int(round((y - grid[1]) / res))))
    if guide[iy, ix, 2] > 0.5:
        return math.hypot(gx - x, gy - y)
    free, anyway = math.inf, math.inf
    for jy in range(max(0, iy - 1), min(ny, iy + 2)):
        for jx in range(max(0, ix - 1), min(nx, ix + 2)):
            d = field[jy, jx] + math.hypot(grid[0] + jx * res - x, grid[1] + jy * res - y)
            anyway = min(anyway, d)
            if guide[jy, jx, 2] > -0.5:
                free = min(free, d)
    return free if free < math.inf else anyway


@numba.njit(cache=True)
def _guide_command(
    x: float,
    y: float,
    th: float,
    gx: float,
    gy: float,
    guide: FloatArray,
    grid: FloatArray,
    v_max: float,
    w_max: float,
) -> tuple[float, float]:
    """Seek along the guide from a world pose (the goal-seeking tail's rule)."""
    ux, uy = _direction(x, y, gx, gy, guide, grid)
    c, s = math.cos(th), math.sin(th)
    return _seek(c * ux + s * uy, c * uy - s * ux, v_max, w_max)


# ----------------------------------------------------------------------------------------- the screen
@numba.njit(cache=True)
def _screen(
    pose: FloatArray,
    goal: FloatArray,
    segments: FloatArray,
    explicit: FloatArray,
    obstacles: FloatArray,
    radii: FloatArray,
    walls: FloatArray,
    field: FloatArray,
    guide: FloatArray,
    grid: FloatArray,
    p: FloatArray,
    commands: FloatArray,
    cost: FloatArray,
    hit: NDArray[np.int64],
) -> None:
    """Roll every candidate out against predicted obstacles and score it (outputs written in place).

    ``segments (S, 6)``: ``v1, w1, n1, tail, v2, w2`` (``tail`` 0: constant ``(v2, w2)``, 1: seek along
    the guide; ``n1 >= H``: one constant segment). ``explicit (E, H, 2)``: given command sequences
    (already quantised). ``obstacles (H + 1, N, 2)``: predicted positions at the step boundaries. Writes
    each candidate's commands ``(S + E, H, 2)``, its cost without the collision term, and ``hit``: the
    step (1..H) of its first predicted contact, or -1 (always -1 when ``p[P_DETECT]`` is 0: exact scoring
    of a plan whose contact a clone already told). A candidate that makes contact is scored on to the
    horizon (overlap counts as clearance shortfall), so contacts can be ranked.
    """
    n_seg = segments.shape[0]
    horizon = commands.shape[1]
    dt, v_max, w_max = p[P_DT], p[P_VMAX], p[P_WMAX]
    robot_r, goal_r = p[P_ROBOT_R], p[P_GOAL_R]
    detect = p[P_DETECT] > 0.5
    clear, wall_clear, margin = p[P_CLEAR], p[P_WALL_CLEAR], p[P_HIT_MARGIN]
    t_safe = p[P_T_SAFE]
    stride = max(1, horizon // 4)
    gx, gy = goal[0], goal[1]
    n_obs = radii.shape[0]
    # obstacle j can matter at step k only if it comes within the robot's reach of the start by then
    near = np.zeros((horizon, n_obs), dtype=np.bool_)
    for k in range(horizon):
        reach = v_max * (k + 1) * dt + robot_r + max(clear, margin) + 1e-6
        for j in range(n_obs):
            d = min(
                math.hypot(obstacles[k, j, 0] - pose[0], obstacles[k, j, 1] - pose[1]),
                math.hypot(obstacles[k + 1, j, 0] - pose[0], obstacles[k + 1, j, 1] - pose[1]),
            )
            step = math.hypot(
                obstacles[k + 1, j, 0] - obstacles[k, j, 0], obstacles[k + 1, j, 1] - obstacles[k, j, 1]
            )
            near[k, j] = d - radii[j] - step < reach
    # a constant candidate leaves its state after every step here, and the two-segment candidates with
    # the same first segment that follow it start from there (x, y, th, cos, sin, penalty, running, hit,
    # reached after k steps)
    cache = np.zeros((horizon + 1, 9))
    cache_v, cache_w = math.nan, math.nan
    for c in range(commands.shape[0]):
        x, y, th = pose[0], pose[1], pose[2]
        cos_th, sin_th = math.cos(th), math.sin(th)
        penalty = 0.0
        running = 0.0
        hit[c] = -1
        reached = -1
        v1, w1, n1, tail, v2, w2 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        if c < n_seg:
            v1, w1, n1 = segments[c, 0], segments[c, 1], segments[c, 2]
            tail, v2, w2 = segments[c, 3], segments[c, 4], segments[c, 5]
        record = c < n_seg and n1 >= horizon
        start = 0
        if record:
            cache_v, cache_w = v1, w1
            cache[0, 0], cache[0, 1], cache[0, 2], cache[0, 3], cache[0, 4] = x, y, th, cos_th, sin_th
            cache[0, 5], cache[0, 6], cache[0, 7], cache[0, 8] = 0.0, 0.0, -1.0, -1.0
        elif c < n_seg and n1 > 0 and v1 == cache_v and w1 == cache_w:
            start = int(n1)
            x, y, th, cos_th, sin_th = (
                cache[start, 0],
                cache[start, 1],
                cache[start, 2],
                cache[start, 3],
                cache[start, 4],
            )
            penalty, running = cache[start, 5], cache[start, 6]
            hit[c], reached = int(cache[start, 7]), int(cache[start, 8])
            for k in range(start):
                commands[c, k, 0] = v1
                commands[c, k, 1] = w1
        for k in range(start, horizon):
            if c < n_seg:
                if k < n1:
                    v, w = v1, w1
                elif tail > 0.5:
                    ux, uy = _direction(x, y, gx, gy, guide, grid)
                    v, w = _seek(cos_th * ux + sin_th * uy, cos_th * uy - sin_th * ux, v_max, w_max)
                else:
                    v, w = v2, w2
            else:
                v, w = explicit[c - n_seg, k, 0], explicit[c - n_seg, k, 1]
            commands[c, k, 0] = v
            commands[c, k, 1] = w
            if reached >= 0:
                if record:
                    cache[k + 1] = cache[k]
                continue  # keep writing the commands (the plan goes on), score no further
            # the exact unicycle arc; the heading's cosine and sine are carried along by rotation
            if abs(w) < 1e-9:
                nx, ny, nth, ncos, nsin = x + v * dt * cos_th, y + v * dt * sin_th, th, cos_th, sin_th
            else:
                turn = w * dt
                ct, st = math.cos(turn), math.sin(turn)
                nth = th + turn
                ncos, nsin = cos_th * ct - sin_th * st, sin_th * ct + cos_th * st
                r = v / w
                nx = x + r * (nsin - sin_th)
                ny = y - r * (ncos - cos_th)
            # swept contact with the obstacles (both move linearly over the step), then the walls
            for j in range(n_obs):
                if not near[k, j]:
                    continue
                px = obstacles[k, j, 0] - x
                py = obstacles[k, j, 1] - y
                qx = (obstacles[k + 1, j, 0] - nx) - px
                qy = (obstacles[k + 1, j, 1] - ny) - py
                contact = robot_r + radii[j]
                if detect and hit[c] < 0:
                    rr = contact + margin
                    qq = qx * qx + qy * qy
                    t = 0.0
                    if qq > 1e-18:
                        t = min(1.0, max(0.0, -(px * qx + py * qy) / qq))
                    if (px + t * qx) ** 2 + (py + t * qy) ** 2 < rr * rr:
                        hit[c] = k + 1
                # clearance at the end of the step (the root only for the near ones)
                close = contact + clear
                d2 = (px + qx) ** 2 + (py + qy) ** 2
                if d2 < close * close:
                    gap = math.sqrt(d2) - contact
                    penalty += ((clear - gap) / clear) ** 2
            wall = disc_segment_distance(nx, ny, walls) - robot_r
            if detect and hit[c] < 0 and wall < margin:
                hit[c] = k + 1
            if wall < wall_clear:
                penalty += ((wall_clear - wall) / wall_clear) ** 2
            x, y, th, cos_th, sin_th = nx, ny, nth, ncos, nsin
            if hit[c] < 0 and math.sqrt((gx - x) ** 2 + (gy - y) ** 2) <= goal_r:
                reached = k + 1
            elif (k + 1) % stride == 0 and k + 1 < horizon:
                running += max(0.0, _distance_to_go(x, y, gx, gy, field, guide, grid) - goal_r)
            if record:
                cache[k + 1, 0], cache[k + 1, 1], cache[k + 1, 2] = x, y, th
                cache[k + 1, 3], cache[k + 1, 4], cache[k + 1, 5] = cos_th, sin_th, penalty
                cache[k + 1, 6], cache[k + 1, 7], cache[k + 1, 8] = running, hit[c], reached
        # the way still to go at a few points along the horizon: getting closer sooner is better
        extra = p[P_W_CLEAR] * dt * penalty + p[P_W_RUN] * stride * dt * running / v_max
        if reached >= 0:
            cost[c] = reached * dt + extra
            continue
        # beyond the horizon: the path still to go at full speed, the turn onto it, and how soon an
        # obstacle would run into the robot if it stood where the horizon leaves it
        ux, uy = _direction(x, y, gx, gy, guide, grid)
        b = abs(math.atan2(cos_th * uy - sin_th * ux, cos_th * ux + sin_th * uy))
        danger = 0.0
        for j in range(n_obs):
            ox, oy = obstacles[horizon, j, 0] - x, obstacles[horizon, j, 1] - y
            vx = (obstacles[horizon, j, 0] - obstacles[horizon - 1, j, 0]) / dt
            vy = (obstacles[horizon, j, 1] - obstacles[horizon - 1, j, 1]) / dt
            rr = robot_r + radii[j]
            qa = vx * vx + vy * vy
            qb = ox * vx + oy * vy
            qc = ox * ox + oy * oy - rr * rr
            if qc <= 0.0:
                danger += 1.0
            elif qb < 0.0 and qa > 1e-12 and qb * qb - qa * qc > 0.0:
                ttc = (-qb - math.sqrt(qb * qb - qa * qc)) / qa
                if ttc < t_safe:
                    danger += 1.0 - ttc / t_safe
        to_go = _distance_to_go(x, y, gx, gy, field, guide, grid)
        cost[c] = (
            horizon * dt
            + max(0.0, to_go - goal_r) / v_max
            + p[P_W_TURN] * b / w_max
            + p[P_W_TTC] * danger
            + extra
        )


@dataclass
class _Plan:
    """A command sequence with its true outcome: what a clone stepped with it went through."""

    commands: FloatArray  # (H, 2), quantised
    obstacles: FloatArray  # (H + 1, N, 2) obstacle positions at the step boundaries
    robot: FloatArray  # (H + 1, 3) robot poses
    time_s: FloatArray  # (H + 1,)
    hit: int  # step of the first contact, -1 none
    reached: int  # step the goal was reached, -1 not within the horizon
    cost: float
    end: World | None  # the clone after step H (None when it stopped early)


class OracleMPC(_Baseline):
    """Privileged sampling MPC on exact copies of the world (see the module docstring)."""

    kind = "oracle-mpc"
    default_k = 1
    horizon_steps = 20  # 3 s at dt = 0.15 s
    v_levels = 5  # evenly over [0, v_max]
    w_levels = 9  # evenly over [-w_max, w_max]
    first_segment_steps = (1, 2, 4, 7, 11, 15)  # n1 of two-segment candidates
    hit_margin_m = 0.01  # screening only: predicted contact within this surface gap
    clearance_m = 0.08  # surface gap to an obstacle below which a step is penalised
    wall_clearance_m = 0.04  # the same for walls
    clearance_weight = 4.0  # seconds per step spent touching (quadratic in the gap's shortfall)
    turn_weight = 0.5  # x the turn left onto the guide at the horizon / w_max (seconds)
    danger_weight = 1.0  # seconds per obstacle about to run into the robot where the horizon ends
    danger_horizon_s = 1.5  # ... within this time, were the robot to stand there
    progress_weight = 0.3  # x the mean way to go over the horizon / v_max: sooner is better
    hysteresis_s = 0.02  # a candidate is verified only when it beats the best verified plan by this
    max_verify = 2  # clone rollouts per step when the nominal plan is collision-free
    max_verify_rescue = 8  # when the nominal plan runs into something
    guide_resolution_m = 0.1  # grid of the distance-to-goal field
    guide_blocked_cost = 50.0  # a metre where the robot would touch something costs this many
    slow_mps = 0.11  # discs slower than this shape the field (the others are left to the MPC)
    guide_refresh_m = 0.15  # rebuild the field once a slow disc has moved this far

    def __init__(self, k: int | None = None, scan_sectors: int = 360, perception: str = "lidar") -> None:
        super().__init__(k, scan_sectors, perception)
        self.observation_size = None  # the observation is ignored
        self.env: CrowdNavEnv | None = None
        self.plan: _Plan | None = None
        self.goal_radius_m = RewardConfig().goal_radius_m
        self._noisy_scan = False
        self.stats: dict[str, float] = {
            "steps": 0,
            "fresh_predictions": 0,
            "rollouts": 0,
            "guides": 0,
            "plan_s": 0.0,
        }
        self._configure()
        self._guides_seen = -1
        self._guide_discs = np.zeros((0, 3))
        self._guide_rows = np.zeros(0, dtype=np.int64)
        self.field = np.zeros((1, 1))
        self.guide = np.zeros((1, 1, 3))
        self.grid = np.array([0.0, 0.0, 1.0])

    # ------------------------------------------------------------------------------------------ setup
    def _configure(self) -> None:
        rc = self.robot
        h = self.horizon_steps
        vs = np.linspace(0.0, rc.max_v_mps, self.v_levels)
        ws = np.linspace(-rc.max_w_radps, rc.max_w_radps, self.w_levels)
        straight = _quantise(rc.max_v_mps, 0.0, rc.max_v_mps, rc.max_w_radps)
        rows = []
        for v in vs:
            for w in ws:
                vq, wq = _quantise(float(v), float(w), rc.max_v_mps, rc.max_w_radps)
                rows.append((vq, wq, h, 0, 0.0, 0.0))  # one constant segment
                for n1 in self.first_segment_steps:
                    rows.append((vq, wq, n1, 1, 0.0, 0.0))  # then seek along the guide
                    rows.append((vq, wq, n1, 0, *straight))  # then straight on at full speed
        rows.append((0.0, 0.0, 0, 1, 0.0, 0.0))  # seek along the guide from now
        self.segments = np.ascontiguousarray(np.array(rows, dtype=np.float64))
        n = self.segments.shape[0] + 1
        self._commands = np.zeros((n, h, 2))
        self._cost = np.zeros(n)
        self._hit = np.zeros(n, dtype=np.int64)
        self._no_segments = np.zeros((0, 6))

    def _params(self, detect: bool) -> FloatArray:
        p = np.zeros(N_PARAMS)
        rc = self.robot
        p[P_DT], p[P_VMAX], p[P_WMAX], p[P_ROBOT_R] = rc.dt_s, rc.max_v_mps, rc.max_w_radps, rc.radius_m
        p[P_GOAL_R] = self.goal_radius_m
        p[P_DETECT] = 1.0 if detect else 0.0
        p[P_HIT_MARGIN] = self.hit_margin_m
        p[P_CLEAR], p[P_WALL_CLEAR] = self.clearance_m, self.wall_clearance_m
        p[P_W_CLEAR], p[P_W_TURN] = self.clearance_weight, self.turn_weight
        p[P_W_TTC], p[P_T_SAFE] = self.danger_weight, self.danger_horizon_s
        p[P_W_RUN] = self.progress_weight
        return p

    def bind(self, env: CrowdNavEnv) -> None:
        """Attach to ``env`` for the episode that ``env.reset`` just started (forgets the last plan)."""
        self.env = env
        self.robot = env.robot_cfg
        self.goal_radius_m = env.reward_fn.cfg.goal_radius_m
        lc = env.world.lidar_cfg
        self._noisy_scan = lc.noise_std_m > 0 or lc.dropout > 0
        self._configure()
        self._screen_p = self._params(detect=True)
        self._exact_p = self._params(detect=False)  # exact scoring: the contact comes from the clone
        self.plan = None
        sc = env.world.scenario
        res = self.guide_resolution_m
        self.grid = np.array([-sc.arena_width_m / 2, -sc.arena_height_m / 2, res])
        self._grid_shape = (
            int(math.ceil(sc.arena_width_m / res)) + 1,
            int(math.ceil(sc.arena_height_m / res)) + 1,
        )
        self._guide_rows = np.full(1, -1, dtype=np.int64)  # forces a build at the first step

    # ----------------------------------------------------------------------------------------- guide
    def _refresh_guide(
        self, world: World, predicted: FloatArray, known: NDArray[np.bool_] | None = None
    ) -> None:
        """(Re)build the distance-to-goal field when the slow discs changed or moved on (only the
        ``known`` obstacles count, by default every active one)."""
        sc = world.scenario
        hw, hh = sc.arena_width_m / 2, sc.arena_height_m / 2
        speed = np.hypot(world.obstacle_velocities[:, 0], world.obstacle_velocities[:, 1])
        inside = (np.abs(predicted[:, 0]) < hw) & (np.abs(predicted[:, 1]) < hh)
        known = world.obstacle_active if known is None else known
        rows = np.flatnonzero(known & inside & (speed < self.slow_mps))
        if rows.shape == self._guide_rows.shape and np.array_equal(rows, self._guide_rows):
            moved = np.hypot(*(predicted[rows] - self._guide_discs[:, :2]).T)
            if not moved.size or moved.max() < self.guide_refresh_m:
                return
        discs = np.ascontiguousarray(np.column_stack([predicted[rows], world.obstacle_radii[rows]]))
        nx, ny = self._grid_shape
        self.field, self.guide = _build_guide(
            world.goal,
            self.grid,
            nx,
            ny,
            world.walls,
            discs,
            self._screen_p,
            self.guide_blocked_cost,
            _MOVES,
        )
        self._guide_rows, self._guide_discs = rows, discs
        self.stats["guides"] += 1

    def _seek_command(self, sim: World) -> tuple[float, float]:
        rc = self.robot
        pe = sim.robot_pose
        return _guide_command(
            pe.x,
            pe.y,
            pe.theta,
            sim.goal[0],
            sim.goal[1],
            self.guide,
            self.grid,
            rc.max_v_mps,
            rc.max_w_radps,
        )

    # ------------------------------------------------------------------------------------------- act
    def act(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        if self.env is None:
            raise RuntimeError(f"{self.name} plans on the true world: bind(env) after every env.reset()")
        t0 = time.perf_counter()
        world = self.env.world
        if self.plan is None:
            self._refresh_guide(world, world.obstacle_positions)
        nominal = self._nominal(world)
        self._refresh_guide(world, nominal.obstacles[-1])
        if self.stats["guides"] != self._guides_seen:  # the field changed: rescore the nominal
            nominal = self._finish(
                nominal.commands,
                nominal.obstacles,
                nominal.robot,
                nominal.time_s,
                nominal.hit,
                nominal.reached,
                nominal.end,
            )
            self._guides_seen = int(self.stats["guides"])
        plan = self._improve(world, nominal)
        self.plan = plan
        self.stats["steps"] += 1
        self.stats["plan_s"] += time.perf_counter() - t0
        v, w = plan.commands[0]
        return _to_action(float(v), float(w), self.robot)

    def _pose(self, world: World) -> FloatArray:
        p = world.robot_pose
        return np.array([p.x, p.y, p.theta])

    def _nominal(self, world: World) -> _Plan:
        """The previous plan shifted by a step (its rollout reused when the world went as predicted)."""
        old = self.plan
        if old is None:
            return self._rollout(world, None)
        h = self.horizon_steps
        commands = np.empty((h, 2))
        commands[:-1] = old.commands[1:]
        end = old.end
        if (
            (end is None and old.reached < 2)
            or world.time_s != old.time_s[1]
            or not np.array_equal(self._pose(world), old.robot[1])
            or not np.array_equal(world.obstacle_positions, old.obstacles[1])
        ):
            commands[-1] = old.commands[-1]
            if old.hit < 0:
                self.stats["fresh_predictions"] += 1  # the world did not go as the clone said
            return self._rollout(world, commands)
        if end is None:  # the plan reaches the goal at step old.reached: nothing after it matters
            commands[-1] = old.commands[-1]
            obstacles = np.concatenate([old.obstacles[1:], old.obstacles[-1:]])
            robot = np.concatenate([old.robot[1:], old.robot[-1:]])
            times = np.concatenate([old.time_s[1:], old.time_s[-1:]])
            return self._finish(commands, obstacles, robot, times, -1, old.reached - 1, None)
        commands[-1] = self._seek_command(end)
        obstacles = np.empty_like(old.obstacles)
        obstacles[:-1] = old.obstacles[1:]
        robot = np.empty_like(old.robot)
        robot[:-1] = old.robot[1:]
        times = np.empty_like(old.time_s)
        times[:-1] = old.time_s[1:]
        hit, reached = self._advance(end, commands[-1], obstacles, robot, times, h)
        return self._finish(
            commands, obstacles, robot, times, hit, reached, end if hit < 0 and reached < 0 else None
        )

    def _advance(
        self,
        sim: World,
        command: FloatArray,
        obstacles: FloatArray,
        robot: FloatArray,
        times: FloatArray,
        k: int,
    ) -> tuple[int, int]:
        """Step ``sim`` once, record step ``k``; the contact and goal flags (``k`` or -1)."""
        collided = sim.step(float(command[0]), float(command[1]))
        if self._noisy_scan:
            sim.scan()  # the environment scans after every step: keep the generators in step
        pose = sim.robot_pose
        obstacles[k] = sim.obstacle_positions
        robot[k] = (pose.x, pose.y, pose.theta)
        times[k] = sim.time_s
        if collided:
            return k, -1
        if math.hypot(sim.goal[0] - pose.x, sim.goal[1] - pose.y) <= self.goal_radius_m:
            return -1, k
        return -1, -1

    def _rollout(self, world: World, commands: FloatArray | None) -> _Plan:
        """Step a clone of ``world`` with ``commands`` (``None``: seek along the guide in closed loop)."""
        h = self.horizon_steps
        sim = world.clone()
        n = world.obstacle_positions.shape[0]
        cmds = np.zeros((h, 2)) if commands is None else commands.copy()
        obstacles = np.empty((h + 1, n, 2))
        robot = np.empty((h + 1, 3))
        times = np.empty(h + 1)
        obstacles[0] = sim.obstacle_positions
        robot[0] = self._pose(sim)
        times[0] = sim.time_s
        hit = reached = -1
        k = 0
        while k < h:
            if commands is None:
                cmds[k] = self._seek_command(sim)
            hit, reached = self._advance(sim, cmds[k], obstacles, robot, times, k + 1)
            k += 1
            if hit >= 0 or reached >= 0:
                break
        obstacles[k + 1 :] = obstacles[k]
        robot[k + 1 :] = robot[k]
        times[k + 1 :] = times[k]
        if commands is None and k < h:
            cmds[k:] = cmds[k - 1]
        self.stats["rollouts"] += 1
        return self._finish(cmds, obstacles, robot, times, hit, reached, sim if k == h and hit < 0 else None)

    def _finish(
        self,
        commands: FloatArray,
        obstacles: FloatArray,
        robot: FloatArray,
        times: FloatArray,
        hit: int,
        reached: int,
        end: World | None,
    ) -> _Plan:
        """Score a rolled-out plan: the kernel on its own true obstacle motion, the contact from the clone."""
        assert self.env is not None
        world = self.env.world
        cost = np.zeros(1)
        flags = np.zeros(1, dtype=np.int64)
        out = np.zeros((1, *commands.shape))
        _screen(
            robot[0],
            world.goal,
            self._no_segments,
            commands[None],
            obstacles,
            world.obstacle_radii,
            world.walls,
            self.field,
            self.guide,
            self.grid,
            self._exact_p,
            out,
            cost,
            flags,
        )
        total = float(cost[0]) + (0.0 if hit < 0 else COLLISION_COST + self.horizon_steps - hit)
        return _Plan(commands, obstacles, robot, times, hit, reached, total, end)

    def _screen_candidates(
        self,
        pose: FloatArray,
        goal: FloatArray,
        nominal: FloatArray,
        obstacles: FloatArray,
        radii: FloatArray,
        walls: FloatArray,
    ) -> FloatArray:
        """Screen every candidate and the ``nominal`` commands (last row) against predicted obstacles
        ``(H + 1, N, 2)``; their costs, a predicted contact included (the commands land in ``_commands``)."""
        _screen(
            pose,
            goal,
            self.segments,
            nominal[None],
            obstacles,
            radii,
            walls,
            self.field,
            self.guide,
            self.grid,
            self._screen_p,
            self._commands,
            self._cost,
            self._hit,
        )
        h = self.horizon_steps
        return self._cost + np.where(self._hit >= 0, COLLISION_COST + h - self._hit, 0.0)

    def _improve(self, world: World, nominal: _Plan) -> _Plan:
        """Screen the candidates against the nominal prediction; verify the promising ones on clones."""
        rc = self.robot
        h = self.horizon_steps
        pose = nominal.robot[0]
        # only obstacles and walls the robot could reach within the horizon matter
        reach = rc.max_v_mps * h * rc.dt_s + rc.radius_m + self.clearance_m + 0.05
        d = np.hypot(nominal.obstacles[..., 0] - pose[0], nominal.obstacles[..., 1] - pose[1]).min(axis=0)
        keep = d - world.obstacle_radii <= reach
        obstacles = np.ascontiguousarray(nominal.obstacles[:, keep])
        radii = np.ascontiguousarray(world.obstacle_radii[keep])
        walls = world.walls
        a, e = walls[:, :2], walls[:, 2:] - walls[:, :2]
        t = np.clip(((pose[:2] - a) * e).sum(axis=1) / np.maximum((e * e).sum(axis=1), 1e-18), 0.0, 1.0)
        near = np.hypot(*(a + t[:, None] * e - pose[:2]).T) <= reach
        walls = np.ascontiguousarray(walls[near])
        score = self._screen_candidates(pose, world.goal, nominal.commands, obstacles, radii, walls)
        best = nominal
        budget = self.max_verify if nominal.hit < 0 else self.max_verify_rescue
        last = score.shape[0] - 1  # the nominal itself
        for c in np.argsort(score, kind="stable"):
            if budget == 0 or score[c] >= best.cost - self.hysteresis_s:
                break
            if c == last:
                continue
            budget -= 1
            plan = self._rollout(world, self._commands[c])
            if plan.cost < best.cost:
                best = plan
        return best
