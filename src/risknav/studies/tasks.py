"""The two kinds of study task, as plain functions of plain data (so Ray can ship them to any node).

A task never writes into the study folder: it returns its result as data and the driver stores it
(:mod:`risknav.studies.runner`), so a cluster needs no shared filesystem. Training works in a scratch
folder: on the driver's machine it lies under the study folder, so a killed run resumes from its last
checkpoint; on a remote node it is a temporary folder.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

from risknav.agents.td3 import load_policy_file
from risknav.agents.train import TrainConfig, checkpoint_wall_s, train
from risknav.config import from_mapping
from risknav.evaluation.rollout import evaluate_many
from risknav.evaluation.select import select

TIMING_KEYS = ("wall_time_s", "steps_per_second")
"""Evaluate-JSON keys that depend on the machine, not on the policy: kept apart from the figures."""


def _scratch(scratch: str | None) -> tuple[Path, bool]:
    """The training folder and whether it is temporary (a remote node, or the path cannot be made)."""
    if scratch is not None:
        try:
            path = Path(scratch)
            path.mkdir(parents=True, exist_ok=True)
            return path, False
        except OSError:
            pass
    return Path(tempfile.mkdtemp(prefix="risknav-study-")), True


def _resumable(work: Path) -> Path | None:
    """A run folder of an earlier, killed attempt that has a checkpoint to resume from; attempts that died
    before their first checkpoint are removed (their partial validation files would mislead the new run)."""
    found = None
    for run_json in sorted(work.glob("*/run.json")):
        run_dir = run_json.parent
        if (run_dir / "checkpoints" / "latest_model.zip").is_file() and found is None:
            found = run_dir
        else:
            shutil.rmtree(run_dir)
    return found


def _validation_rows(run_dir: Path) -> list[dict[str, float]]:
    path = run_dir / "validation.csv"
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        return [{k: float(v) for k, v in row.items() if v not in ("", None)} for row in csv.DictReader(f)]


def train_task(
    run_id: str,
    config: dict[str, Any],
    select_episodes: int,
    select_min_steps: int,
    scratch: str | None,
) -> dict[str, Any]:
    """Train one run and pick its policy; returns ``{"run_id", "policy_npz": bytes, "record": {...}}``.

    The policy is the training's best-on-validation export, or with ``select_episodes > 0`` the
    checkpoint that :func:`risknav.evaluation.select.select` re-scores best on that many validation
    episodes per scenario.
    """
    cfg = from_mapping(TrainConfig, config, run_id)
    work, temporary = _scratch(scratch)
    start = time.perf_counter()
    log = io.StringIO()
    try:
        resume = _resumable(work)
        before = checkpoint_wall_s(resume) if resume is not None else 0.0
        with contextlib.redirect_stdout(log):
            run_dir = train(cfg, runs_dir=work, resume=resume)
            chosen = run_dir / "policy.npz"
            selection: dict[str, Any] | None = None
            if select_episodes > 0:
                selection = select(run_dir, select_episodes, 1, select_min_steps)
                chosen = run_dir / "selected.npz"
        policy = load_policy_file(chosen)
        record = {
            "run_id": run_id,
            "resumed": resume is not None,
            "timesteps": int(policy.meta.get("timesteps", 0)),
            "selection": selection,
            "validation": _validation_rows(run_dir),
            "provenance": json.loads((run_dir / "run.json").read_text()),
            # this attempt's wall-clock plus, for a resumed run, the earlier attempts' up to the checkpoint
            # (0 for checkpoints written before that was recorded)
            "train_wall_s": time.perf_counter() - start + before,
            "train_wall_s_before_resume": before,
        }
        return {"run_id": run_id, "policy_npz": chosen.read_bytes(), "record": record}
    finally:
        if temporary:
            shutil.rmtree(work, ignore_errors=True)


def eval_task(
    run_id: str,
    trained: dict[str, Any] | bytes,
    policy_name: str,
    scenario: str,
    episodes: int,
    seed: int,
    max_steps: int | None,
) -> dict[str, Any]:
    """Evaluate a run's policy (the bytes of its ``.npz``, or a :func:`train_task` result) on one
    scenario; returns ``{"run_id", "scenario", "result": figures, "timing": {...}}`` where ``result`` is
    the evaluate JSON without ``per_episode`` and the machine-dependent timing keys."""
    data = trained if isinstance(trained, bytes) else trained["policy_npz"]
    with tempfile.TemporaryDirectory(prefix="risknav-eval-") as tmp:
        path = Path(tmp) / "policy.npz"
        path.write_bytes(data)
        policy = load_policy_file(path, policy_name)
        (result,) = evaluate_many(policy, [scenario], episodes, seed, progress=False, max_steps=max_steps)
    result.pop("per_episode")
    timing = {k: result.pop(k) for k in TIMING_KEYS}
    return {"run_id": run_id, "scenario": scenario, "result": result, "timing": timing}
