"""How a study scales from 1 to 2 workers on this machine: writes benchmarks/results/study_scaling.json.

A small study of the real recipe (``configs/k1.toml``: TD3 256-256, four environments, scan perception;
two variants x two seeds, ``STEPS`` training steps each, the four paper tests at ``EPISODES`` episodes)
runs twice from nothing: in-process (``--workers 1``, no Ray) and on a local Ray instance with two task
slots (``--workers 2``). Both wall-clocks include everything the command does (Ray's start included),
and the two summaries' figures must be identical. Run it with nothing else busy (the machine has two
cores). Usage: ``python benchmarks/bench_study.py [STEPS] [EPISODES]``.
"""

from __future__ import annotations

import json
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from risknav.cli import write_json
from risknav.evaluation.benchmark import python_loop_s
from risknav.studies.grid import load_study
from risknav.studies.runner import Layout, run_study

OUT = Path("benchmarks/results/study_scaling.json")
ROOT = Path(__file__).resolve().parents[1]


def config(steps: int, episodes: int) -> str:
    return f"""
name = "scaling"
base = "{(ROOT / "configs" / "k1.toml").as_posix()}"
seeds = [0, 10]
suites = ["paper"]
episodes = {episodes}
select_episodes = 0

[train]
total_steps = {steps}
learning_starts = {min(1000, steps // 2)}
eval_every_steps = {steps}
checkpoint_every_steps = {steps}

[variants.k1]
k = 1

[variants.scan-only]
k = 0
"""


def figures(summary: dict[str, Any]) -> str:
    return json.dumps(
        [(r["variant"], r["seed"], r["timesteps"], r["results"]) for r in summary["runs"]], sort_keys=True
    )


def run(root: Path, steps: int, episodes: int, workers: int) -> tuple[float, dict[str, Any]]:
    path = root / "scaling.toml"
    path.write_text(config(steps, episodes))
    study = load_study(path)
    layout = Layout.of(study, root=root)
    t0 = time.perf_counter()
    summary = run_study(study, layout, workers=workers, use_ray=workers > 1, log=lambda _line: None)
    wall = time.perf_counter() - t0
    if workers > 1:
        import ray

        ray.shutdown()
    return wall, summary


def main() -> int:
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 6000
    episodes = int(sys.argv[2]) if len(sys.argv) > 2 else 20
    yard_before = python_loop_s()
    walls: dict[int, float] = {}
    summaries: dict[int, dict[str, Any]] = {}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            walls[workers], summaries[workers] = run(Path(tmp), steps, episodes, workers)
        print(f"workers {workers}: {walls[workers]:.1f} s", flush=True)
    same = figures(summaries[1]) == figures(summaries[2])
    tasks = len(summaries[1]["runs"]) + sum(len(r["results"]) for r in summaries[1]["runs"])
    record = {
        "benchmark": "study-scaling",
        "study": "2 variants (k1, scan-only) x 2 seeds on the k1 recipe, paper suite",
        "train_steps_per_run": steps,
        "episodes_per_scenario": episodes,
        "tasks": tasks,
        "wall_s": {"workers_1": walls[1], "workers_2": walls[2]},
        "speedup_2_over_1": walls[1] / walls[2],
        "identical_figures": same,
        "machine": {
            "platform": platform.platform(),
            "python": platform.python_version(),
            "python_loop_s_before": round(yard_before, 3),
            "python_loop_s_after": round(python_loop_s(), 3),
        },
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    write_json(OUT, record)
    print(f"speedup 2 workers over 1: {record['speedup_2_over_1']:.2f}x; identical figures: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
