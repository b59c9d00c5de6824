"""Simulator throughput on one core (SPEC 11): the full env step and ray casting alone.

The crowd size is varied with scenarios derived from ``crossing-20`` (its first N obstacles; beyond 20,
extra obstacles at fixed pseudo-random places moving at 0.04 m/s), the beam count through
the env's ``n_beams``. The robot drives at the goal (go-to-goal on the observation), so it
crosses the crowd and collides now and then; an episode that ends is reset with the next seed, and only
``step()`` calls are timed.

One core: the process is pinned to one CPU for the measurement (Linux ``sched_setaffinity``, so every
thread of numpy's BLAS shares that core) and numba's thread count is set to 1.

The beam count is the env's ``n_beams`` argument, with the scan observation at full resolution.
"""

from __future__ import annotations

import math
import os
import platform
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import replace
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from risknav.config import LidarConfig, RobotConfig
from risknav.env.crowd_nav_env import CrowdNavEnv
from risknav.sim.lidar import beam_angles, cast_rays
from risknav.sim.scenario import ObstacleSpec, RandomCrowdSpec, Scenario
from risknav.sim.scenarios import get_scenario
from risknav.sim.world import World

BASE_SCENARIO = "crossing-20"
CROWD_SPEED_MPS = 0.04
REPEATS = 5  # identical seeded runs per timing; the fastest counts (time_env_steps)


def crowd_scenario(n_obstacles: int, base: str = BASE_SCENARIO) -> Scenario:
    """``base`` with ``n_obstacles`` obstacles: its first ones, then extra seeded ones clear of start/goal."""
    s = get_scenario(base)
    specs = list(s.obstacles[:n_obstacles])
    rng = np.random.default_rng(20230407)
    half_w, half_h = s.arena_width_m / 2 - 0.3, s.arena_height_m / 2 - 0.3
    start, goal = np.array(s.robot_start), np.array(s.goal)
    while len(specs) < n_obstacles:
        p = rng.uniform((-half_w, -half_h), (half_w, half_h))
        if np.hypot(*(p - start)) < 0.5 or np.hypot(*(p - goal)) < 0.4:
            continue
        sx, sy = rng.integers(-1, 2, size=2)
        specs.append(
            ObstacleSpec(
                position=(float(p[0]), float(p[1])),
                velocity=(CROWD_SPEED_MPS * float(sx), CROWD_SPEED_MPS * float(sy)),
            )
        )
    return replace(s, name=f"{base}-n{n_obstacles}", obstacles=tuple(specs))


def env_with_beams(scenario: Scenario, n_beams: int, perception: str) -> CrowdNavEnv:
    """A ``CrowdNavEnv`` whose laser has ``n_beams`` beams (scan observation at full resolution)."""
    return CrowdNavEnv(scenario=scenario, perception=perception, n_beams=n_beams, scan_sectors=n_beams)


def _go_to_goal(obs: NDArray[np.float32], n_scan: int) -> NDArray[np.float32]:
    bearing = math.atan2(float(obs[n_scan + 1]), float(obs[n_scan + 2]))
    v_frac = max(0.0, 1.0 - abs(bearing) / (math.pi / 3))
    return np.array([2.0 * v_frac - 1.0, max(-1.0, min(1.0, 1.25 * bearing))], dtype=np.float32)


def time_env_steps(env: CrowdNavEnv, steps: int, warmup: int = 50, seed: int = 0, repeats: int = 1) -> float:
    """Env steps per second over ``steps`` timed ``step()`` calls (after ``warmup`` untimed ones).

    With ``repeats > 1`` the same seeded sequence (the same episodes, steps and actions) runs that many
    times and the fastest run counts: the work is identical, so the spread between runs is the host's
    (other tenants, frequency), and the fastest run is the nearest to what the code costs."""
    best = math.inf
    for _ in range(max(1, repeats)):
        episode = seed
        obs, _ = env.reset(seed=episode)
        n_scan = env.builder.n_scan
        elapsed = 0.0
        for i in range(warmup + steps):
            action = _go_to_goal(obs, n_scan)
            t0 = time.perf_counter()
            obs, _, terminated, truncated, _ = env.step(action)
            if i >= warmup:
                elapsed += time.perf_counter() - t0
            if terminated or truncated:
                episode += 1
                obs, _ = env.reset(seed=episode)
        best = min(best, elapsed)
    return steps / best if best > 0 else math.inf


def time_raycast(scenario: Scenario, n_beams: int, steps: int, seed: int = 0) -> float:
    """``cast_rays`` calls per second from the poses of a robot driving at the goal through the crowd."""
    world = World(scenario, RobotConfig(), LidarConfig(n_beams=n_beams))
    rng = np.random.default_rng(seed)
    world.spawn(rng)
    angles = beam_angles(n_beams)
    range_m = world.lidar_cfg.range_max_m
    cast_rays(0.0, 0.0, 0.0, angles, world.walls, np.zeros((0, 3)), range_m)  # compile / load the cache
    elapsed = 0.0
    for _ in range(steps):
        p = world.robot_pose
        circles = np.ascontiguousarray(np.column_stack([world.obstacle_positions, world.obstacle_radii]))
        t0 = time.perf_counter()
        cast_rays(p.x, p.y, p.theta, angles, world.walls, circles, range_m)
        elapsed += time.perf_counter() - t0
        bearing = math.atan2(world.goal[1] - p.y, world.goal[0] - p.x) - p.theta
        bearing = (bearing + math.pi) % (2 * math.pi) - math.pi
        v = world.robot_cfg.max_v_mps * max(0.0, 1.0 - abs(bearing) / (math.pi / 3))
        collided = world.step(v, max(-2.0, min(2.0, 2.5 * bearing)))
        if collided or np.hypot(*(world.goal - world.robot_pose.position)) < 0.2:
            world.spawn(rng)
    return steps / elapsed if elapsed > 0 else math.inf


@contextmanager
def one_core() -> Iterator[int | None]:
    """Pin this process to one CPU (where the OS allows) and numba to one thread; undone on exit."""
    previous = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    cpu: int | None = None
    threads = numba.get_num_threads()
    try:
        if previous:
            cpu = max(previous)
            os.sched_setaffinity(0, {cpu})
        numba.set_num_threads(1)
        yield cpu
    finally:
        numba.set_num_threads(threads)
        if previous:
            os.sched_setaffinity(0, previous)


def bench_sim(
    obstacles: Sequence[int] = (4, 8, 12, 20, 40),
    beams: Sequence[int] = (90, 360),
    steps: int = 2000,
    perception: Sequence[str] = ("oracle", "lidar"),
) -> dict[str, Any]:
    """Steps per second of the full env step and of ray casting alone, for every configuration.

    A configuration that cannot run (e.g. the lidar perception is not importable) is reported with
    ``status: "skipped"`` and the reason, not raised.
    """
    raycast: list[dict[str, Any]] = []
    full: list[dict[str, Any]] = []
    with one_core() as cpu:
        for n in obstacles:
            scenario = crowd_scenario(n)
            for b in beams:
                rate = time_raycast(scenario, b, steps)
                raycast.append(
                    {"obstacles": n, "beams": b, "calls_per_second": rate, "us_per_call": 1e6 / rate}
                )
                for p in perception:
                    row: dict[str, Any] = {"obstacles": n, "beams": b, "perception": p}
                    try:
                        env = env_with_beams(scenario, b, p)
                        rate = time_env_steps(env, steps)
                    except ImportError as exc:
                        full.append({**row, "status": "skipped", "reason": f"{type(exc).__name__}: {exc}"})
                        continue
                    full.append({**row, "status": "ok", "steps_per_second": rate, "us_per_step": 1e6 / rate})
    return {
        "benchmark": "sim",
        "base_scenario": BASE_SCENARIO,
        "timed_steps": steps,
        "pinned_cpu": cpu,
        "machine": _machine(),
        "raycast": raycast,
        "step": full,
    }


CROWD_MODELS = ("social-force", "orca", "random-walk")
CROWD_COUNTS = (10, 20, 40, 80)


def model_crowd_scenario(motion: str, count: int) -> Scenario:
    """A 4.8 m room holding ``count`` pedestrians of one crowd model (r 0.1 m, 0.2 m/s, random goals);
    beyond 40 the room grows so that everyone fits."""
    side = 4.8 if count <= 40 else 4.8 * math.sqrt(count / 40)
    crowd = RandomCrowdSpec(count=count, radius_m=0.1, motion=motion, speed_mps=0.2, clearance_m=0.3)
    return Scenario(
        name=f"{motion}-{count}",
        time_limit_s=150.0,
        arena_width_m=side,
        arena_height_m=side,
        robot_start=(-side / 2 + 0.6, 0.0),
        robot_heading_rad=0.0,
        goal=(side / 2 - 0.6, 0.0),
        crowd=crowd,
    )


def python_loop_s(n: int = 3_000_000) -> float:
    """Seconds for a plain Python loop of ``n`` additions: a yardstick of how fast the core ran at the time
    of a benchmark (shared virtual machines vary by 2x with the host's load; compare figures as ratios or
    beside this number)."""
    t0 = time.perf_counter()
    total = 0
    for i in range(n):
        total += i
    return time.perf_counter() - t0


def _machine() -> dict[str, Any]:
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "python_loop_s": round(python_loop_s(), 3),
    }


def bench_scenario(
    scenario: str | Scenario, steps: int = 2000, perception: str = "lidar", repeats: int = REPEATS
) -> dict[str, Any]:
    """The full env step (360 beams, default perception) on any scenario; ``steps_per_second`` at top (the
    fastest of ``repeats`` identical seeded runs, see :func:`time_env_steps`)."""
    return bench_scenarios([scenario], steps, perception, repeats)[0]


def bench_scenarios(
    scenarios: Sequence[str | Scenario], steps: int = 2000, perception: str = "lidar", repeats: int = REPEATS
) -> list[dict[str, Any]]:
    """:func:`bench_scenario` for several scenarios, their runs taken in turns
    (:func:`time_env_steps_alternating`), so that a slow spell of the host hits all of them alike."""
    specs = [get_scenario(s) for s in scenarios]
    with one_core() as cpu:
        envs = [CrowdNavEnv(scenario=s, perception=perception) for s in specs]
        rates = time_env_steps_alternating(envs, steps, repeats)
    machine = _machine()
    return [
        {
            "benchmark": "sim-scenario",
            "scenario": s.name,
            "perception": perception,
            "obstacles": int(env.world.obstacle_positions.shape[0]),
            "timed_steps": steps,
            "repeats": repeats,
            "steps_per_second": rate,
            "us_per_step": 1e6 / rate,
            "pinned_cpu": cpu,
            "machine": machine,
        }
        for s, env, rate in zip(specs, envs, rates, strict=True)
    ]


def time_crowd_updates(scenario: Scenario, steps: int, seed: int = 0) -> float:
    """Microseconds per crowd-model update alone (the world's other work excluded), robot standing."""
    world = World(scenario)
    world.spawn(np.random.default_rng(seed))
    elapsed = 0.0
    for _ in range(steps):
        state = world._crowd_state()
        t0 = time.perf_counter()
        world.crowd.update(state, world._rng)
        elapsed += time.perf_counter() - t0
        world.step(0.0, 0.0)
    return 1e6 * elapsed / max(steps, 1)


def time_env_steps_alternating(
    envs: Sequence[CrowdNavEnv], steps: int, repeats: int = REPEATS
) -> list[float]:
    """:func:`time_env_steps` of several envs, their ``repeats`` runs taken in turns (a, b, a, b, ...):
    when the host slows down or speeds up during the measurement, every env meets it alike, so ratios of
    the fastest runs stay fair."""
    best = [0.0] * len(envs)
    for _ in range(max(1, repeats)):
        for i, env in enumerate(envs):
            best[i] = max(best[i], time_env_steps(env, steps, repeats=1))
    return best


def bench_crowd_scaling(
    models: Sequence[str] = CROWD_MODELS,
    counts: Sequence[int] = CROWD_COUNTS,
    steps: int = 1000,
    perception: str = "lidar",
    repeats: int = REPEATS,
) -> dict[str, Any]:
    """How a crowd model's cost grows with its pedestrians: the model's update alone and the full step.

    Each row's full step is timed in turns with the paper's ``crossing-20`` (20 scripted discs), the
    fastest of ``repeats`` runs each, and reported beside it and as a ratio to it: the host's speed drifts
    over a run of minutes (``machine.python_loop_s``), a row's ratio is measured in one stretch."""
    rows = []
    with one_core() as cpu:
        reference_env = CrowdNavEnv(scenario=BASE_SCENARIO, perception=perception)
        references = []
        for motion in models:
            for n in counts:
                s = model_crowd_scenario(motion, n)
                update_us = time_crowd_updates(s, steps)
                env = CrowdNavEnv(scenario=s, perception=perception)
                rate, reference = time_env_steps_alternating([env, reference_env], steps, repeats)
                references.append(reference)
                rows.append(
                    {
                        "model": motion,
                        "pedestrians": n,
                        "update_us": update_us,
                        "steps_per_second": rate,
                        "us_per_step": 1e6 / rate,
                        "reference_steps_per_second": reference,
                        "ratio_to_reference": rate / reference,
                    }
                )
    return {
        "benchmark": "crowd-scaling",
        "reference_scenario": BASE_SCENARIO,
        "reference_steps_per_second": max(references) if references else None,
        "perception": perception,
        "timed_steps": steps,
        "repeats": repeats,
        "pinned_cpu": cpu,
        "machine": _machine(),
        "rows": rows,
    }


def format_bench(result: dict[str, Any]) -> str:
    """The benchmark as a terminal table: one row per (obstacles, beams), perception as columns."""
    from risknav.evaluation.tables import format_table

    perceptions = sorted({r["perception"] for r in result["step"]})
    headers = ["obstacles", "beams", "raycast calls/s", *(f"step/s {p}" for p in perceptions)]
    rows = []
    for rc in result["raycast"]:
        cells: list[object] = [rc["obstacles"], rc["beams"], f"{rc['calls_per_second']:.0f}"]
        for p in perceptions:
            match = [
                r
                for r in result["step"]
                if r["obstacles"] == rc["obstacles"] and r["beams"] == rc["beams"] and r["perception"] == p
            ]
            ok = match and match[0]["status"] == "ok"
            cells.append(f"{match[0]['steps_per_second']:.0f}" if ok else "skipped")
        rows.append(cells)
    return format_table(headers, rows, align="r" * len(headers))


def format_scenario_bench(results: Sequence[dict[str, Any]]) -> str:
    from risknav.evaluation.tables import format_table

    rows = [[r["scenario"], r["obstacles"], r["perception"], f"{r['steps_per_second']:.0f}"] for r in results]
    return format_table(["scenario", "obstacles", "perception", "steps/s"], rows, align="lrlr")


def format_crowd_scaling(result: dict[str, Any]) -> str:
    from risknav.evaluation.tables import format_table

    rows = [
        [
            r["model"],
            r["pedestrians"],
            f"{r['update_us']:.1f}",
            f"{r['steps_per_second']:.0f}",
            f"{r['reference_steps_per_second']:.0f}",
            f"{r['ratio_to_reference']:.2f}",
        ]
        for r in result["rows"]
    ]
    ref = result["reference_scenario"]
    headers = ["model", "pedestrians", "update us", "step/s", f"{ref} step/s (in turns)", f"x {ref}"]
    return format_table(headers, rows, align="lrrrrr")
