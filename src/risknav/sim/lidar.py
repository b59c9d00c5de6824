"""360-degree 2-D laser: ray casting against wall segments and obstacle discs (the simulator's hot loop).

Compiled with numba. Obstacles and walls farther than the maximum range are culled before the beam loop,
so the cost grows with what the robot can see rather than with the crowd size.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from risknav.types import FloatArray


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
    for i in range(n):
        a = theta + beam_angles[i]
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
