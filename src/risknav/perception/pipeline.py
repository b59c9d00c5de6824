"""The scan-to-tracks pipeline: segmentation (robot frame) then tracking (world frame)."""

from __future__ import annotations

import math

import numpy as np

from risknav.geometry import robot_to_world
from risknav.perception.config import PerceptionConfig
from risknav.perception.segmentation import Detections, segment_scan
from risknav.perception.tracking import MultiObstacleTracker
from risknav.types import EgoState, Scan, TrackSet


class LidarPerception:
    """Obstacles from the laser scan alone (SPEC 4): the default perception of the env and the ROS node.

    One :meth:`update` per control step (``dt_s`` apart) turns a raw robot-frame scan and the robot's
    world-frame odometry into confirmed obstacle tracks: world-frame centres (m), Kalman velocities (m/s)
    and the nominal radius. Walls never become tracks.
    """

    def __init__(self, config: PerceptionConfig | None = None, dt_s: float = 0.15) -> None:
        self.config = config if config is not None else PerceptionConfig()
        self.tracker = MultiObstacleTracker(self.config, dt_s)
        self.last_detections: Detections = Detections.empty()

    @property
    def dt_s(self) -> float:
        return self.tracker.dt_s

    def reset(self) -> None:
        """Drop all tracks (a new episode)."""
        self.tracker.reset()
        self.last_detections = Detections.empty()

    def update(self, scan: Scan, ego: EgoState) -> TrackSet:
        """Process one scan taken at the robot's pose ``ego.pose``; return the confirmed tracks (world).

        A pose that is not finite skips the measurement (the tracks are only predicted), so bad odometry
        neither crashes nor corrupts the tracks.
        """
        pose = ego.pose
        x, y, theta = float(pose.x), float(pose.y), float(pose.theta)
        self.last_detections = detections = segment_scan(scan, self.config)
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(theta)):
            self.tracker.predict()
            return self.tracker.track_set()
        centres_world = robot_to_world(detections.centres_robot, x, y, theta)
        self.tracker.step(np.asarray(centres_world, dtype=np.float64))
        return self.tracker.track_set()
