"""How predictable a crowd is from what the robot perceives: each predictor's error against the true future.

The safety filter (``shield:``) tests each command against the tracks predicted at constant velocity.
Whether another prediction of the same tracks would do better is a question about the crowd, and this
module answers it. A policy drives episodes. Every ``every`` steps, each moving track near the robot is
taken: faster than the filter's ``moving_mps``, its edge within ``near_m`` of the robot's centre, and
matched to a true obstacle within ``MATCH_M``. Each predictor's forecast of its centre is compared with
where the obstacle really is ``horizons_s`` later. The truth comes from a copy of the world stepped
with the robot standing still, so every model's redraws, goals, turns and replayed tracks are in it.

The predictors see only what the filter sees: this step's tracks, the scan's static returns and the
history of each track id (:class:`TrackHistory`). They are:

- ``cv``: constant velocity (what the filter uses);
- ``mean-1s``: the track's velocity averaged over its last 1.05 s;
- ``turn``: constant speed and turn rate, the rate from the track's heading change over the last 0.45 s;
- ``avoid``: the tracks avoid each other and the static returns. Each step, each track takes the velocity
  of a fixed set (its present speed x 1, 0.6, 0.2, turned by 0 to +-1.2 rad) that costs least. The cost
  is the velocity's distance from the present one, relative to the present speed, plus 2 x
  ``max(0, 1 - ttc / 1 s)``, with ttc the time until it would touch another track (at that track's
  velocity) or a static return. This is a sampled velocity-obstacle model of the kind ORCA and social
  force walkers follow.

One reference needs the truth and is not deployable: ``cv-true``, constant velocity from the true
position and velocity, which shows what part of ``cv``'s error is the tracker's.

``python -m risknav.evaluation.prediction --policy P --scenario S ... [--rooms R] [--episodes E]``. A
generator preset runs its first ``R`` validation rooms on validation seeds; any other scenario runs ``E``
episodes on evaluation seeds. It prints one line per predictor and scenario and writes the record as JSON
(docs/design.md, "Can the filter predict better?").
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from risknav.agents.policy import Policy, bind_policy, load_policy
from risknav.agents.route import static_returns
from risknav.agents.shield import ShieldConfig, _subset
from risknav.config import EVALUATION_SEED, VALIDATION_SEED, ConfigError
from risknav.evaluation.rollout import make_env
from risknav.risk.cone import time_to_collision
from risknav.sim.generator import GENERATOR_PRESETS
from risknav.sim.mix import validation_rooms
from risknav.sim.scenario import Scenario
from risknav.sim.scenarios import get_scenario
from risknav.types import FloatArray, TrackSet

MATCH_M = 0.15
"""A track counts only if a true obstacle's centre lies this close to its own."""
HISTORY_STEPS = 8
"""Steps of each track's history kept (1.05 s of past at dt 0.15, plus the present)."""
TURN_LAG_STEPS = 3
"""``turn`` takes the heading change over this many steps (0.45 s)."""
MAX_TURN_RADPS = 1.5
"""``turn``'s rate is clipped to this."""
AVOID_TAU_S = 1.0
AVOID_WEIGHT = 2.0
AVOID_ANGLES = (0.0, 0.25, -0.25, 0.5, -0.5, 0.8, -0.8, 1.2, -1.2)
AVOID_FACTORS = (1.0, 0.6, 0.2)


class TrackHistory:
    """The last :data:`HISTORY_STEPS` + 1 velocities of each track id, oldest first; an id not seen in a
    step is forgotten (the tracker gives a returning obstacle a new id)."""

    def __init__(self) -> None:
        self.velocities: dict[int, deque[FloatArray]] = {}

    def update(self, tracks: TrackSet) -> None:
        seen = {int(i) for i in tracks.ids}
        for gone in set(self.velocities) - seen:
            del self.velocities[gone]
        for i, v in zip(tracks.ids, tracks.velocities_world, strict=True):
            self.velocities.setdefault(int(i), deque(maxlen=HISTORY_STEPS + 1)).append(np.array(v, float))

    def past(self, track_id: int, lag: int) -> FloatArray | None:
        """The velocity ``lag`` steps ago, or None if the track is younger."""
        h = self.velocities.get(int(track_id))
        if h is None or len(h) <= lag:
            return None
        return h[-1 - lag]

    def mean(self, track_id: int) -> FloatArray | None:
        h = self.velocities.get(int(track_id))
        return None if not h else np.mean(np.stack(list(h)), axis=0)


Predictor = Callable[[TrackSet, TrackHistory, FloatArray, float, int], FloatArray]
"""``(tracks, history, static points, dt, steps) -> centres (steps + 1, n, 2)``, row 0 the present."""


def _straight(p: FloatArray, v: FloatArray, dt: float, steps: int) -> FloatArray:
    t = dt * np.arange(steps + 1, dtype=np.float64)
    return p[None] + t[:, None, None] * v[None]  # type: ignore[no-any-return]


def predict_cv(
    tracks: TrackSet, history: TrackHistory, static: FloatArray, dt: float, steps: int
) -> FloatArray:
    return _straight(tracks.positions_world, tracks.velocities_world, dt, steps)


def predict_mean(
    tracks: TrackSet, history: TrackHistory, static: FloatArray, dt: float, steps: int
) -> FloatArray:
    v = tracks.velocities_world.copy()
    for k, i in enumerate(tracks.ids):
        m = history.mean(int(i))
        if m is not None:
            v[k] = m
    return _straight(tracks.positions_world, v, dt, steps)


def predict_turn(
    tracks: TrackSet, history: TrackHistory, static: FloatArray, dt: float, steps: int
) -> FloatArray:
    v = tracks.velocities_world
    speed = np.hypot(v[:, 0], v[:, 1])
    heading = np.arctan2(v[:, 1], v[:, 0])
    rate = np.zeros(len(tracks))
    for k, i in enumerate(tracks.ids):
        old = history.past(int(i), TURN_LAG_STEPS)
        if old is not None and speed[k] > 0.02 and math.hypot(*old) > 0.02:
            turn = (heading[k] - math.atan2(old[1], old[0]) + math.pi) % (2 * math.pi) - math.pi
            rate[k] = float(np.clip(turn / (TURN_LAG_STEPS * dt), -MAX_TURN_RADPS, MAX_TURN_RADPS))
    out = np.empty((steps + 1, len(tracks), 2))
    p = tracks.positions_world.astype(np.float64)
    out[0] = p
    for k in range(steps):  # midpoint heading: exact enough over one period
        mid = heading + rate * (k + 0.5) * dt
        p = p + dt * np.stack([speed * np.cos(mid), speed * np.sin(mid)], axis=-1)
        out[k + 1] = p
    return out


def time_to_contact(d: FloatArray, w: FloatArray, reach: FloatArray) -> FloatArray:
    """The earliest ``t >= 0`` with ``|d - w t| <= reach``, elementwise over ``d, w (..., 2)`` and
    ``reach (...)``; ``inf`` if never: the collision cone's time to collision
    (:func:`risknav.risk.cone.time_to_collision`), except that a pair already within reach and opening
    is ``inf`` rather than 0, so two tracks whose estimated discs overlap do not block each other."""
    shape = np.shape(reach)
    t = time_to_collision(np.reshape(d, (-1, 2)), np.reshape(w, (-1, 2)), np.ravel(reach)).reshape(shape)
    opening = ((d * d).sum(-1) <= reach * reach) & ((d * w).sum(-1) <= 0)
    return np.where(opening, np.inf, t)  # type: ignore[no-any-return]


def predict_avoid(
    tracks: TrackSet, history: TrackHistory, static: FloatArray, dt: float, steps: int
) -> FloatArray:
    n = len(tracks)
    p = tracks.positions_world.astype(np.float64).copy()
    v = tracks.velocities_world.astype(np.float64).copy()
    r = tracks.radii_m.astype(np.float64)
    speed = np.hypot(v[:, 0], v[:, 1])
    ang = np.arctan2(v[:, 1], v[:, 0])[:, None, None] + np.array(AVOID_ANGLES)[None, :, None]
    s = speed[:, None, None] * np.array(AVOID_FACTORS)[None, None, :]
    cand = np.stack([np.cos(ang) * s, np.sin(ang) * s], axis=-1).reshape(n, -1, 2)
    dev = np.hypot(*(cand - v[:, None, :]).transpose(2, 0, 1)) / np.maximum(speed, 1e-6)[:, None]
    if static.shape[0]:  # only the returns a track could reach over the horizon matter
        reach = speed * steps * dt + r + 0.3
        dd = np.hypot(static[None, :, 0] - p[:, None, 0], static[None, :, 1] - p[:, None, 1])
        static = static[(dd <= reach[:, None]).any(axis=0)]
    out = np.empty((steps + 1, n, 2))
    out[0] = p
    rows = np.arange(n)
    for k in range(steps):
        d = np.broadcast_to(p[None, :, None, :] - p[:, None, None, :], (n, n, cand.shape[1], 2))
        w = cand[:, None, :, :] - v[None, :, None, :]
        pair = np.broadcast_to((r[:, None] + r[None, :])[:, :, None], d.shape[:3])
        t = time_to_contact(d, w, pair)
        t[rows, rows] = np.inf
        ttc = t.min(axis=1)
        if static.shape[0]:
            ds = np.broadcast_to(
                static[None, :, None, :] - p[:, None, None, :], (n, static.shape[0], cand.shape[1], 2)
            )
            ws = np.broadcast_to(cand[:, None, :, :], ds.shape)
            ttc = np.minimum(
                ttc, time_to_contact(ds, ws, np.broadcast_to(r[:, None, None], ds.shape[:3])).min(axis=1)
            )
        best = (dev + AVOID_WEIGHT * np.maximum(0.0, 1.0 - ttc / AVOID_TAU_S)).argmin(axis=1)
        v = cand[rows, best]
        p = p + v * dt
        out[k + 1] = p
    return out


PREDICTORS: dict[str, Predictor] = {
    "cv": predict_cv,
    "mean-1s": predict_mean,
    "turn": predict_turn,
    "avoid": predict_avoid,
}
"""The deployable predictors, by name (module docstring)."""
REFERENCE = "cv-true"


def _episodes(name: str, rooms: int, episodes: int) -> list[tuple[Scenario, int]]:
    """``(scenario, seed)`` per episode: a preset's validation rooms on validation seeds, else the named
    scenario on evaluation seeds."""
    if name in GENERATOR_PRESETS:
        return [(s, VALIDATION_SEED + i) for i, s in enumerate(validation_rooms(name, rooms))]
    scenario = get_scenario(name)
    return [(scenario, EVALUATION_SEED + i) for i in range(episodes)]


def prediction_errors(
    policy: str | Policy,
    scenario: str,
    rooms: int = 12,
    episodes: int = 12,
    horizons_s: Sequence[float] = (1.2, 2.1),
    every: int = 3,
    near_m: float = 1.0,
    predictors: Sequence[str] = tuple(PREDICTORS),
    perception: str | None = None,
) -> dict[str, Any]:
    """Each predictor's displacement error (m) at each horizon over the samples of ``scenario``
    (module docstring): mean, 90th percentile and the number of samples. ``perception`` overrides the
    policy's (``oracle``: the tracks are the true obstacles, so ``cv`` equals ``cv-true``)."""
    unknown = [p for p in predictors if p not in PREDICTORS]
    if unknown:
        raise ConfigError(f"unknown predictor '{unknown[0]}' (known: {', '.join(PREDICTORS)})")
    if every < 1 or near_m <= 0 or not horizons_s or min(horizons_s) <= 0:
        raise ConfigError("prediction: every >= 1, near_m > 0 and horizons > 0 are needed")
    pol = load_policy(policy) if isinstance(policy, str) else policy
    moving_mps = ShieldConfig().moving_mps
    names = [*predictors, REFERENCE]
    errors: dict[str, list[FloatArray]] = {p: [] for p in names}
    env = None
    for scenario_i, seed in _episodes(scenario, rooms, episodes):
        if env is None or env.scenario is not scenario_i:  # a named scenario's episodes share one env
            env = make_env(pol, scenario_i, perception=perception)
        dt = env.robot_cfg.dt_s
        at = np.array([max(1, round(h / dt)) for h in horizons_s])
        steps = int(at.max())
        obs, _ = env.reset(seed=seed)
        bind_policy(pol, env)
        history = TrackHistory()
        for step in range(env.max_steps):
            history.update(env.last_tracks)
            if step % every == 0 and len(env.last_tracks):
                _sample(env, history, at, steps, dt, near_m, moving_mps, predictors, errors)
            obs, _, terminated, truncated, _ = env.step(pol.act(obs))
            if terminated or truncated:
                break
    out: dict[str, Any] = {"scenario": scenario, "policy": pol.name, "horizons_s": list(horizons_s)}
    out["samples"] = sum(len(e) for e in errors[REFERENCE])
    out["predictors"] = {}
    for name in names:
        e = np.concatenate(errors[name]) if errors[name] else np.zeros((0, len(horizons_s)))
        out["predictors"][name] = {
            "mean_m": [float(x) for x in e.mean(axis=0)] if len(e) else None,
            "p90_m": [float(x) for x in np.percentile(e, 90, axis=0)] if len(e) else None,
        }
    return out


def _sample(
    env: Any,
    history: TrackHistory,
    at: FloatArray,
    steps: int,
    dt: float,
    near_m: float,
    moving_mps: float,
    predictors: Sequence[str],
    errors: dict[str, list[FloatArray]],
) -> None:
    """One step's samples: the near moving tracks matched to a true obstacle that stays in the world."""
    world = env.world
    tracks = env.last_tracks
    pose = (world.robot_pose.x, world.robot_pose.y, world.robot_pose.theta)
    moving = _subset(tracks, np.hypot(*tracks.velocities_world.T) > moving_mps)
    if not len(moving):
        return
    here = np.array(pose[:2])
    d = np.hypot(
        moving.positions_world[:, None, 0] - world.obstacle_positions[None, :, 0],
        moving.positions_world[:, None, 1] - world.obstacle_positions[None, :, 1],
    )
    d[:, ~world.obstacle_active] = np.inf
    if d.shape[1] == 0:
        return
    j = d.argmin(axis=1)
    gap = np.hypot(*(moving.positions_world - here).T) - moving.radii_m
    keep = (gap < near_m) & (d[np.arange(len(j)), j] < MATCH_M)
    if not keep.any():
        return
    twin = world.clone()
    truth = np.empty((steps + 1, len(j), 2))
    truth[0] = twin.obstacle_positions[j]
    for k in range(steps):
        twin.step(0.0, 0.0)
        truth[k + 1] = twin.obstacle_positions[j]
        keep &= twin.obstacle_active[j]  # a respawn or a finished replay track is no future to score
    if not keep.any():
        return
    static = static_returns(env.last_scan, pose, moving) if env.last_scan is not None else np.zeros((0, 2))
    forecasts = {name: PREDICTORS[name](moving, history, static, dt, steps) for name in predictors}
    forecasts[REFERENCE] = _straight(world.obstacle_positions[j], world.obstacle_velocities[j], dt, steps)
    for name, f in forecasts.items():
        e = np.hypot(f[at, :, 0] - truth[at, :, 0], f[at, :, 1] - truth[at, :, 1])  # (horizons, n)
        errors[name].append(e[:, keep].T)


def markdown_table(records: Sequence[dict[str, Any]]) -> str:
    """The records as a markdown table: a row per scenario, a column per predictor, each cell the mean
    and 90th-percentile error (cm) at each horizon, ``mean / p90``."""
    if not records:
        return ""
    names = list(records[0]["predictors"])
    horizons = " and ".join(f"{h:g} s" for h in records[0]["horizons_s"])
    head = "| scenario (samples) | " + " | ".join(f"`{n}`" for n in names) + " |"
    lines = [f"Error in cm, mean / p90, at {horizons}:", "", head, "|---" * (len(names) + 1) + "|"]
    for r in records:
        cells = []
        for n in names:
            row = r["predictors"][n]
            if row["mean_m"] is None:
                cells.append("-")
                continue
            cells.append(
                ", ".join(
                    f"{100 * m:.1f} / {100 * q:.1f}" for m, q in zip(row["mean_m"], row["p90_m"], strict=True)
                )
            )
        lines.append(f"| `{r['scenario']}` ({r['samples']}) | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """``python -m risknav.evaluation.prediction --policy P --scenario S ... [--rooms R] [--episodes E]
    [--json F]``: one line per scenario and predictor, and the full record as JSON."""
    import argparse
    import json
    import sys
    from pathlib import Path

    parser = argparse.ArgumentParser(prog="python -m risknav.evaluation.prediction", description=__doc__)
    parser.add_argument("--policy", default="pretrained:crowd")
    parser.add_argument("--scenario", nargs="+", default=[], help="generator presets or scenario names")
    parser.add_argument("--rooms", type=int, default=12, help="validation rooms per generator preset")
    parser.add_argument("--episodes", type=int, default=12, help="episodes per named scenario")
    parser.add_argument("--horizons", type=float, nargs="+", default=[1.2, 2.1], help="seconds ahead")
    parser.add_argument("--predictors", nargs="+", default=list(PREDICTORS), choices=list(PREDICTORS))
    parser.add_argument("--json", type=Path, default=None, help="write every scenario's record here")
    parser.add_argument(
        "--markdown",
        action="store_true",
        help="run nothing: print the records of --json F (an earlier run) as a markdown table",
    )
    args = parser.parse_args(argv)
    if args.markdown:
        if args.json is None or not args.json.exists():
            parser.error("--markdown needs --json F, an existing record of an earlier run")
        try:
            print(markdown_table(json.loads(args.json.read_text())))
        except (ValueError, KeyError, TypeError) as exc:
            print(f"error: {args.json}: not a record of this module ({exc})", file=sys.stderr)
            return 2
        return 0
    if not args.scenario:
        parser.error("name at least one --scenario")
    if args.rooms < 1 or args.episodes < 1:
        parser.error("--rooms and --episodes must be >= 1")
    records = []
    try:
        policy = load_policy(args.policy)
        for name in args.scenario:
            r = prediction_errors(
                policy, name, args.rooms, args.episodes, args.horizons, predictors=args.predictors
            )
            records.append(r)
            for pred, row in r["predictors"].items():
                cells = "  ".join(
                    f"{h:.2f} s: mean {m:.3f} m, p90 {q:.3f} m"
                    for h, m, q in zip(r["horizons_s"], row["mean_m"] or [], row["p90_m"] or [], strict=False)
                )
                print(f"{name}  {pred:8s} ({r['samples']} samples)  {cells or 'no samples'}")
            if args.json is not None:  # after each scenario: a stopped run keeps what it measured
                args.json.write_text(json.dumps(records, indent=1))
    except (ConfigError, ValueError, KeyError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
