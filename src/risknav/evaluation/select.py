"""``risknav select``: pick a training run's checkpoint on held-out validation episodes.

Training exports a policy file at every validation point (``checkpoints/policy_<steps>.npz``), judged
then on few episodes. This re-scores each of them on more validation episodes, with seeds from 900,000:
disjoint from training (below 900,000) and from evaluation (1,000,000 onwards), and copies the winner to
``selected.npz`` in the run folder, with the scores in ``selection.json``.

- A run trained across crowds (or with a ``validation`` set) is scored on its own validation set:
  generated rooms seeded from 900,000 and training scenarios, never a test suite (``--tests`` replaces
  the set and is checked the same way). Ranked by the validation score (the mean over the groups: each
  generator preset's rooms, each named scenario), then the worst group, then collisions.
- A legacy single-scenario run is scored on the four paper tests (or ``--tests``) and its training
  crowd, ranked by the worst test success rate, then the mean, then collisions.

``risknav select --pool SRC ... --out DIR`` chooses among runs instead: each source is a run folder (its
``selected.npz``, chosen on its own validation set) or a shipped ``pretrained:NAME``, and all of them are
scored on one validation set (``POOL_VALIDATION``, or ``--tests``), ranked as above. Since the spread
between seeds of one recipe is larger than between recipes, a shipped policy is chosen this way among
every seed trained, not taken from one run (docs/design.md, "Choosing among runs").
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import shlex
import shutil
import sys
from pathlib import Path
from typing import Any

from risknav.agents.policy import load_policy
from risknav.agents.route import REVISION as ROUTE_REVISION
from risknav.agents.shield import ShieldConfig, ShieldedPolicy
from risknav.agents.td3 import (
    GOAL_HORIZON_KEY,
    goal_horizon,
    load_policy_file,
    weights_digest,
    with_header,
)
from risknav.agents.train import TrainConfig
from risknav.config import VALIDATION_SEED, from_mapping
from risknav.evaluation.rollout import evaluate_many
from risknav.sim import DYNAMICS_REVISION
from risknav.sim.generator import GENERATOR_PRESETS, room_prefix
from risknav.sim.mix import check_validation_seeds, validation_set
from risknav.sim.scenario import Scenario
from risknav.sim.scenarios import PAPER_TESTS

ROOM_EPISODES = 10
"""Default validation episodes per generated room (``--room-episodes``)."""
POOL_VALIDATION = (
    "generated",
    "generated-reactive",
    "generated-stream",
    "train",
    "train-fast",
    "generated-intercept",
    "generated-intercept-blind",
    "generated-fast",
    "generated-corridor-blind",
    "generated-crowd-blind",
    "generated-lane-blind",
    "generated-replay",
)
"""The validation set a pool of runs is ranked on (``--pool`` without ``--tests``): the generated presets
the recipes train on, a generated counterpart of each kind of crowd the targets name that they do not
(``generated-fast`` for the v1 fast tests, ``generated-corridor-blind``, ``generated-crowd-blind`` and
``generated-lane-blind`` for the social suite's blind walkers, ``generated-replay`` for its replayed
scenes, every room over a training-only recording), and the two training crowds on validation seeds;
rooms from the default generator."""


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
        "checkpoint": path if isinstance(path, str) else path.name,
        "success": success,
        "worst_test": min(rates),
        "mean_test": sum(rates) / len(rates),
        "test_collision_rate_sum": collisions,
    }


def score_on_set(
    path: Path | str,
    plan: list[tuple[str, Scenario, int]],
    workers: int,
    shield: bool | ShieldConfig = False,
    seed: int = VALIDATION_SEED,
) -> dict[str, Any]:
    """Score a checkpoint (or a ``baseline:NAME``) on a validation set: ``(group, scenario, episodes)``
    triples, each scenario's episodes seeded from ``seed``; with ``shield``, behind the scan-only safety
    filter (``shield:``: its default constants, or the given ones), unless the file drives behind its own
    (its header says so)."""
    policy: Any = path
    if not isinstance(path, str):  # a file: behind the filter its header names (a run trained behind it)
        policy = load_policy(str(path))
    config = _shield_config(shield)
    if config is not None and not isinstance(policy, ShieldedPolicy):
        inner = load_policy(policy) if isinstance(policy, str) else policy
        # named as its spec: evaluation workers rebuild it from that name
        policy = ShieldedPolicy(inner, config, name=f"{config.spec_prefix()}{path}")
    success: dict[str, float] = {}
    groups: dict[str, list[float]] = {}
    collisions = 0.0
    for n in sorted({episodes for _, _, episodes in plan}):
        part = [(group, scen) for group, scen, episodes in plan if episodes == n]
        results = evaluate_many(policy, [scen for _, scen in part], n, seed, workers=workers, progress=False)
        for (group, _), r in zip(part, results, strict=True):
            success[r["scenario"]] = r["success_rate"]
            groups.setdefault(group, []).append(r["success_rate"])
            collisions += r["collision_rate"]
    means = {g: sum(v) / len(v) for g, v in groups.items()}
    return {
        "checkpoint": path if isinstance(path, str) else path.name,
        "success": success,
        "groups": means,
        "score": sum(means.values()) / len(means),
        "worst_group": min(means.values()),
        "collision_rate_sum": collisions,
    }


def validation_plan(
    cfg: TrainConfig,
    names: tuple[str, ...] | None,
    rooms: int | None,
    episodes: int,
    room_episodes: int,
    seed: int = VALIDATION_SEED,
) -> list[tuple[str, Scenario, int]]:
    """The run's validation set (or ``names``) as ``(group, scenario, episodes)``, its rooms from ``seed``
    (and every episode seeded from it, a named scenario's ``episodes`` too); test suites refused."""
    chosen = names or cfg.validation_names or ()
    rooms = cfg.validation_rooms if rooms is None else rooms
    check_validation_seeds(seed, max(episodes, room_episodes), "validation episodes")
    pairs = validation_set(chosen, rooms, cfg.generator, seed)
    return [
        (
            f"{room_prefix(g)}_mean" if g in GENERATOR_PRESETS else g,
            s,
            room_episodes if g in GENERATOR_PRESETS else episodes,
        )
        for g, s in pairs
    ]


def select(
    run_dir: Path,
    episodes: int,
    workers: int,
    min_steps: int,
    tests: tuple[str, ...] | None = None,
    rooms: int | None = None,
    room_episodes: int = ROOM_EPISODES,
) -> dict[str, Any]:
    cands = checkpoints(run_dir, min_steps)
    if not cands:
        raise ValueError(f"{run_dir}: no checkpoints/policy_*.npz at or after {min_steps} steps")
    config = json.loads((run_dir / "run.json").read_text())["config"]
    cfg = from_mapping(TrainConfig, config, str(run_dir / "run.json"))
    if cfg.validation_names is not None:
        return _select_on_set(run_dir, cands, cfg, tests, rooms, episodes, room_episodes, workers)
    tests = PAPER_TESTS if tests is None else tests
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


def _select_on_set(
    run_dir: Path,
    cands: list[Path],
    cfg: TrainConfig,
    names: tuple[str, ...] | None,
    rooms: int | None,
    episodes: int,
    room_episodes: int,
    workers: int,
) -> dict[str, Any]:
    plan = validation_plan(cfg, names, rooms, episodes, room_episodes)
    labelled = [(path.name, path) for path in cands]
    return _rank_on_set(labelled, "checkpoint", plan, workers, episodes, room_episodes, run_dir)


def _rank_on_set(
    candidates: list[tuple[str, Path]],
    key: str,
    plan: list[tuple[str, Scenario, int]],
    workers: int,
    episodes: int,
    room_episodes: int,
    out_dir: Path,
    shield: bool | ShieldConfig = False,
    seed: int = VALIDATION_SEED,
) -> dict[str, Any]:
    """Score ``(label, policy file)`` candidates on ``plan``, its episodes seeded from ``seed`` (``shield``:
    each behind the safety filter), rank them (mean over groups, then the worst group, then fewer
    collisions), copy the best to ``out_dir/selected.npz`` and write the summary (each row's label under
    ``key``) to ``out_dir/selection.json``. A candidate already scored there with the same episodes, seed,
    filter and simulator (``DYNAMICS_REVISION``), from a file with the same digest, keeps its rates
    instead of being re-run (the episodes are seeded, so they would come out the same), and only the
    scenarios of ``plan`` that its row lacks are scored: a pool grows in candidates and in validation
    groups without rescoring. The file is rewritten after each newly scored candidate (``"complete":
    false`` until the end), so a pool stopped half-way resumes with what it had scored."""
    validation = sorted({s.name for _, s, _ in plan})
    config = _shield_config(shield)
    record = None if config is None else config.record()
    route = ROUTE_REVISION if config is not None and config.route else None  # the memory's rules
    done: dict[tuple[str, str], dict[str, Any]] = {}
    previous = out_dir / "selection.json"
    if previous.is_file():
        old = json.loads(previous.read_text())
        if (
            old.get("episodes_per_scenario"),
            old.get("episodes_per_room"),
            old.get("shield"),
            old.get("dynamics", 1),
            old.get("route_revision", None if route is None else 1),  # rows from before the revision: 1
            old.get("validation_seed", VALIDATION_SEED),
        ) == (episodes, room_episodes, record, DYNAMICS_REVISION, route, seed):
            done = {(r[key], r["sha256"]): r for r in old["candidates"] if key in r and "sha256" in r}
    head = {
        "episodes_per_scenario": episodes,
        "episodes_per_room": room_episodes,
        "validation_seed": seed,
        "validation": validation,
        "shield": record,
        "dynamics": DYNAMICS_REVISION,
        **({} if route is None else {"route_revision": route}),
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    for label, path in candidates:
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        kept = done.pop((label, digest), None)
        if kept is not None and not set(kept.get("success", {})) <= set(validation):
            kept = None  # scored on scenarios this set no longer has: its collision count cannot be split
        missing = plan if kept is None else [t for t in plan if t[1].name not in kept["success"]]
        row = kept or {}
        if missing:
            row = _merged(row, score_on_set(path, missing, workers, shield=shield, seed=seed), plan)
        row = {key: label, **row, "sha256": digest, "weights_sha256": weights_digest(path)}
        rows.append(row)
        if missing:  # after each newly scored row, so a stopped pool resumes where it was (rows kept)
            _write_json(out_dir / "selection.json", {**head, "complete": False, "selected": None,
                                                     "candidates": rows + list(done.values())})  # fmt: skip
        groups = "  ".join(f"{g} {v:.3f}" for g, v in row["groups"].items())
        note = "" if kept is None else "  (kept)" if not missing else f"  (kept, {len(missing)} scored)"
        print(
            f"{label:>22}: score {row['score']:.3f}  worst {row['worst_group']:.3f}  {groups}{note}",
            flush=True,
        )
    best = max(rows, key=_rank_key)
    shutil.copyfile(dict(candidates)[best[key]], out_dir / "selected.npz")
    summary = {**head, "selected": best[key], "candidates": rows}
    _write_json(out_dir / "selection.json", summary)
    return summary


def _write_json(path: Path, data: dict[str, Any]) -> None:
    """Write ``data`` so that a reader (or a stop half-way) never sees half a file."""
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    tmp.replace(path)


def _merged(
    kept: dict[str, Any], new: dict[str, Any], plan: list[tuple[str, Scenario, int]]
) -> dict[str, Any]:
    """A row on ``plan`` from a kept row's rates and a new row's (on the scenarios the kept one lacks)."""
    if not kept:
        return new
    success = {**kept["success"], **new["success"]}
    groups: dict[str, list[float]] = {}
    for group, scen, _ in plan:
        groups.setdefault(group, []).append(success[scen.name])
    means = {g: sum(v) / len(v) for g, v in groups.items()}
    return {
        **kept,
        "success": {scen.name: success[scen.name] for _, scen, _ in plan},
        "groups": means,
        "score": sum(means.values()) / len(means),
        "worst_group": min(means.values()),
        "collision_rate_sum": kept["collision_rate_sum"] + new["collision_rate_sum"],
    }


def pool_source(spec: str) -> tuple[Path, dict[str, Any]]:
    """A pool member's policy file and provenance: ``pretrained:NAME`` (its shipped file and JSON) or a run
    folder (its ``selected.npz`` and ``run.json``)."""
    from risknav.agents.policy import PRETRAINED_DIR

    if spec.startswith("pretrained:"):
        name = spec.split(":", 1)[1]
        path = PRETRAINED_DIR / f"{name}.npz"
        if not path.is_file():
            raise ValueError(f"--pool: no shipped policy '{spec}'")
        meta_file = PRETRAINED_DIR / f"{name}.json"
        return path, (json.loads(meta_file.read_text()) if meta_file.is_file() else {})
    run_dir = Path(spec)
    if not (run_dir / "run.json").is_file():
        raise ValueError(f"--pool: '{spec}' is neither pretrained:NAME nor a run folder with run.json")
    if not (run_dir / "selected.npz").is_file():
        raise ValueError(f"--pool: run '{spec}' has no selected.npz: run 'risknav select {spec}' first")
    selection = run_dir / "selection.json"
    return run_dir / "selected.npz", _run_provenance(
        run_dir, json.loads(selection.read_text()) if selection.is_file() else None
    )


def _run_provenance(run_dir: Path, selection: dict[str, Any] | None) -> dict[str, Any]:
    """What a shipped policy of this run carries: the run's config, commit, versions and command
    (``run.json``), its selection scores, and the teacher's phase (``teacher.json``, when it had one)."""
    provenance: dict[str, Any] = {"run": run_dir.name, **json.loads((run_dir / "run.json").read_text())}
    if selection is not None:
        provenance["selection"] = selection
    if (run_dir / "teacher.json").is_file():  # a run warm-started from a teacher: its phase's figures
        provenance["teacher"] = json.loads((run_dir / "teacher.json").read_text())
    return provenance


def select_pool(
    sources: list[str],
    out_dir: Path,
    episodes: int,
    workers: int,
    names: tuple[str, ...] | None = None,
    rooms: int = 16,
    room_episodes: int = ROOM_EPISODES,
    finalists: int = 0,
    final_rooms: int | None = None,
    references: tuple[str, ...] = (),
    shield: bool | ShieldConfig = False,
    goal_horizon_m: float | None = None,
    seed: int = VALIDATION_SEED,
) -> dict[str, Any]:
    """Score every source's policy on one validation set and copy the best to ``out_dir/selected.npz``
    (scores in ``out_dir/selection.json``). With ``finalists`` N, the best N of that round are scored
    again on ``final_rooms`` rooms per preset (default three times ``rooms``; named scenarios get their
    episodes scaled alike) in ``out_dir/final/``, and the best of those wins: the first round only sorts
    out the clearly worse, since its scores of the leaders lie within its noise. ``references``
    (``baseline:NAME`` planners) are scored on the deciding round's set for scale, never chosen. With
    ``shield`` every candidate is scored behind the scan-only safety filter (its default constants), the
    way it would then be shipped; references are scored as they are. With ``goal_horizon_m`` every
    source is scored (and the winner shipped) as a copy of its file in ``out_dir/goal-horizon/`` whose
    header has that goal horizon (``MlpPolicy``): the same layers, a goal further away read as that far.
    ``seed`` (default ``VALIDATION_SEED``) moves the whole set, rooms and episodes, to other validation
    seeds: from ``VALIDATION_SEED + R`` with ``R`` rooms per preset, a block that no selection on the
    first ``R`` rooms has seen."""
    if len(set(sources)) != len(sources):
        raise ValueError("--pool: a source is named twice")
    if finalists < 0 or (final_rooms is not None and final_rooms < 1):
        raise ValueError("--finalists must be >= 0 and --final-rooms >= 1")
    from risknav.agents.policy import load_policy

    for spec in references:
        if not spec.startswith("baseline:"):
            raise ValueError(f"--references takes baseline:NAME planners, got '{spec}'")
        load_policy(spec)  # an unknown baseline fails here, before any episode
    members = [(spec, *pool_source(spec)) for spec in sources]
    validation = TrainConfig(validation=names or POOL_VALIDATION)
    plan = validation_plan(validation, None, rooms, episodes, room_episodes, seed)
    files = [(spec, path) for spec, path, _ in members]
    if goal_horizon_m is not None:
        files = [(spec, _with_goal_horizon(spec, path, out_dir, goal_horizon_m)) for spec, path in files]
    summary = _rank_on_set(files, "source", plan, workers, episodes, room_episodes, out_dir, shield, seed)
    deciding = plan
    if 0 < finalists < len(members):
        order = sorted(summary["candidates"], key=_rank_key, reverse=True)
        chosen = {r["source"] for r in order[:finalists]}
        wide = 3 * rooms if final_rooms is None else final_rooms
        more = max(1, round(episodes * wide / rooms))
        print(f"finalists ({finalists}), on {wide} rooms per preset:", flush=True)
        final_plan = validation_plan(validation, None, wide, more, room_episodes, seed)
        final = _rank_on_set(
            [f for f in files if f[0] in chosen],
            "source",
            final_plan,
            workers,
            more,
            room_episodes,
            out_dir / "final",
            shield,
            seed,
        )
        first = [_compact(r) for r in summary["candidates"]]
        summary = {
            **final,
            "first_round": {**{k: v for k, v in summary.items() if k != "candidates"}, "candidates": first},
        }
        shutil.copyfile(out_dir / "final" / "selected.npz", out_dir / "selected.npz")
        (out_dir / "final" / "summary.json").write_text(json.dumps(summary, indent=1))
        deciding = final_plan
    if references:
        rows = []
        for spec in references:
            row = score_on_set(spec, deciding, workers, seed=seed)
            rows.append(_compact({**row, "source": spec}))
            print(
                f"{spec:>22}: score {row['score']:.3f}  worst {row['worst_group']:.3f}  (reference)",
                flush=True,
            )
        summary = {**summary, "references": rows}
        (out_dir / "references.json").write_text(json.dumps(rows, indent=1))
    if goal_horizon_m is not None:  # what a shipped winner's pool record says it was scored with
        summary = {**summary, GOAL_HORIZON_KEY: goal_horizon_m}
        if not 0 < finalists < len(members):
            _write_json(out_dir / "selection.json", summary)
    provenance = next(meta for spec, _, meta in members if spec == summary["selected"])
    (out_dir / "provenance.json").write_text(
        json.dumps({"source": summary["selected"], **provenance}, indent=1)
    )
    return summary


def _with_goal_horizon(spec: str, path: Path, out_dir: Path, metres: float) -> Path:
    """A copy of a pool member's file whose header caps the goal distance the actor reads at ``metres``."""
    goal_horizon({GOAL_HORIZON_KEY: metres}, "--goal-horizon")  # a bad value fails before any episode
    target = out_dir / "goal-horizon" / (re.sub(r"[^A-Za-z0-9_.-]+", "_", spec).strip("_.") + ".npz")
    target.parent.mkdir(parents=True, exist_ok=True)
    return with_header(path, target, {GOAL_HORIZON_KEY: metres})


def _compact(row: dict[str, Any]) -> dict[str, Any]:
    """A pool row without its per-room rates: what a summary keeps of each candidate or reference."""
    keep = ("source", "score", "worst_group", "collision_rate_sum", "groups", "sha256", "weights_sha256")
    return {k: row[k] for k in keep if k in row}


def _shield_config(shield: bool | ShieldConfig) -> ShieldConfig | None:
    """``True``: the filter's default constants; a config: those; ``False``: no filter."""
    if isinstance(shield, ShieldConfig):
        return shield
    return ShieldConfig() if shield else None


def _shield_record(shield: bool | ShieldConfig) -> dict[str, Any] | None:
    """What a summary (and a shipped file's header) records of the filter: its constants, or None."""
    config = _shield_config(shield)
    return None if config is None else config.record()


def _rank_key(row: dict[str, Any]) -> tuple[float, float, float]:
    """Higher is better: the mean over groups, then the worst group, then fewer collisions."""
    return (row["score"], row["worst_group"], -row["collision_rate_sum"])


def ship_pool(out_dir: Path, name: str, summary: dict[str, Any], command: str = "") -> Path:
    """Install a pool's winner as ``pretrained:NAME``: the winner's own provenance (command, commit,
    config, its run's selection) with the pool's command and scores under ``pool`` (each candidate's
    group scores; the per-room rates stay in ``out_dir``), and its validation curve.

    When ``pretrained:NAME`` already holds the winner's network (the same layers) and a pool, this pool
    chose something else for it, the filter it drives behind: the installed provenance, with the pool
    that chose the network, is kept, and this pool goes under ``filter_pool``."""
    from risknav.agents.policy import PRETRAINED_DIR

    _check_name(name)
    source = summary["selected"]
    provenance = json.loads((out_dir / "provenance.json").read_text())
    installed = PRETRAINED_DIR / f"{name}.json"
    same_network = (
        installed.is_file()
        and (PRETRAINED_DIR / f"{name}.npz").is_file()
        and weights_digest(PRETRAINED_DIR / f"{name}.npz") == weights_digest(out_dir / "selected.npz")
    )
    earlier = json.loads(installed.read_text()) if same_network else {}
    curve = None
    if source.startswith("pretrained:"):
        curve = PRETRAINED_DIR / f"{source.split(':', 1)[1]}_validation.csv"
    elif (Path(source) / "validation.csv").is_file():
        curve = Path(source) / "validation.csv"
    target = PRETRAINED_DIR / f"{name}.npz"
    curve_text = curve.read_text() if curve is not None and curve.is_file() else None
    if summary.get("shield") is not None:  # shipped behind the filter it was chosen with
        with_header(out_dir / "selected.npz", target, {"shield": summary["shield"]})
    else:
        shutil.copyfile(out_dir / "selected.npz", target)
    pool = {
        **{k: v for k, v in summary.items() if k not in ("candidates", "validation")},
        "command": command,
        "validation_rooms": len(summary["validation"]),
        "candidates": [_compact(r) for r in summary["candidates"]],
    }
    # the network chosen before keeps its record, and this pool is what chose its filter now
    record = {**earlier, "filter_pool": pool} if "pool" in earlier else {**provenance, "pool": pool}
    installed.write_text(json.dumps(record, indent=1))
    if curve_text is not None:
        (PRETRAINED_DIR / f"{name}_validation.csv").write_text(curve_text)
    return target


def _check_name(name: str) -> None:
    if not re.fullmatch(r"[a-z0-9][a-z0-9_-]*", name):
        raise ValueError(f"pretrained name must be lower-case letters, digits, '-' or '_', got {name!r}")


def ship(run_dir: Path, name: str, summary: dict[str, Any]) -> Path:
    """Copy the selected policy into the package as ``pretrained:NAME`` with its provenance: the run's
    config, commit, versions and command (``run.json``), the selection scores, the teacher's phase
    (``teacher.json``, when the run had one) and the validation curve."""
    from risknav.agents.policy import PRETRAINED_DIR

    _check_name(name)
    target = PRETRAINED_DIR / f"{name}.npz"
    shutil.copyfile(run_dir / "selected.npz", target)
    (PRETRAINED_DIR / f"{name}.json").write_text(json.dumps(_run_provenance(run_dir, summary), indent=1))
    if (run_dir / "validation.csv").is_file():
        shutil.copyfile(run_dir / "validation.csv", PRETRAINED_DIR / f"{name}_validation.csv")
    return target


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_dir", nargs="?", help="a run folder written by risknav train")
    parser.add_argument(
        "--pool",
        nargs="+",
        metavar="SRC",
        help="choose among runs instead: run folders (each its selected.npz) and pretrained:NAME policies, "
        "all scored on one validation set (default: POOL_VALIDATION, 16 rooms per preset); needs --out",
    )
    parser.add_argument("--out", help="with --pool: the folder for selection.json and selected.npz")
    parser.add_argument(
        "--finalists",
        type=int,
        default=0,
        help="with --pool: score the best N again on --final-rooms rooms per preset, and choose among them",
    )
    parser.add_argument(
        "--references",
        nargs="+",
        default=(),
        metavar="BASELINE",
        help="with --pool: baseline:NAME planners scored on the deciding round's set for scale, never chosen",
    )
    parser.add_argument(
        "--shield",
        action="store_true",
        help="with --pool: score every candidate behind the scan-only safety filter (shield:), and ship the "
        "winner with it",
    )
    parser.add_argument(
        "--shield-escape",
        type=float,
        default=0.0,
        metavar="S",
        help="with --shield: the filter's escape test, seconds (ShieldConfig.escape_s; default 0, off)",
    )
    parser.add_argument(
        "--shield-horizon",
        type=float,
        default=None,
        metavar="S",
        help="with --shield: how long the filter holds each action in its test, seconds "
        "(ShieldConfig.horizon_s; default its 1.2)",
    )
    parser.add_argument(
        "--shield-spread",
        type=float,
        default=0.0,
        metavar="MPS",
        help="with --shield: each track's radius grows this much per second of the filter's look-ahead "
        "(ShieldConfig.spread_mps; default 0, off)",
    )
    parser.add_argument(
        "--shield-keep-off-static",
        action="store_true",
        help="with --shield: when no command passes, never one that drives into the static returns while "
        "another keeps off them (ShieldConfig.keep_off_static; default off)",
    )
    parser.add_argument(
        "--shield-route",
        action="store_true",
        help="with --shield: show the policy a way round what its scan has shown when that stands between "
        "it and the goal (ShieldConfig.route; default off)",
    )
    parser.add_argument(
        "--goal-horizon",
        type=float,
        default=None,
        metavar="M",
        help="with --pool: score (and ship) every candidate reading a goal further than M metres as M away, "
        "on its bearing (the policy header's goal_horizon_m; default: the goal as it is)",
    )
    parser.add_argument(
        "--validation-seed",
        type=int,
        default=None,
        metavar="S",
        help=f"with --pool: the validation set's rooms and episodes from seed S (default {VALIDATION_SEED}); "
        f"{VALIDATION_SEED} + R with --rooms R: a block of rooms no selection on the first R has seen",
    )
    parser.add_argument(
        "--final-rooms",
        type=int,
        default=None,
        help="rooms per preset for the finalists (default 3x --rooms)",
    )
    parser.add_argument("--episodes", type=int, default=50, help="validation episodes per scenario")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--min-steps", type=int, default=0, help="ignore checkpoints before this many steps")
    parser.add_argument("--ship", metavar="NAME", help="also install the winner as pretrained:NAME")
    parser.add_argument(
        "--tests",
        nargs="+",
        default=None,
        help="validation scenarios ranked on (default: the run's validation set for a run trained across "
        "crowds, where test suites are refused; else the four 20-obstacle tests)",
    )
    parser.add_argument(
        "--rooms", type=int, default=None, help="generated validation rooms per preset (default: the run's)"
    )
    parser.add_argument(
        "--room-episodes",
        type=int,
        default=ROOM_EPISODES,
        help=f"validation episodes per generated room (default {ROOM_EPISODES})",
    )


def run(args: argparse.Namespace) -> int:
    if args.episodes < 1 or args.room_episodes < 1:
        raise ValueError("--episodes and --room-episodes must be >= 1")
    options = args.shield_escape or args.shield_spread or args.shield_keep_off_static or args.shield_route
    if (options or args.shield_horizon is not None) and not args.shield:
        raise ValueError(
            "--shield-escape, --shield-horizon, --shield-spread, --shield-keep-off-static and --shield-route "
            "need --shield"
        )
    shield: bool | ShieldConfig = False
    if args.shield:
        horizon = {} if args.shield_horizon is None else {"horizon_s": args.shield_horizon}
        shield = ShieldConfig(
            escape_s=args.shield_escape,
            spread_mps=args.shield_spread,
            keep_off_static=args.shield_keep_off_static,
            route=args.shield_route,
            **horizon,
        )
    tests = tuple(args.tests) if args.tests else None
    if args.pool:
        if args.run_dir or not args.out:
            raise ValueError("--pool takes its sources instead of a run folder, and needs --out DIR")
        out = Path(args.out)
        rooms = 16 if args.rooms is None else args.rooms
        summary = select_pool(
            args.pool,
            out,
            args.episodes,
            args.workers,
            tests,
            rooms,
            args.room_episodes,
            args.finalists,
            args.final_rooms,
            tuple(args.references),
            shield,
            args.goal_horizon,
            VALIDATION_SEED if args.validation_seed is None else args.validation_seed,
        )
        print(f"selected {summary['selected']} -> {out / 'selected.npz'}")
        if args.ship:
            command = shlex.join(sys.argv)  # as run.json records a training command
            print(f"shipped as pretrained:{args.ship} -> {ship_pool(out, args.ship, summary, command)}")
        return 0
    if args.goal_horizon is not None:
        raise ValueError("--goal-horizon is a --pool option")
    if args.validation_seed is not None:
        raise ValueError("--validation-seed is a --pool option")
    if not args.run_dir:
        raise ValueError("name a run folder (or choose among runs with --pool SRC ... --out DIR)")
    summary = select(
        Path(args.run_dir), args.episodes, args.workers, args.min_steps, tests, args.rooms, args.room_episodes
    )
    print(f"selected {summary['selected']} -> {Path(args.run_dir) / 'selected.npz'}")
    if args.ship:
        print(f"shipped as pretrained:{args.ship} -> {ship(Path(args.run_dir), args.ship, summary)}")
    return 0
