"""The collision-warning diagnostic: how long the obstacle that hit the robot was in view, and in a slot."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from risknav.agents.policy import ObservationSpec
from risknav.evaluation.collision_warning import collision_warnings, main
from risknav.sim.scenario import ObstacleSpec, Scenario, scenario_to_toml


class _Stand:
    """Stands still (v = 0, w = 0)."""

    name = "test:stand"
    observation = ObservationSpec(k=1, perception="oracle")
    observation_size = None

    def act(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        return np.array([-1.0, 0.0], dtype=np.float32)


def _walker_room(tmp_path: Path) -> str:
    # a walker 1.5 m behind the robot at 0.2 m/s: in the 0.6 m laser range from 0.5 m (surface) on, so
    # in view for about (0.6 - 0.105) / 0.2 s before it touches the robot standing still
    scenario = Scenario(
        name="walker",
        time_limit_s=30.0,
        arena_width_m=6.0,
        arena_height_m=6.0,
        robot_start=(0.0, 0.0),
        robot_heading_rad=0.0,
        goal=(2.0, 0.0),
        obstacles=(ObstacleSpec(position=(-1.5, 0.0), velocity=(0.2, 0.0), radius_m=0.15),),
    )
    path = tmp_path / "walker.toml"
    path.write_text(scenario_to_toml(scenario))
    return str(path)


def test_the_collider_is_in_view_and_in_the_slot_before_it_hits(tmp_path: Path) -> None:
    r = collision_warnings(_Stand(), _walker_room(tmp_path), 2, 0)  # type: ignore[arg-type]
    assert r["collisions"] == 2 and [h["seed"] for h in r["per_collision"]] == [0, 1]
    # in view from a surface gap of 0.6 m (laser range) down to contact: (0.6 - 0.105) / 0.2 = 2.5 s
    assert r["tracked_s_median"] == pytest.approx(2.5, abs=0.2)
    assert r["in_slot_share"] == {"1": 1.0, "3": 1.0, "7": 1.0}


def test_no_collision_no_figures_and_the_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    r = collision_warnings("baseline:cp-avoid", "empty", 1)
    assert r["collisions"] == 0 and r["tracked_s_median"] is None and r["in_slot_share"] is None
    out = tmp_path / "w.json"
    assert (
        main(["--policy", "baseline:cp-avoid", "--scenario", "empty", "--episodes", "1", "--json", str(out)])
        == 0
    )
    assert "0 collisions in 1 episodes" in capsys.readouterr().out
    assert json.loads(out.read_text())[0]["scenario"] == "empty"
    assert main(["--policy", "baseline:cp-avoid", "--scenario", "nosuch", "--episodes", "1"]) == 2
    assert "unknown scenario 'nosuch'" in capsys.readouterr().err
