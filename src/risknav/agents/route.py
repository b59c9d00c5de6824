"""A way round what the robot has seen: the goal the policy is shown when a wall stands between.

The policy of SPEC 6 has no memory: behind a wall longer than its laser's 0.6 m it follows the wall back
and forth until the time runs out (docs/design.md, "A way round"). :class:`ScanRoute` remembers what the
scan has shown of the world and, only when that memory puts something between the robot and its goal,
shows the policy a nearer goal on the shortest way round instead: a carrot. It is the classic answer to
navigation in an unknown map (plan on what is known, assume what is unknown is free, replan as it is
seen), with the learned policy as the local controller that still drives, among people, to what it is
shown.

- **Memory.** An occupancy grid of ``CELL_M`` cells over a square of ``2 * HALF_M`` around the first pose,
  in the odometry frame, fed only by the scan: each return that does not belong to a disc track (moving
  or still: people, and whatever else the perception takes for a disc, are the policy's) raises its cell
  by ``HIT``, each cell a beam passes through lowers it by ``MISS`` (0 to ``CAP``); a cell at
  ``OCCUPIED`` or more, the returns of three scans net of the beams through it, is taken as seen to be
  occupied. What only passed through a cell (a walker the tracker missed) seldom marks it, and what stood
  there and has gone is cleared by the beams that pass where it stood.
- **When.** The straight segment from the robot to the goal passes within ``robot radius + CLEAR_M`` of
  a cell seen occupied. Otherwise the policy sees its true goal, so in open rooms nothing changes.
- **Where.** The shortest 8-connected path on the grid from the robot to the goal, over a box around the
  two and what is known between them: occupied cells are impassable, cells within ``robot radius +
  INFLATE_M`` of one cost ``NEAR_COST`` times more, unknown and free cells cost their length. The goal
  shown is the path's point ``CARROT_M`` along it (or the goal, if nearer). With no path the true goal
  is shown.

It sees what the policy's observation is built from and the odometry, nothing more: no map is given. The
constants are fixed here, from the robot's size and the laser's range, not tuned on any scenario; only
``HIT`` was chosen, 1 against 3, on the validation rooms (docs/design.md, "A memory without ghosts").
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import distance_transform_edt
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from risknav.types import FloatArray, Scan, TrackSet

CELL_M = 0.1  # grid cell
HALF_M = 32.0  # the grid spans this much on each side of the first pose
HIT, MISS, CAP, OCCUPIED = 1, 1, 9, 3  # occupancy counts: a return raises, a beam through lowers
CLEAR_M = 0.05  # the straight way is free if it keeps this much beyond the robot's radius off what is seen
INFLATE_M = 0.1  # cells within the robot's radius plus this of an occupied one cost more
NEAR_COST = 20.0
CARROT_M = 1.0  # how far along the way round the goal shown lies
MARGIN_M = 3.0  # the planning box: robot, goal and what is known between, plus this much around
TRACK_MARGIN_M = 0.05  # a return within a track's radius plus this belongs to the track
# what the memory keeps: 1, returns off moving tracks, one marking its cell; 2, off every track, three scans
# to mark (docs/design.md, "A memory without ghosts"); validation rows cached under another are stale
REVISION = 2


def static_returns(scan: Scan, pose: tuple[float, float, float], tracks: TrackSet) -> FloatArray:
    """World-frame returns of ``scan`` (taken at ``pose``) that do not belong to one of ``tracks``: with
    the moving tracks, those the safety filter holds still; with every track, those the route remembers."""
    r = np.asarray(scan.ranges_m, dtype=np.float64)
    ok = np.isfinite(r) & (r >= scan.range_min_m) & (r <= scan.range_max_m)
    if not ok.any():
        return np.zeros((0, 2))
    ang = scan.angles_rad()[ok] + pose[2]
    pts = np.stack([pose[0] + r[ok] * np.cos(ang), pose[1] + r[ok] * np.sin(ang)], axis=-1)
    if len(tracks):
        d = np.hypot(
            pts[:, None, 0] - tracks.positions_world[None, :, 0],
            pts[:, None, 1] - tracks.positions_world[None, :, 1],
        )
        pts = pts[~(d <= tracks.radii_m[None, :] + TRACK_MARGIN_M).any(axis=1)]
    return pts


@numba.njit(cache=True)
def _lower_passed(
    grid: NDArray[np.int8],
    stamp: NDArray[np.int64],
    tag: int,
    x0: float,
    y0: float,
    ux: FloatArray,
    uy: FloatArray,
    reach: FloatArray,
    steps: FloatArray,
    origin_x: float,
    origin_y: float,
    half: int,
    cells: int,
) -> None:  # pragma: no cover - compiled
    """Lower by ``MISS`` (to 0) each cell of the flat ``grid`` that a beam passes through well short of its
    return, once per scan however many beams pass (``stamp`` marks the cells done for ``tag``): the points
    ``CELL_M`` apart along each beam, the same arithmetic as the cell of any world point."""
    for b in range(ux.shape[0]):
        limit = reach[b] - CELL_M
        for k in range(steps.shape[0]):
            if not steps[k] < limit:
                break
            i = int(math.floor((x0 + ux[b] * steps[k] - origin_x) / CELL_M)) + half
            j = int(math.floor((y0 + uy[b] * steps[k] - origin_y) / CELL_M)) + half
            if 0 <= i < cells and 0 <= j < cells:
                f = i * cells + j
                if stamp[f] != tag:
                    stamp[f] = tag
                    grid[f] = max(grid[f] - MISS, 0)


class ScanRoute:
    """The memory and the way round (module docstring); :meth:`reset` at each new episode."""

    def __init__(self, robot_radius_m: float) -> None:
        self.robot_radius_m = robot_radius_m
        self.cells = int(round(2 * HALF_M / CELL_M))
        self.grid: NDArray[np.int8] | None = None
        self.origin = np.zeros(2)
        self.detours = 0  # control steps on which a nearer goal was shown
        self.plans = 0
        # the last plan: its box, cells and path, reused while none of them has changed (the same path)
        self._last: tuple[tuple[int, ...], bytes, NDArray[np.intp] | None] | None = None
        self._folded: Scan | None = None  # the last scan object folded in
        self._stamp = np.zeros(0, dtype=np.int64)  # per cell, the last scan whose beams lowered it
        self._tag = 0  # scans folded in

    def reset(self) -> None:
        self.grid = None
        self._last = None
        self._folded = None

    # ------------------------------------------------------------------------------------------- memory
    def _ij(self, points: FloatArray) -> NDArray[np.intp]:
        """The grid cell (row, column) of each world point, inside the grid or not."""
        return np.floor((points - self.origin) / CELL_M).astype(np.intp) + self.cells // 2

    def _index(self, points: FloatArray) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
        ij = self._ij(points)
        inside: NDArray[np.bool_] = np.asarray(((ij >= 0) & (ij < self.cells)).all(axis=1))
        return ij, inside

    def update(self, scan: Scan | None, pose: tuple[float, float, float], tracks: TrackSet) -> None:
        """Fold one scan, taken at ``pose``, into the memory (returns on ``tracks``, the perception's
        discs, left out). A scan is folded in once: the ROS node's control ticks can outpace the laser
        (5 Hz on a TurtleBot3) and pass the same ``Scan`` object again, which is not another look."""
        if self.grid is None:
            self.grid = np.zeros((self.cells, self.cells), dtype=np.int8)
            self.origin = np.array(pose[:2], dtype=np.float64)
            self._stamp = np.zeros(self.cells * self.cells, dtype=np.int64)
            self._tag = 0
        if scan is None or scan is self._folded:
            return
        self._folded = scan
        self._tag += 1
        r = np.asarray(scan.ranges_m, dtype=np.float64)
        valid = np.isfinite(r) & (r >= scan.range_min_m) & (r <= scan.range_max_m)
        none = r > scan.range_max_m  # no return (inf): free out to the range; nan, 0 or -inf: nothing known
        reach = np.where(valid, r, np.where(none, scan.range_max_m, 0.0))
        ang = scan.angles_rad() + pose[2]
        grid = self.grid
        _lower_passed(
            grid.reshape(-1),
            self._stamp,
            self._tag,
            float(pose[0]),
            float(pose[1]),
            np.cos(ang),
            np.sin(ang),
            reach,
            np.arange(0.5 * CELL_M, scan.range_max_m, CELL_M),
            float(self.origin[0]),
            float(self.origin[1]),
            self.cells // 2,
            self.cells,
        )
        if valid.any():
            ij, inside = self._index(static_returns(scan, pose, tracks))
            if inside.any():
                flat = np.unique(np.ravel_multi_index(ij[inside].T, grid.shape))
                grid.flat[flat] = np.minimum(grid.flat[flat] + HIT, CAP)

    # --------------------------------------------------------------------------------------------- way
    def goal_for(self, pose: tuple[float, float, float], goal: FloatArray) -> FloatArray:
        """The goal to show the policy: ``goal`` itself unless what is known stands between."""
        if self.grid is None:
            return np.asarray(goal, dtype=np.float64)
        here = np.array(pose[:2], dtype=np.float64)
        there = np.asarray(goal, dtype=np.float64)
        box = self._box(here, there)
        if box is None:
            return there
        (i0, j0), occupied = box
        if not self._blocked(here, there, i0, j0, occupied):
            return there
        self.plans += 1
        carrot = self._carrot(here, there, i0, j0, occupied)
        if carrot is None:
            return there
        self.detours += 1
        return carrot

    def _box(self, here: FloatArray, there: FloatArray) -> tuple[tuple[int, int], NDArray[np.bool_]] | None:
        """The planning box's first cell and its occupied cells; None if nothing there is seen occupied."""
        assert self.grid is not None
        lo = np.minimum(here, there) - MARGIN_M
        hi = np.maximum(here, there) + MARGIN_M
        (i0, j0), (i1, j1) = self._index(np.stack([lo, hi]))[0]
        i0, j0 = max(int(i0), 0), max(int(j0), 0)
        i1, j1 = min(int(i1), self.cells - 1), min(int(j1), self.cells - 1)
        if i1 <= i0 or j1 <= j0:
            return None
        occupied = self.grid[i0 : i1 + 1, j0 : j1 + 1] >= OCCUPIED
        if not occupied.any():
            return None
        return (i0, j0), occupied

    def _cell(self, point: FloatArray, i0: int, j0: int, shape: tuple[int, ...]) -> tuple[int, int]:
        ij = self._ij(point)
        return (min(max(int(ij[0]) - i0, 0), shape[0] - 1), min(max(int(ij[1]) - j0, 0), shape[1] - 1))

    def _points(self, i: NDArray[np.intp], j: NDArray[np.intp], i0: int, j0: int) -> FloatArray:
        """The world centres of the box's cells (``i``, ``j``), the box starting at cell (``i0``, ``j0``)."""
        ij = np.stack([i + i0, j + j0], axis=-1).astype(np.float64)
        return self.origin + (ij - self.cells // 2 + 0.5) * CELL_M  # type: ignore[no-any-return]

    def _blocked(
        self, here: FloatArray, there: FloatArray, i0: int, j0: int, occupied: NDArray[np.bool_]
    ) -> bool:
        """Whether the straight segment passes within the robot's radius plus ``CLEAR_M`` of the seen: some
        cell it crosses has an occupied cell that near, centre to centre."""
        length = float(np.hypot(*(there - here)))
        n = max(2, int(math.ceil(length / (0.5 * CELL_M))) + 1)
        pts = here[None, :] + np.linspace(0.0, 1.0, n)[:, None] * (there - here)[None, :]
        ij = self._ij(pts) - [i0, j0]
        ok = ((ij >= 0) & (ij < occupied.shape)).all(axis=1)
        crossed = np.unique(ij[ok], axis=0)
        if not crossed.shape[0]:
            return False
        reach = self.robot_radius_m + CLEAR_M
        pad = int(math.ceil(reach / CELL_M))  # only occupied cells this close to the crossed ones can count
        lo = np.maximum(crossed.min(axis=0) - pad, 0)
        hi = crossed.max(axis=0) + pad + 1
        seen = np.argwhere(occupied[lo[0] : hi[0], lo[1] : hi[1]]) + lo
        if not seen.shape[0]:
            return False
        d2 = ((crossed[:, None, :] - seen[None, :, :]) ** 2).sum(axis=2)
        return bool((np.sqrt(d2.min(axis=1).astype(np.float64)) * CELL_M < reach).any())

    def _carrot(
        self,
        here: FloatArray,
        there: FloatArray,
        i0: int,
        j0: int,
        occupied: NDArray[np.bool_],
    ) -> FloatArray | None:
        """The point ``CARROT_M`` along the shortest way round, or None when there is none."""
        w = occupied.shape[1]
        start = self._cell(here, i0, j0, occupied.shape)
        end = self._cell(there, i0, j0, occupied.shape)
        key = (i0, j0, *occupied.shape, *start, *end)
        seen = occupied.tobytes()
        if self._last is not None and self._last[0] == key and self._last[1] == seen:
            cells = self._last[2]  # same box, same cells seen, same start and end: the same path
        else:
            cells = self._path(occupied, start, end)
            self._last = (key, seen, cells)
        if cells is None:
            return None
        points = self._points(cells // w, cells % w, i0, j0)
        points[-1] = there
        points[0] = here
        along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
        if along[-1] <= CARROT_M:
            return there
        k = int(np.searchsorted(along, CARROT_M))
        return points[k]  # type: ignore[no-any-return]

    def _path(
        self, occupied: NDArray[np.bool_], start: tuple[int, int], end: tuple[int, int]
    ) -> NDArray[np.intp] | None:
        """The box's cells (flat indices) of the shortest way from ``start`` to ``end``, or None."""
        h, w = occupied.shape
        near = distance_transform_edt(~occupied) * CELL_M  # from each cell to the nearest occupied one (m)
        cost = np.where(near < self.robot_radius_m + INFLATE_M, NEAR_COST, 1.0)
        idx = np.arange(h * w).reshape(h, w)
        rows, cols, vals = [], [], []
        for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
            i_lo, i_hi = max(0, -di), h - max(0, di)
            j_lo, j_hi = max(0, -dj), w - max(0, dj)
            a = idx[i_lo:i_hi, j_lo:j_hi]  # each cell and its neighbour at (di, dj)
            b = idx[i_lo + di : i_hi + di, j_lo + dj : j_hi + dj]
            ca = cost.ravel()[a.ravel()]
            cb = cost.ravel()[b.ravel()]
            blocked = occupied.ravel()[a.ravel()] | occupied.ravel()[b.ravel()]
            step = math.hypot(di, dj) * CELL_M
            keep = ~blocked
            rows.append(a.ravel()[keep])
            cols.append(b.ravel()[keep])
            vals.append(step * 0.5 * (ca + cb)[keep])
        graph = coo_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(h * w, h * w)
        ).tocsr()
        s, e = int(idx[start]), int(idx[end])
        dist, pred = dijkstra(graph, directed=False, indices=s, return_predecessors=True)
        if not np.isfinite(dist[e]):
            return None
        path = [e]
        while path[-1] != s:
            path.append(int(pred[path[-1]]))
        path.reverse()  # robot -> goal, cell indices
        return np.array(path, dtype=np.intp)
