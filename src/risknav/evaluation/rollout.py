"""Evaluation of a policy on a scenario: seeded episodes, metrics, the JSON of SPEC 9.

Episode ``i`` of a run with seed ``X`` resets the environment with seed ``X + i`` and nothing else, so
every episode can be re-run (or rendered) alone and the result does not depend on how episodes are shared
among worker processes. Workers are spawned (not forked: the parent may hold torch or numba threads) and
each re-loads the policy from its spec string; as with any spawned pool, a script that calls
``evaluate(..., workers=2)`` must guard its entry point with ``if __name__ == "__main__":``.

``steps_per_second`` counts env steps together with the policy's action computation, over the wall time
of one scenario's episode loop (all workers together when ``workers > 1``; the first scenario of a
multi-worker run also pays for starting the workers).
"""

from __future__ import annotations

import math
import multiprocessing as mp
import sys
import time
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from dataclasses import dataclass
from typing import Any

from tqdm import tqdm

from risknav.agents.policy import Policy, bind_policy, check_observation_size, load_policy
from risknav.agents.shield import ShieldedPolicy
from risknav.config import ConfigError
from risknav.env.crowd_nav_env import CrowdNavEnv
from risknav.evaluation.metrics import EpisodeMetrics, EpisodeRecorder, aggregate
from risknav.sim.scenario import Scenario
from risknav.sim.scenarios import get_scenario

SUMMARY_KEYS = (
    "success_rate",
    "collision_rate",
    "timeout_rate",
    "robot_at_fault_rate",
    "obstacle_at_fault_rate",
    "arrival_time_s",
    "ego_score",
    "social_score",
    "ego_score_in_range",
    "social_score_in_range",
    "overall_score",
    "path_length_m",
    "min_clearance_m",
    "personal_space_fraction",
    "min_pedestrian_distance_m",
)


@dataclass(frozen=True)
class _Job:
    """What a worker needs to rebuild the evaluation: everything picklable, the policy as a string."""

    policy_spec: str
    scenarios: tuple[Scenario, ...]
    env_kwargs: tuple[tuple[str, object], ...]
    seed: int
    max_steps: int | None


def make_env(
    policy: Policy, scenario: str | Scenario, perception: str | None = None, render_mode: str | None = None
) -> CrowdNavEnv:
    """The environment a policy expects (its observation settings), optionally with other perception."""
    kwargs = dict(policy.observation.env_kwargs())
    if perception is not None:
        kwargs["perception"] = perception
    env = CrowdNavEnv(scenario=get_scenario(scenario), render_mode=render_mode, **kwargs)  # type: ignore[arg-type]
    check_observation_size(policy, int(env.observation_space.shape[0]))  # type: ignore[index]
    return env


def run_episode(
    env: CrowdNavEnv,
    policy: Policy,
    seed: int,
    max_steps: int | None = None,
    on_step: Callable[[CrowdNavEnv, dict[str, Any]], None] | None = None,
) -> EpisodeMetrics:
    """One episode from ``env.reset(seed=seed)``; a NaN action is a ``ValueError`` naming the episode.
    ``on_step(env, info)``, when given, sees the env after each step (for diagnostics)."""
    obs, info = env.reset(seed=seed)
    bind_policy(policy, env)  # the optional hook of a privileged planner
    recorder = EpisodeRecorder(info, env.world.goal, env.robot_cfg.dt_s)
    limit = env.max_steps if max_steps is None else min(env.max_steps, max_steps)
    for step in range(limit):
        action = policy.act(obs)
        try:
            obs, _, terminated, truncated, info = env.step(action)
        except ValueError as exc:
            raise ValueError(f"policy {policy.name}, episode seed {seed}, step {step}: {exc}") from None
        recorder.record(info)
        if on_step is not None:
            on_step(env, info)
        if terminated or truncated:
            break
    return recorder.finish()


# ----------------------------------------------------------------------------------------------- workers
_WORKER: dict[str, Any] = {}


def _worker_init(job: _Job) -> None:
    # an initializer that raises makes Pool respawn workers forever: keep the error for the first task
    _WORKER.clear()
    _WORKER.update(job=job, envs={}, error=None)
    try:
        _WORKER["policy"] = load_policy(job.policy_spec)
    except Exception as exc:  # noqa: BLE001 - re-raised in the parent by _worker_episode
        _WORKER["error"] = exc


def _worker_episode(task: tuple[int, int]) -> tuple[int, EpisodeMetrics]:
    if _WORKER["error"] is not None:
        raise _WORKER["error"]
    scenario_index, index = task
    job: _Job = _WORKER["job"]
    envs: dict[int, CrowdNavEnv] = _WORKER["envs"]
    policy: Policy = _WORKER["policy"]
    if scenario_index not in envs:
        env = CrowdNavEnv(scenario=job.scenarios[scenario_index], **dict(job.env_kwargs))  # type: ignore[arg-type]
        check_observation_size(policy, int(env.observation_space.shape[0]))  # type: ignore[index]
        envs[scenario_index] = env
    return index, run_episode(envs[scenario_index], policy, job.seed + index, job.max_steps)


def _check_reloadable(policy: Policy) -> None:
    """Workers rebuild the policy from ``policy.name``: make sure that gives the same observation."""
    if policy.name.startswith("baseline:"):
        twin = load_policy(policy.name)
        if twin.observation != policy.observation or twin.observation_size != policy.observation_size:
            raise ConfigError(f"policy {policy.name} cannot be rebuilt from its name; use workers=1")


# -------------------------------------------------------------------------------------------- evaluate
def evaluate(
    policy: Policy | str,
    scenario: str | Scenario,
    episodes: int,
    seed: int,
    *,
    perception: str | None = None,
    workers: int = 1,
    progress: bool = True,
    max_steps: int | None = None,
) -> dict[str, Any]:
    """Run ``episodes`` seeded episodes and return the SPEC 9 result object (JSON-ready).

    ``policy`` is a :class:`~risknav.agents.policy.Policy` or a spec string; ``scenario`` a registered
    name, a ``.toml`` path or a :class:`Scenario`; ``perception`` overrides the policy's own setting;
    ``max_steps`` caps each episode below the scenario's time limit (a capped episode is a timeout).
    """
    return evaluate_many(
        policy,
        [scenario],
        episodes,
        seed,
        perception=perception,
        workers=workers,
        progress=progress,
        max_steps=max_steps,
    )[0]


def evaluate_many(
    policy: Policy | str,
    scenarios: Sequence[str | Scenario],
    episodes: int,
    seed: int,
    *,
    perception: str | None = None,
    workers: int = 1,
    progress: bool = True,
    max_steps: int | None = None,
) -> list[dict[str, Any]]:
    """:func:`evaluate` on several scenarios, sharing one worker pool; every scenario is checked (and
    its environment built) before any episode runs."""
    if episodes < 1:
        raise ConfigError(f"episodes must be >= 1, got {episodes}")
    if not scenarios:
        raise ConfigError("no scenario to evaluate")
    if workers < 1:
        raise ConfigError(f"workers must be >= 1, got {workers}")
    if max_steps is not None and max_steps < 1:
        raise ConfigError(f"max_steps must be >= 1, got {max_steps}")
    pol = load_policy(policy) if isinstance(policy, str) else policy
    scens = [get_scenario(s) for s in scenarios]
    envs = [make_env(pol, s, perception) for s in scens]
    env_kwargs = dict(pol.observation.env_kwargs())
    env_kwargs["perception"] = envs[0].perception_name
    workers = min(workers, episodes)
    results = []
    with ExitStack() as stack:
        for env in envs:
            stack.callback(env.close)
        pool = None
        if workers > 1:
            _check_reloadable(pol)
            job = _Job(pol.name, tuple(scens), tuple(sorted(env_kwargs.items())), seed, max_steps)
            pool = stack.enter_context(mp.get_context("spawn").Pool(workers, _worker_init, (job,)))
        for si, (scen, env) in enumerate(zip(scens, envs, strict=True)):
            done: list[EpisodeMetrics | None] = [None] * episodes
            bar = stack.enter_context(
                tqdm(
                    total=episodes,
                    desc=scen.name,
                    unit="ep",
                    file=sys.stderr,
                    disable=not progress,
                    leave=False,
                )
            )
            start = time.perf_counter()
            if pool is None:
                for i in range(episodes):
                    done[i] = run_episode(env, pol, seed + i, max_steps)
                    bar.update(1)
            else:
                tasks = [(si, i) for i in range(episodes)]  # one episode per task balances the load
                for i, metrics in pool.imap_unordered(_worker_episode, tasks):
                    done[i] = metrics
                    bar.update(1)
            wall_s = time.perf_counter() - start
            bar.close()
            finished = [m for m in done if m is not None]
            results.append(_result(pol, scen, env_kwargs, seed, finished, wall_s, max_steps))
    return results


def _finite_or_none(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _result(
    policy: Policy,
    scenario: Scenario,
    env_kwargs: dict[str, object],
    seed: int,
    episodes: list[EpisodeMetrics],
    wall_s: float,
    max_steps: int | None,
) -> dict[str, Any]:
    summary = aggregate(episodes)
    total_steps = sum(e.steps for e in episodes)
    out: dict[str, Any] = {
        "scenario": scenario.name,
        "policy": policy.name,
        "episodes": len(episodes),
        "seed": seed,
        "perception": env_kwargs["perception"],
        "k": env_kwargs["k"],
        "cp": env_kwargs["cp"],
        "scan_sectors": env_kwargs["scan_sectors"],
        "max_steps": max_steps,
    }
    if isinstance(policy, ShieldedPolicy):  # behind the safety filter: its constants
        out["shield"] = policy.config.record()
    for key in SUMMARY_KEYS:
        out[key] = summary.pop(key)
        out[f"{key}_ci95"] = summary.pop(f"{key}_ci95")
    out.update(summary)  # the extra metrics (path efficiency, jerk, stall time) after the SPEC ones
    out["total_steps"] = total_steps
    out["wall_time_s"] = wall_s
    out["steps_per_second"] = total_steps / wall_s if wall_s > 0 else None
    out["per_episode"] = [
        {"seed": seed + i, **{k: _finite_or_none(v) for k, v in e.to_dict().items()}}
        for i, e in enumerate(episodes)
    ]
    return out
