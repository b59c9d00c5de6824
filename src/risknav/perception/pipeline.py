"""The scan-to-tracks pipeline: segmentation (robot frame), then tracking (world frame)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from risknav.perception.config import PerceptionConfig
from risknav.perception.segmentation import (
    Detections,
    RawDetections,
    detections_from_raw,
    kernel_params,
    segment_raw,
)
from risknav.perception.tracking import MultiObstacleTracker
from risknav.types import EgoState, FloatArray, Scan, TrackSet


class LidarPerception:
    """Obstacles from the laser scan alone (SPEC 4): the default perception of the env and the ROS node.

    One :meth:`update` per control step (``dt_s`` apart) turns a raw robot-frame scan and the robot's
    world-frame odometry into confirmed obstacle tracks: world-frame centres (m), Kalman velocities (m/s)
    and the nominal radius (m). Walls never become tracks.
    """

    def __init__(self, config: PerceptionConfig | None = None, dt_s: float = 0.15) -> None:
        self.config = config if config is not None else PerceptionConfig()
        self.tracker = MultiObstacleTracker(self.config, dt_s)
        self._params = kernel_params(self.config)
        self._raw: RawDetections | None = None
        self._n_beams = 0

    @property
    def dt_s(self) -> float:
        """Control period (s): the time between two :meth:`update` calls."""
        return self.tracker.dt_s

    @property
    def last_detections(self) -> Detections:
        """The detections (robot frame) of the last scan, with per-beam labels and wall lines."""
        if self._raw is None:
            return Detections.empty(self._n_beams)
        return detections_from_raw(*self._raw)

    def reset(self) -> None:
        """Drop all tracks (a new episode)."""
        self.tracker.reset()
        self._raw = None
        self._n_beams = 0

    def update(self, scan: Scan, ego: EgoState) -> TrackSet:
        """Process one scan taken at the robot's pose ``ego.pose``; return the confirmed tracks (world).

        A malformed scan counts as a scan without detections. A pose that is not finite skips the
        measurement (the tracks are only predicted), so bad odometry neither crashes nor corrupts tracks.
        """
        self._raw = raw = segment_raw(scan, self._params)
        shape = getattr(scan.ranges_m, "shape", (0,))
        self._n_beams = int(shape[0]) if len(shape) == 1 else 0
        try:
            pose = ego.pose
            x, y, theta = float(pose.x), float(pose.y), float(pose.theta)
        except (AttributeError, TypeError, ValueError):
            x = y = theta = math.nan
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(theta)):
            self.tracker.predict()
            return self.tracker.track_set()
        centres = raw[0] if raw is not None else np.zeros((0, 6))
        self.tracker.step(_to_world(centres, x, y, theta))
        return self.tracker.track_set()


@njit(cache=True)
def _to_world(det: FloatArray, x: float, y: float, theta: float) -> FloatArray:
    """Columns 0-1 of ``det`` (robot-frame centres) in the world frame, ``(K, 2)``."""
    c = math.cos(theta)
    s = math.sin(theta)
    out = np.empty((det.shape[0], 2))
    for k in range(det.shape[0]):
        out[k, 0] = x + c * det[k, 0] - s * det[k, 1]
        out[k, 1] = y + s * det[k, 0] + c * det[k, 1]
    return out
