"""How much warning a policy had of the obstacle that hit it: for each collision, how long the collider
had been tracked without a break before the contact, and whether it held one of the K observation slots
shortly before. A diagnostic of *why* a policy collides (it did not see the obstacle in time, or it saw
it and did not get out of the way), used in ``docs/design.md``.

Episodes run with ``oracle`` perception, whose tracks carry the true obstacle index (scan tracks have no
ground-truth identity to match against), so the figures describe the policy's behaviour given what its
sensor range shows, not its tracker's errors.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from risknav.agents.policy import Policy, load_policy
from risknav.config import EVALUATION_SEED
from risknav.env.crowd_nav_env import CrowdNavEnv
from risknav.evaluation.rollout import make_env, run_episode

LAGS = (1, 3, 7)
"""Steps before the contact at which the top-K slots are checked (0.15, 0.45 and 1.05 s at dt 0.15)."""


def collision_warnings(
    policy: str | Policy, scenario: str, episodes: int, seed: int = EVALUATION_SEED
) -> dict[str, Any]:
    """Run ``episodes`` episodes (``reset(seed=seed + i)``) and describe each collision with an obstacle:
    ``tracked_s``, the time the collider was continuously in view before the contact (the whole episode
    when it always was), and ``in_slot`` for each of :data:`LAGS`, whether it held a top-K slot then."""
    pol = load_policy(policy) if isinstance(policy, str) else policy
    env = make_env(pol, scenario, perception="oracle")
    dt = env.robot_cfg.dt_s
    hits: list[dict[str, Any]] = []
    for i in range(episodes):
        history: list[tuple[set[int], set[int]]] = []  # (in a slot, in view) per step, as obstacle indices
        last: dict[str, Any] = {}

        def watch(
            e: CrowdNavEnv, info: dict[str, Any], history: list[Any] = history, last: dict[str, Any] = last
        ) -> None:
            ids = e.last_tracks.ids
            history.append(({int(ids[j]) for j in e.last_topk.indices}, {int(x) for x in ids}))
            last["info"] = info

        if run_episode(env, pol, seed + i, on_step=watch).outcome != "collision":
            continue
        j = int(last["info"].get("contact_index", -1))
        if j < 0:
            continue
        unseen = [k for k, (_, seen) in enumerate(history) if j not in seen]
        first = unseen[-1] + 1 if unseen else 0
        hits.append(
            {
                "seed": seed + i,
                "tracked_s": (len(history) - first) * dt,
                "in_slot": {str(lag): len(history) > lag and j in history[-1 - lag][0] for lag in LAGS},
            }
        )
    tracked = np.array([h["tracked_s"] for h in hits], dtype=np.float64)
    return {
        "policy": pol.name,
        "scenario": scenario,
        "episodes": episodes,
        "seed": seed,
        "collisions": len(hits),
        "tracked_s_median": float(np.median(tracked)) if hits else None,
        "tracked_s_quartiles": [float(np.percentile(tracked, 25)), float(np.percentile(tracked, 75))]
        if hits
        else None,
        "in_slot_share": {str(lag): sum(h["in_slot"][str(lag)] for h in hits) / len(hits) for lag in LAGS}
        if hits
        else None,
        "per_collision": hits,
    }


def main(argv: list[str] | None = None) -> int:
    """``python -m risknav.evaluation.collision_warning --policy P --scenario S ... [--episodes N]
    [--json F]``: one line per scenario, and the full record as JSON."""
    import argparse
    import json
    import sys
    from pathlib import Path

    from risknav.config import ConfigError

    parser = argparse.ArgumentParser(
        prog="python -m risknav.evaluation.collision_warning", description=__doc__
    )
    parser.add_argument("--policy", required=True)
    parser.add_argument("--scenario", nargs="+", required=True)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=EVALUATION_SEED)
    parser.add_argument("--json", type=Path, default=None, help="write every scenario's record here")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error("--episodes must be >= 1")
    records = []
    try:
        policy = load_policy(args.policy)
        for name in args.scenario:
            r = collision_warnings(policy, name, args.episodes, args.seed)
            records.append(r)
            median = "-" if r["tracked_s_median"] is None else f"{r['tracked_s_median']:.2f}"
            slots = ", ".join(
                f"{100 * v:.0f} % {lag} steps before" for lag, v in (r["in_slot_share"] or {}).items()
            )
            print(
                f"{r['scenario']}: {r['collisions']} collisions in {r['episodes']} episodes; the collider "
                f"was tracked for {median} s (median) before the contact; in a slot: {slots or '-'}"
            )
    except (ConfigError, ValueError, KeyError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.json is not None:
        args.json.write_text(json.dumps(records, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
