"""Evaluation speed (SPEC 11): the four 20-obstacle tests x 100 episodes on 2 workers.

Writes benchmarks/results/evaluate.json with the wall time beside the per-scenario results; with another
policy as the argument (``pretrained:crowd``, which drives behind its safety filter, say), writes
``evaluate_<policy>.json`` instead, so two policies timed one after the other compare as a ratio.
"""

import json
import sys
import time

from risknav.cli import main

POLICY = sys.argv[1] if len(sys.argv) > 1 else "pretrained:k1"

if __name__ == "__main__":
    default = POLICY == "pretrained:k1"
    stem = "evaluate" if default else "evaluate_" + POLICY.replace(":", "_").replace("/", "_")
    out = f"benchmarks/results/{stem}_runs.json"
    t0 = time.perf_counter()
    code = main(
        ["evaluate", "--policy", POLICY, "--scenario", "crossing-20", "towards-20", "ahead-20", "random-20"]
        + ["--episodes", "100", "--workers", "2", "--no-progress", "--json", out]
    )
    wall = time.perf_counter() - t0
    summary = {
        "policy": POLICY,
        "episodes_per_test": 100,
        "workers": 2,
        "wall_time_s": round(wall, 1),
        "target_s": 120,
    }
    with open(f"benchmarks/results/{stem}.json", "w") as f:
        json.dump(summary, f, indent=1)
    print(json.dumps(summary))
    raise SystemExit(code)
