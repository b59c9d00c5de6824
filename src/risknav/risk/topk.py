"""Selection of the K most dangerous obstacles: highest CP first, ties broken by distance."""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from risknav.types import FloatArray


@numba.njit(cache=True)
def rank_kernel(cp: FloatArray, dist: FloatArray, k: int, by_distance: bool) -> NDArray[np.int64]:
    """The ``k`` best indices: highest CP first (nearer first among equals), or nearest first."""
    n = cp.shape[0]
    m = min(k, n)
    taken = np.zeros(n, dtype=np.bool_)
    out = np.empty(m, dtype=np.int64)
    for slot in range(m):
        best = -1
        for i in range(n):
            if taken[i]:
                continue
            if best < 0:
                best = i
            elif by_distance:
                if dist[i] < dist[best]:
                    best = i
            elif cp[i] > cp[best] or (cp[i] == cp[best] and dist[i] < dist[best]):
                best = i
        taken[best] = True
        out[slot] = best
    return out


def top_k_indices(cp: FloatArray, distance_m: FloatArray, k: int) -> NDArray[np.intp]:
    """Indices of the ``k`` obstacles with the highest CP (nearer first among equals), CP-descending.

    Fewer than ``k`` indices come back when there are fewer obstacles. (The authors' released code kept
    the K *lowest*; SPEC 5 fixes that.)
    """
    if k < 0:
        raise ValueError(f"k must be >= 0, got {k}")
    cp_arr = np.ascontiguousarray(cp, dtype=np.float64)
    dist = np.ascontiguousarray(distance_m, dtype=np.float64)
    return rank_kernel(cp_arr, dist, k, False).astype(np.intp)


def nearest_k_indices(distance_m: FloatArray, k: int) -> NDArray[np.intp]:
    """Indices of the ``k`` nearest obstacles (the no-CP ablation's ranking)."""
    if k < 0:
        raise ValueError(f"k must be >= 0, got {k}")
    dist = np.ascontiguousarray(distance_m, dtype=np.float64)
    return rank_kernel(np.zeros_like(dist), dist, k, True).astype(np.intp)
