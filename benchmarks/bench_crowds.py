"""Crowd models' cost (SPEC 11): writes benchmarks/results/crowds.json.

Each model (social-force, orca, random-walk) with 10, 20, 40 and 80 pedestrians: its update alone and the
full env step, each timed in turns with crossing-20 and given as a ratio to it; then the full step on
registered crowd scenes and replayed ones, timed in turns with each other.
"""

import json
from pathlib import Path

from risknav.evaluation.benchmark import (
    bench_crowd_scaling,
    bench_scenarios,
    format_crowd_scaling,
    format_scenario_bench,
)

OUT = Path("benchmarks/results/crowds.json")
SCENES = ["crossing-20", "crowd-social-force", "crowd-orca-unaware", "replay-students", "replay-zara"]

if __name__ == "__main__":
    scaling = bench_crowd_scaling(steps=1000)
    scenes = bench_scenarios(SCENES, steps=2000)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({"crowd_scaling": scaling, "scenarios": scenes}, indent=2) + "\n")
    print(format_crowd_scaling(scaling))
    print(format_scenario_bench(scenes))
