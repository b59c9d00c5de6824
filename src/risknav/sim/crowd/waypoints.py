"""Where each goal-seeking pedestrian is heading: its waypoints and what it does at the last one.

Shared by the reactive models (social force, ORCA): they turn the current waypoint into a preferred
velocity and then avoid others on top of it. ``on_arrival`` (SPEC 3.6): ``stop`` stands still at the last
waypoint, ``loop`` starts over at the first, ``respawn`` reappears at the start position (once the start
is clear of the robot and of other discs) and walks the waypoints again.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from risknav.types import FloatArray

ON_ARRIVAL = ("stop", "loop", "respawn")
STOP, LOOP, RESPAWN = 0, 1, 2
RESPAWN_GAP_M = 0.05
"""A respawning pedestrian waits until its start is this clear (edge to edge) of every other disc."""
RESPAWN_ROBOT_GAP_M = 1.0
"""... and this clear of the robot: a person entering the scene does not appear within a step of it,
walking into it, where no robot could have avoided them (docs/crowds.md, "Respawning")."""


@numba.njit(cache=True)
def _advance(
    points: FloatArray,
    count: NDArray[np.int64],
    on_arrival: NDArray[np.int64],
    tolerance: FloatArray,
    current: NDArray[np.int64],
    stopped: NDArray[np.bool_],
    waiting: NDArray[np.bool_],
    positions: FloatArray,
) -> None:
    for i in range(count.shape[0]):
        if stopped[i] or waiting[i]:
            continue
        c = current[i]
        dx = positions[i, 0] - points[i, c, 0]
        dy = positions[i, 1] - points[i, c, 1]
        if dx * dx + dy * dy >= tolerance[i, c] * tolerance[i, c]:
            continue
        if c + 1 < count[i]:
            current[i] = c + 1
        elif on_arrival[i] == LOOP:
            current[i] = 0
        elif on_arrival[i] == RESPAWN:
            waiting[i] = True
        else:
            stopped[i] = True


@numba.njit(cache=True)
def _preferred(
    points: FloatArray,
    count: NDArray[np.int64],
    on_arrival: NDArray[np.int64],
    current: NDArray[np.int64],
    stopped: NDArray[np.bool_],
    waiting: NDArray[np.bool_],
    positions: FloatArray,
    speed_mps: FloatArray,
    dt_s: float,
) -> FloatArray:
    out = np.zeros((count.shape[0], 2))
    for i in range(count.shape[0]):
        if stopped[i] or waiting[i]:
            continue
        c = current[i]
        dx = points[i, c, 0] - positions[i, 0]
        dy = points[i, c, 1] - positions[i, 1]
        dist = math.sqrt(dx * dx + dy * dy)
        if dist <= 1e-9:
            continue
        speed = speed_mps[i]
        if c + 1 >= count[i] and on_arrival[i] == STOP:
            speed = min(speed, dist / max(dt_s, 1e-9))
        out[i, 0] = dx * speed / dist
        out[i, 1] = dy * speed / dist
    return out


class WaypointPlan:
    """Waypoints of ``n`` pedestrians, padded to one array ``(n, W, 2)``; all updates vectorised.

    ``waypoints[i]`` is an ``(W_i, 2)`` array (``W_i >= 1``), ``on_arrival[i]`` an index into
    :data:`ON_ARRIVAL`, ``tolerance_m[i]`` how near counts as reached: one number per pedestrian, or
    (``(W_i,)`` each, a list) one per waypoint, as for the corners of a way round a wall.
    """

    def __init__(
        self,
        waypoints: list[FloatArray],
        on_arrival: NDArray[np.int64],
        tolerance_m: FloatArray | list[FloatArray],
    ) -> None:
        n = len(waypoints)
        width = max((len(w) for w in waypoints), default=1)
        self.points = np.zeros((n, width, 2))
        self.count = np.zeros(n, dtype=np.int64)
        for i, w in enumerate(waypoints):
            w = np.asarray(w, dtype=np.float64).reshape(-1, 2)
            if len(w) == 0:
                raise ValueError("every pedestrian needs at least one waypoint")
            self.points[i, : len(w)] = w
            self.count[i] = len(w)
        self.on_arrival = np.asarray(on_arrival, dtype=np.int64).reshape(n)
        self.tolerance = np.zeros((n, width))  # per pedestrian and waypoint
        for i in range(n):
            self.tolerance[i, : self.count[i]] = np.asarray(tolerance_m[i], dtype=np.float64)
        self.current = np.zeros(n, dtype=np.int64)
        self.stopped = np.zeros(n, dtype=bool)
        self.waiting = np.zeros(n, dtype=bool)  # arrived, waiting for a clear start to respawn
        self.starts = np.zeros((n, 2))
        self._rows = np.arange(n)

    def __len__(self) -> int:
        return int(self.count.shape[0])

    def reset(self, starts: FloatArray) -> None:
        self.starts = np.array(starts, dtype=np.float64).reshape(-1, 2)
        self.current[:] = 0
        self.stopped[:] = False
        self.waiting[:] = False

    def targets(self) -> FloatArray:
        return self.points[self._rows, self.current]

    def advance(self, positions: FloatArray) -> None:
        """Move on to the next waypoint where the current one is reached (positions ``(n, 2)``)."""
        _advance(
            self.points,
            self.count,
            self.on_arrival,
            self.tolerance,
            self.current,
            self.stopped,
            self.waiting,
            np.ascontiguousarray(positions, dtype=np.float64),
        )

    def respawn(
        self,
        positions: FloatArray,
        radii: FloatArray,
        others: FloatArray,
        other_radii: FloatArray,
        robot: FloatArray | None = None,
        robot_radius_m: float = 0.0,
    ) -> NDArray[np.int64]:
        """Put waiting pedestrians back at their start where it is clear of ``others`` (discs) by
        ``RESPAWN_GAP_M`` and of the robot by ``RESPAWN_ROBOT_GAP_M``; writes ``positions`` in place and
        returns the rows that respawned."""
        if not self.waiting.any():
            return np.zeros(0, dtype=np.int64)
        rows = np.flatnonzero(self.waiting)
        done = []
        for i in rows:
            if robot is not None:
                near = math.dist(robot, self.starts[i]) - robot_radius_m - radii[i]
                if near <= RESPAWN_ROBOT_GAP_M:
                    continue
            gap = np.hypot(*(others - self.starts[i]).T) - other_radii - radii[i]
            if gap.size == 0 or gap.min() > RESPAWN_GAP_M:
                positions[i] = self.starts[i]
                self.current[i] = 0
                self.waiting[i] = False
                done.append(i)
        return np.asarray(done, dtype=np.int64)

    def preferred_velocity(self, positions: FloatArray, speed_mps: FloatArray, dt_s: float) -> FloatArray:
        """Straight toward the current waypoint at the desired speed (not overshooting a final stop);
        zero for pedestrians that stopped or wait to respawn."""
        result: FloatArray = _preferred(
            self.points,
            self.count,
            self.on_arrival,
            self.current,
            self.stopped,
            self.waiting,
            np.ascontiguousarray(positions, dtype=np.float64),
            np.ascontiguousarray(speed_mps, dtype=np.float64),
            float(dt_s),
        )
        return result
