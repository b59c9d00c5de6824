"""Walkers go round walls: a goal-directed pedestrian's legs bent round the walls it cannot walk through.

The social-force and ORCA models steer towards their next waypoint and avoid walls only locally, so a
walker whose goal lies behind a wall (drawn at random in a room split by walls, or in a generated room's
other half) would press against that wall for the rest of the episode, where a person walks through the
door. Before an episode, each leg of a reactive walker's route (from its start to its first waypoint, between
waypoints, and back to the start for a loop) along which the walker would touch a wall is replaced by the
shortest way round: a visibility graph over points the walker's radius plus ``CORNER_M`` beyond each wall
end (eight around each, those clear of every wall), edges the segments that keep its radius plus
``CLEARANCE_M`` off every wall. A corner counts as passed within as much of it (its radius plus
``CORNER_M``), so walkers round a wall end in a band instead of queueing for one point. A leg with no way
round (a gap narrower than the walker) is kept straight, as before.
Nothing is drawn at random, and a leg in sight is left as it is, so open rooms are unchanged to the bit.
"""

from __future__ import annotations

import math
from collections import OrderedDict

import numba
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from risknav.sim.collision import segment_walls_distance2
from risknav.types import FloatArray

CLEARANCE_M = 0.05  # the way round keeps the walker's radius plus this off every wall ...
CORNER_M = 0.12  # ... through points the walker's radius plus this beyond wall ends


@numba.njit(cache=True)
def _clear(ax: float, ay: float, bx: float, by: float, walls: FloatArray, clear: float) -> bool:
    """Whether the segment ``a``-``b`` keeps ``clear`` off every wall segment ``(M, 4)``."""
    return math.sqrt(segment_walls_distance2(ax, ay, bx, by, walls, clear * clear)) >= clear


@numba.njit(cache=True)
def _visibility(points: FloatArray, walls: FloatArray, clear: float) -> FloatArray:
    """``(n, n)`` lengths of the segments between ``points`` that keep ``clear`` off every wall, else 0."""
    n = points.shape[0]
    out = np.zeros((n, n))
    for i in range(n):
        for k in range(i + 1, n):
            if _clear(points[i, 0], points[i, 1], points[k, 0], points[k, 1], walls, clear):
                d = math.hypot(points[k, 0] - points[i, 0], points[k, 1] - points[i, 1])
                out[i, k] = out[k, i] = max(d, 1e-9)
    return out


@numba.njit(cache=True)
def _reach(p: FloatArray, points: FloatArray, walls: FloatArray, clear: float) -> FloatArray:
    """``(n,)`` lengths of the segments from ``p`` to each of ``points`` that keep ``clear`` off every
    wall, else 0."""
    out = np.zeros(points.shape[0])
    for k in range(points.shape[0]):
        if _clear(p[0], p[1], points[k, 0], points[k, 1], walls, clear):
            out[k] = max(math.hypot(points[k, 0] - p[0], points[k, 1] - p[1]), 1e-9)
    return out


class Detours:
    """The ways round one episode's ``walls`` ``(M, 4)`` (the arena's sides among them), for walkers of any
    radius: the graph of corner points is built once per radius and reused for every leg."""

    def __init__(self, walls: FloatArray) -> None:
        self.walls = np.ascontiguousarray(np.asarray(walls, dtype=np.float64).reshape(-1, 4))
        self._corners: dict[float, tuple[FloatArray, FloatArray]] = {}

    def in_sight(self, a: FloatArray, b: FloatArray, radius_m: float) -> bool:
        """Whether a walker of ``radius_m`` can walk straight from ``a`` to ``b`` without touching a wall."""
        return bool(_clear(float(a[0]), float(a[1]), float(b[0]), float(b[1]), self.walls, radius_m))

    def _graph(self, radius_m: float) -> tuple[FloatArray, FloatArray]:
        """The corner points for walkers of ``radius_m`` and the lengths of the edges between them."""
        key = round(float(radius_m), 6)
        if key not in self._corners:
            clear = radius_m + CLEARANCE_M
            reach = radius_m + CORNER_M
            ends = np.vstack([self.walls[:, :2], self.walls[:, 2:]])
            ends = np.unique(np.round(ends, 9), axis=0)
            angles = np.arange(8) * (math.pi / 4)
            ring = reach * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
            cand = (ends[:, None, :] + ring[None, :, :]).reshape(-1, 2)
            keep = np.array(
                [_clear(float(x), float(y), float(x), float(y), self.walls, clear) for x, y in cand],
                dtype=bool,
            )
            corners = np.ascontiguousarray(cand[keep]) if cand.shape[0] else np.zeros((0, 2))
            self._corners[key] = (corners, _visibility(corners, self.walls, clear))
        return self._corners[key]

    def way(self, a: FloatArray, b: FloatArray, radius_m: float) -> list[FloatArray] | None:
        """The corner points to pass, in order, on the shortest way round from ``a`` to ``b`` (empty if
        ``b`` is in sight), or None when there is no way round for a walker of ``radius_m``."""
        a = np.asarray(a, dtype=np.float64)
        b = np.asarray(b, dtype=np.float64)
        if self.in_sight(a, b, radius_m):
            return []
        corners, edges = self._graph(radius_m)
        n = corners.shape[0]
        if n == 0:
            return None
        points = np.ascontiguousarray(np.vstack([corners, a[None, :], b[None, :]]))
        full = np.zeros((n + 2, n + 2))
        full[:n, :n] = edges
        clear = radius_m + CLEARANCE_M
        for end in (n, n + 1):  # the leg's two ends, joined to every corner in sight
            full[end, :n] = full[:n, end] = _reach(points[end], corners, self.walls, clear)
        rows, cols = np.nonzero(full)
        graph = coo_matrix((full[rows, cols], (rows, cols)), shape=full.shape).tocsr()
        dist, pred = dijkstra(graph, directed=False, indices=n, return_predecessors=True)
        if not np.isfinite(dist[n + 1]):
            return None
        path = []
        node = int(pred[n + 1])
        while node != n:
            path.append(points[node].copy())
            node = int(pred[node])
        return path[::-1]

    def route(
        self, start: FloatArray, points: list[FloatArray], radius_m: float, tolerance_m: float
    ) -> tuple[list[FloatArray], list[float]]:
        """``points`` (a walker's waypoints, walked from ``start``, each reached within ``tolerance_m``)
        with the corners of the way round inserted before each waypoint behind a wall, and each point's
        tolerance: a corner is passed once the walker is as near it as it lies beyond the wall end
        (``radius_m + CORNER_M``), so walkers round a wall end in a band, not through one point. A leg with
        no way round stays straight. A loop's points end at ``start`` (the spawn appends it), so its wrap
        from the last waypoint to the first is the first leg again, already bent."""
        out: list[FloatArray] = []
        tol: list[float] = []
        here = np.asarray(start, dtype=np.float64)
        for p in points:
            p = np.asarray(p, dtype=np.float64)
            way = self.way(here, p, radius_m) or []
            out.extend(way)
            tol.extend([radius_m + CORNER_M] * len(way))
            out.append(p)
            tol.append(tolerance_m)
            here = p
        return out, tol


CACHE_SIZE = 32  # rooms whose ways round are kept: a scenario's walls are the same in every episode
_CACHE: OrderedDict[bytes, Detours] = OrderedDict()


def detours_for(walls: FloatArray) -> Detours:
    """The :class:`Detours` of ``walls``, kept for the next episodes of the same room (the corner graph of
    each walker radius is built once there)."""
    arr = np.ascontiguousarray(np.asarray(walls, dtype=np.float64).reshape(-1, 4))
    key = arr.tobytes()
    found = _CACHE.get(key)
    if found is None:
        found = _CACHE[key] = Detours(arr)
        if len(_CACHE) > CACHE_SIZE:
            _CACHE.popitem(last=False)
    else:
        _CACHE.move_to_end(key)
    return found
