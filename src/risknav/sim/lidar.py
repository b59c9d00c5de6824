"""360-degree 2-D laser: ray casting against wall segments and obstacle discs (the simulator's hot loop).

Compiled with numba. Obstacles and walls farther than the maximum range are culled before the beam loop,
so the cost grows with what the robot can see rather than with the crowd size; beams that point away from
everything left are skipped (an angular window per object).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from risknav.types import FloatArray

_WINDOW_MARGIN = 1e-6  # rad: far more than the rounding of the window angles


@numba.njit(cache=True)
def _wrap(a: float) -> float:
    """``a`` wrapped into [-pi, pi)."""
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


@numba.njit(cache=True)
def cast_rays(
    x: float,
    y: float,
    theta: float,
    beam_angles: FloatArray,
    segments: FloatArray,
    circles: FloatArray,
    range_max: float,
) -> FloatArray:
    """Ranges (m) of each beam from ``(x, y)``; ``inf`` where nothing lies within ``range_max``.

    ``beam_angles`` (n,) in the robot frame; ``segments`` (M, 4) as ``x0, y0, x1, y1``; ``circles`` (N, 3)
    as ``cx, cy, r`` (world frame).
    """
    n = beam_angles.shape[0]
    out = np.full(n, np.inf)
    # cull circles and segments that cannot be hit within range
    nc = circles.shape[0]
    keep_c = np.empty(nc, dtype=np.int64)
    kc = 0
    for j in range(nc):
        dx = circles[j, 0] - x
        dy = circles[j, 1] - y
        reach = range_max + circles[j, 2]
        if dx * dx + dy * dy <= reach * reach:
            keep_c[kc] = j
            kc += 1
    ns = segments.shape[0]
    keep_s = np.empty(ns, dtype=np.int64)
    ks = 0
    for j in range(ns):
        ax, ay = segments[j, 0], segments[j, 1]
        ex, ey = segments[j, 2] - ax, segments[j, 3] - ay
        ll = ex * ex + ey * ey
        t = ((x - ax) * ex + (y - ay) * ey) / ll if ll > 0 else 0.0
        t = min(1.0, max(0.0, t))
        qx, qy = ax + t * ex - x, ay + t * ey - y
        if qx * qx + qy * qy <= range_max * range_max:
            keep_s[ks] = j
            ks += 1
    if kc == 0 and ks == 0:
        return out
    # the directions each kept object can be hit from: a window (centre, half-width) in world angles,
    # widened by a margin, or every direction. Beams outside every window skip the trigonometry and the
    # tests below, which could not hit anything there; the beams inside run the very same arithmetic, so
    # the ranges are bit for bit what testing every beam gives.
    nw = kc + ks
    win_c = np.empty(nw)
    win_h = np.empty(nw)
    every = False
    for jj in range(kc):
        j = keep_c[jj]
        ox = circles[j, 0] - x
        oy = circles[j, 1] - y
        r = circles[j, 2]
        d2 = ox * ox + oy * oy
        if d2 <= r * r * (1.0 + 1e-9) + 1e-18:
            every = True
            break
        win_c[jj] = math.atan2(oy, ox)
        win_h[jj] = math.asin(min(1.0, r / math.sqrt(d2))) + _WINDOW_MARGIN
    for jj in range(ks):
        if every:
            break
        j = keep_s[jj]
        ax, ay = segments[j, 0] - x, segments[j, 1] - y
        bx, by = segments[j, 2] - x, segments[j, 3] - y
        na, nb = math.hypot(ax, ay), math.hypot(bx, by)
        if abs(ax * by - ay * bx) <= 1e-9 * (na * nb + 1e-12):  # on the segment's line: every direction
            every = True
            break
        a0 = math.atan2(ay, ax)
        half = 0.5 * _wrap(math.atan2(by, bx) - a0)  # the smaller arc: a segment off the line spans < pi
        win_c[kc + jj] = a0 + half
        win_h[kc + jj] = abs(half) + _WINDOW_MARGIN
    for i in range(n):
        a = theta + beam_angles[i]
        if not every:
            seen = False
            for w in range(nw):
                if abs(_wrap(a - win_c[w])) <= win_h[w]:
                    seen = True
                    break
            if not seen:
                continue
        dx = math.cos(a)
        dy = math.sin(a)
        best = range_max
        hit = False
        for jj in range(kc):
            j = keep_c[jj]
            ox = circles[j, 0] - x
            oy = circles[j, 1] - y
            r = circles[j, 2]
            b = ox * dx + oy * dy
            c = ox * ox + oy * oy - r * r
            if c <= 0.0:  # the sensor is inside the disc
                best = 0.0
                hit = True
                continue
            if b <= 0.0:
                continue
            disc = b * b - c
            if disc < 0.0:
                continue
            t = b - math.sqrt(disc)
            if t < best:
                best = t
                hit = True
        for jj in range(ks):
            j = keep_s[jj]
            ax = segments[j, 0] - x
            ay = segments[j, 1] - y
            ex = segments[j, 2] - segments[j, 0]
            ey = segments[j, 3] - segments[j, 1]
            denom = dx * ey - dy * ex
            if abs(denom) < 1e-12:
                continue
            t = (ax * ey - ay * ex) / denom
            s = (ax * dy - ay * dx) / denom
            if t >= 0.0 and 0.0 <= s <= 1.0 and t < best:
                best = t
                hit = True
        if hit:
            out[i] = best
    return out


def beam_angles(n_beams: int) -> FloatArray:
    """Robot-frame beam angles: beam ``i`` at ``2 pi i / n`` (beam 0 straight ahead, counter-clockwise)."""
    return 2.0 * np.pi * np.arange(n_beams, dtype=np.float64) / n_beams


def apply_noise(
    ranges: FloatArray, rng: np.random.Generator, noise_std_m: float, dropout: float, range_max: float
) -> FloatArray:
    """Gaussian range noise on returns and random beam dropout (a dropped beam reads ``inf``)."""
    out = ranges
    if noise_std_m > 0.0:
        finite = np.isfinite(out)
        out = out.copy()
        out[finite] = np.maximum(out[finite] + rng.normal(0.0, noise_std_m, int(finite.sum())), 0.0)
        out[out > range_max] = np.inf
    if dropout > 0.0:
        out = np.where(rng.random(out.shape[0]) < dropout, np.inf, out)
    return out
