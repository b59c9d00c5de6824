"""Scan-based obstacle perception (SPEC 4): segmentation, classification, centre fit and tracking.

Imports only :mod:`risknav.types` and :mod:`risknav.geometry` (never the simulator), so the ROS node
runs the very same code on a real robot.
"""

from risknav.perception.config import PerceptionConfig
from risknav.perception.pipeline import LidarPerception
from risknav.perception.segmentation import (
    BEAM_CLUTTER,
    BEAM_INVALID,
    BEAM_OBSTACLE,
    BEAM_WALL,
    Detections,
    segment_scan,
)
from risknav.perception.tracking import MultiObstacleTracker

__all__ = [
    "BEAM_CLUTTER",
    "BEAM_INVALID",
    "BEAM_OBSTACLE",
    "BEAM_WALL",
    "Detections",
    "LidarPerception",
    "MultiObstacleTracker",
    "PerceptionConfig",
    "segment_scan",
]
