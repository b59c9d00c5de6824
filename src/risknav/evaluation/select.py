"""``risknav select``: pick a training run's checkpoint on held-out validation episodes.

Training exports a policy file at every validation point (``checkpoints/policy_<steps>.npz``), judged
then on few episodes. This re-scores each of them on more validation episodes of the four paper tests
(or the scenarios given with ``--tests``) and the training crowd, with seeds from 900,000: disjoint
from training (below 900,000) and from evaluation (1,000,000 onwards). It ranks them by the worst test
success rate, then the mean, then collisions, and copies the winner to ``selected.npz`` in the run
folder, with the scores in ``selection.json``.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
from pathlib import Path
from typing import Any

from risknav.agents.td3 import load_policy_file
from risknav.config import VALIDATION_SEED
from risknav.evaluation.rollout import evaluate_many
from risknav.sim.scenarios import PAPER_TESTS


def checkpoints(run_dir: Path, min_steps: int = 0) -> list[Path]:
    found = []
    for p in (run_dir / "checkpoints").glob("policy_*.npz"):
        m = re.fullmatch(r"policy_(\d+)\.npz", p.name)
        if m and int(m.group(1)) >= min_steps:
            found.append((int(m.group(1)), p))
    return [p for _, p in sorted(found)]


def score_checkpoint(
    path: Path, episodes: int, workers: int, train_scenario: str, tests: tuple[str, ...] = PAPER_TESTS
) -> dict[str, Any]:
    policy = load_policy_file(path, str(path))
    names = list(dict.fromkeys([*tests, train_scenario]))
    results = evaluate_many(policy, names, episodes, VALIDATION_SEED, workers=workers, progress=False)
    success = {r["scenario"]: r["success_rate"] for r in results}
    collisions = sum(r["collision_rate"] for r in results if r["scenario"] in tests)
    rates = [success[s] for s in tests]
    return {
        "checkpoint": path.name,
        "success": success,
        "worst_test": min(rates),
        "mean_test": sum(rates) / len(rates),
        "test_collision_rate_sum": collisions,
    }


def select(
    run_dir: Path, episodes: int, workers: int, min_steps: int, tests: tuple[str, ...] = PAPER_TESTS
) -> dict[str, Any]:
    cands = checkpoints(run_dir, min_steps)
    if not cands:
        raise ValueError(f"{run_dir}: no checkpoints/policy_*.npz at or after {min_steps} steps")
    config = json.loads((run_dir / "run.json").read_text())["config"]
    rows = []
    for path in cands:
        row = score_checkpoint(path, episodes, workers, config["scenario"], tests)
        rows.append(row)
        print(
            f"{row['checkpoint']:>22}: worst test {row['worst_test']:.3f}  mean test "
            f"{row['mean_test']:.3f}  {config['scenario']} {row['success'][config['scenario']]:.3f}"
        )
    best = max(
        rows,
        key=lambda r: (
            r["worst_test"],
            r["mean_test"],
            -r["test_collision_rate_sum"],
            r["success"][config["scenario"]],
        ),
    )
    shutil.copyfile(run_dir / "checkpoints" / best["checkpoint"], run_dir / "selected.npz")
    summary = {
        "episodes_per_scenario": episodes,
        "validation_seed": VALIDATION_SEED,
        "selected": best["checkpoint"],
        "candidates": rows,
    }
    (run_dir / "selection.json").write_text(json.dumps(summary, indent=1))
    return summary


def ship(run_dir: Path, name: str, summary: dict[str, Any]) -> Path:
    """Copy the selected policy into the package as ``pretrained:NAME`` with its provenance: the run's
    config, commit, versions and command (``run.json``), the selection scores and the validation curve."""
    from risknav.agents.policy import PRETRAINED_DIR

    if not re.fullmatch(r"[a-z0-9][a-z0-9_-]*", name):
        raise ValueError(f"pretrained name must be lower-case letters, digits, '-' or '_', got {name!r}")
    target = PRETRAINED_DIR / f"{name}.npz"
    shutil.copyfile(run_dir / "selected.npz", target)
    provenance = {"run": run_dir.name, **json.loads((run_dir / "run.json").read_text()), "selection": summary}
    (PRETRAINED_DIR / f"{name}.json").write_text(json.dumps(provenance, indent=1))
    if (run_dir / "validation.csv").is_file():
        shutil.copyfile(run_dir / "validation.csv", PRETRAINED_DIR / f"{name}_validation.csv")
    return target


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_dir", help="a run folder written by risknav train")
    parser.add_argument("--episodes", type=int, default=50, help="validation episodes per scenario")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--min-steps", type=int, default=0, help="ignore checkpoints before this many steps")
    parser.add_argument("--ship", metavar="NAME", help="also install the winner as pretrained:NAME")
    parser.add_argument(
        "--tests",
        nargs="+",
        default=list(PAPER_TESTS),
        help="validation scenarios ranked on (default: the four 20-obstacle tests)",
    )


def run(args: argparse.Namespace) -> int:
    if args.episodes < 1:
        raise ValueError("--episodes must be >= 1")
    summary = select(Path(args.run_dir), args.episodes, args.workers, args.min_steps, tuple(args.tests))
    print(f"selected {summary['selected']} -> {Path(args.run_dir) / 'selected.npz'}")
    if args.ship:
        print(f"shipped as pretrained:{args.ship} -> {ship(Path(args.run_dir), args.ship, summary)}")
    return 0
