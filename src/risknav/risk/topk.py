"""Selection of the K most dangerous obstacles: highest CP first, ties broken by distance."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from risknav.types import FloatArray


def top_k_indices(cp: FloatArray, distance_m: FloatArray, k: int) -> NDArray[np.intp]:
    """Indices of the ``k`` obstacles with the highest CP (nearer first among equals), CP-descending.

    Fewer than ``k`` indices come back when there are fewer obstacles. (The authors' released code kept
    the K *lowest*; SPEC 5 fixes that.)
    """
    if k < 0:
        raise ValueError(f"k must be >= 0, got {k}")
    order = np.lexsort((np.asarray(distance_m), -np.asarray(cp)))
    return order[:k]


def nearest_k_indices(distance_m: FloatArray, k: int) -> NDArray[np.intp]:
    """Indices of the ``k`` nearest obstacles (the no-CP ablation's ranking)."""
    if k < 0:
        raise ValueError(f"k must be >= 0, got {k}")
    return np.argsort(np.asarray(distance_m), kind="stable")[:k]
