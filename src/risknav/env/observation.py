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

import numba
import numpy as np
from numpy.typing import NDArray

from risknav.config import LidarConfig, ObservationConfig, RobotConfig
from risknav.risk.probability import cp_kernel
from risknav.risk.topk import nearest_k_indices, top_k_indices
from risknav.types import EgoState, FloatArray, Scan, TrackSet

SLOT_SIZE = 6
SLOT_CLIP = 1.5


@dataclass(frozen=True)
class TopK:
    """Which tracks fill the K slots (indices into the ``TrackSet``) and their risk, for rendering."""

    indices: NDArray[np.intp]
    cp: FloatArray
    all_cp: FloatArray


@numba.njit(cache=True)
def _clean(ranges: FloatArray, lo: float, hi: float) -> FloatArray:
    out = np.empty(ranges.shape[0])
    for i in range(ranges.shape[0]):
        r = ranges[i]
        if not (r > 0.0) or not math.isfinite(r):  # NaN, inf, zero, negative: no usable return
            r = hi
        out[i] = min(hi, max(lo, r))
    return out


def clean_ranges(ranges_m: FloatArray, range_min_m: float, range_max_m: float) -> FloatArray:
    """ROS ranges to finite values in ``[range_min, range_max]``: ``inf``, NaN, zero and negative
    readings (no return or invalid) read as ``range_max``."""
    return np.asarray(_clean(np.ascontiguousarray(ranges_m, dtype=np.float64), range_min_m, range_max_m))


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

    def scan_part(self, scan: Scan) -> FloatArray:
        ranges = scan.ranges_m
        if ranges.shape[0] != self.lidar.n_beams or scan.angle_min_rad != 0.0:
            ranges = resample_ranges(ranges, scan.angle_min_rad, scan.angle_increment_rad, self.lidar.n_beams)
        r = clean_ranges(ranges, self.lidar.range_min_m, self.lidar.range_max_m) / self.lidar.range_max_m
        if self.n_scan != r.shape[0]:
            r = r.reshape(self.n_scan, -1).min(axis=1)
        return r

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
        out = np.zeros(self.size, np.float32)
        s = self.n_scan
        out[:s] = self.scan_part(scan)
        p = ego.pose
        dx, dy = goal_world[0] - p.x, goal_world[1] - p.y
        c, sn = math.cos(p.theta), math.sin(p.theta)
        gx, gy = c * dx + sn * dy, -sn * dx + c * dy
        bearing = math.atan2(gy, gx)
        out[s] = min(1.0, math.hypot(dx, dy) / self.cfg.goal_distance_scale_m)
        out[s + 1] = math.sin(bearing)
        out[s + 2] = math.cos(bearing)
        out[s + 3] = min(1.0, max(0.0, ego.v_mps / self.robot.max_v_mps))
        out[s + 4] = min(1.0, max(-1.0, ego.w_radps / self.robot.max_w_radps))
        k = self.cfg.k
        if len(tracks) == 0:
            return out, TopK(np.zeros(0, np.intp), np.zeros(0), np.zeros(0))
        cp, dist = self.risk(ego, tracks)
        if k == 0:
            return out, TopK(np.zeros(0, np.intp), np.zeros(0), cp)
        idx = nearest_k_indices(dist, k) if self.cfg.cp == "none" else top_k_indices(cp, dist, k)
        rel = tracks.positions_world[idx] - p.position
        relv = tracks.velocities_world[idx] - ego.velocity_world
        m = idx.shape[0]
        slots = np.empty((m, SLOT_SIZE))
        slots[:, 0] = (c * rel[:, 0] + sn * rel[:, 1]) / self.lidar.range_max_m
        slots[:, 1] = (-sn * rel[:, 0] + c * rel[:, 1]) / self.lidar.range_max_m
        vs = self.cfg.obstacle_velocity_scale_mps
        slots[:, 2] = (c * relv[:, 0] + sn * relv[:, 1]) / vs
        slots[:, 3] = (-sn * relv[:, 0] + c * relv[:, 1]) / vs
        slots[:, 4] = cp[idx]
        slots[:, 5] = 1.0
        np.clip(slots[:, :4], -SLOT_CLIP, SLOT_CLIP, out=slots[:, :4])
        np.nan_to_num(slots, copy=False, nan=0.0, posinf=SLOT_CLIP, neginf=-SLOT_CLIP)
        out[s + 5 : s + 5 + SLOT_SIZE * m] = slots.ravel()
        return out, TopK(idx, cp[idx], cp)
