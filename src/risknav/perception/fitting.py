"""Compiled fitting primitives on 2-D point runs (robot frame, m): line, known-radius circle, bulge.

Points are given as coordinate arrays ``xs, ys`` (and their ranges ``rs``) with an inclusive index range
``a..b``, so that the segmentation kernel can fit any run of a scan without copying it.
"""

from __future__ import annotations

import math

from numba import njit

from risknav.types import FloatArray


@njit(cache=True)
def line_fit(xs: FloatArray, ys: FloatArray, a: int, b: int) -> tuple[float, float, float, float, float]:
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
def circle_fit(
    xs: FloatArray,
    ys: FloatArray,
    rs: FloatArray,
    a: int,
    b: int,
    radius: float,
) -> tuple[float, float, float]:
    """Known-radius circle through points ``a..b`` by Gauss-Newton; returns centre and RMS residual.

    Starts from the nearest point pushed back along its beam by the radius (also the fallback), and
    keeps the centre on the far side of the points (the laser sees the near half of a disc).
    """
    k_near = a
    for k in range(a, b + 1):
        if rs[k] < rs[k_near]:
            k_near = k
    r_near = rs[k_near]
    cx0 = xs[k_near] * (r_near + radius) / r_near
    cy0 = ys[k_near] * (r_near + radius) / r_near
    cx = cx0
    cy = cy0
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
def circle_explains(
    xs: FloatArray,
    ys: FloatArray,
    rs: FloatArray,
    a: int,
    b: int,
    radius: float,
    max_rms: float,
    ratio: float,
) -> tuple[bool, float]:
    """Whether a disc of the nominal radius explains points ``a..b`` (and better than a line); its RMS."""
    _, _, c_rms = circle_fit(xs, ys, rs, a, b, radius)
    _, _, _, _, l_rms = line_fit(xs, ys, a, b)
    return c_rms <= max_rms and c_rms <= ratio * l_rms, c_rms


@njit(cache=True)
def bulges(xs: FloatArray, ys: FloatArray, a: int, b: int, radius: float) -> bool:
    """Whether points ``a..b`` rise towards the sensor, above their chord, by at least a quarter of the
    sagitta a disc of ``radius`` has over that chord (range noise only raises the highest point)."""
    bx = xs[b] - xs[a]
    by = ys[b] - ys[a]
    c_sq = bx * bx + by * by
    if c_sq < 1e-12:
        return False
    blen = math.sqrt(c_sq)
    sagitta = radius - math.sqrt(max(radius * radius - 0.25 * c_sq, 0.0))
    toward = 1.0 if bx * (0.0 - ys[a]) - by * (0.0 - xs[a]) > 0.0 else -1.0
    best = -1.0
    for k in range(a + 1, b):
        best = max(best, toward * (bx * (ys[k] - ys[a]) - by * (xs[k] - xs[a])) / blen)
    return best >= 0.25 * sagitta
