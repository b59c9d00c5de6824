"""The study's plots (matplotlib PNGs), from ``summary.json``: figures vs K, and every variant side by side.

Each point is the mean over seeds; error bars are the 95% t interval across seeds.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from risknav.studies import stats

PANELS = (("success_rate", "success %", 100.0), ("social_score", "social score", 1.0))


def k_variants(summary: dict[str, Any]) -> list[tuple[int, str]]:
    """``(K, variant)`` of the variants that differ from the reference only in K (full CP, paper reward,
    scan perception), sorted by K."""
    out = {}
    for run in summary["runs"]:
        c = run["config"]
        if c["k"] >= 1 and c["cp"] == "full" and c["reward"] == "paper" and c["perception"] == "lidar":
            out[run["variant"]] = int(c["k"])
    return sorted((k, v) for v, k in out.items())


def _errors(e: stats.Estimate, scale: float) -> tuple[float, float, float]:
    mean = np.nan if e.mean is None else scale * e.mean
    if e.ci is None or e.mean is None:
        return mean, 0.0, 0.0
    return mean, mean - scale * e.ci[0], scale * e.ci[1] - mean


def _runs(summary: dict[str, Any], variant: str) -> list[dict[str, Any]]:
    return [r for r in summary["runs"] if r["variant"] == variant]


def plot_vs_k(summary: dict[str, Any], path: Path) -> Path | None:
    """Success and social score against K, one line per suite; None with fewer than two K values."""
    ks = k_variants(summary)
    if len(ks) < 2:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(PANELS), figsize=(10, 3.8))
    for ax, (key, label, scale) in zip(axes, PANELS, strict=True):
        for suite_name, scenarios in summary["suites"].items():
            pts = [_errors(stats.across_seeds(_runs(summary, v), scenarios, key), scale) for _, v in ks]
            mean, lo, hi = (np.array(x) for x in zip(*pts, strict=True))
            ax.errorbar(
                [k for k, _ in ks], mean, yerr=[lo, hi], marker="o", capsize=3, label=suite_name or "other"
            )
        ax.set_ylim(0, 105)
        ax.set_xlabel("K (obstacle slots)")
        ax.set_ylabel(label)
        ax.set_xticks([k for k, _ in ks])
        ax.grid(alpha=0.3)
    axes[0].legend(title="suite")
    fig.suptitle(f"study {summary['study']['name']}: mean over seeds, 95% t interval across seeds")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_ablations(summary: dict[str, Any], path: Path) -> Path | None:
    """Grouped bars: every variant, per suite, for success and social score."""
    variants = [v for v in summary["study"]["variants"] if _runs(summary, v)]
    if not variants:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    suites = list(summary["suites"])
    fig, axes = plt.subplots(len(PANELS), 1, figsize=(max(6.0, 0.9 * len(variants) * len(suites)), 6.5))
    width = 0.8 / max(1, len(suites))
    x = np.arange(len(variants))
    for ax, (key, label, scale) in zip(axes, PANELS, strict=True):
        for i, suite_name in enumerate(suites):
            scenarios = summary["suites"][suite_name]
            pts = [_errors(stats.across_seeds(_runs(summary, v), scenarios, key), scale) for v in variants]
            mean, lo, hi = (np.array(p) for p in zip(*pts, strict=True))
            ax.bar(
                x + (i - (len(suites) - 1) / 2) * width,
                mean,
                width,
                yerr=[lo, hi],
                capsize=2,
                label=suite_name or "other",
            )
        ax.set_ylim(0, 105)
        ax.set_xticks(x, variants, rotation=20)
        ax.set_ylabel(label)
        ax.grid(axis="y", alpha=0.3)
    # beside the bars, not over them
    axes[0].legend(
        title="suite", ncols=len(suites), loc="lower center", bbox_to_anchor=(0.5, 1.0), frameon=False
    )
    fig.suptitle(f"study {summary['study']['name']}: variants side by side (95% t interval across seeds)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
