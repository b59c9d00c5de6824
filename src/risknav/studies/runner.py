"""Running a study: the plan of tasks still to do, the in-process and Ray executors, the study folder.

The study folder ``studies/<name>/`` on the driver is the only state::

    runs/<variant>__s<seed>/policy.npz           the run's selected policy (small; committed)
    runs/<variant>__s<seed>/train.json           training record: provenance, validation curve, timing
    runs/<variant>__s<seed>/eval/<scenario>.json  the evaluate figures of the policy on one scenario
    summary.json                                 everything above gathered (SPEC 12), the report's input

A task is done when its file exists; files are written to a temporary name and renamed, so a killed
study never leaves a half-written one and picks up with exactly the tasks that had not finished.
``policy.npz`` is written before ``train.json``, which marks the training run as done.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from risknav.config import ConfigError
from risknav.studies.grid import Run, Study, run_config
from risknav.studies.tasks import eval_task, train_task

Log = Callable[[str], None]


class StudyError(ValueError):
    """A task of the study failed (the message names the task and the cause); a ValueError, so the CLI
    reports it on one line."""


@dataclass(frozen=True)
class Layout:
    """Where a study's files live; paths in ``summary.json`` are relative to ``root`` (the repository)."""

    root: Path
    study_dir: Path

    @classmethod
    def of(cls, study: Study, root: Path | None = None, study_dir: Path | None = None) -> Layout:
        base = (root or Path.cwd()).resolve()
        return cls(base, (study_dir or base / "studies" / study.name).resolve())

    def run_dir(self, run: Run) -> Path:
        return self.study_dir / "runs" / run.run_id

    def policy(self, run: Run) -> Path:
        return self.run_dir(run) / "policy.npz"

    def train_json(self, run: Run) -> Path:
        return self.run_dir(run) / "train.json"

    @property
    def invocations_json(self) -> Path:
        """The driver's record of each invocation that had work: start, wall-clock, workers, tasks."""
        return self.study_dir / "invocations.json"

    def eval_json(self, run: Run, scenario: str) -> Path:
        return self.run_dir(run) / "eval" / f"{scenario}.json"

    def scratch(self, run: Run) -> Path:
        return self.study_dir / ".scratch" / run.run_id

    def relative(self, path: Path) -> str:
        try:
            return path.resolve().relative_to(self.root).as_posix()
        except ValueError:
            return path.resolve().as_posix()


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file beside it and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json_atomic(path: Path, data: Any) -> None:
    write_atomic(path, (json.dumps(data, indent=1, allow_nan=False) + "\n").encode())


# ------------------------------------------------------------------------------------------------ plan
@dataclass(frozen=True)
class Plan:
    """What is left to do: runs to train and ``(run, scenario)`` evaluations."""

    train: tuple[Run, ...]
    evaluate: tuple[tuple[Run, str], ...]
    done_train: int
    done_evaluate: int


def plan(study: Study, layout: Layout) -> Plan:
    train = tuple(r for r in study.runs if not layout.train_json(r).is_file())
    # a run trained again gets a new policy: any evaluation left from an earlier one is stale
    evals = tuple(
        (r, s)
        for r in study.runs
        for _, s in study.scenarios
        if r in train or not layout.eval_json(r, s).is_file()
    )
    total_evals = len(study.runs) * len(study.scenarios)
    return Plan(train, evals, len(study.runs) - len(train), total_evals - len(evals))


# ------------------------------------------------------------------------------------------ the store
class Store:
    """Stores task results in the study folder as they arrive, and says so on the log."""

    def __init__(
        self, study: Study, layout: Layout, todo: Plan, log: Log, summary_every_s: float = 60.0
    ) -> None:
        self.study, self.layout, self.log = study, layout, log
        self.runs = {r.run_id: r for r in study.runs}
        self.total = len(todo.train) + len(todo.evaluate)
        self.finished = 0
        self.task_s = 0.0  # the finished tasks' own wall-clock, summed (each task holds one CPU)
        self.summary_every_s = summary_every_s
        self._summary_at = time.perf_counter()

    def _count(self, text: str) -> None:
        self.finished += 1
        self.log(f"[{self.finished}/{self.total}] {text}")
        # keep summary.json current while the study runs (at most once a minute: it reads every result
        # file), so that a study killed part-way still reports what it finished
        if time.perf_counter() - self._summary_at >= self.summary_every_s:
            self.write_summary()

    def write_summary(self, **extra: Any) -> dict[str, Any]:
        self._summary_at = time.perf_counter()
        return write_summary(self.study, self.layout, **extra)

    def train_done(self, result: dict[str, Any]) -> None:
        run = self.runs[result["run_id"]]
        write_atomic(self.layout.policy(run), result["policy_npz"])
        write_json_atomic(self.layout.train_json(run), result["record"])
        shutil.rmtree(self.layout.scratch(run), ignore_errors=True)
        rec = result["record"]
        # this invocation's share: a resumed run's time before its checkpoint was spent in an earlier one
        self.task_s += float(rec["train_wall_s"]) - float(rec.get("train_wall_s_before_resume") or 0.0)
        self._count(f"trained {run.run_id}: {rec['timesteps']} steps policy, {rec['train_wall_s']:.0f} s")

    def eval_done(self, result: dict[str, Any]) -> None:
        run = self.runs[result["run_id"]]
        write_json_atomic(self.layout.eval_json(run, result["scenario"]), result)
        r = result["result"]
        self.task_s += float(result["timing"]["wall_time_s"])
        self._count(
            f"evaluated {run.run_id} on {result['scenario']}: success {r['success_rate']:.2f} "
            f"collision {r['collision_rate']:.2f}, {result['timing']['wall_time_s']:.0f} s"
        )


def train_args(study: Study, layout: Layout, run: Run, local: bool) -> tuple[Any, ...]:
    scratch = str(layout.scratch(run)) if local else None
    return (run.run_id, run_config(run), study.select_episodes, study.select_min_steps, scratch)


def eval_args(study: Study, layout: Layout, run: Run, scenario: str, trained: Any) -> tuple[Any, ...]:
    name = layout.relative(layout.policy(run))
    return (run.run_id, trained, name, scenario, study.episodes, study.eval_seed, study.eval_max_steps)


# -------------------------------------------------------------------------------------- the executors
def run_in_process(study: Study, layout: Layout, todo: Plan, store: Store) -> None:
    """Every task in this process, one after the other: each run's training, then its evaluations."""
    trained: dict[str, dict[str, Any]] = {}
    for run in todo.train:
        result = train_task(*train_args(study, layout, run, local=True))
        store.train_done(result)
        trained[run.run_id] = result
    for run, scenario in todo.evaluate:
        source = trained.get(run.run_id) or layout.policy(run).read_bytes()
        store.eval_done(eval_task(*eval_args(study, layout, run, scenario, source)))


def run_study(
    study: Study,
    layout: Layout,
    *,
    workers: int = 1,
    address: str | None = None,
    use_ray: bool | None = None,
    log: Log = print,
    summary_every_s: float = 60.0,
) -> dict[str, Any]:
    """Run what is left of ``study`` and write ``summary.json``; returns the summary.

    ``use_ray`` None: Ray when ``workers > 1`` or an ``address`` is given, else in-process. While tasks
    finish, ``summary.json`` is rewritten at most every ``summary_every_s`` seconds.
    """
    if workers < 1:
        raise ConfigError(f"workers must be >= 1, got {workers}")
    todo = plan(study, layout)
    store = Store(study, layout, todo, log, summary_every_s)
    log(
        f"study {study.name}: {len(todo.train)} training runs and {len(todo.evaluate)} evaluations to do "
        f"({todo.done_train} runs and {todo.done_evaluate} evaluations already done)"
    )
    start = time.perf_counter()
    started = datetime.now(UTC).isoformat(timespec="seconds")
    ray_wanted = (workers > 1 or address is not None) if use_ray is None else use_ray
    completed = False
    try:
        if todo.train or todo.evaluate:
            if ray_wanted:
                from risknav.studies.on_ray import run_on_ray

                run_on_ray(study, layout, todo, store, workers, address)
            else:
                run_in_process(study, layout, todo, store)
        completed = True
    finally:  # stopped, interrupted or with failed tasks: the summary still holds what finished
        wall = time.perf_counter() - start
        if store.total:
            record_invocation(
                layout,
                {
                    "started": started,
                    "wall_s": wall,
                    "workers": workers,
                    "ray": ray_wanted,
                    "cluster": address is not None,
                    "tasks_planned": store.total,
                    "tasks_finished": store.finished,
                    "task_s": store.task_s,
                    "stopped_early": not completed,
                },
            )
        summary = store.write_summary(last_invocation_wall_s=wall)
    return summary


def record_invocation(layout: Layout, record: dict[str, Any]) -> None:
    """Append one invocation's record to ``invocations.json`` (a list; rewritten atomically)."""
    path = layout.invocations_json
    records = json.loads(path.read_text()) if path.is_file() else []
    records.append(record)
    write_json_atomic(path, records)


# ------------------------------------------------------------------------------------------ summary
def write_summary(study: Study, layout: Layout, **extra: Any) -> dict[str, Any]:
    """Rebuild ``summary.json`` from the study folder (plus ``extra`` keys), write it, return it."""
    summary = build_summary(study, layout)
    summary.update(extra)
    write_json_atomic(layout.study_dir / "summary.json", summary)
    return summary


def build_summary(study: Study, layout: Layout) -> dict[str, Any]:
    """``summary.json`` from the study folder's files alone (only finished work appears in it)."""
    runs = []
    for run in study.runs:
        if not layout.train_json(run).is_file():
            continue
        record = json.loads(layout.train_json(run).read_text())
        results: dict[str, Any] = {}
        eval_s: dict[str, float] = {}
        for _, scenario in study.scenarios:
            path = layout.eval_json(run, scenario)
            if path.is_file():
                stored = json.loads(path.read_text())
                results[scenario] = stored["result"]
                eval_s[scenario] = stored["timing"]["wall_time_s"]
        selection = record.get("selection") or {}
        runs.append(
            {
                "variant": run.variant,
                "seed": run.seed,
                "policy": layout.relative(layout.policy(run)),
                "config": run_config(run),
                "timesteps": record["timesteps"],
                "selected": selection.get("selected"),
                "git_commit": record["provenance"].get("git_commit", ""),
                "results": results,
                "timing": {
                    "train_wall_s": record["train_wall_s"],
                    "resumed": bool(record.get("resumed")),
                    "train_wall_s_before_resume": record.get("train_wall_s_before_resume"),
                    "eval_wall_s": eval_s,
                },
            }
        )
    todo = plan(study, layout)
    invocations = json.loads(layout.invocations_json.read_text()) if layout.invocations_json.is_file() else []
    return {
        "study": study.describe(),
        "suites": {
            s: [n for g, n in study.scenarios if g == s] for s in dict.fromkeys(g for g, _ in study.scenarios)
        },
        "complete": not todo.train and not todo.evaluate,
        "runs": runs,
        "invocations": invocations,
    }
