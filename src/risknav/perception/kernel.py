"""The compiled segmentation kernel: one scan's ranges to walls and obstacle-centre detections.

Robot frame (m), sensor at the origin. :mod:`risknav.perception.segmentation` describes the method and
wraps this kernel; the functions here write into caller-owned arrays and return counts, because a
compiled function that returns new arrays pays for boxing each of them on every call.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from risknav.perception.fitting import bulges, circle_explains, circle_fit, line_fit
from risknav.types import FloatArray

BEAM_INVALID = -1
"""Label of a beam without a usable return (``inf``, ``nan``, out of range)."""
BEAM_CLUTTER = 0
"""Label of a beam in a segment that is neither a wall nor an obstacle (too few points, too curved)."""
BEAM_WALL = 1
"""Label of a beam on a wall (a straight part, any orientation)."""
BEAM_OBSTACLE = 2
"""Label of a beam on a detected obstacle."""


@njit(cache=True)
def _concave_cuts(
    xs: FloatArray, ys: FloatArray, s: int, e: int, window: float, depth: float, cut: NDArray[np.bool_]
) -> None:
    """Mark in ``cut`` the concave corners of segment ``s..e``, as seen from the sensor at the origin.

    A point's concavity is how far it lies *behind* (away from the sensor) the chord between the points
    ``window`` metres before and after it along the segment: about zero on a wall, negative on the near
    side of a disc, positive at a wall-obstacle junction, between two touching discs, in a room corner.
    Local maxima deeper than ``depth`` (one per ``window``) become cuts.
    """
    n = e - s + 1
    conc = np.full(n, -1.0)
    for k in range(s + 1, e):
        a = k - 1
        while a > s and (xs[a] - xs[k]) ** 2 + (ys[a] - ys[k]) ** 2 < window * window:
            a -= 1
        b = k + 1
        while b < e and (xs[b] - xs[k]) ** 2 + (ys[b] - ys[k]) ** 2 < window * window:
            b += 1
        half_sq = 0.25 * window * window  # too little support on one side (near the segment's end)
        da_sq = (xs[a] - xs[k]) ** 2 + (ys[a] - ys[k]) ** 2
        db_sq = (xs[b] - xs[k]) ** 2 + (ys[b] - ys[k]) ** 2
        if da_sq < half_sq or db_sq < half_sq:
            continue
        bx = xs[b] - xs[a]
        by = ys[b] - ys[a]
        blen = math.sqrt(bx * bx + by * by)
        if blen < 1e-9:
            continue
        side_k = (bx * (ys[k] - ys[a]) - by * (xs[k] - xs[a])) / blen
        side_o = bx * (0.0 - ys[a]) - by * (0.0 - xs[a])
        conc[k - s] = -side_k if side_o > 0.0 else side_k
    while True:  # greedy non-maximum suppression
        best = depth
        k_best = -1
        for j in range(n):
            if conc[j] > best:
                best = conc[j]
                k_best = j
        if k_best < 0:
            break
        cut[s + k_best] = True
        kx = xs[s + k_best]
        ky = ys[s + k_best]
        for j in range(n):
            if (xs[s + j] - kx) ** 2 + (ys[s + j] - ky) ** 2 < window * window:
                conc[j] = -1.0


@njit(cache=True)
def segment_kernel(
    ranges: FloatArray,
    cos_beam: FloatArray,
    sin_beam: FloatArray,
    angle_inc: float,
    range_min: float,
    range_max: float,
    params: FloatArray,
    det: FloatArray,
    labels: NDArray[np.int8],
    walls: FloatArray,
) -> tuple[int, int]:
    """Segment, classify and fit one scan; write detections, labels and walls; return their counts."""
    radius = params[0]
    lam = params[1]
    sigma = params[2]
    max_gap_beams = int(params[3])
    min_points = int(params[4])
    window = params[5]
    depth = params[6]
    max_chord = params[7]
    wall_max_rms = params[8]
    circle_max_rms = params[9]
    ratio = params[10]
    clearance = params[11] * radius
    end_margin = params[12]
    n = ranges.shape[0]
    for i in range(n):
        labels[i] = BEAM_INVALID

    # 1. valid beams -> points, in an order rotated so that no segment straddles the seam
    idx0 = np.empty(n, dtype=np.int64)
    m = 0
    for i in range(n):
        r = ranges[i]
        if r >= range_min and r <= range_max:  # false for nan and inf
            idx0[m] = i
            m += 1
    if m == 0:
        return 0, 0
    dphi = abs(angle_inc)
    full_circle = abs(dphi * n - 2.0 * math.pi) < 0.5 * dphi
    # break-point distance factors and chord cosines for gaps of 1 .. max_gap_beams + 1 beams
    n_gap = max_gap_beams + 2
    cos_gap = np.zeros(n_gap)
    thr_gap = np.full(n_gap, -1.0)  # negative: never linked
    for g in range(1, n_gap):
        dang = g * dphi
        if dang < lam:
            cos_gap[g] = math.cos(dang)
            thr_gap[g] = math.sin(dang) / math.sin(lam - dang)
    # link[k]: point k joins point k + 1 (link[m - 1]: the last joins the first across the seam)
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
        if gap >= n_gap or thr_gap[gap] < 0.0:
            continue
        r1 = ranges[idx0[k]]
        r2 = ranges[idx0[k2]]
        dist_sq = r1 * r1 + r2 * r2 - 2.0 * r1 * r2 * cos_gap[gap]
        thr = min(r1, r2) * thr_gap[gap] + 3.0 * sigma
        link[k] = dist_sq <= thr * thr
    off = 0
    if full_circle and link[m - 1]:
        for k in range(m - 1):
            if not link[k]:
                off = k + 1
                break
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
        xs[j] = rs[j] * cos_beam[i]
        ys[j] = rs[j] * sin_beam[i]
        lk[j] = link[k]
    lk[m - 1] = False

    # 2-3. segments -> parts (cut at concave corners) -> walls and obstacle candidates
    cut = np.zeros(m, dtype=np.bool_)
    cand = np.empty((m, 2), dtype=np.int64)  # candidate parts (inclusive point ranges)
    n_cand = 0
    n_walls = 0
    s = 0
    while s < m:
        e = s
        while lk[e]:
            e += 1
        for j in range(s, e + 1):
            labels[beam[j]] = BEAM_CLUTTER
        if e - s + 1 >= min_points:
            if (xs[e] - xs[s]) ** 2 + (ys[e] - ys[s]) ** 2 > max_chord * max_chord:
                _concave_cuts(xs, ys, s, e, window, depth, cut)
            a = s
            for v in range(s + 1, e + 1):
                if v == e or cut[v]:
                    # the cut point itself is shared: it belongs to the neighbouring wall or valley
                    a2 = a + 1 if cut[a] else a
                    b2 = v - 1 if cut[v] else v
                    n_cand, n_walls = _classify_part(
                        xs, ys, rs, a2, b2, radius, min_points, max_chord, wall_max_rms, circle_max_rms,
                        ratio, cand, n_cand, walls, n_walls, labels, beam,
                    )  # fmt: skip
                    a = v
        s = e + 1

    # 4. candidates: known-radius circle fit (end outliers trimmed); no straight wall fragments, no
    #    centre behind a wall
    k_out = 0
    for c in range(n_cand):
        a = cand[c, 0]
        b = cand[c, 1]
        cx, cy, c_rms = circle_fit(xs, ys, rs, a, b, radius)
        for _ in range(2):  # drop an end point the disc does not explain (a wall point at a junction)
            if b - a + 1 <= min_points:
                break
            ea = abs(math.sqrt((xs[a] - cx) ** 2 + (ys[a] - cy) ** 2) - radius)
            eb = abs(math.sqrt((xs[b] - cx) ** 2 + (ys[b] - cy) ** 2) - radius)
            if max(ea, eb) <= 2.0 * circle_max_rms:
                break
            if ea >= eb:
                a += 1
            else:
                b -= 1
            cx, cy, c_rms = circle_fit(xs, ys, rs, a, b, radius)
        _, _, _, _, l_rms = line_fit(xs, ys, a, b)
        ok = c_rms <= circle_max_rms and c_rms <= ratio * l_rms
        w = 0
        while ok and w < n_walls:
            ok = not _behind_wall(cx, cy, walls, w, clearance, end_margin)
            w += 1
        if ok:
            det[k_out, 0] = cx
            det[k_out, 1] = cy
            det[k_out, 2] = beam[a]
            det[k_out, 3] = beam[b]
            det[k_out, 4] = b - a + 1
            det[k_out, 5] = c_rms
            k_out += 1
            for j in range(a, b + 1):
                labels[beam[j]] = BEAM_OBSTACLE
        elif l_rms <= wall_max_rms:
            for j in range(a, b + 1):
                labels[beam[j]] = BEAM_WALL
    return k_out, n_walls


@njit(cache=True)
def _classify_part(
    xs: FloatArray,
    ys: FloatArray,
    rs: FloatArray,
    a: int,
    b: int,
    radius: float,
    min_points: int,
    max_chord: float,
    wall_max_rms: float,
    circle_max_rms: float,
    ratio: float,
    cand: NDArray[np.int64],
    n_cand: int,
    walls: FloatArray,
    n_walls: int,
    labels: NDArray[np.int8],
    beam: NDArray[np.int64],
) -> tuple[int, int]:
    """Points ``a..b`` of one part: an obstacle candidate (short), two candidates (two discs side by side
    with no visible corner between them), a wall (long and straight) or clutter."""
    if b - a + 1 < min_points:
        return n_cand, n_walls
    chord = math.sqrt((xs[b] - xs[a]) ** 2 + (ys[b] - ys[a]) ** 2)
    if chord <= max_chord:
        cand[n_cand, 0] = a
        cand[n_cand, 1] = b
        return n_cand + 1, n_walls
    if chord <= 2.0 * max_chord and b - a + 1 >= 2 * min_points:
        # overlapping or touching discs: the best split into two disc-shaped halves
        best = circle_max_rms
        k_best = -1
        for k in range(a + min_points - 1, b - min_points + 1):
            if (xs[k] - xs[a]) ** 2 + (ys[k] - ys[a]) ** 2 > max_chord * max_chord:
                break
            if (xs[b] - xs[k + 1]) ** 2 + (ys[b] - ys[k + 1]) ** 2 > max_chord * max_chord:
                continue
            # cheap test first: each half must bulge towards the sensor like the near side of a disc
            if not (bulges(xs, ys, a, k, radius) and bulges(xs, ys, k + 1, b, radius)):
                continue
            ok_l, rms_l = circle_explains(xs, ys, rs, a, k, radius, circle_max_rms, ratio)
            if not ok_l:
                continue
            ok_r, rms_r = circle_explains(xs, ys, rs, k + 1, b, radius, circle_max_rms, ratio)
            if ok_r and max(rms_l, rms_r) <= best:
                best = max(rms_l, rms_r)
                k_best = k
        if k_best >= 0:
            cand[n_cand, 0] = a
            cand[n_cand, 1] = k_best
            cand[n_cand + 1, 0] = k_best + 1
            cand[n_cand + 1, 1] = b
            return n_cand + 2, n_walls
    mx, my, ux, uy, rms = line_fit(xs, ys, a, b)
    if rms <= wall_max_rms:
        t0 = (xs[a] - mx) * ux + (ys[a] - my) * uy
        t1 = (xs[b] - mx) * ux + (ys[b] - my) * uy
        walls[n_walls, 0] = mx + t0 * ux
        walls[n_walls, 1] = my + t0 * uy
        walls[n_walls, 2] = mx + t1 * ux
        walls[n_walls, 3] = my + t1 * uy
        for j in range(a, b + 1):
            labels[beam[j]] = BEAM_WALL
        return n_cand, n_walls + 1
    return n_cand, n_walls


@njit(cache=True)
def _behind_wall(
    cx: float, cy: float, walls: FloatArray, w: int, clearance: float, end_margin: float
) -> bool:
    """Whether centre ``(cx, cy)`` lies less than ``clearance`` in front of wall ``w``, or behind it.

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
    nx = -uy  # unit normal, turned towards the sensor at the origin
    ny = ux
    if (0.0 - x0) * nx + (0.0 - y0) * ny < 0.0:
        nx = -nx
        ny = -ny
    signed = (cx - x0) * nx + (cy - y0) * ny
    return bool(signed < clearance)
