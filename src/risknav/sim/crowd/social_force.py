"""``social-force``: Helbing-Molnar pedestrians (SPEC 3.6), slowed to the robot's scale.

After Helbing and Molnar, *Social force model for pedestrian dynamics* (Phys. Rev. E 51, 4282, 1995;
HM95). Each pedestrian ``a`` walking at ``v0`` toward its current waypoint (direction ``e``) accelerates as

    dv/dt = (v0 e - v) / tau                                    driving term
          + sum_b  w (V0 / sigma) exp(-s_ab / sigma) grad s_ab   every other active disc, and the robot
          + sum_W  (U0 / R) exp(-s_aW / R) n_aW                  every wall segment

* ``s_ab`` is the elliptical distance of HM95 measured between disc surfaces: ``b`` is the semi-minor
  axis of the ellipse through ``a`` whose foci are the other disc and that disc one step ``y`` ahead,
  and ``s_ab = b (|r| - r_a - r_b) / |r|`` (``r`` the centre offset): the surface gap for ``y = 0``, zero
  on contact from any side and on the other's path; overlapping discs use the (negative) surface gap.
  The step is the relative one, ``y = (v_b - v_a) Delta t`` (the "elliptical specification II" of
  Johansson, Helbing and Shukla 2007; HM95's own ``y = v_b Delta t`` with ``relative_velocity=False``), so
  a walker also sidesteps a standing disc early instead of bouncing off it, and walkers moving together
  feel plain circular potentials.
* ``w`` is HM95's field of view: 1 for a force coming from within ``view_angle_deg / 2`` of the walking
  direction, ``c = outside_view_weight`` otherwise.
* ``s_aW`` is the distance to the segment minus the radius, ``n_aW`` the unit vector away from it.
* The robot is one more disc (``robot_radius_m``, moving at ``robot_velocity``), its term scaled by the
  pedestrian's ``robot_awareness`` (0: invisible, 1: avoided like a pedestrian of its radius). Every
  active disc counts: pedestrians of any model, scripted, replayed and static discs.

Parameters (:class:`SocialForceParams`) are published values for people walking at 1.34 m/s: HM95 for the
driving term, the pedestrians and the field of view; Helbing, Farkas and Vicsek (2000) for the walls,
whose short range lets people through doors (HM95's walls keep a walker more than half a metre off
them). Each pedestrian here is such a person in slow motion at its own ``speed_mps``: with ``k =
speed_mps / 1.34`` its times are divided by ``k`` (``tau``, ``Delta t``) and its accelerations multiplied
by ``k^2`` (``V0``, ``U0``), lengths kept, which leaves its paths those of the published model.

Additions that HM95 does not have:

* a keep-right term ``side_bias * w (V0 / sigma) exp(-s / sigma) cos(theta)`` toward the walker's right
  for discs ahead (``theta`` between the walking direction and the disc's centre): a deterministic model
  otherwise keeps two exactly head-on pedestrians on their line of centres, where no force has a
  sideways part, and they stop face to face;
* the body force of Helbing, Farkas and Vicsek (2000) on overlap (``k / m`` per metre of overlap, along
  the line of centres), so discs squeezed together (by walls, a crowd, or a robot) part again;
* arrival at the last waypoint of a ``stop`` or ``respawn`` route: the walker brakes at its own
  acceleration scale ``v0 / tau`` (desired speed, and cap on the speed toward the waypoint, ``min(v0,
  sqrt(2 d v0 / tau))``, ``d`` the distance left) and steers the tighter the slower it goes, so it stops
  on the waypoint instead of coasting ``v0 tau`` past it. Once arrived it stands at ease (plain ``tau``
  again, no walking direction: it looks all around, and steps to its right for a disc coming at it), so
  it gives way when pushed and drifts back to its spot.

Speed is capped at ``max_speed_factor * speed_mps`` (HM95: 1.3). The model integrates its pedestrians over
the control period in ``substeps`` sub-steps (driving term exactly, forces semi-implicitly, all from the
same positions), the other discs and the robot moving on at their last velocities meanwhile. It writes
the *mean* velocity over the period (what the world applies, so positions end where its integration
ended) and keeps the end-of-period velocity as its state; what the world changed on the applied velocity
(wall sliding) is carried over into that state.

One numba kernel per update; the state is numpy arrays and the plan, so it deep-copies, and it draws no
random numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from risknav.sim.crowd.base import CrowdModel, CrowdState, IntArray
from risknav.sim.crowd.waypoints import LOOP, RESPAWN, WaypointPlan
from risknav.types import FloatArray

_EPS = 1e-9


@dataclass(frozen=True)
class SocialForceParams:
    """Social-force settings shared by all pedestrians of one model, in the published model's time.

    Published values for people walking at ``reference_speed_mps`` (HM95's mean desired speed, 1.34 m/s).
    Helbing and Molnar (1995): relaxation time ``tau_s``, pedestrian potential ``V0 = ped_strength_m2ps2``
    with range ``sigma = ped_range_m`` and step time ``Delta t = step_time_s`` (0: circular potential),
    field of view ``2 phi = view_angle_deg`` with weight ``c = outside_view_weight`` outside it, maximal
    speed ``max_speed_factor * v0``. Helbing, Farkas and Vicsek (2000): wall force ``A / m = 2000 N / 80 kg
    = 25 m/s^2`` at contact with range ``B = 0.08 m``, i.e. ``U0 = A B / m = wall_strength_m2ps2`` and ``R =
    wall_range_m``. A pedestrian walking at ``v0`` uses them slowed by ``k = v0 / reference_speed_mps``
    (:meth:`time_factor`): times over ``k``, accelerations times ``k^2``.
    """

    tau_s: float = 0.5
    ped_strength_m2ps2: float = 2.1
    ped_range_m: float = 0.3
    step_time_s: float = 2.0
    relative_velocity: bool = True
    """Ellipse step ``(v_b - v_a) Delta t`` (Johansson et al. 2007) rather than HM95's ``v_b Delta t``."""
    wall_strength_m2ps2: float = 2.0
    wall_range_m: float = 0.08
    view_angle_deg: float = 200.0
    outside_view_weight: float = 0.5
    max_speed_factor: float = 1.3
    reference_speed_mps: float = 1.34
    body_stiffness_per_s2: float = 1500.0
    """Contact force per metre of overlap, HFV 2000's ``k / m = 1.2e5 kg/s^2 / 80 kg`` (0: none)."""
    side_bias: float = 0.1
    """Keep-right term, a fraction of the repulsion's magnitude (0 turns it off; not in HM95)."""
    cutoff_ranges: float = 6.0
    """Interactions whose gap exceeds this many ranges are skipped (the force is below ``e^-6`` of its
    value at contact)."""
    stability: float = 1.0
    """Largest ``omega h`` per sub-step, ``omega`` the stiffest repulsion's frequency (see substeps)."""

    def __post_init__(self) -> None:
        for key in (
            "tau_s",
            "ped_range_m",
            "wall_range_m",
            "reference_speed_mps",
            "cutoff_ranges",
            "stability",
            "max_speed_factor",
        ):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"social-force: {key} must be > 0, got {value}")
        for key in (
            "ped_strength_m2ps2",
            "wall_strength_m2ps2",
            "step_time_s",
            "side_bias",
            "body_stiffness_per_s2",
        ):
            value = getattr(self, key)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"social-force: {key} must be >= 0, got {value}")
        if not 0.0 < self.view_angle_deg <= 360.0:
            raise ValueError(f"social-force: view_angle_deg must be in (0, 360], got {self.view_angle_deg}")
        if not 0.0 <= self.outside_view_weight <= 1.0:
            raise ValueError(
                f"social-force: outside_view_weight must be in [0, 1], got {self.outside_view_weight}"
            )

    def time_factor(self, speed_mps: float) -> float:
        """``k``: how much slower a pedestrian walking at ``speed_mps`` lives than the published one."""
        return speed_mps / self.reference_speed_mps

    def substeps(self, dt_s: float, max_speed_mps: float) -> int:
        """Sub-steps per control period for pedestrians up to ``max_speed_mps``. Semi-implicit Euler is
        stable for ``omega h < 2``: the stiffest potential (its curvature at a gap of minus one range,
        ``e * strength / range^2``, times ``k^2``) is held to ``omega h <= stability``, the contact force
        (acting only on overlap) to ``omega h <= 2 * stability``."""
        k = self.time_factor(max_speed_mps)
        stiff = max(
            self.ped_strength_m2ps2 / self.ped_range_m**2, self.wall_strength_m2ps2 / self.wall_range_m**2
        )
        omega = k * max(math.sqrt(math.e * stiff), 0.5 * math.sqrt(self.body_stiffness_per_s2))
        if omega <= 0.0:
            return 1
        return max(1, math.ceil(dt_s * omega / self.stability - 1e-9))


@numba.njit(cache=True, inline="always")
def _pair_force(
    rx: float,
    ry: float,
    yx: float,
    yy: float,
    rr: float,
    hx: float,
    hy: float,
    scale: float,
    inv_range: float,
    cos_half_view: float,
    outside_weight: float,
    side_bias: float,
    cutoff: float,
    body: float,
) -> tuple[float, float]:
    """Acceleration on a walker from one disc: ``r = (rx, ry)`` from the disc's centre to the walker's,
    ``y = (yx, yy)`` the disc's step ``v Delta t``, ``rr`` both radii summed, ``(hx, hy)`` the unit walking
    direction (zero: none), ``scale = V0 / sigma`` and ``inv_range = 1 / sigma``; ``cutoff`` in metres;
    ``body`` the stiffness of the contact force on overlap (per second squared)."""
    d2 = rx * rx + ry * ry
    y2 = yx * yx + yy * yy
    near = rr + cutoff
    if d2 > near * near:  # cheap test first; then s > cutoff whenever gap > cutoff + |y|
        far = near + math.sqrt(y2)
        if d2 > far * far:
            return 0.0, 0.0
    if d2 <= _EPS * _EPS:  # concentric: push to the walker's right (deterministic)
        ux, uy = hy, -hx
        if ux == 0.0 and uy == 0.0:
            ux = 1.0
        s = -rr
        gx, gy = ux, uy
    else:
        d = math.sqrt(d2)
        inv_d = 1.0 / d
        ux, uy = rx * inv_d, ry * inv_d
        gap = d - rr
        if gap <= 0.0 or y2 <= _EPS * _EPS:
            s = gap
            gx, gy = ux, uy
        else:
            # HM95's ellipse: 2b = sqrt((|r| + |r - y|)^2 - |y|^2), grad b = (|r| + |r - y|)
            # (r / |r| + (r - y) / |r - y|) / (4 b); then s = b gap / |r|
            qx, qy = rx - yx, ry - yy
            q = math.sqrt(qx * qx + qy * qy)
            big = d + q
            two_b = math.sqrt(max(big * big - y2, 0.0))
            ratio = gap * inv_d
            b = 0.5 * two_b
            s = b * ratio
            radial = b * rr * inv_d * inv_d
            if two_b <= _EPS or q <= _EPS:
                # exactly on the disc's path: no sideways direction (the side bias picks one)
                gx, gy = radial * ux, radial * uy
            else:
                coef = big * ratio / (2.0 * two_b)
                inv_q = 1.0 / q
                gx = coef * (ux + qx * inv_q) + radial * ux
                gy = coef * (uy + qy * inv_q) + radial * uy
    if s > cutoff:
        return 0.0, 0.0
    mag = scale * math.exp(-s * inv_range)
    fx = mag * gx
    fy = mag * gy
    if hx != 0.0 or hy != 0.0:
        # HM95's field of view: the force counts fully when it comes from within the view angle, i.e.
        # when -f.h >= |f| cos(phi) (compared squared, sign kept)
        toward = -(fx * hx + fy * hy)
        if toward * abs(toward) < (fx * fx + fy * fy) * cos_half_view * abs(cos_half_view):
            fx *= outside_weight
            fy *= outside_weight
            mag *= outside_weight
        ahead = -(ux * hx + uy * hy)
        if side_bias > 0.0 and ahead > 0.0:
            fx += side_bias * mag * ahead * hy
            fy -= side_bias * mag * ahead * hx
    elif side_bias > 0.0 and y2 > _EPS * _EPS:
        # a standing walker faces a disc coming at it and steps to its right
        closing = (yx * ux + yy * uy) / math.sqrt(y2)
        if closing > 0.0:
            fx -= side_bias * mag * closing * uy
            fy += side_bias * mag * closing * ux
    if s < 0.0:  # overlapping bodies push apart (HFV 2000's body force)
        fx -= body * s * ux
        fy -= body * s * uy
    return fx, fy


# layout of the kernel's constant vector
_DT, _REF, _TAU, _V0, _SIGMA, _STEP, _U0, _R, _COS_VIEW, _C, _BIAS, _VMAX, _CUT, _ROBOT_R, _BODY = range(15)


@numba.njit(cache=True, fastmath=True, error_model="numpy")
def _social_force_kernel(
    own: NDArray[np.int64],
    own_row: NDArray[np.int64],
    positions: FloatArray,
    velocities: FloatArray,
    radii: FloatArray,
    active: NDArray[np.bool_],
    walls: FloatArray,
    robot_position: FloatArray,
    robot_velocity: FloatArray,
    points: FloatArray,
    current: NDArray[np.int64],
    holds_at: NDArray[np.int64],
    v0: FloatArray,
    awareness: FloatArray,
    consts: FloatArray,
    substeps: int,
    relative: bool,
    tolerance: FloatArray,
    stopped: NDArray[np.bool_],
    waiting: NDArray[np.bool_],
    vel: FloatArray,
    applied: FloatArray,
    desired: FloatArray,
) -> bool:
    """Integrate the pedestrians ``own`` (rows of the world's discs) over one control period.

    ``vel`` ``(n, 2)`` holds the model's velocities at the period's start (before the world's changes to
    ``applied``, the velocities it wrote last period, which are carried over from ``velocities``) and
    gets those at its end. ``points[i, current[i]]`` is walker ``i``'s waypoint; it brakes onto it when
    ``current[i] >= holds_at[i]``. The mean velocity over the period goes to ``desired[own]`` and
    ``applied``. The world's arrays are only read.

    Returns whether any walker not ``stopped`` or ``waiting`` (to respawn) may end the period within
    ``tolerance`` of its waypoint (predicted end position within tolerance plus its step, the most the
    world's wall sliding can move it): only then has the plan anything to advance next period.
    """
    dt = consts[_DT]
    reference_speed = consts[_REF]
    tau = consts[_TAU]
    ped_strength = consts[_V0]
    ped_range = consts[_SIGMA]
    step_time = consts[_STEP]
    wall_strength = consts[_U0]
    wall_range = consts[_R]
    cos_half_view = consts[_COS_VIEW]
    outside_weight = consts[_C]
    side_bias = consts[_BIAS]
    max_speed_factor = consts[_VMAX]
    cutoff_ranges = consts[_CUT]
    robot_radius = consts[_ROBOT_R]
    body_stiffness = consts[_BODY]
    n = own.shape[0]
    total = positions.shape[0]
    h = dt / substeps
    standing = 0.05  # desired speed below this fraction of v0: a standing walker, looking all around
    p = positions.copy()
    for i in range(n):  # what the world changed on the applied velocities (wall sliding) carries over
        vel[i, 0] += velocities[own[i], 0] - applied[i, 0]
        vel[i, 1] += velocities[own[i], 1] - applied[i, 1]
    rx = robot_position[0]
    ry = robot_position[1]
    acc = np.zeros((n, 2))
    # each walker's desired velocity, relaxation factor exp(-h / tau) and direction to its waypoint
    drive = np.zeros((n, 5))
    cap = np.zeros(n)  # the fastest each walker may go
    brake = np.zeros(n)  # the fastest it may go toward its waypoint (holding: can still stop there)
    ped_cut = cutoff_ranges * ped_range
    inv_ped_range = 1.0 / ped_range
    wall_cut = cutoff_ranges * wall_range
    inv_wall_range = 1.0 / wall_range
    n_walls = walls.shape[0]
    seg = np.zeros((n_walls, 3))  # direction and 1 / length^2 of each wall segment
    for w in range(n_walls):
        seg[w, 0] = walls[w, 2] - walls[w, 0]
        seg[w, 1] = walls[w, 3] - walls[w, 1]
        ll = seg[w, 0] * seg[w, 0] + seg[w, 1] * seg[w, 1]
        seg[w, 2] = 1.0 / ll if ll > 0.0 else 0.0
    ob = np.empty((total + 1, 5))  # the active discs and the robot: position, velocity, radius
    self_slot = np.full(n, -1)
    for _ in range(substeps):
        m = 0
        for j in range(total):
            if not active[j]:
                continue
            ob[m, 0] = p[j, 0]
            ob[m, 1] = p[j, 1]
            row = own_row[j]
            if row >= 0:
                ob[m, 2] = vel[row, 0]
                ob[m, 3] = vel[row, 1]
                self_slot[row] = m
            else:
                ob[m, 2] = velocities[j, 0]
                ob[m, 3] = velocities[j, 1]
            ob[m, 4] = radii[j]
            m += 1
        ob[m, 0] = rx
        ob[m, 1] = ry
        ob[m, 2] = robot_velocity[0]
        ob[m, 3] = robot_velocity[1]
        ob[m, 4] = robot_radius
        for i in range(n):
            k = own[i]
            ki = v0[i] / reference_speed  # this walker's slow motion factor
            if ki <= 0.0 or not active[k]:
                drive[i, 0] = 0.0
                drive[i, 1] = 0.0
                drive[i, 2] = 0.0
                drive[i, 3] = 0.0
                drive[i, 4] = 0.0
                acc[i, 0] = 0.0
                acc[i, 1] = 0.0
                cap[i] = 0.0
                brake[i] = 0.0
                continue
            tau_i = tau / ki
            x = p[k, 0]
            y = p[k, 1]
            vx = vel[i, 0]
            vy = vel[i, 1]
            ri = radii[k]
            # driving term toward the current waypoint
            dx = points[i, current[i], 0] - x
            dy = points[i, current[i], 1] - y
            dist = math.sqrt(dx * dx + dy * dy)
            speed = v0[i]
            ex = 0.0
            ey = 0.0
            if dist > _EPS:
                ex = dx / dist
                ey = dy / dist
            relax = tau_i
            cap[i] = max_speed_factor * v0[i]
            brake[i] = cap[i]
            if current[i] >= holds_at[i]:
                # braking onto the waypoint at the acceleration scale v0 / tau, steering the tighter the
                # slower (so the driving acceleration stays at that scale)
                allowed = min(math.sqrt(2.0 * dist * v0[i] / tau_i), dist / h)
                if allowed < speed:
                    speed = allowed
                    brake[i] = allowed
                    if not (stopped[i] or waiting[i]):  # once there, it stands at ease
                        relax = max(tau_i * allowed / v0[i], h)
            drive[i, 0] = speed * ex
            drive[i, 1] = speed * ey
            drive[i, 2] = math.exp(-h / relax)
            drive[i, 3] = ex
            drive[i, 4] = ey
            # walking direction for the field of view: the desired one; none for a standing walker
            hx = ex
            hy = ey
            if speed <= standing * v0[i]:
                hx = 0.0
                hy = 0.0
            strength = ped_strength * ki * ki
            step = step_time / ki
            ax = 0.0
            ay = 0.0
            # every other active disc, then the robot (weighted by the awareness)
            slot = self_slot[i]
            pscale = strength * inv_ped_range
            for c in range(m + 1):
                if c == slot:
                    continue
                if c == m:
                    weight = awareness[i]
                    if weight <= 0.0:
                        continue
                else:
                    weight = 1.0
                ovx = ob[c, 2]
                ovy = ob[c, 3]
                if relative:
                    ovx -= vx
                    ovy -= vy
                fx, fy = _pair_force(
                    x - ob[c, 0],
                    y - ob[c, 1],
                    ovx * step,
                    ovy * step,
                    ri + ob[c, 4],
                    hx,
                    hy,
                    pscale,
                    inv_ped_range,
                    cos_half_view,
                    outside_weight,
                    side_bias,
                    ped_cut,
                    body_stiffness * ki * ki,
                )
                ax += weight * fx
                ay += weight * fy
            # walls
            wall_a = wall_strength * ki * ki * inv_wall_range
            reach = wall_cut + ri
            for w in range(n_walls):
                sx = walls[w, 0]
                sy = walls[w, 1]
                tx = seg[w, 0]
                ty = seg[w, 1]
                t = min(1.0, max(0.0, ((x - sx) * tx + (y - sy) * ty) * seg[w, 2]))
                nx = x - (sx + t * tx)
                ny = y - (sy + t * ty)
                d2 = nx * nx + ny * ny
                if d2 > reach * reach or d2 <= _EPS * _EPS:
                    continue
                d = math.sqrt(d2)
                mag = wall_a * math.exp(-(d - ri) * inv_wall_range) / d
                ax += mag * nx
                ay += mag * ny
            acc[i, 0] = ax
            acc[i, 1] = ay
        # every walker at once: driving term exactly (stable for any relaxation time), repulsion
        # semi-implicitly, then the speed cap
        for i in range(n):
            keep = drive[i, 2]
            vx = drive[i, 0] + (vel[i, 0] - drive[i, 0]) * keep + h * acc[i, 0]
            vy = drive[i, 1] + (vel[i, 1] - drive[i, 1]) * keep + h * acc[i, 1]
            sp = math.sqrt(vx * vx + vy * vy)
            if sp > cap[i]:
                scale = cap[i] / sp
                vx *= scale
                vy *= scale
            along = vx * drive[i, 3] + vy * drive[i, 4]
            if along > brake[i]:  # holding: never faster toward the waypoint than one can stop there
                vx -= (along - brake[i]) * drive[i, 3]
                vy -= (along - brake[i]) * drive[i, 4]
            vel[i, 0] = vx
            vel[i, 1] = vy
            p[own[i], 0] += h * vx
            p[own[i], 1] += h * vy
        # everyone else moves on at its last velocity
        for j in range(total):
            if own_row[j] < 0:
                p[j, 0] += h * velocities[j, 0]
                p[j, 1] += h * velocities[j, 1]
        rx += h * robot_velocity[0]
        ry += h * robot_velocity[1]
    near = False
    for i in range(n):
        k = own[i]
        applied[i, 0] = (p[k, 0] - positions[k, 0]) / dt
        applied[i, 1] = (p[k, 1] - positions[k, 1]) / dt
        desired[k, 0] = applied[i, 0]
        desired[k, 1] = applied[i, 1]
        step = math.sqrt(applied[i, 0] ** 2 + applied[i, 1] ** 2) * dt
        dx = points[i, current[i], 0] - p[k, 0]
        dy = points[i, current[i], 1] - p[k, 1]
        reach = tolerance[i, current[i]] + step + 1e-3
        if not (stopped[i] or waiting[i]) and dx * dx + dy * dy < reach * reach:
            near = True
    return near


class SocialForceCrowd(CrowdModel):
    """Goal-seeking pedestrians under the social force model (see the module docstring).

    ``speed_mps`` ``(n,)`` desired speeds, ``awareness`` ``(n,)`` robot awareness in ``[0, 1]`` (0: the
    robot is invisible, 1: repelled like a pedestrian of its radius), ``plan`` their waypoints.
    """

    name = "social-force"

    def __init__(
        self,
        indices: IntArray,
        speed_mps: FloatArray,
        awareness: FloatArray,
        plan: WaypointPlan,
        params: SocialForceParams | None = None,
    ) -> None:
        super().__init__(indices)
        n = self.indices.size
        self.speed = np.asarray(speed_mps, dtype=np.float64).reshape(-1)
        self.awareness = np.asarray(awareness, dtype=np.float64).reshape(-1)
        if self.speed.size != n or self.awareness.size != n or len(plan) != n:
            raise ValueError("social-force: speed_mps, awareness and plan need one entry per pedestrian")
        if not np.all(np.isfinite(self.speed) & (self.speed >= 0)):
            raise ValueError("social-force: speed_mps must be finite and >= 0")
        if not np.all(np.isfinite(self.awareness) & (self.awareness >= 0) & (self.awareness <= 1)):
            raise ValueError("social-force: robot_awareness must be in [0, 1]")
        self.plan = plan
        self.params = params if params is not None else SocialForceParams()
        self.velocity = np.zeros((n, 2))  # end-of-period velocities (the model's own state)
        self.applied = np.zeros((n, 2))  # what the model last wrote (the world may slide it on walls)
        self._own_row = np.zeros(0, dtype=np.int64)
        self._substeps: dict[float, int] = {}
        # plan.advance only changes something for walkers within tolerance of their waypoint: the kernel
        # tells whether any may be, and the plan is advanced only then
        self._near_waypoint = True
        self._may_respawn = bool(np.any(plan.on_arrival == RESPAWN))
        # the waypoint a walker brakes onto: the last of a stop or respawn route (none for a loop)
        big = np.iinfo(np.int64).max
        self._holds_at = np.where(plan.on_arrival == LOOP, big, plan.count - 1).astype(np.int64)
        p = self.params
        self._consts = np.zeros(15)
        self._consts[[_REF, _TAU, _V0, _SIGMA, _STEP, _U0, _R, _COS_VIEW, _C, _BIAS, _VMAX, _CUT, _BODY]] = [
            p.reference_speed_mps,
            p.tau_s,
            p.ped_strength_m2ps2,
            p.ped_range_m,
            p.step_time_s,
            p.wall_strength_m2ps2,
            p.wall_range_m,
            math.cos(math.radians(p.view_angle_deg) / 2.0),
            p.outside_view_weight,
            p.side_bias,
            p.max_speed_factor,
            p.cutoff_ranges * 1.0,
            p.body_stiffness_per_s2,
        ]

    def reset(self, state: CrowdState, rng: np.random.Generator, velocities: FloatArray) -> None:
        if self.indices.size == 0:
            return
        positions = state.positions[self.indices]
        self.plan.reset(positions)
        self._near_waypoint = True
        self.velocity = self._preferred(positions)
        self.applied = self.velocity.copy()
        velocities[self.indices] = self.velocity

    def update(self, state: CrowdState, rng: np.random.Generator, desired: FloatArray) -> None:
        n = self.indices.size
        if n == 0:
            return
        if self._own_row.size != state.positions.shape[0]:
            self._own_row = np.full(state.positions.shape[0], -1, dtype=np.int64)
            self._own_row[self.indices] = np.arange(n)
        plan = self.plan
        if self._near_waypoint:
            positions = state.positions[self.indices]
            plan.advance(positions)
            if self._may_respawn and plan.waiting.any():
                self._respawn(state, positions)
        consts = self._consts
        consts[_DT] = state.dt_s
        consts[_ROBOT_R] = state.robot_radius_m
        self._near_waypoint = _social_force_kernel(
            self.indices,
            self._own_row,
            state.positions,
            state.velocities,
            state.radii,
            state.active,
            state.walls,
            state.robot_position,
            state.robot_velocity,
            plan.points,
            plan.current,
            self._holds_at,
            self.speed,
            self.awareness,
            consts,
            self._n_substeps(float(state.dt_s)),
            self.params.relative_velocity,
            plan.tolerance,
            plan.stopped,
            plan.waiting,
            self.velocity,
            self.applied,
            desired,
        ) or (self._may_respawn and bool(plan.waiting.any()))

    def _holding(self) -> NDArray[np.bool_]:
        """Pedestrians that brake onto their current waypoint: the last one of a ``stop`` or ``respawn``
        route (also once stopped there or waiting to respawn)."""
        return np.asarray(self.plan.current >= self._holds_at, dtype=np.bool_)

    def _preferred(self, positions: FloatArray) -> FloatArray:
        """The driving term's desired velocity (what a free pedestrian settles at), ``(n, 2)``."""
        delta = self.plan.targets() - positions
        dist = np.hypot(delta[:, 0], delta[:, 1])
        tau = self.params.tau_s * self.params.reference_speed_mps / np.maximum(self.speed, _EPS)
        braking = np.sqrt(2.0 * dist * self.speed / tau)
        speed = np.where(self._holding(), np.minimum(self.speed, braking), self.speed)
        speed = np.where(self.plan.stopped | self.plan.waiting, 0.0, speed)
        scale = np.where(dist > _EPS, speed / np.maximum(dist, _EPS), 0.0)
        return delta * scale[:, None]

    def _respawn(self, state: CrowdState, positions: FloatArray) -> None:
        """Put waiting pedestrians back at their start once it is clear of the robot and of every other
        active disc (the waiting pedestrians themselves are about to leave, so they do not count)."""
        keep = state.active.copy()
        keep[self.indices[self.plan.waiting]] = False
        rows = self.plan.respawn(
            positions,
            state.radii[self.indices],
            state.positions[keep],
            state.radii[keep],
            np.reshape(state.robot_position, 2),
            float(state.robot_radius_m),
        )
        if rows.size == 0:
            return
        state.positions[self.indices[rows]] = positions[rows]
        self.velocity[rows] = self._preferred(positions)[rows]
        # they did not walk last period's velocity: nothing of it to carry over
        self.applied[rows] = state.velocities[self.indices[rows]]

    def _n_substeps(self, dt_s: float) -> int:
        n = self._substeps.get(dt_s)
        if n is None:
            top = float(self.speed.max()) if self.speed.size else 0.0
            n = self._substeps[dt_s] = self.params.substeps(dt_s, top)
        return n


__all__ = ["SocialForceCrowd", "SocialForceParams"]
