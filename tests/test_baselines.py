"""The hand-written baselines: registry, options, actions on crafted observations, and their quality."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from numpy.typing import NDArray

from risknav.agents.baselines import BASELINES, ObservationLayout, make_baseline
from risknav.agents.policy import load_policy
from risknav.config import ConfigError
from risknav.evaluation.rollout import evaluate, make_env


def _obs(
    layout: ObservationLayout, bearing: float, goal_m: float = 2.0, scan: NDArray[np.float32] | None = None
) -> NDArray[np.float32]:
    obs = np.zeros(layout.size, np.float32)
    s = layout.scan_sectors
    obs[:s] = 1.0 if scan is None else scan
    obs[s : s + 3] = (goal_m / 5.0, math.sin(bearing), math.cos(bearing))
    return obs


def test_registry_and_names() -> None:
    assert set(BASELINES) == {"go-to-goal", "cp-avoid", "oracle-mpc", "range-mpc", "sight-mpc"}
    assert make_baseline("go-to-goal").name == "baseline:go-to-goal"
    p = make_baseline("cp-avoid?k=8&scan_sectors=90&perception=oracle")
    assert p.name == "baseline:cp-avoid?k=8&scan_sectors=90&perception=oracle"
    assert (p.observation.k, p.observation.scan_sectors, p.observation.perception) == (8, 90, "oracle")
    assert p.observation_size == 90 + 5 + 6 * 8
    assert load_policy(p.name).observation == p.observation  # the name rebuilds the same controller
    assert make_baseline("go-to-goal").observation.perception == "lidar"  # scan perception by default


@pytest.mark.parametrize(
    "name", ["nope", "cp-avoid?k=x", "cp-avoid?colour=red", "cp-avoid?k=0", "go-to-goal?scan_sectors=7"]
)
def test_bad_names_are_config_errors(name: str) -> None:
    with pytest.raises(ConfigError):
        make_baseline(name)


def test_go_to_goal_turns_toward_the_goal_and_slows_when_off_heading() -> None:
    p = make_baseline("go-to-goal")
    layout = ObservationLayout(360, 1)
    ahead = p.act(_obs(layout, 0.0))
    assert ahead == pytest.approx([1.0, 0.0])  # full speed, no turn
    left = p.act(_obs(layout, math.pi / 2))
    assert left[1] > 0.9 and left[0] == pytest.approx(-1.0)  # turn in place, counter-clockwise
    right = p.act(_obs(layout, -0.3))
    assert right[1] < 0 and -1.0 < right[0] < 1.0


def test_cp_avoid_does_not_drive_into_a_wall_of_returns_ahead() -> None:
    p = make_baseline("cp-avoid")
    layout = ObservationLayout(360, 4)
    scan = np.ones(360, np.float32)
    scan[np.r_[0:30, 330:360]] = 0.22 / 0.6  # a surface 0.22 m ahead across +-30 degrees
    a = p.act(_obs(layout, 0.0, scan=scan))
    v = (a[0] + 1) / 2 * 0.22
    forward = v * 1.5 * math.cos(a[1] * 2.0 * 0.75)  # rough forward travel over the horizon
    assert forward < 0.1
    free = p.act(_obs(layout, 0.0))
    assert free[0] == pytest.approx(1.0) and abs(free[1]) < 1e-6


def test_cp_avoid_gives_way_to_an_obstacle_coming_at_it() -> None:
    p = make_baseline("cp-avoid?k=1")
    layout = ObservationLayout(360, 1)
    obs = _obs(layout, 0.0)
    start = 360 + 5
    # slot: 0.35 m ahead, closing at 0.3 m/s (relative, scaled by 0.5 m/s), high CP
    obs[start : start + 6] = (0.35 / 0.6, 0.0, -0.3 / 0.5, 0.0, 0.9, 1.0)
    a = p.act(obs)
    assert not (a[0] > 0.9 and abs(a[1]) < 0.2)  # not full speed straight ahead


@pytest.mark.parametrize(
    "spec",
    [
        "go-to-goal?k=1&scan_sectors=90",
        "cp-avoid?k=1&scan_sectors=360",
        "cp-avoid?k=8&scan_sectors=90",
        "cp-avoid?k=16&scan_sectors=180",
    ],
)
def test_baselines_run_for_any_k_and_sectors(spec: str) -> None:
    p = make_baseline(spec)
    env = make_env(p, "crossing-20")
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        a = p.act(obs)
        assert a.shape == (2,) and a.dtype == np.float32 and np.all(np.abs(a) <= 1.0)
        obs, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            obs, _ = env.reset(seed=1)


def test_cp_avoid_beats_go_to_goal() -> None:
    kwargs = {"progress": False}
    naive = evaluate("baseline:go-to-goal", "towards-20", 8, 1_000_000, **kwargs)
    avoid = evaluate("baseline:cp-avoid", "towards-20", 8, 1_000_000, **kwargs)
    assert avoid["success_rate"] >= 0.85 > naive["success_rate"] + 0.5
    assert avoid["ego_score"] > naive["ego_score"] and avoid["social_score"] > naive["social_score"]


def test_baselines_do_not_import_torch() -> None:
    code = (
        "import sys; from risknav.evaluation.rollout import evaluate; "
        "evaluate('baseline:cp-avoid', 'crossing-20', 1, 0, progress=False, max_steps=5); "
        "assert 'torch' not in sys.modules, 'torch imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
