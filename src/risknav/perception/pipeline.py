"""The scan-to-tracks pipeline: segmentation (robot frame), then tracking (world frame)."""

from __future__ import annotations

import math

from risknav.perception.config import PerceptionConfig
from risknav.perception.segmentation import Detections, SegmentBuffers, kernel_params, segment_into
from risknav.perception.tracking import MultiObstacleTracker
from risknav.types import EgoState, Scan, TrackSet


class LidarPerception:
    """Obstacles from the laser scan alone (SPEC 4): the default perception of the env and the ROS node.

    One :meth:`update` per control step (``dt_s`` apart) turns a raw robot-frame scan and the robot's
    world-frame odometry into confirmed obstacle tracks: world-frame centres (m), Kalman velocities (m/s)
    and radii (m): each track's smoothed estimate (``radius_mode="estimate"``, the default) or the nominal
    ``obstacle_radius_m`` (``"nominal"``). Walls never become tracks.
    """

    def __init__(self, config: PerceptionConfig | None = None, dt_s: float = 0.15) -> None:
        self.config = config if config is not None else PerceptionConfig()
        self.tracker = MultiObstacleTracker(self.config, dt_s)
        self._params = kernel_params(self.config)
        self._buffers = SegmentBuffers()
        self._counts: tuple[int, int] | None = None
        self._ranges: object = None  # the last scan's ranges, for the beam count of last_detections

    @property
    def dt_s(self) -> float:
        """Control period (s): the time between two :meth:`update` calls."""
        return self.tracker.dt_s

    @property
    def last_detections(self) -> Detections:
        """The detections (robot frame) of the last scan, with per-beam labels and wall lines."""
        if self._counts is None:
            shape = getattr(self._ranges, "shape", (0,))
            return Detections.empty(int(shape[0]) if len(shape) == 1 else 0)
        return self._buffers.detections(*self._counts)

    def reset(self) -> None:
        """Drop all tracks (a new episode)."""
        self.tracker.reset()
        self._counts = None
        self._ranges = None

    def update(self, scan: Scan, ego: EgoState) -> TrackSet:
        """Process one scan taken at the robot's pose ``ego.pose``; return the confirmed tracks (world).

        A malformed scan counts as a scan without detections. A pose that is not finite skips the
        measurement (the tracks are only predicted), so bad odometry neither crashes nor corrupts tracks.
        """
        self._counts = counts = segment_into(scan, self._params, self._buffers)
        self._ranges = scan.ranges_m
        try:
            pose = ego.pose
            x, y, theta = float(pose.x), float(pose.y), float(pose.theta)
        except (AttributeError, TypeError, ValueError):
            x = y = theta = math.nan
        if not math.isfinite(x + y + theta):  # a NaN or an inf in any of them (or a pose beyond 1e308 m)
            self.tracker.predict()
            return self.tracker.track_set()
        k = counts[0] if counts is not None else 0
        return self.tracker.step_robot_frame(self._buffers.det, k, x, y, theta, self.config.fit_noise_gain)
