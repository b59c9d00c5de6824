"""Scan segmentation and classification: raw ranges to obstacle-centre detections (SPEC 4, steps 1-4).

All geometry here is in the **robot frame** (x forward, y left, metres), the sensor at the origin.

1. Beams with a return inside ``[range_min, range_max]`` become points; ``inf``, ``nan``, ``0`` and
   negative ranges are no return.
2. Neighbouring points (up to ``max_gap_beams`` invalid beams apart) join one segment unless further apart
   than the Borges-Aldon adaptive break-point distance ``r sin(dphi) / sin(lambda - dphi) + 3 sigma``,
   which grows with range; a full 360 degree scan is merged across its seam.
3. A segment longer than a typical obstacle (``2 * obstacle_radius_m + max_chord_margin_m``) is cut at
   its *concave* corners as seen from the sensor (where an obstacle meets the wall behind it, between
   touching obstacles, in a room corner): points lying more than ``concave_depth_m`` behind the chord of
   their neighbours ``concave_window_m`` away. Each part is then classified. A part no longer than the
   largest obstacle's chord (``max_obstacle_chord_m``) is an obstacle candidate; a longer one is a wall
   when its total-least-squares line residual is small (any orientation), else clutter, or (up to twice
   that chord) two touching or overlapping discs.
4. ``radius_mode="estimate"`` (default): each candidate gets a free-radius circle fit (algebraic start,
   Gauss-Newton on centre and radius, weighted towards range noise); its radius, blended with the prior
   ``obstacle_radius_m`` by inverse variance and clipped to ``[min_radius_m, max_radius_m]``, is the
   detection's radius, and the centre is the known-radius fit at that radius. A candidate that two free
   circles explain much better than one (an F-test) becomes two detections. ``"nominal"``: the known
   radius ``obstacle_radius_m`` for every fit (the two-disc split then tries every split point). Either
   way a candidate is an obstacle when its circle explains it (small residual, and at least as well as a
   line does: a straight fragment of a wall does not pass) and its centre does not lie on or behind a wall
   found in the same scan; the centre is the disc's, not its surface.

The compiled kernel lives in :mod:`risknav.perception.kernel`; a scan costs a few to a few tens of
microseconds. Use :class:`~risknav.perception.LidarPerception` (which reuses its work arrays) in loops.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from risknav.perception.config import PerceptionConfig
from risknav.perception.kernel import (
    BEAM_CLUTTER,
    BEAM_INVALID,
    BEAM_OBSTACLE,
    BEAM_WALL,
    DET_COLUMNS,
    segment_kernel,
)
from risknav.types import FloatArray, Scan


@dataclass(frozen=True, slots=True)
class Detections:
    """Obstacles found in one scan, robot frame (m), row-aligned over ``K`` detections.

    ``centres_robot (K, 2)``: estimated obstacle centres; ``first_beam, last_beam (K,)``: the beam indices
    bounding each detection (``first > last`` when it straddles the 0/360 seam); ``n_points (K,)``: beams
    used; ``fit_rms_m (K,)``: RMS residual of the circle fit (at ``radii_m``). ``radii_m (K,)``: the radius
    the centre was fitted with (``"estimate"`` mode: the free fit blended with the prior and clipped to
    the bounds; ``"nominal"``: ``obstacle_radius_m``); ``fit_radii_m, fit_radius_std_m (K,)``: the free
    fit's own radius and its standard deviation (``inf`` when the points do not tell the radius, and in
    ``"nominal"`` mode). ``beam_labels (n_beams,)`` holds one of
    ``BEAM_INVALID, BEAM_CLUTTER, BEAM_WALL, BEAM_OBSTACLE`` per beam and ``walls_robot (W, 2, 2)`` the end
    points of the wall lines found.
    """

    centres_robot: FloatArray
    first_beam: NDArray[np.int64]
    last_beam: NDArray[np.int64]
    n_points: NDArray[np.int64]
    fit_rms_m: FloatArray
    radii_m: FloatArray
    fit_radii_m: FloatArray
    fit_radius_std_m: FloatArray
    beam_labels: NDArray[np.int8]
    walls_robot: FloatArray

    def __len__(self) -> int:
        return int(self.centres_robot.shape[0])

    @staticmethod
    def empty(n_beams: int = 0) -> Detections:
        """No detection; every beam labelled ``BEAM_INVALID``."""
        return Detections(
            centres_robot=np.zeros((0, 2)),
            first_beam=np.zeros(0, dtype=np.int64),
            last_beam=np.zeros(0, dtype=np.int64),
            n_points=np.zeros(0, dtype=np.int64),
            fit_rms_m=np.zeros(0),
            radii_m=np.zeros(0),
            fit_radii_m=np.zeros(0),
            fit_radius_std_m=np.zeros(0),
            beam_labels=np.full(max(n_beams, 0), BEAM_INVALID, dtype=np.int8),
            walls_robot=np.zeros((0, 2, 2)),
        )


def segment_scan(scan: Scan, config: PerceptionConfig | None = None) -> Detections:
    """Detect obstacles in ``scan`` (robot frame). Never raises on bad ranges or a malformed scan.

    A scan whose ranges are not a 1-D numeric array, or whose angle or range limits are not finite,
    yields no detection.
    """
    buffers = SegmentBuffers()
    counts = segment_into(scan, kernel_params(config if config is not None else PerceptionConfig()), buffers)
    if counts is None:
        n = scan.ranges_m.shape[0] if isinstance(scan.ranges_m, np.ndarray) and scan.ranges_m.ndim == 1 else 0
        return Detections.empty(n)
    return buffers.detections(*counts)


def kernel_params(cfg: PerceptionConfig) -> FloatArray:
    """The segmentation constants of ``cfg`` packed for the compiled kernel (compute once, reuse)."""
    estimate = cfg.estimates_radius
    return np.array(
        [
            cfg.prior_radius_m,
            cfg.breakpoint_lambda_rad,
            cfg.range_noise_std_m,
            cfg.max_gap_beams,
            cfg.min_points,
            cfg.concave_window_m,
            cfg.concave_depth_m,
            cfg.max_obstacle_chord_m,
            cfg.wall_max_rms_m,
            cfg.circle_max_rms_m,
            cfg.curvature_ratio,
            cfg.wall_clearance_fraction,
            cfg.wall_end_margin_m,
            1.0 if estimate else 0.0,
            cfg.min_radius_m,
            cfg.max_radius_m,
            cfg.radius_prior_std_m**2,
            # segments longer than a typical (prior or nominal) obstacle are cut at concave corners
            2.0 * cfg.prior_radius_m + cfg.max_chord_margin_m,
            2.0 * cfg.prior_radius_m + cfg.max_chord_margin_m,
            cfg.split_f_min,
            max(cfg.split_min_points, cfg.min_points),
        ],
        dtype=np.float64,
    )


class SegmentBuffers:
    """Reusable output arrays of the compiled kernel (one set per perception instance, grown on demand).

    ``det`` rows hold ``cx, cy, first_beam, last_beam, n_points, fit_rms, radius, fit_radius,
    fit_radius_var, gx, gy`` (robot frame, m; see :data:`~risknav.perception.kernel.DET_COLUMNS`),
    ``labels`` one label per beam, ``walls`` rows ``x0, y0, x1, y1`` (robot frame, m).
    """

    def __init__(self) -> None:
        self.n_beams = 0
        self.det = np.zeros((0, DET_COLUMNS))
        self.labels = np.zeros(0, dtype=np.int8)
        self.walls = np.zeros((0, 4))
        self._angles = (0.0, 0.0)
        self.cos = np.zeros(0)
        self.sin = np.zeros(0)
        self.checked: tuple[float, float, float, float] | None = None  # the last scan geometry that passed

    def fit(self, n_beams: int, angle_min: float, angle_inc: float) -> None:
        """Make room for a scan of ``n_beams`` beams; tabulate the beam directions."""
        if n_beams != self.n_beams:
            self.n_beams = n_beams
            self.det = np.zeros((n_beams, DET_COLUMNS))
            self.labels = np.zeros(n_beams, dtype=np.int8)
            self.walls = np.zeros((n_beams, 4))
            self._angles = (math.nan, math.nan)
        if (angle_min, angle_inc) != self._angles:
            self._angles = (angle_min, angle_inc)
            angles = angle_min + angle_inc * np.arange(n_beams, dtype=np.float64)
            self.cos = np.cos(angles)
            self.sin = np.sin(angles)

    def detections(self, n_det: int, n_walls: int) -> Detections:
        """A :class:`Detections` record (fresh copies) of the first ``n_det`` rows and ``n_walls`` walls."""
        det = self.det[:n_det]
        return Detections(
            centres_robot=det[:, 0:2].copy(),
            first_beam=det[:, 2].astype(np.int64),
            last_beam=det[:, 3].astype(np.int64),
            n_points=det[:, 4].astype(np.int64),
            fit_rms_m=det[:, 5].copy(),
            radii_m=det[:, 6].copy(),
            fit_radii_m=det[:, 7].copy(),
            fit_radius_std_m=np.sqrt(det[:, 8]),
            beam_labels=self.labels.copy(),
            walls_robot=self.walls[:n_walls].reshape(-1, 2, 2).copy(),
        )


def segment_into(scan: Scan, params: FloatArray, buffers: SegmentBuffers) -> tuple[int, int] | None:
    """Run the kernel on ``scan`` with packed ``params``, writing into ``buffers``.

    Returns ``(n_detections, n_walls)``, or ``None`` for a malformed scan (no detection).
    """
    ranges = scan.ranges_m
    key = (scan.angle_min_rad, scan.angle_increment_rad, scan.range_min_m, scan.range_max_m)
    try:
        same = key == buffers.checked
    except (TypeError, ValueError):  # array-valued fields: not a geometry seen before
        same = False
    if (
        same
        and type(ranges) is np.ndarray
        and ranges.dtype == np.float64
        and ranges.ndim == 1
        and ranges.shape[0] == buffers.n_beams
        and ranges.flags.c_contiguous
    ):  # the same scan geometry as last time, already checked: straight to the kernel
        return segment_kernel(  # type: ignore[no-any-return]
            ranges,
            buffers.cos,
            buffers.sin,
            key[1],
            max(key[2], 1e-6),
            key[3],
            params,
            buffers.det,
            buffers.labels,
            buffers.walls,
        )
    if not (isinstance(ranges, np.ndarray) and ranges.dtype == np.float64 and ranges.flags.c_contiguous):
        try:
            ranges = np.ascontiguousarray(ranges, dtype=np.float64)
        except (TypeError, ValueError):
            return None
    if ranges.ndim != 1 or ranges.shape[0] == 0:
        return None
    try:
        angle_min = float(scan.angle_min_rad)
        angle_inc = float(scan.angle_increment_rad)
        range_min = float(scan.range_min_m)
        range_max = float(scan.range_max_m)
    except (TypeError, ValueError):
        return None
    if not (
        math.isfinite(angle_min)
        and math.isfinite(angle_inc)
        and abs(angle_inc) > 1e-9
        and math.isfinite(range_max)
        and math.isfinite(range_min)
        and range_max > max(range_min, 0.0)
    ):
        return None
    buffers.fit(ranges.shape[0], angle_min, angle_inc)
    # remembered only as plain floats: NaN never equals itself and other types never take the fast path
    buffers.checked = (
        (angle_min, angle_inc, range_min, range_max) if all(type(v) is float for v in key) else None
    )
    return segment_kernel(  # type: ignore[no-any-return]
        ranges,
        buffers.cos,
        buffers.sin,
        angle_inc,
        max(range_min, 1e-6),
        range_max,
        params,
        buffers.det,
        buffers.labels,
        buffers.walls,
    )


__all__ = [
    "BEAM_CLUTTER",
    "BEAM_INVALID",
    "BEAM_OBSTACLE",
    "BEAM_WALL",
    "Detections",
    "SegmentBuffers",
    "kernel_params",
    "segment_into",
    "segment_scan",
]
