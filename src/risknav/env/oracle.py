"""Ground-truth perception, an ablation and upper bound for the scan-based pipeline.

It reports the true centre and velocity of every obstacle whose surface lies within the laser's range
(what the scan could see, but without occlusion, noise or tracking lag).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from risknav.sim.world import World
from risknav.types import EgoState, FloatArray, Scan, TrackSet


@numba.njit(cache=True)
def _within(pos: FloatArray, radii: FloatArray, x: float, y: float, range_m: float) -> NDArray[np.int64]:
    keep = np.empty(pos.shape[0], dtype=np.int64)
    n = 0
    for i in range(pos.shape[0]):
        d = math.sqrt((pos[i, 0] - x) ** 2 + (pos[i, 1] - y) ** 2) - radii[i]
        if d < range_m:
            keep[n] = i
            n += 1
    return keep[:n]


class OraclePerception:
    def __init__(self, world: World, range_m: float) -> None:
        self.world = world
        self.range_m = range_m
        self._ids = np.zeros(0, dtype=np.int64)

    def reset(self) -> None:
        self._ids = np.arange(self.world.obstacle_positions.shape[0], dtype=np.int64)

    def update(self, scan: Scan, ego: EgoState) -> TrackSet:
        w = self.world
        keep = _within(w.obstacle_positions, w.obstacle_radii, ego.pose.x, ego.pose.y, self.range_m)
        return TrackSet(
            ids=self._ids[keep],
            positions_world=w.obstacle_positions[keep],
            velocities_world=w.obstacle_velocities[keep],
            radii_m=w.obstacle_radii[keep],
        )
