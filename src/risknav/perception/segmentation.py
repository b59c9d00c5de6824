"""Scan segmentation and classification: raw ranges to obstacle-centre detections (SPEC 4, steps 1-4).

All geometry here is in the **robot frame** (x forward, y left, metres), the sensor at the origin.

1. Beams with a return inside ``[range_min, range_max]`` become points; ``inf``, ``nan``, ``0`` and
   negative ranges are no return.
2. Neighbouring points (up to ``max_gap_beams`` invalid beams apart) join one segment unless further apart
   than the Borges-Aldon adaptive break-point distance ``r sin(dphi) / sin(lambda - dphi) + 3 sigma``,
   which grows with range; a full 360 degree scan is merged across its seam.
3. A segment longer than any obstacle is cut by an iterative end-point fit, and split at the *concave*
   corners it finds (corners bending away from the sensor: where an obstacle meets the wall behind it,
   two touching obstacles, a room corner). Each part is then classified: a part longer than an obstacle
   is a wall when its total-least-squares line residual is small (any orientation), else clutter; a short
   part is an obstacle when a disc of the nominal radius explains it (small residual, and at least as
   well as a line does), it is not a straight fragment of a wall seen in the same scan, and its centre
   is not behind such a wall.
4. An obstacle's centre is the known-radius circle fit (Gauss-Newton) of its points, not its surface.

The kernel is compiled with numba: the per-scan cost is a few microseconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from risknav.perception.config import PerceptionConfig
from risknav.types import FloatArray, Scan

BEAM_INVALID = -1
"""Label of a beam without a usable return (``inf``, ``nan``, out of range)."""
BEAM_CLUTTER = 0
"""Label of a beam in a segment that is neither a wall nor an obstacle (too few points, too curved)."""
BEAM_WALL = 1
"""Label of a beam on a wall (a straight part, any orientation)."""
BEAM_OBSTACLE = 2
"""Label of a beam on a detected obstacle."""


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
    raw = segment_raw(scan, kernel_params(config if config is not None else PerceptionConfig()))
    if raw is None:
        n = scan.ranges_m.shape[0] if isinstance(scan.ranges_m, np.ndarray) and scan.ranges_m.ndim == 1 else 0
        return Detections.empty(n)
    return detections_from_raw(*raw)


def kernel_params(cfg: PerceptionConfig) -> FloatArray:
    """The segmentation constants of ``cfg`` packed for the compiled kernel (compute once, reuse)."""
    return np.array(
        [
            cfg.obstacle_radius_m,
            cfg.breakpoint_lambda_rad,
            cfg.range_noise_std_m,
            cfg.max_gap_beams,
            cfg.min_points,
            cfg.split_tolerance_m,
            cfg.max_obstacle_chord_m,
            cfg.wall_max_rms_m,
            cfg.circle_max_rms_m,
            cfg.curvature_ratio,
            cfg.wall_clearance_fraction,
            cfg.wall_end_margin_m,
        ],
        dtype=np.float64,
    )


RawDetections = tuple[FloatArray, NDArray[np.int8], FloatArray]
"""Kernel output: ``(K, 6)`` rows ``cx, cy, first_beam, last_beam, n_points, fit_rms``, labels, walls."""


def segment_raw(scan: Scan, params: FloatArray) -> RawDetections | None:
    """The kernel on ``scan`` with packed ``params``; ``None`` for a malformed scan (no detection)."""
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
    return _segment_kernel(ranges, angle_min, angle_inc, max(range_min, 1e-6), range_max, params)


def detections_from_raw(det: FloatArray, labels: NDArray[np.int8], walls: FloatArray) -> Detections:
    """Wrap the kernel's output in a :class:`Detections` record."""
    return Detections(
        centres_robot=det[:, 0:2].copy(),
        first_beam=det[:, 2].astype(np.int64),
        last_beam=det[:, 3].astype(np.int64),
        n_points=det[:, 4].astype(np.int64),
        fit_rms_m=det[:, 5].copy(),
        beam_labels=labels,
        walls_robot=walls.reshape(-1, 2, 2),
    )


# --- numba kernel -------------------------------------------------------------------------------------


@njit(cache=True)
def _line_fit(xs: FloatArray, ys: FloatArray, a: int, b: int) -> tuple[float, float, float, float, float]:
    """Total-least-squares line through points ``a..b`` (inclusive): centroid, unit direction, RMS."""
    n = b - a + 1
    mx = 0.0
    my = 0.0
    for k in range(a, b + 1):
        mx += xs[k]
        my += ys[k]
    mx /= n
    my /= n
    sxx = 0.0
    sxy = 0.0
    syy = 0.0
    for k in range(a, b + 1):
        dx = xs[k] - mx
        dy = ys[k] - my
        sxx += dx * dx
        sxy += dx * dy
        syy += dy * dy
    sxx /= n
    sxy /= n
    syy /= n
    half_tr = 0.5 * (sxx + syy)
    disc = math.sqrt(max(0.25 * (sxx - syy) ** 2 + sxy * sxy, 0.0))
    lam_min = max(half_tr - disc, 0.0)
    theta = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
    return mx, my, math.cos(theta), math.sin(theta), math.sqrt(lam_min)


@njit(cache=True)
def _circle_fit(
    xs: FloatArray, ys: FloatArray, rs: FloatArray, a: int, b: int, radius: float
) -> tuple[float, float, float]:
    """Known-radius circle through points ``a..b`` by Gauss-Newton; returns centre and RMS residual.

    Starts from the nearest point pushed back along its beam by the radius, and keeps the centre on the
    far side of the points (the laser sees the near half of a disc).
    """
    k_near = a
    for k in range(a, b + 1):
        if rs[k] < rs[k_near]:
            k_near = k
    r_near = rs[k_near]
    cx = xs[k_near] * (r_near + radius) / r_near
    cy = ys[k_near] * (r_near + radius) / r_near
    cx0 = cx
    cy0 = cy
    n = b - a + 1
    for _ in range(12):
        h11 = 1e-9 * n
        h12 = 0.0
        h22 = 1e-9 * n
        g1 = 0.0
        g2 = 0.0
        for k in range(a, b + 1):
            dx = xs[k] - cx
            dy = ys[k] - cy
            d = math.sqrt(dx * dx + dy * dy)
            if d < 1e-12:
                continue
            ux = dx / d
            uy = dy / d
            e = d - radius
            h11 += ux * ux
            h12 += ux * uy
            h22 += uy * uy
            g1 += ux * e
            g2 += uy * e
        det = h11 * h22 - h12 * h12
        if det <= 1e-15:
            break
        sx = (h22 * g1 - h12 * g2) / det
        sy = (h11 * g2 - h12 * g1) / det
        step = math.sqrt(sx * sx + sy * sy)
        if step > radius:  # damp: never jump more than a radius per iteration
            sx *= radius / step
            sy *= radius / step
        cx += sx
        cy += sy
        if step < 1e-7:
            break
    if not (math.isfinite(cx) and math.isfinite(cy)) or math.sqrt(cx * cx + cy * cy) <= r_near:
        cx = cx0
        cy = cy0
    sse = 0.0
    for k in range(a, b + 1):
        e = math.sqrt((xs[k] - cx) ** 2 + (ys[k] - cy) ** 2) - radius
        sse += e * e
    return cx, cy, math.sqrt(sse / n)


@njit(cache=True)
def _iepf_vertices(xs: FloatArray, ys: FloatArray, s: int, e: int, tol: float, flags: NDArray[np.bool_]) -> None:
    """Iterative end-point fit over points ``s..e`` (inclusive): set ``flags`` at the polyline vertices."""
    stack = np.empty((e - s + 2, 2), dtype=np.int64)
    top = 0
    flags[s] = True
    flags[e] = True
    stack[0, 0] = s
    stack[0, 1] = e
    top = 1
    while top > 0:
        top -= 1
        a = stack[top, 0]
        b = stack[top, 1]
        if b - a < 2:
            continue
        dx = xs[b] - xs[a]
        dy = ys[b] - ys[a]
        length = math.sqrt(dx * dx + dy * dy)
        best = -1.0
        k_best = -1
        for k in range(a + 1, b):
            px = xs[k] - xs[a]
            py = ys[k] - ys[a]
            d = abs(dx * py - dy * px) / length if length > 1e-12 else math.sqrt(px * px + py * py)
            if d > best:
                best = d
                k_best = k
        if best > tol:
            flags[k_best] = True
            stack[top, 0] = a
            stack[top, 1] = k_best
            stack[top + 1, 0] = k_best
            stack[top + 1, 1] = b
            top += 2


@njit(cache=True)
def _segment_kernel(
    ranges: FloatArray, angle_min: float, angle_inc: float, range_min: float, range_max: float, params: FloatArray
) -> tuple[FloatArray, NDArray[np.int8], FloatArray]:
    radius = params[0]
    lam = params[1]
    sigma = params[2]
    max_gap_beams = int(params[3])
    min_points = int(params[4])
    split_tol = params[5]
    max_chord = params[6]
    wall_max_rms = params[7]
    circle_max_rms = params[8]
    curvature_ratio = params[9]
    wall_clearance_fraction = params[10]
    wall_end_margin = params[11]
    n = ranges.shape[0]
    labels = np.full(n, -1, dtype=np.int8)
    # 1. valid beams -> points, in an order rotated so that no segment straddles the seam
    idx0 = np.empty(n, dtype=np.int64)
    m = 0
    for i in range(n):
        r = ranges[i]
        if r >= range_min and r <= range_max:  # false for nan and inf
            idx0[m] = i
            m += 1
    if m == 0:
        return np.zeros((0, 6)), labels, np.zeros((0, 4))
    dphi = abs(angle_inc)
    full_circle = abs(dphi * n - 2.0 * math.pi) < 0.5 * dphi
    # link[k]: point k joins point k+1 (link[m-1]: the last joins the first across the seam)
    link = np.zeros(m, dtype=np.bool_)
    for k in range(m):
        k2 = k + 1
        if k2 == m:
            if not full_circle or m < 2:
                continue
            k2 = 0
            gap = idx0[0] + n - idx0[m - 1]
        else:
            gap = idx0[k2] - idx0[k]
        if gap > max_gap_beams + 1:
            continue
        dang = gap * dphi
        if dang >= lam:
            continue
        i1 = idx0[k]
        i2 = idx0[k2]
        r1 = ranges[i1]
        r2 = ranges[i2]
        a1 = angle_min + angle_inc * i1
        a2 = angle_min + angle_inc * i2
        dist = math.sqrt((r1 * math.cos(a1) - r2 * math.cos(a2)) ** 2 + (r1 * math.sin(a1) - r2 * math.sin(a2)) ** 2)
        thr = min(r1, r2) * math.sin(dang) / math.sin(lam - dang) + 3.0 * sigma
        link[k] = dist <= thr
    off = 0
    if full_circle and link[m - 1]:
        off = -1
        for k in range(m - 1):
            if not link[k]:
                off = k + 1
                break
        if off == -1:
            off = 0  # one closed ring: cut it anywhere
    beam = np.empty(m, dtype=np.int64)
    xs = np.empty(m)
    ys = np.empty(m)
    rs = np.empty(m)
    lk = np.empty(m, dtype=np.bool_)
    for j in range(m):
        k = (off + j) % m
        i = idx0[k]
        beam[j] = i
        rs[j] = ranges[i]
        a = angle_min + angle_inc * i
        xs[j] = rs[j] * math.cos(a)
        ys[j] = rs[j] * math.sin(a)
        lk[j] = link[k]
    lk[m - 1] = False

    # 2-3. segments -> parts -> classification
    flags = np.zeros(m, dtype=np.bool_)
    cand = np.empty((m, 2), dtype=np.int64)  # candidate parts (inclusive point ranges)
    n_cand = 0
    walls = np.empty((m, 4))  # x0, y0, x1, y1
    n_walls = 0
    s = 0
    while s < m:
        e = s
        while lk[e]:
            e += 1
        # segment s..e inclusive
        for j in range(s, e + 1):
            labels[beam[j]] = 0
        if e - s + 1 >= min_points:
            chord = math.sqrt((xs[e] - xs[s]) ** 2 + (ys[e] - ys[s]) ** 2)
            if chord <= max_chord:
                cand[n_cand, 0] = s
                cand[n_cand, 1] = e
                n_cand += 1
            else:
                _iepf_vertices(xs, ys, s, e, split_tol, flags)
                # cut at concave vertices (the vertex lies beyond the chord of its neighbour vertices)
                prev_v = s
                part_start = s
                start_is_cut = False
                v = s + 1
                while v <= e:
                    if not flags[v]:
                        v += 1
                        continue
                    if v == e:
                        break
                    nxt = v + 1
                    while not flags[nxt]:
                        nxt += 1
                    bx = xs[nxt] - xs[prev_v]
                    by = ys[nxt] - ys[prev_v]
                    side_v = bx * (ys[v] - ys[prev_v]) - by * (xs[v] - xs[prev_v])
                    side_o = bx * (0.0 - ys[prev_v]) - by * (0.0 - xs[prev_v])
                    blen = math.sqrt(bx * bx + by * by)
                    if side_v * side_o < 0.0 and abs(side_v) > 0.5 * split_tol * blen:
                        n_walls, n_cand = _classify_part(
                            xs, ys, part_start, v, start_is_cut, True, max_chord, wall_max_rms,
                            min_points, cand, n_cand, walls, n_walls, labels, beam,
                        )  # fmt: skip
                        part_start = v
                        start_is_cut = True
                    prev_v = v
                    v = nxt
                n_walls, n_cand = _classify_part(
                    xs, ys, part_start, e, start_is_cut, False, max_chord, wall_max_rms,
                    min_points, cand, n_cand, walls, n_walls, labels, beam,
                )  # fmt: skip
        s = e + 1

    # 4. candidates: known-radius circle, against the line and against the walls found
    det = np.empty((n_cand, 6))
    k_out = 0
    for c in range(n_cand):
        a = cand[c, 0]
        b = cand[c, 1]
        cx, cy, c_rms = _circle_fit(xs, ys, rs, a, b, radius)
        _, _, _, _, l_rms = _line_fit(xs, ys, a, b)
        ok = c_rms <= circle_max_rms and c_rms <= curvature_ratio * l_rms
        if ok:
            for w in range(n_walls):
                ok = ok and not _behind_wall(cx, cy, walls, w, radius * wall_clearance_fraction, wall_end_margin)
        if ok:
            det[k_out, 0] = cx
            det[k_out, 1] = cy
            det[k_out, 2] = beam[a]
            det[k_out, 3] = beam[b]
            det[k_out, 4] = b - a + 1
            det[k_out, 5] = c_rms
            k_out += 1
            for j in range(a, b + 1):
                labels[beam[j]] = 2
        elif l_rms <= wall_max_rms:
            for j in range(a, b + 1):
                labels[beam[j]] = 1
    return det[:k_out].copy(), labels, walls[:n_walls].copy()


@njit(cache=True)
def _classify_part(
    xs: FloatArray,
    ys: FloatArray,
    a: int,
    b: int,
    start_is_cut: bool,
    end_is_cut: bool,
    max_chord: float,
    wall_max_rms: float,
    min_points: int,
    cand: NDArray[np.int64],
    n_cand: int,
    walls: FloatArray,
    n_walls: int,
    labels: NDArray[np.int8],
    beam: NDArray[np.int64],
) -> tuple[int, int]:
    """A part of a long segment: a wall (long and straight), clutter (long, curved) or a candidate."""
    chord = math.sqrt((xs[b] - xs[a]) ** 2 + (ys[b] - ys[a]) ** 2)
    if chord > max_chord:
        mx, my, ux, uy, rms = _line_fit(xs, ys, a, b)
        if rms <= wall_max_rms:
            t0 = (xs[a] - mx) * ux + (ys[a] - my) * uy
            t1 = (xs[b] - mx) * ux + (ys[b] - my) * uy
            walls[n_walls, 0] = mx + t0 * ux
            walls[n_walls, 1] = my + t0 * uy
            walls[n_walls, 2] = mx + t1 * ux
            walls[n_walls, 3] = my + t1 * uy
            n_walls += 1
            for j in range(a, b + 1):
                labels[beam[j]] = 1
        return n_walls, n_cand
    # the cut vertex is shared with the neighbouring part: it is the wall's (or the valley's), not ours
    a2 = a + 1 if start_is_cut else a
    b2 = b - 1 if end_is_cut else b
    if b2 - a2 + 1 >= min_points:
        cand[n_cand, 0] = a2
        cand[n_cand, 1] = b2
        n_cand += 1
    return n_walls, n_cand


@njit(cache=True)
def _behind_wall(cx: float, cy: float, walls: FloatArray, w: int, clearance: float, end_margin: float) -> bool:
    """Whether centre ``(cx, cy)`` lies within ``clearance`` in front of wall ``w`` or behind it.

    "In front" is the sensor's side; only the stretch of the wall's line within ``end_margin`` of its
    visible ends counts.
    """
    x0 = walls[w, 0]
    y0 = walls[w, 1]
    dx = walls[w, 2] - x0
    dy = walls[w, 3] - y0
    length = math.sqrt(dx * dx + dy * dy)
    if length < 1e-9:
        return False
    ux = dx / length
    uy = dy / length
    t = (cx - x0) * ux + (cy - y0) * uy
    if t < -end_margin or t > length + end_margin:
        return False
    # unit normal pointing to the sensor (origin)
    nx = -uy
    ny = ux
    if (0.0 - x0) * nx + (0.0 - y0) * ny < 0.0:
        nx = -nx
        ny = -ny
    signed = (cx - x0) * nx + (cy - y0) * ny
    return signed < clearance
