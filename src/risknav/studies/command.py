"""``risknav study``: arguments, the dry-run plan with its cost estimate, and the entry point (imported
lazily by the CLI)."""

from __future__ import annotations

import argparse
import json
import signal
from importlib.util import find_spec
from pathlib import Path

from risknav.config import ConfigError
from risknav.studies.grid import Study, load_study
from risknav.studies.runner import Layout, Plan, plan, run_study, write_summary

VALIDATION_SCENARIOS = 5
"""Scenarios a legacy run validates on (its training crowd and the four paper tests)."""


def _measured(study: Study, layout: Layout) -> tuple[float | None, dict[str, float]]:
    """Training steps/s and per-suite seconds per episode measured by this study's finished tasks."""
    steps = wall = 0.0
    per_suite: dict[str, list[float]] = {}
    suite_of = {n: g for g, n in study.scenarios}
    for run in study.runs:
        if layout.train_json(run).is_file():
            rec = json.loads(layout.train_json(run).read_text())
            steps += run.config.total_steps
            wall += rec["train_wall_s"]
        for _, scenario in study.scenarios:
            path = layout.eval_json(run, scenario)
            if path.is_file():
                stored = json.loads(path.read_text())
                per = stored["timing"]["wall_time_s"] / stored["result"]["episodes"]
                per_suite.setdefault(suite_of[scenario], []).append(per)
    rate = steps / wall if wall > 0 else None
    return rate, {s: sum(v) / len(v) for s, v in per_suite.items()}


def estimate(study: Study, layout: Layout, todo: Plan, workers: int) -> dict[str, float]:
    """Core-seconds left for training (with validation and selection) and evaluation, and the wall-clock
    with ``workers`` task slots (never below the longest single training run)."""
    rate, per_episode = _measured(study, layout)
    train_rate = rate or study.cost.train_steps_per_s
    suite_of = {n: g for g, n in study.scenarios}

    def episode_s(suite_name: str) -> float:
        return per_episode.get(suite_name) or study.cost.per_episode(suite_name)

    train_s = 0.0
    for run in todo.train:
        train_s += run.config.total_steps / train_rate
        if study.select_episodes:
            points = run.config.total_steps // run.config.eval_every_steps
            train_s += points * VALIDATION_SCENARIOS * study.select_episodes * episode_s("paper")
    eval_s = sum(study.episodes * episode_s(suite_of[s]) for _, s in todo.evaluate)
    longest = max((r.config.total_steps / train_rate for r in todo.train), default=0.0)
    return {
        "train_core_s": train_s,
        "eval_core_s": eval_s,
        "wall_s": max((train_s + eval_s) / workers, longest),
        "train_steps_per_s": train_rate,
        "measured": float(rate is not None or bool(per_episode)),
    }


def dry_run(study: Study, layout: Layout, workers: int) -> str:
    todo = plan(study, layout)
    cost = estimate(study, layout, todo, workers)
    budgets = sorted({r.config.total_steps for r in study.runs})
    lines = [
        f"study {study.name} ({study.source}) -> {layout.relative(layout.study_dir)}",
        f"  variants: {', '.join(study.variants)}",
        f"  seeds: {', '.join(map(str, study.seeds))}; training budget "
        f"{', '.join(map(str, budgets))} steps per run",
        f"  evaluation: {len(study.scenarios)} scenarios x {study.episodes} episodes, "
        f"seeds from {study.eval_seed}",
        f"  training runs: {len(study.runs)} ({todo.done_train} done, {len(todo.train)} to do)",
        f"  evaluations: {len(study.runs) * len(study.scenarios)} ({todo.done_evaluate} done, "
        f"{len(todo.evaluate)} to do)",
        f"  estimate ({'measured by finished tasks' if cost['measured'] else 'from the [cost] table'}): "
        f"training {cost['train_core_s'] / 3600:.1f} core-h at {cost['train_steps_per_s']:.0f} steps/s, "
        f"evaluation {cost['eval_core_s'] / 3600:.1f} core-h; about {cost['wall_s'] / 3600:.1f} h "
        f"wall-clock with {workers} worker(s)",
    ]
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", required=True, help="study config (e.g. configs/studies/paper.toml)")
    parser.add_argument(
        "--workers",
        type=int,
        default=1,
        help="task slots: 1 runs every task in this process; more run them on a local Ray instance "
        "(the cluster extra)",
    )
    parser.add_argument("--ray-address", metavar="ADDR", help="run the tasks on this existing Ray cluster")
    parser.add_argument("--dry-run", action="store_true", help="print the plan and its cost; run nothing")
    parser.add_argument("--report", action="store_true", help="regenerate the report from summary.json only")
    parser.add_argument(
        "--summary",
        action="store_true",
        help="rebuild summary.json from the study folder's finished tasks; run nothing",
    )
    parser.add_argument("--study-dir", help="the study folder (default: studies/<name>)")
    parser.add_argument(
        "--report-out", default="docs/studies.md", help="report file (default docs/studies.md)"
    )
    parser.add_argument(
        "--img-dir", default="docs/img", help="folder of the report's plots (default docs/img)"
    )


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    if args.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {args.workers}")
    study = load_study(args.config)
    layout = Layout.of(study, study_dir=Path(args.study_dir) if args.study_dir else None)
    if args.report:
        from risknav.studies.report import write_report

        out = write_report(layout.study_dir / "summary.json", Path(args.report_out), Path(args.img_dir))
        print(f"report: {out}")
        return 0
    if args.dry_run:
        print(dry_run(study, layout, args.workers))
        return 0
    if args.summary:
        summary = write_summary(study, layout)
        state = "complete" if summary["complete"] else "incomplete"
        where = layout.relative(layout.study_dir / "summary.json")
        print(f"summary ({state}, {len(summary['runs'])} runs): {where}")
        return 0
    if (args.workers > 1 or args.ray_address) and find_spec("ray") is None:
        raise ModuleNotFoundError("ray is not installed", name="ray")
    for module in ("torch", "stable_baselines3"):
        if plan(study, layout).train and find_spec(module) is None:
            raise ModuleNotFoundError(f"{module} is not installed", name=module)
    # `kill PID` stops a study like Ctrl-C: what finished is kept and summary.json written (a rerun
    # resumes); tasks in flight are lost back to their last checkpoint
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        summary = run_study(study, layout, workers=args.workers, address=args.ray_address)
    finally:
        signal.signal(signal.SIGTERM, previous)
    state = "complete" if summary["complete"] else "incomplete"
    print(f"summary ({state}): {layout.relative(layout.study_dir / 'summary.json')}")
    where = f" --study-dir {args.study_dir}" if args.study_dir else ""
    print(f"report: risknav study --config {args.config}{where} --report")
    return 0
