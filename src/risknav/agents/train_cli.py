"""``risknav train``: arguments and entry point (imported lazily by the CLI)."""

from __future__ import annotations

import argparse

from risknav.agents.train import TrainConfig, load_train_config, train

_OVERRIDABLE = (
    "scenario",
    "exp_name",
    "seed",
    "total_steps",
    "n_envs",
    "vec_env",
    "k",
    "cp",
    "perception",
    "scan_sectors",
    "reward",
    "eval_every_steps",
)


def add_train_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", help="TOML file of TrainConfig fields (e.g. configs/k1.toml)")
    parser.add_argument("--runs-dir", default="runs", help="where run folders are created (default: runs)")
    parser.add_argument("--resume", metavar="RUN_DIR", help="continue a killed run from its last checkpoint")
    defaults = TrainConfig()
    for name in _OVERRIDABLE:
        value = getattr(defaults, name)
        parser.add_argument(
            f"--{name.replace('_', '-')}",
            dest=name,
            type=type(value),
            default=None,
            help=f"override (default {value})",
        )


def run_train(args: argparse.Namespace) -> int:
    cfg = load_train_config(args.config, {name: getattr(args, name) for name in _OVERRIDABLE})
    # resuming keeps the run's own config; only an explicit --total-steps extends it
    run_dir = train(cfg, runs_dir=args.runs_dir, resume=args.resume, total_steps=args.total_steps)
    print(f"run folder: {run_dir}")
    print(f"policy: {run_dir / 'policy.npz'} (best on validation), {run_dir / 'final.npz'} (last)")
    return 0
