"""The simulator benchmark at tiny sizes: structure, derived scenarios, beam counts, one-core pinning."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from risknav.cli import main
from risknav.evaluation.benchmark import bench_sim, crowd_scenario, env_with_beams, format_bench, one_core


def test_crowd_scenarios_derive_from_crossing_20() -> None:
    four, forty = crowd_scenario(4), crowd_scenario(40)
    assert len(four.obstacles) == 4 and len(forty.obstacles) == 40
    base = crowd_scenario(20)
    assert forty.obstacles[:20] == base.obstacles  # the paper's obstacles first, extras after
    assert crowd_scenario(40) == forty  # extras are placed deterministically
    assert all(max(abs(v) for v in o.velocity) <= 0.04 for o in forty.obstacles)


def test_env_with_fewer_beams_observes_them() -> None:
    env = env_with_beams(crowd_scenario(8), 90, "oracle")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (90 + 5 + 6,)
    assert env.world.scan().n_beams == 90


def test_bench_sim_tiny() -> None:
    r = bench_sim(obstacles=(4, 25), beams=(90,), steps=30, perception=("oracle",))
    assert [(x["obstacles"], x["beams"]) for x in r["raycast"]] == [(4, 90), (25, 90)]
    assert all(x["calls_per_second"] > 0 for x in r["raycast"])
    assert [x["status"] for x in r["step"]] == ["ok", "ok"]
    assert all(x["steps_per_second"] > 0 and x["perception"] == "oracle" for x in r["step"])
    table = format_bench(r)
    assert "step/s oracle" in table and "25" in table


@pytest.mark.skipif(not hasattr(os, "sched_getaffinity"), reason="no CPU affinity on this OS")
def test_one_core_pins_and_restores() -> None:
    before = os.sched_getaffinity(0)
    with one_core() as cpu:
        assert os.sched_getaffinity(0) == {cpu}
    assert os.sched_getaffinity(0) == before


def test_unimportable_perception_is_skipped_not_crashed(monkeypatch: pytest.MonkeyPatch) -> None:
    from risknav.env import crowd_nav_env

    def broken(*args: object) -> object:
        raise ImportError("risknav.perception is being rewritten")

    monkeypatch.setitem(crowd_nav_env.PERCEPTIONS, "lidar", broken)
    r = bench_sim(obstacles=(4,), beams=(360,), steps=10, perception=("oracle", "lidar"))
    status = {x["perception"]: x["status"] for x in r["step"]}
    assert status == {"oracle": "ok", "lidar": "skipped"}
    assert "being rewritten" in r["step"][1]["reason"]
    assert "skipped" in format_bench(r)


def test_bench_scenario_puts_steps_per_second_at_the_top(tmp_path: Path) -> None:
    out = tmp_path / "b.json"
    assert (
        main(["bench", "sim", "--scenario", "crowd-orca-unaware", "--steps", "30", "--json", str(out)]) == 0
    )
    data = json.loads(out.read_text())
    assert data["scenario"] == "crowd-orca-unaware" and data["steps_per_second"] > 0
    assert data["perception"] == "lidar" and data["obstacles"] == 12


def test_crowd_scaling_times_every_model() -> None:
    from risknav.evaluation.benchmark import bench_crowd_scaling

    r = bench_crowd_scaling(models=("social-force", "orca"), counts=(4,), steps=20)
    assert [(row["model"], row["pedestrians"]) for row in r["rows"]] == [("social-force", 4), ("orca", 4)]
    assert all(row["update_us"] > 0 and row["ratio_to_reference"] > 0 for row in r["rows"])
    for row in r["rows"]:  # each row's ratio is to the reference timed in turns with it
        assert row["ratio_to_reference"] == row["steps_per_second"] / row["reference_steps_per_second"]
    assert r["reference_steps_per_second"] == max(row["reference_steps_per_second"] for row in r["rows"])


def test_alternating_timing_takes_turns(monkeypatch: pytest.MonkeyPatch) -> None:
    from risknav.evaluation import benchmark

    order: list[str] = []
    rates = {"a": iter([100.0, 300.0, 200.0]), "b": iter([50.0, 40.0, 60.0])}

    def fake(env: str, steps: int, repeats: int = 1) -> float:
        order.append(env)
        return next(rates[env])

    monkeypatch.setattr(benchmark, "time_env_steps", fake)
    assert benchmark.time_env_steps_alternating(["a", "b"], 10, repeats=3) == [300.0, 60.0]  # type: ignore[list-item]
    assert order == ["a", "b", "a", "b", "a", "b"]


def test_benchmark_json_carries_a_machine_speed_yardstick() -> None:
    from risknav.evaluation.benchmark import _machine, python_loop_s

    assert 0 < python_loop_s(10_000) < python_loop_s(1_000_000)
    machine = _machine()
    assert machine["python_loop_s"] > 0 and {"platform", "numba", "numpy"} <= machine.keys()


def test_scenarios_benchmark_times_each_scenario() -> None:
    from risknav.evaluation.benchmark import bench_scenarios

    rows = bench_scenarios(["crossing-4-slow", "replay-zara"], steps=20, repeats=2)
    assert [r["scenario"] for r in rows] == ["crossing-4-slow", "replay-zara"]
    assert all(r["steps_per_second"] > 0 and r["repeats"] == 2 for r in rows)
    assert rows[0]["machine"] is rows[1]["machine"]  # one measurement, one yardstick
