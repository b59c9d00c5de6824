"""The observation of SPEC 6: ``[o_l, o_g, o_a, o_co]``, egocentric, float32, scaled to about [-1, 1].

The same builder serves the simulator and the ROS node: it sees only a ``Scan``, an ``EgoState``, the
goal in the world frame and a ``TrackSet``.

| slice          | content                                                        | range            |
|----------------|----------------------------------------------------------------|------------------|
| ``o_l`` (S)    | clipped ranges / l_max, min-pooled to S sectors                | [l_min/l_max, 1] |
| ``o_g`` (3)    | goal distance / goal scale (clipped), sin and cos of bearing   | [0, 1], [-1, 1]  |
| ``o_a`` (2)    | v / v_max, w / w_max                                           | [0, 1], [-1, 1]  |
| ``o_co`` (6 K) | per slot: x, y / l_max and vx, vy / v scale (relative to the   | [-1.5, 1.5]      |
|                | robot, in its frame), then CP and a valid flag                 | [0, 1]           |
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numba
import numpy as np
from numpy.typing import NDArray

from risknav.config import LidarConfig, ObservationConfig, RobotConfig
from risknav.risk.probability import cp_kernel
from risknav.risk.topk import rank_kernel
from risknav.types import EgoState, FloatArray, Scan, TrackSet, fast_frozen_init

SLOT_SIZE = 6
SLOT_CLIP = 1.5


@fast_frozen_init
@dataclass(frozen=True, slots=True)
class TopK:
    """Which tracks fill the K slots (indices into the ``TrackSet``) and their risk, for rendering."""

    indices: NDArray[np.intp]
    cp: FloatArray
    all_cp: FloatArray


@numba.njit(cache=True)
def _scan_into(out: FloatArray, ranges: FloatArray, lo: float, hi: float, sectors: int) -> None:
    """Clean, min-pool and scale ranges into ``out[:sectors]`` in one pass."""
    per = ranges.shape[0] // sectors
    for s in range(sectors):
        m = hi
        for j in range(s * per, (s + 1) * per):
            r = ranges[j]
            if not (r > 0.0) or not math.isfinite(r):
                r = hi
            m = min(m, r)
        out[s] = max(lo, m) / hi


@numba.njit(cache=True)
def _slots_into(
    out: FloatArray,
    offset: int,
    idx: NDArray[np.int64],
    positions: FloatArray,
    velocities: FloatArray,
    cp: FloatArray,
    x: float,
    y: float,
    theta: float,
    vx: float,
    vy: float,
    pos_scale: float,
    vel_scale: float,
    clip: float,
) -> None:
    """Write each chosen obstacle's slot (robot-frame relative position and velocity, CP, valid)."""
    c, sn = math.cos(theta), math.sin(theta)
    vals = np.empty(4)
    for m in range(idx.shape[0]):
        i = idx[m]
        rx, ry = positions[i, 0] - x, positions[i, 1] - y
        ux, uy = velocities[i, 0] - vx, velocities[i, 1] - vy
        vals[0] = (c * rx + sn * ry) / pos_scale
        vals[1] = (-sn * rx + c * ry) / pos_scale
        vals[2] = (c * ux + sn * uy) / vel_scale
        vals[3] = (-sn * ux + c * uy) / vel_scale
        base = offset + 6 * m
        for j in range(4):
            v = vals[j]
            out[base + j] = 0.0 if math.isnan(v) else min(clip, max(-clip, v))
        out[base + 4] = 0.0 if math.isnan(cp[i]) else cp[i]
        out[base + 5] = 1.0


def resample_ranges(
    ranges_m: FloatArray, angle_min_rad: float, angle_increment_rad: float, n_beams: int
) -> FloatArray:
    """Nearest-beam resampling of any scan onto ``n_beams`` beams at ``2 pi i / n_beams``."""
    n_in = ranges_m.shape[0]
    target = 2.0 * np.pi * np.arange(n_beams) / n_beams
    idx = np.rint(((target - angle_min_rad) % (2 * np.pi)) / angle_increment_rad).astype(np.int64)
    if abs(n_in * abs(angle_increment_rad) - 2 * np.pi) < 1.5 * abs(angle_increment_rad):
        idx %= n_in  # a full-circle scan wraps: the index past the last beam is beam 0 again
    valid = (idx >= 0) & (idx < n_in)
    out = np.full(n_beams, np.inf)
    out[valid] = ranges_m[idx[valid]]
    return out


class Perception(Protocol):
    """Scan (robot frame) plus odometry in, world-frame tracks out: the lidar pipeline or the oracle."""

    def reset(self) -> None: ...

    def update(self, scan: Scan, ego: EgoState) -> TrackSet: ...


def command_from_action(action: NDArray[np.float32], robot: RobotConfig) -> tuple[float, float]:
    """Map a normalised action in ``[-1, 1]^2`` to ``(v_mps, w_radps)``, shared by the env and the ROS
    node so both send the same command; NaN or a wrong shape is a ``ValueError``."""
    if type(action) is np.ndarray and action.shape == (2,):
        a0, a1 = action.tolist()  # one call for both (float64 exactly as float() gives each)
        a0, a1 = float(a0), float(a1)
    else:
        if np.shape(action) != (2,):
            raise ValueError(f"action must have shape (2,), got {np.shape(action)}")
        a0, a1 = float(action[0]), float(action[1])
    if not (math.isfinite(a0) and math.isfinite(a1)):
        raise ValueError(f"action contains NaN or inf: [{a0}, {a1}]")
    a0, a1 = min(1.0, max(-1.0, a0)), min(1.0, max(-1.0, a1))
    return (a0 + 1.0) * 0.5 * robot.max_v_mps, a1 * robot.max_w_radps


class ObservationBuilder:
    """Builds observation vectors; holds preallocated buffers (one builder per environment)."""

    def __init__(
        self,
        config: ObservationConfig | None = None,
        lidar: LidarConfig | None = None,
        robot: RobotConfig | None = None,
    ) -> None:
        self.cfg = config or ObservationConfig()
        self.lidar = lidar or LidarConfig()
        self.robot = robot or RobotConfig()
        n = self.lidar.n_beams
        if n % self.cfg.scan_sectors:
            raise ValueError(f"scan_sectors ({self.cfg.scan_sectors}) must divide the beam count ({n})")
        self.n_scan = self.cfg.scan_sectors
        self.size = self.n_scan + 3 + 2 + SLOT_SIZE * self.cfg.k
        self.low, self.high = self._bounds()
        self._cp = np.zeros(32)  # CP of every track and the slots' track indices, grown on demand
        self._idx = np.zeros(32, np.int64)
        self._buf = np.zeros(self.size)  # the float64 observation, refilled by every build
        # the scales of the goal distance and of the velocity, as the kernel reads them
        self._scales = np.array(
            [self.cfg.goal_distance_scale_m, self.robot.max_v_mps, self.robot.max_w_radps], dtype=np.float64
        )
        # the kernel's scalar arguments, read once (the configurations are frozen)
        self._kernel_consts = (
            self.cfg.effective_alpha,
            self.robot.dt_s,
            self.cfg.k,
            self.cfg.cp == "none",
            self.cfg.obstacle_velocity_scale_mps,
        )

    def _bounds(self) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        lo = np.empty(self.size, np.float32)
        hi = np.empty(self.size, np.float32)
        s = self.n_scan
        lo[:s], hi[:s] = 0.0, 1.0
        lo[s : s + 5] = (0.0, -1.0, -1.0, 0.0, -1.0)
        hi[s : s + 5] = 1.0
        slots = np.tile(np.array([-SLOT_CLIP] * 4 + [0.0, 0.0], np.float32), self.cfg.k)
        lo[s + 5 :] = slots
        hi[s + 5 :] = np.tile(np.array([SLOT_CLIP] * 4 + [1.0, 1.0], np.float32), self.cfg.k)
        return lo, hi

    def _ranges(self, scan: Scan) -> FloatArray:
        ranges = scan.ranges_m
        if ranges.shape[0] != self.lidar.n_beams or scan.angle_min_rad != 0.0:
            ranges = resample_ranges(ranges, scan.angle_min_rad, scan.angle_increment_rad, self.lidar.n_beams)
        return np.ascontiguousarray(ranges, dtype=np.float64)

    def scan_part(self, scan: Scan) -> FloatArray:
        """The ``o_l`` slice: clipped, min-pooled ranges over ``l_max``."""
        out = np.empty(self.n_scan)
        _scan_into(out, self._ranges(scan), self.lidar.range_min_m, self.lidar.range_max_m, self.n_scan)
        return out

    def risk(self, ego: EgoState, tracks: TrackSet) -> tuple[FloatArray, FloatArray]:
        """CP and surface distance of every track (CP zero in ``cp="none"`` mode)."""
        lc = self.lidar
        cp, _, _, _, dist = cp_kernel(
            ego.pose.position,
            ego.velocity_world,
            tracks.positions_world,
            tracks.velocities_world,
            tracks.radii_m,
            ego.radius_m,
            self.cfg.effective_alpha,
            self.robot.dt_s,
            lc.range_min_m,
            lc.range_max_m,
        )
        if self.cfg.cp == "none":
            cp = np.zeros_like(cp)
        return cp, dist

    def build(
        self, scan: Scan, ego: EgoState, goal_world: FloatArray, tracks: TrackSet
    ) -> tuple[NDArray[np.float32], TopK]:
        p = ego.pose
        lc = self.lidar
        n = tracks.radii_m.shape[0]
        if n > self._cp.shape[0]:
            self._cp = np.zeros(2 * n)
            self._idx = np.zeros(2 * n, np.int64)
        out = np.empty(self.size, np.float32)
        alpha, dt, k, cp_none, vel_scale = self._kernel_consts
        # one compiled call for the scan part, CP, the ranking and the slots, writing into buffers: each
        # call into numba costs about a microsecond of argument checks and each array it returns another
        # two, more than the work itself at a few tracks (measured: benchmarks/bench_sim.py)
        m = _features_kernel(
            self._buf,
            out,
            self._idx,
            self._cp,
            self._ranges(scan),
            lc.range_min_m,
            lc.range_max_m,
            self.n_scan,
            p.x,
            p.y,
            p.theta,
            float(ego.v_mps),
            float(ego.w_radps),
            float(goal_world[0]),
            float(goal_world[1]),
            self._scales,
            tracks.positions_world,
            tracks.velocities_world,
            tracks.radii_m,
            ego.radius_m,
            alpha,
            dt,
            k,
            cp_none,
            vel_scale,
        )
        cp = self._cp[:n].copy()
        idx = self._idx[:m].copy()
        return out, TopK(idx, cp[idx], cp)


@numba.njit(cache=True)
def goal_features(
    x: float, y: float, theta: float, goal_x: float, goal_y: float, scale: float
) -> tuple[float, float, float]:
    """``o_g`` for the robot at ``(x, y, theta)`` and a goal at ``(goal_x, goal_y)``: the distance over
    ``scale`` (clipped at 1), the sine and cosine of the goal's bearing in the robot's frame."""
    dx = goal_x - x
    dy = goal_y - y
    c = math.cos(theta)
    sn = math.sin(theta)
    bearing = math.atan2(-sn * dx + c * dy, c * dx + sn * dy)
    return min(1.0, math.hypot(dx, dy) / scale), math.sin(bearing), math.cos(bearing)


@numba.njit(cache=True)
def _features_kernel(
    buf: FloatArray,
    out: NDArray[np.float32],
    idx_out: NDArray[np.int64],
    cp_out: FloatArray,
    ranges: FloatArray,
    l_min: float,
    l_max: float,
    sectors: int,
    x: float,
    y: float,
    theta: float,
    v: float,
    w: float,
    goal_x: float,
    goal_y: float,
    scales: FloatArray,
    positions: FloatArray,
    velocities: FloatArray,
    radii: FloatArray,
    robot_radius: float,
    alpha: float,
    dt: float,
    k: int,
    cp_none: bool,
    vel_scale: float,
) -> int:
    """The whole observation into ``buf`` (zeroed first), then as float32 into ``out``: ``o_l``, the goal
    (distance over ``scales[0]``, bearing as sin and cos), the velocity (over ``scales[1:3]``, the
    robot's limits) and ``o_co``; every track's CP (zeros with ``cp_none``) into ``cp_out`` and the
    slots' track indices into ``idx_out``. Returns the number of filled slots."""
    buf[:] = 0.0
    _scan_into(buf, ranges, l_min, l_max, sectors)
    buf[sectors], buf[sectors + 1], buf[sectors + 2] = goal_features(x, y, theta, goal_x, goal_y, scales[0])
    buf[sectors + 3] = min(1.0, max(0.0, v / scales[1]))
    buf[sectors + 4] = min(1.0, max(-1.0, w / scales[2]))
    vx = v * math.cos(theta)
    vy = v * math.sin(theta)
    n = positions.shape[0]
    robot_pos = np.empty(2)
    robot_pos[0] = x
    robot_pos[1] = y
    robot_vel = np.empty(2)
    robot_vel[0] = vx
    robot_vel[1] = vy
    cp, _, _, _, dist = cp_kernel(
        robot_pos, robot_vel, positions, velocities, radii, robot_radius, alpha, dt, l_min, l_max
    )
    if cp_none:
        cp[:] = 0.0
    cp_out[:n] = cp
    m = 0
    if n > 0 and k > 0:
        idx = rank_kernel(cp, dist, k, cp_none)
        m = idx.shape[0]
        idx_out[:m] = idx
        _slots_into(
            buf, sectors + 5, idx, positions, velocities, cp, x, y, theta, vx, vy, l_max, vel_scale, SLOT_CLIP
        )
    for i in range(buf.shape[0]):
        out[i] = buf[i]
    return m


def observe(
    perception: Perception, builder: ObservationBuilder, scan: Scan, ego: EgoState, goal_world: FloatArray
) -> tuple[NDArray[np.float32], TrackSet, TopK]:
    """One control step's observation: the scan through perception, then risk, top-K and scaling.

    The env and the ROS node both call this, so the same scan and odometry give the same observation.
    """
    tracks = perception.update(scan, ego)
    obs, topk = builder.build(scan, ego, goal_world, tracks)
    return obs, tracks, topk
