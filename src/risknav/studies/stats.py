"""Study statistics: per-run suite figures, means across seeds, pooled episode rates, differences.

Seeds are the unit of replication for a training method, so a variant's figure is the mean over its
seeds with a Student-t interval across seeds; the pooled rate (every episode of every seed, Wilson) says
how precisely the episodes pin down the runs we happened to train, not how another seed would do.
Differences between variants are Welch intervals across seeds (and Newcombe's interval for pooled rates).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.special import stdtrit

from risknav.evaluation.metrics import mean_interval, wilson_interval

FIGURES = ("success_rate", "collision_rate", "timeout_rate", "social_score", "ego_score", "arrival_time_s")
RATES = ("success_rate", "collision_rate", "timeout_rate")


@dataclass(frozen=True)
class Estimate:
    """A mean over seeds and its 95% interval (None with fewer than two seeds)."""

    mean: float | None
    ci: tuple[float, float] | None
    n: int


def run_figure(run: dict[str, Any], scenarios: Sequence[str], key: str) -> float | None:
    """One run's figure over a suite: the mean over its scenarios (equal episodes, so for a rate the
    pooled rate of that run); None when no scenario has a value (e.g. no successful episode)."""
    values = [run["results"][s][key] for s in scenarios if s in run["results"]]
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else None


def bounds(key: str) -> tuple[float, float]:
    """The range a figure can take: a rate ``[0, 1]``, a score ``[0, 100]``, a time ``[0, inf)``."""
    if key.endswith("_rate"):
        return 0.0, 1.0
    if "score" in key:
        return 0.0, 100.0
    return 0.0, math.inf


def across_seeds(runs: Sequence[dict[str, Any]], scenarios: Sequence[str], key: str) -> Estimate:
    """The mean over seeds of a run figure, with its t interval clipped to the figure's range (three seeds
    near 100 % give a symmetric interval past 100 %, which no run can reach)."""
    values = [v for v in (run_figure(r, scenarios, key) for r in runs) if v is not None]
    mean, ci = mean_interval(values)
    if ci is None:
        return Estimate(mean, None, len(values))
    lo, hi = bounds(key)
    return Estimate(mean, (max(lo, ci[0]), min(hi, ci[1])), len(values))


def pooled_rate(runs: Sequence[dict[str, Any]], scenarios: Sequence[str], key: str) -> tuple[int, int]:
    """``(events, episodes)`` of a rate over every episode of ``runs`` on ``scenarios``."""
    k = n = 0
    for run in runs:
        for s in scenarios:
            r = run["results"].get(s)
            if r is not None:
                n += int(r["episodes"])
                k += round(float(r[key]) * int(r["episodes"]))
    return k, n


def wilson(k: int, n: int) -> tuple[float, float, float] | None:
    if n == 0:
        return None
    lo, hi = wilson_interval(k, n)
    return k / n, lo, hi


def welch(a: Sequence[float], b: Sequence[float], confidence: float = 0.95) -> Estimate:
    """``mean(a) - mean(b)`` with the Welch-Satterthwaite t interval."""
    x, y = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if x.size == 0 or y.size == 0:
        return Estimate(None, None, 0)
    diff = float(x.mean() - y.mean())
    if x.size < 2 or y.size < 2:
        return Estimate(diff, None, min(x.size, y.size))
    va, vb = float(x.var(ddof=1)) / x.size, float(y.var(ddof=1)) / y.size
    se = math.sqrt(va + vb)
    if se == 0.0:
        return Estimate(diff, (diff, diff), min(x.size, y.size))
    df = (va + vb) ** 2 / (va**2 / (x.size - 1) + vb**2 / (y.size - 1))
    half = float(stdtrit(df, 0.5 + confidence / 2.0)) * se
    return Estimate(diff, (diff - half, diff + half), min(x.size, y.size))


def newcombe(k1: int, n1: int, k2: int, n2: int) -> tuple[float, float, float] | None:
    """``k1/n1 - k2/n2`` with Newcombe's hybrid score interval (from the two Wilson intervals)."""
    a, b = wilson(k1, n1), wilson(k2, n2)
    if a is None or b is None:
        return None
    (p1, l1, u1), (p2, l2, u2) = a, b
    d = p1 - p2
    return d, d - math.hypot(p1 - l1, u2 - p2), d + math.hypot(u1 - p1, p2 - l2)


def seed_values(runs: Sequence[dict[str, Any]], scenarios: Sequence[str], key: str) -> list[float]:
    return [v for v in (run_figure(r, scenarios, key) for r in runs) if v is not None]


def diff(
    runs: Sequence[dict[str, Any]], reference: Sequence[dict[str, Any]], scenarios: Sequence[str], key: str
) -> Estimate:
    """A variant's figure minus the reference's, across seeds (Welch)."""
    return welch(seed_values(runs, scenarios, key), seed_values(reference, scenarios, key))
