"""Turning a scenario's obstacles into crowd models for one episode.

The world draws positions (and for ``[crowd]`` members radii and speeds); this module groups the obstacles
by motion, draws what the models still need (goals of reactive crowd members, the replay start time) and
builds one model per group. Scripted obstacles come first in one :class:`ScriptedCrowd`, in scenario order,
so the paper's scenarios draw exactly the random numbers they always did.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from risknav.config import ConfigError
from risknav.sim.collision import disc_segment_distance
from risknav.sim.crowd.base import CrowdModel
from risknav.sim.crowd.detour import detours_for
from risknav.sim.crowd.random_walk import RandomWalkCrowd
from risknav.sim.crowd.scripted import ScriptedCrowd, ScriptedModel
from risknav.sim.crowd.waypoints import ON_ARRIVAL, WaypointPlan
from risknav.sim.scenario import REACTIVE_MOTIONS, SCRIPTED_MOTIONS, ObstacleSpec, Scenario
from risknav.types import FloatArray

WAYPOINT_TOLERANCE_M = 0.1
_MODE = {
    ("constant", "axis"): 0,
    ("constant", "polar"): 0,
    ("static", "axis"): 0,
    ("static", "polar"): 0,
    ("random", "axis"): 1,
    ("random", "polar"): 2,
}


@dataclass
class Member:
    """One obstacle of this episode: its record, where it starts, its size and speed, its waypoints."""

    spec: ObstacleSpec
    position: FloatArray
    radius_m: float
    speed_mps: float
    waypoints: tuple[tuple[float, float], ...]


def build_models(
    scenario: Scenario,
    members: list[Member],
    rng: np.random.Generator,
    *,
    start: FloatArray,
    goal: FloatArray,
    walls: FloatArray,
    dt_s: float,
) -> tuple[list[CrowdModel], FloatArray, FloatArray]:
    """The models of one episode, and the radii ``(N,)`` and start positions ``(N, 2)`` of all obstacles
    (members first, then a replay scene's pedestrians)."""
    models: list[CrowdModel] = []
    groups: dict[str, list[int]] = {}
    for i, m in enumerate(members):
        key = "scripted" if m.spec.motion in SCRIPTED_MOTIONS else m.spec.motion
        groups.setdefault(key, []).append(i)
    if "scripted" in groups:
        idx = groups["scripted"]
        specs = [members[i].spec for i in idx]
        crowd = ScriptedCrowd(
            np.array([o.velocity for o in specs], dtype=np.float64).reshape(-1, 2),
            np.array([_MODE[(o.motion, o.distribution)] for o in specs], dtype=np.int64),
            np.array([members[i].speed_mps for i in idx], dtype=np.float64),
            np.array([o.redraw_s for o in specs], dtype=np.float64),
        )
        models.append(ScriptedModel(np.array(idx, dtype=np.int64), crowd))
    if "random-walk" in groups:
        idx = groups["random-walk"]
        models.append(
            RandomWalkCrowd(
                np.array(idx, dtype=np.int64),
                np.array([members[i].speed_mps for i in idx]),
                np.array([members[i].spec.turn_rate_std_radps for i in idx]),
            )
        )
    for motion in REACTIVE_MOTIONS:
        if motion in groups:
            models.append(_reactive(scenario, motion, groups[motion], members, rng, walls))
    radii = np.array([m.radius_m for m in members], dtype=np.float64)
    positions = np.array([m.position for m in members], dtype=np.float64).reshape(-1, 2)
    if scenario.replay is not None:
        replay = _replay(scenario, rng, len(members), start, goal, dt_s)
        models.append(replay)
        n = len(replay.indices)
        radii = np.concatenate([radii, np.full(n, scenario.replay.radius_m)])
        positions = np.vstack([positions, np.zeros((n, 2))])
    return models, radii, positions


def _reactive(
    s: Scenario,
    motion: str,
    idx: list[int],
    members: list[Member],
    rng: np.random.Generator,
    walls: FloatArray,
) -> CrowdModel:
    waypoints = []
    tolerances = []
    detours = detours_for(walls)
    interior = len(s.walls) > 0  # the arena's own sides never stand in a walker's way
    for i in idx:
        m = members[i]
        points = [np.asarray(p, dtype=np.float64) for p in m.waypoints]
        if not points:  # a [crowd] member: a goal drawn at random in the arena
            points = [_draw_goal(s, m, rng, walls)]
        if m.spec.on_arrival == "loop":
            points.append(np.asarray(m.position, dtype=np.float64))  # the loop runs through the start
        tolerance = [WAYPOINT_TOLERANCE_M] * len(points)
        if interior:  # round the walls, not into them (risknav.sim.crowd.detour)
            start = np.asarray(m.position, dtype=np.float64)
            points, tolerance = detours.route(start, points, m.radius_m, WAYPOINT_TOLERANCE_M)
        waypoints.append(np.array(points))
        tolerances.append(np.array(tolerance))
    plan = WaypointPlan(
        waypoints,
        np.array([ON_ARRIVAL.index(members[i].spec.on_arrival) for i in idx], dtype=np.int64),
        tolerances,
    )
    speed = np.array([members[i].speed_mps for i in idx])
    awareness = np.array([members[i].spec.robot_awareness for i in idx])
    indices = np.array(idx, dtype=np.int64)
    if motion == "social-force":
        from risknav.sim.crowd.social_force import SocialForceCrowd

        return SocialForceCrowd(indices, speed, awareness, plan)
    from risknav.sim.crowd.orca import OrcaCrowd

    return OrcaCrowd(indices, speed, awareness, plan)


def _draw_goal(s: Scenario, m: Member, rng: np.random.Generator, walls: FloatArray) -> FloatArray:
    r = m.radius_m
    hw, hh = s.arena_width_m / 2 - r - 0.05, s.arena_height_m / 2 - r - 0.05
    far = s.crowd.goal_distance_m if s.crowd is not None else 0.0
    for _ in range(1000):
        g = rng.uniform((-hw, -hh), (hw, hh))
        if (
            np.hypot(*(g - m.position)) >= far
            and disc_segment_distance(float(g[0]), float(g[1]), walls) >= r + 0.05
        ):
            return np.asarray(g, dtype=np.float64)
    raise ConfigError(
        f"scenario {s.name}: no goal {far} m from a crowd member fits the arena (crowd.goal_distance_m)"
    )


def _replay(
    s: Scenario, rng: np.random.Generator, first_index: int, start: FloatArray, goal: FloatArray, dt_s: float
) -> CrowdModel:
    from risknav.sim.crowd.replay import load_recording, replay_episode

    spec = s.replay
    assert spec is not None
    t0 = spec.start_s + (float(rng.uniform(0.0, spec.start_jitter_s)) if spec.start_jitter_s > 0 else 0.0)
    return replay_episode(
        load_recording(spec.path(), spec.frames_per_s),
        start_s=t0,
        time_scale=spec.time_scale,
        space_scale=spec.space_scale,
        center=spec.center,
        radius_m=spec.radius_m,
        duration_s=s.time_limit_s,
        dt_s=dt_s,
        arena_width_m=s.arena_width_m,
        arena_height_m=s.arena_height_m,
        exclude_points=np.array([start, goal], dtype=np.float64),
        first_index=first_index,
    )
