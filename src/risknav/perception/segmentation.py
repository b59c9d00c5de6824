"""Scan segmentation and classification: raw ranges to obstacle-centre detections (SPEC 4, steps 1-4).

All geometry here is in the **robot frame** (x forward, y left, metres), the sensor at the origin.

1. Beams with a return inside ``[range_min, range_max]`` become points; ``inf``, ``nan``, ``0`` and
   negative ranges are no return.
2. Neighbouring points (up to ``max_gap_beams`` invalid beams apart) join one segment unless further apart
   than the Borges-Aldon adaptive break-point distance ``r sin(dphi) / sin(lambda - dphi) + 3 sigma``,
   which grows with range; a full 360 degree scan is merged across its seam.
3. A segment longer than any obstacle is cut at its *concave* corners as seen from the sensor (where an
   obstacle meets the wall behind it, between touching obstacles, in a room corner): points lying more
   than ``concave_depth_m`` behind the chord of their neighbours ``concave_window_m`` away. Each part is
   then classified. A short part (chord up to ``2 r + margin``) is an obstacle candidate. A part up to
   twice that long that splits into two disc-shaped halves gives two candidates (overlapping or touching
   discs without a visible corner). A longer part is a wall when its total-least-squares line residual is
   small (any orientation), else clutter. A candidate is an obstacle when a disc of the nominal radius
   explains it (small residual, and at least as well as a line does: a straight fragment of a wall does
   not pass) and its centre does not lie on or behind a wall found in the same scan.
4. An obstacle's centre is the known-radius circle fit (Gauss-Newton) of its points, not its surface.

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
    segment_kernel,
)
from risknav.types import FloatArray, Scan


@dataclass(frozen=True, slots=True)
class Detections:
    """Obstacles found in one scan, robot frame (m), row-aligned over ``K`` detections.

    ``centres_robot (K, 2)``: estimated obstacle centres; ``first_beam, last_beam (K,)``: the beam indices
    bounding each detection (``first > last`` when it straddles the 0/360 seam); ``n_points (K,)``: beams
    used; ``fit_rms_m (K,)``: RMS residual of the circle fit. ``beam_labels (n_beams,)`` holds one of
    ``BEAM_INVALID, BEAM_CLUTTER, BEAM_WALL, BEAM_OBSTACLE`` per beam and ``walls_robot (W, 2, 2)`` the end
    points of the wall lines found.
    """

    centres_robot: FloatArray
    first_beam: NDArray[np.int64]
    last_beam: NDArray[np.int64]
    n_points: NDArray[np.int64]
    fit_rms_m: FloatArray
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
    return np.array(
        [
            cfg.obstacle_radius_m,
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
        ],
        dtype=np.float64,
    )


class SegmentBuffers:
    """Reusable output arrays of the compiled kernel (one set per perception instance, grown on demand).

    ``det`` rows hold ``cx, cy, first_beam, last_beam, n_points, fit_rms`` (robot frame, m), ``labels``
    one label per beam, ``walls`` rows ``x0, y0, x1, y1`` (robot frame, m).
    """

    def __init__(self) -> None:
        self.n_beams = 0
        self.det = np.zeros((0, 6))
        self.labels = np.zeros(0, dtype=np.int8)
        self.walls = np.zeros((0, 4))
        self._angles = (0.0, 0.0)
        self.cos = np.zeros(0)
        self.sin = np.zeros(0)

    def fit(self, n_beams: int, angle_min: float, angle_inc: float) -> None:
        """Make room for a scan of ``n_beams`` beams; tabulate the beam directions."""
        if n_beams != self.n_beams:
            self.n_beams = n_beams
            self.det = np.zeros((n_beams, 6))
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
            beam_labels=self.labels.copy(),
            walls_robot=self.walls[:n_walls].reshape(-1, 2, 2).copy(),
        )


def segment_into(scan: Scan, params: FloatArray, buffers: SegmentBuffers) -> tuple[int, int] | None:
    """Run the kernel on ``scan`` with packed ``params``, writing into ``buffers``.

    Returns ``(n_detections, n_walls)``, or ``None`` for a malformed scan (no detection).
    """
    ranges = scan.ranges_m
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
