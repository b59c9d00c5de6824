"""A study (SPEC 12): training variants x training seeds, one shared budget, evaluated on suites.

A study config is a TOML file (``configs/studies/paper.toml``)::

    name = "paper"                   # the study folder: studies/<name>/
    base = "configs/k1.toml"         # the training recipe every variant starts from (optional)
    seeds = [0, 10, 20]              # training seeds (env seeds seed .. seed + n_envs - 1 must not overlap)
    suites = ["paper", "v1", "social"]
    episodes = 100                   # per scenario, seeds eval_seed + i (disjoint from training/validation)

    [train]                          # TrainConfig fields shared by every variant (the budget lives here)
    total_steps = 100000

    [variants.k4]                    # one table per variant: TrainConfig fields over [train]
    k = 4

Every variant's ``TrainConfig`` is built (and checked) when the config loads, so a typo fails at once with
a one-line :class:`~risknav.config.ConfigError`, before any work starts.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from risknav.agents.train import (
    TrainConfig,
    config_dict,
    load_train_config,
    training_mix,
    validation_scenarios,
)
from risknav.config import EVALUATION_SEED, VALIDATION_SEED, ConfigError, read_toml
from risknav.sim.scenarios import get_scenario, suite

_NAME = re.compile(r"[a-z0-9][a-z0-9_-]*")
_TOP_KEYS = {
    "name",
    "base",
    "seeds",
    "suites",
    "scenarios",
    "episodes",
    "eval_seed",
    "eval_max_steps",
    "select_episodes",
    "select_min_steps",
    "cpus_per_task",
    "train",
    "variants",
    "cost",
}
_COST_KEYS = {"train_steps_per_s", "episode_s"}


@dataclass(frozen=True)
class Cost:
    """The cost model of ``--dry-run``: one core's training speed and seconds per evaluation episode."""

    train_steps_per_s: float = 100.0
    episode_s: dict[str, float] = field(default_factory=dict)
    """Core-seconds per evaluation episode, by suite (``default`` for scenarios outside a suite)."""

    def per_episode(self, suite_name: str) -> float:
        return self.episode_s.get(suite_name, self.episode_s.get("default", 1.0))


@dataclass(frozen=True)
class Run:
    """One training run of the grid: a variant's config with one seed."""

    variant: str
    seed: int
    config: TrainConfig

    @property
    def run_id(self) -> str:
        return f"{self.variant}__s{self.seed}"


@dataclass(frozen=True)
class Study:
    """A loaded, checked study config."""

    name: str
    runs: tuple[Run, ...]
    variants: tuple[str, ...]
    seeds: tuple[int, ...]
    scenarios: tuple[tuple[str, str], ...]
    """``(suite, scenario)`` pairs evaluated for every run (suite ``""`` for an explicit scenario)."""
    episodes: int
    eval_seed: int
    eval_max_steps: int | None
    select_episodes: int
    select_min_steps: int
    cpus_per_task: float
    cost: Cost
    source: str

    def describe(self) -> dict[str, Any]:
        """The settings the summary records beside the runs."""
        return {
            "name": self.name,
            "source": self.source,
            "variants": list(self.variants),
            "seeds": list(self.seeds),
            "scenarios": [list(p) for p in self.scenarios],
            "episodes": self.episodes,
            "eval_seed": self.eval_seed,
            "eval_max_steps": self.eval_max_steps,
            "select_episodes": self.select_episodes,
            "select_min_steps": self.select_min_steps,
        }


def _need(condition: bool, where: str, message: str) -> None:
    if not condition:
        raise ConfigError(f"{where}: {message}")


def _int_list(value: Any, where: str, key: str) -> tuple[int, ...]:
    ok = isinstance(value, list) and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    _need(ok, where, f"{key} must be a list of integers, got {value!r}")
    return tuple(value)


def _str_list(value: Any, where: str, key: str) -> tuple[str, ...]:
    _need(
        isinstance(value, list) and all(isinstance(v, str) for v in value),
        where,
        f"{key} must be a list of names, got {value!r}",
    )
    return tuple(value)


def _cost(data: Any, where: str) -> Cost:
    _need(isinstance(data, dict), where, "[cost] must be a table")
    unknown = sorted(set(data) - _COST_KEYS)
    _need(not unknown, where, f"unknown key 'cost.{unknown[0] if unknown else ''}'")
    rate = data.get("train_steps_per_s", Cost.train_steps_per_s)
    _need(isinstance(rate, int | float) and rate > 0, where, "cost.train_steps_per_s must be > 0")
    episode = data.get("episode_s", {})
    _need(
        isinstance(episode, dict) and all(isinstance(v, int | float) and v > 0 for v in episode.values()),
        where,
        "cost.episode_s must map suite names to seconds > 0",
    )
    return Cost(float(rate), {str(k): float(v) for k, v in episode.items()})


def _scenarios(suites: tuple[str, ...], names: tuple[str, ...], where: str) -> tuple[tuple[str, str], ...]:
    pairs: list[tuple[str, str]] = []
    for s in suites:
        try:
            pairs.extend((s, n) for n in suite(s))
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
    for n in names:
        try:
            get_scenario(n)
        except (ConfigError, OSError, ValueError) as exc:
            raise ConfigError(f"{where}: scenario {n!r}: {exc}") from None
        pairs.append(("", n))
    _need(bool(pairs), where, "no suites or scenarios to evaluate")
    names_only = [n for _, n in pairs]
    _need(len(set(names_only)) == len(names_only), where, "a scenario is listed twice")
    return tuple(pairs)


def _check_seeds(runs: list[Run], where: str) -> None:
    """Training env seeds ``seed .. seed + n_envs - 1`` of two seeds of one variant must not overlap
    (overlapping runs would share training episodes and understate the spread across seeds)."""
    by_variant: dict[str, list[Run]] = {}
    for r in runs:
        by_variant.setdefault(r.variant, []).append(r)
    for variant, rs in by_variant.items():
        rs.sort(key=lambda r: r.seed)
        for a, b in zip(rs, rs[1:], strict=False):
            _need(
                b.seed - a.seed >= a.config.n_envs,
                where,
                f"variant {variant}: seeds {a.seed} and {b.seed} share training env seeds "
                f"(space seeds at least n_envs = {a.config.n_envs} apart)",
            )


def _check_sources(cfg: TrainConfig, where: str) -> None:
    """What training itself refuses before it writes anything (test scenarios in the training mix or the
    validation set), refused here so a worker never starts a run that cannot go."""
    try:
        if cfg.mixed:
            training_mix(cfg)
        if cfg.validation_names is not None:
            validation_scenarios(cfg, rooms=1)
    except (ConfigError, ValueError, OSError) as exc:
        raise ConfigError(f"{where}: {exc}") from None


def load_study(path: str | Path) -> Study:
    """Read and check a study config; every problem is a one-line :class:`ConfigError`."""
    where = str(path)
    data = read_toml(path)
    unknown = sorted(set(data) - _TOP_KEYS)
    _need(
        not unknown,
        where,
        f"unknown key '{unknown[0] if unknown else ''}' (known: {', '.join(sorted(_TOP_KEYS))})",
    )
    name = data.get("name", "")
    _need(
        isinstance(name, str) and bool(_NAME.fullmatch(name)),
        where,
        f"name must be a folder-safe word, got {name!r}",
    )
    seeds = _int_list(data.get("seeds", []), where, "seeds")
    _need(
        bool(seeds) and len(set(seeds)) == len(seeds), where, "seeds must be a non-empty list without repeats"
    )
    variants = data.get("variants", {})
    _need(isinstance(variants, dict) and bool(variants), where, "no [variants.NAME] tables")
    shared = data.get("train", {})
    _need(isinstance(shared, dict), where, "[train] must be a table")
    base = data.get("base")
    if base is not None:
        _need(isinstance(base, str), where, "base must be a path to a training config")
        base_path = Path(base)
        if not base_path.is_absolute() and not base_path.exists():
            base_path = Path(path).parent / base
        base = str(base_path)
    runs: list[Run] = []
    for variant, overrides in variants.items():
        _need(bool(_NAME.fullmatch(variant)), where, f"variant name {variant!r} is not a folder-safe word")
        _need(isinstance(overrides, dict), where, f"variants.{variant} must be a table")
        _need("seed" not in overrides and "seed" not in shared, where, "seeds come from 'seeds', not 'seed'")
        for seed in seeds:
            merged = {**shared, **overrides, "seed": seed, "exp_name": f"{name}-{variant}"}
            cfg = load_train_config(base, merged) if base else load_train_config(None, merged)
            if seed == seeds[0]:
                _check_sources(cfg, f"{where}: variants.{variant}")
            runs.append(Run(variant, seed, cfg))
    _check_seeds(runs, where)
    scenarios = _scenarios(
        _str_list(data.get("suites", []), where, "suites"),
        _str_list(data.get("scenarios", []), where, "scenarios"),
        where,
    )
    episodes = data.get("episodes", 100)
    _need(isinstance(episodes, int) and episodes >= 1, where, f"episodes must be >= 1, got {episodes!r}")
    eval_seed = data.get("eval_seed", EVALUATION_SEED)
    _need(
        isinstance(eval_seed, int) and eval_seed >= EVALUATION_SEED,
        where,
        f"eval_seed must be >= {EVALUATION_SEED} (below are training and validation seeds)",
    )
    max_steps = data.get("eval_max_steps")
    _need(
        max_steps is None or (isinstance(max_steps, int) and max_steps >= 1),
        where,
        "eval_max_steps must be >= 1",
    )
    select_episodes = data.get("select_episodes", 0)
    select_min = data.get("select_min_steps", 0)
    _need(isinstance(select_episodes, int) and select_episodes >= 0, where, "select_episodes must be >= 0")
    _need(isinstance(select_min, int) and select_min >= 0, where, "select_min_steps must be >= 0")
    _need(
        select_episodes * 1 < EVALUATION_SEED - VALIDATION_SEED,
        where,
        "select_episodes would run into the evaluation seeds",
    )
    cpus = data.get("cpus_per_task", 1)
    _need(isinstance(cpus, int | float) and cpus > 0, where, "cpus_per_task must be > 0")
    return Study(
        name=name,
        runs=tuple(runs),
        variants=tuple(variants),
        seeds=seeds,
        scenarios=scenarios,
        episodes=episodes,
        eval_seed=eval_seed,
        eval_max_steps=max_steps,
        select_episodes=select_episodes,
        select_min_steps=select_min,
        cpus_per_task=float(cpus),
        cost=_cost(data.get("cost", {}), where),
        source=where,
    )


def run_config(run: Run) -> dict[str, Any]:
    """A run's resolved training config as plain JSON data (what ``run.json`` records)."""
    return config_dict(run.config)
