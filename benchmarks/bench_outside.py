"""Scenes outside every suite: writes benchmarks/results/outside.json.

Fifteen scenes in `benchmarks/scenarios/outside/`. Ten were written after `pretrained:crowd` was chosen:
bigger halls, a corridor with counter-flow, pillars, clutter and thin poles, a dense cooperative crowd,
fast blind walkers, a training-only recording replayed faster, and a wall between start and goal. Three
more with walls in the way (an office of three rooms joined by doors, an L-shaped corridor, an S-bend)
were written after the route's memory changed ("A memory without ghosts"), and two with dead ends (a
bay closed at its far end, store aisles closed at one end) while a change to the route was on
validation ("Turning round"), before any policy ran on them. No policy was trained, selected or tuned
on them. The corridor and the wall scene did show the route's faults, which were then traced and
mended on training and validation rooms, and the office scene a fault that no candidate mended on
validation (docs/design.md). They say how the shipped policy does
where nothing registered goes. Each policy runs every scene for EPISODES episodes from the evaluation
seeds, two workers.

    python benchmarks/bench_outside.py [EPISODES] [POLICY ...]

Default: 50 episodes; `pretrained:crowd`, its network behind the filter it drove behind before the goal
horizon (`shield?spread_mps=0.03&keep_off_static=1:pretrained:crowd-v16-seed1`), `baseline:range-mpc` and
`baseline:cp-avoid`.
"""

import json
import sys
import time
from pathlib import Path

from risknav.config import EVALUATION_SEED
from risknav.evaluation.rollout import evaluate_many

OUT = Path("benchmarks/results/outside.json")
SCENES = sorted(Path("benchmarks/scenarios/outside").glob("*.toml"))
POLICIES = [
    "pretrained:crowd",
    "shield?spread_mps=0.03&keep_off_static=1:pretrained:crowd-v16-seed1",
    "baseline:range-mpc",
    "baseline:cp-avoid",
]
KEEP = (
    "success_rate",
    "collision_rate",
    "timeout_rate",
    "robot_at_fault_rate",
    "path_length_m",
    "arrival_time_s",
)


def main(argv: list[str]) -> int:
    episodes = int(argv[0]) if argv else 50
    policies = argv[1:] or POLICIES
    rows = []
    for policy in policies:
        start = time.perf_counter()
        results = evaluate_many(policy, [str(s) for s in SCENES], episodes, EVALUATION_SEED, workers=2,
                                progress=False)  # fmt: skip
        for r in results:
            rows.append({"policy": policy, "scenario": r["scenario"], **{k: r.get(k) for k in KEEP}})
        print(f"{policy}: {time.perf_counter() - start:.0f} s", file=sys.stderr, flush=True)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({"episodes": episodes, "seed": EVALUATION_SEED, "rows": rows}, indent=1) + "\n")
    width = max(len(p) for p in policies)
    print(f"{'scenario':<28} {'policy':<{width}}  success %  collision %  robot's fault %  arrival s  path m")
    for r in sorted(rows, key=lambda r: (r["scenario"], policies.index(r["policy"]))):
        arrival = "-" if r["arrival_time_s"] is None else f"{r['arrival_time_s']:.1f}"
        path = "-" if r["path_length_m"] is None else f"{r['path_length_m']:.2f}"
        fault = "-" if r["robot_at_fault_rate"] is None else f"{100 * r['robot_at_fault_rate']:.0f}"
        print(
            f"{r['scenario']:<28} {r['policy']:<{width}}  {100 * r['success_rate']:9.0f}  "
            f"{100 * r['collision_rate']:11.0f}  {fault:>15}  {arrival:>9}  {path:>6}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
