"""Walkers held by walls: writes benchmarks/results/walkers_at_walls.json.

For each scene with inner walls, the goal-directed walkers (social-force and ORCA) are stepped for 45 s
with the robot standing at its start, and every walker-step is counted: how often a walker is slower
than 0.03 m/s, and how often it is that slow at a wall (its edge within 10 cm: the models keep walkers a
few centimetres off) and not yet at its last waypoint, i.e. held by a wall on its way somewhere. Scenes:
the outside scenes with walls (evaluation only) and 40 training rooms (seeds 2000-2039, never
validation) of each generated preset with reactive walkers; also the mean time of an episode reset
there. Run it on a commit before ``risknav.sim.crowd.detour`` (DYNAMICS_REVISION 3) for the figures
without the way round (docs/crowds.md, "Walls in the way").
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from risknav.sim import DYNAMICS_REVISION
from risknav.sim.collision import disc_segment_distance
from risknav.sim.scenarios import get_scenario
from risknav.sim.world import World

OUT = Path("benchmarks/results/walkers_at_walls.json")
OUTSIDE = Path(__file__).resolve().parent / "scenarios" / "outside"
PRESETS = ("gen", "gen-reactive", "gen-corridor-blind", "gen-crowd-blind", "gen-lane-blind")
STEPS = 300  # 45 s at 0.15 s
SLOW_MPS = 0.03
WALL_GAP_M = 0.1  # a walker whose edge is this near a wall is at the wall


def _walkers(world: World) -> np.ndarray:
    """Indices of the goal-directed walkers (those with a waypoint plan)."""
    out = []
    for model in world.crowd.models:
        plan = getattr(model, "plan", None)
        if plan is not None:
            out.extend(int(i) for i in model.indices)
    return np.array(sorted(out), dtype=np.int64)


def _arrived(world: World) -> np.ndarray:
    """Per obstacle: standing at its last waypoint (a ``stop`` walker done), which is not being held."""
    done = np.zeros(world.obstacle_radii.shape[0], dtype=bool)
    for model in world.crowd.models:
        plan = getattr(model, "plan", None)
        if plan is not None:
            done[np.asarray(model.indices)] = plan.stopped
    return done


def measure(scene: str, seeds: range) -> dict[str, float | int]:
    steps = slow = held = 0
    world = World(get_scenario(scene))
    for seed in seeds:
        world.spawn(np.random.default_rng(seed))
        idx = _walkers(world)
        if not idx.size:
            continue
        prev = world.obstacle_positions[idx].copy()
        for _ in range(STEPS):
            world.step(0.0, 0.0)
            now = world.obstacle_positions[idx]
            speed = np.hypot(*(now - prev).T) / world.robot_cfg.dt_s
            prev = now.copy()
            on_wall = np.array(
                [
                    disc_segment_distance(float(p[0]), float(p[1]), world.walls) - r < WALL_GAP_M
                    for p, r in zip(now, world.obstacle_radii[idx], strict=True)
                ]
            )
            is_slow = speed < SLOW_MPS
            live = world.obstacle_active[idx]
            steps += int(live.sum())
            slow += int((is_slow & live).sum())
            held += int((is_slow & on_wall & live & ~_arrived(world)[idx]).sum())
    return {
        "walker_steps": steps,
        "slow_share": slow / steps if steps else 0.0,
        "held_share": held / steps if steps else 0.0,
    }


def spawn_ms() -> float:
    """Mean wall time of one episode reset (``World.spawn``) over the presets' training rooms, in ms."""
    worlds = [World(get_scenario(f"{p}-{k}")) for p in PRESETS for k in range(2000, 2040)]
    for w in worlds:
        w.spawn(np.random.default_rng(0))  # compiled and cached first
    t = time.perf_counter()
    for seed in (1, 2, 3):
        for w in worlds:
            w.spawn(np.random.default_rng(seed))
    return (time.perf_counter() - t) / (3 * len(worlds)) * 1e3


def main() -> None:
    rows: dict[str, object] = {}
    for path in sorted(OUTSIDE.glob("*.toml")):
        if get_scenario(path).walls:
            rows[f"outside/{path.stem}"] = measure(str(path), range(1_000_000, 1_000_010))
    for preset in PRESETS:
        worlds = [f"{preset}-{k}" for k in range(2000, 2040)]
        parts = [measure(name, range(1, 2)) for name in worlds if get_scenario(name).walls]
        steps = sum(int(p["walker_steps"]) for p in parts)
        rows[preset] = {
            "rooms_with_walls": len(parts),
            "walker_steps": steps,
            "slow_share": sum(float(p["slow_share"]) * int(p["walker_steps"]) for p in parts) / max(steps, 1),
            "held_share": sum(float(p["held_share"]) * int(p["walker_steps"]) for p in parts) / max(steps, 1),
        }
    rows["spawn_ms"] = spawn_ms()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout
    result = {"dynamics_revision": DYNAMICS_REVISION, "commit": commit.strip(), "scenes": rows}
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else OUT
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    for name, row in rows.items():
        if not isinstance(row, dict):
            print(f"{name}: {row:.2f}")
            continue
        print(
            f"{name:32s} walker-steps {row['walker_steps']:7d}"
            f"  slow {row['slow_share']:.3f}  held {row['held_share']:.3f}"
        )


if __name__ == "__main__":
    main()
