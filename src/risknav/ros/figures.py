"""The ROS figures for docs/ros.md, from the JSON the benchmark and the demos wrote (ROS-free).

``benchmarks/results/ros.json`` holds the scan-to-cmd_vel latencies; ``benchmarks/results/ros_demo/``
holds ``{inprocess,ros1,ros2}_{scenario}.json``, each the ``risknav evaluate`` JSON of the same seeds.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

PAPER_TESTS = ("crossing-20", "towards-20", "ahead-20", "random-20")
RUNS = ("inprocess", "ros1", "ros2")


def latency_summary(latencies_s: list[float]) -> dict[str, float]:
    """Median, 95th percentile and maximum in ms (nearest-rank percentiles)."""
    if not latencies_s:
        raise ValueError("no latencies")
    ordered = sorted(latencies_s)

    def rank(q: float) -> float:
        return 1e3 * ordered[min(len(ordered) - 1, max(0, math.ceil(q * len(ordered)) - 1))]

    return {"median_ms": rank(0.5), "p95_ms": rank(0.95), "max_ms": 1e3 * ordered[-1], "n": len(ordered)}


def format_latency_table(result: dict[str, Any]) -> str:
    lines = ["| middleware | steps | median (ms) | p95 (ms) | max (ms) |", "|---|---|---|---|---|"]
    for name, s in result["middleware"].items():
        lines.append(f"| {name} | {s['n']} | {s['median_ms']:.2f} | {s['p95_ms']:.2f} | {s['max_ms']:.2f} |")
    return "\n".join(lines)


def format_demo_table(folder: Path) -> str:
    """Per paper test and run: success/collision rates and total steps; ``same`` says whether every
    episode equals the in-process one (all metrics); a missing run shows as ``-``."""
    lines = [
        "| test | run | episodes | seed | success | collision | steps (total) | same as in-process |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for scenario in PAPER_TESTS:
        runs: dict[str, dict[str, Any]] = {}
        for run in RUNS:
            path = folder / f"{run}_{scenario}.json"
            if path.exists():
                runs[run] = json.loads(path.read_text(encoding="utf-8"))
        reference = runs.get("inprocess")
        for run in RUNS:
            r = runs.get(run)
            if r is None:
                lines.append(f"| {scenario} | {run} | - | - | - | - | - | - |")
                continue
            steps = sum(e["steps"] for e in r["per_episode"])
            same = (
                "-"
                if reference is None
                else ("yes" if r["per_episode"] == reference["per_episode"] else "NO")
            )
            lines.append(
                f"| {scenario} | {run} | {r['episodes']} | {r['seed']} | {r['success_rate']:.2f} "
                f"| {r['collision_rate']:.2f} | {steps} | {same} |"
            )
    return "\n".join(lines)
