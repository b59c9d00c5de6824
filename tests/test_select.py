"""Checkpoint selection on validation seeds."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from risknav.agents.policy import ObservationSpec
from risknav.agents.td3 import save_policy_file
from risknav.cli import main
from risknav.config import ConfigError
from risknav.evaluation.select import checkpoints
from risknav.sim import DYNAMICS_REVISION


def _policy(path: Path, forward_bias: float) -> None:
    # a constant-action policy: zero weights, the bias sets the action (tanh of it)
    weights = [(np.zeros((4, 47)), np.zeros(4)), (np.zeros((2, 4)), np.array([forward_bias, 0.0]))]
    save_policy_file(path, weights, ObservationSpec(scan_sectors=36, perception="oracle"), {})


def _pretrained_dir(tmp_path: Path, monkeypatch) -> Path:  # type: ignore[no-untyped-def]
    """An empty folder standing in for the shipped policies (``pretrained:NAME`` resolves there)."""
    import risknav.agents.policy as policy_mod

    pretrained = tmp_path / "pretrained"
    pretrained.mkdir()
    monkeypatch.setattr(policy_mod, "PRETRAINED_DIR", pretrained)
    return pretrained


def test_select_ranks_checkpoints_and_copies_the_best(tmp_path: Path) -> None:
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    (run / "run.json").write_text(json.dumps({"config": {"scenario": "empty"}}))
    _policy(run / "checkpoints" / "policy_1000.npz", -5.0)  # stands still: times out, never collides
    _policy(run / "checkpoints" / "policy_2000.npz", 5.0)  # drives straight: collides
    (run / "checkpoints" / "policy_junk.npz").write_text("ignored: not a step count")
    assert [p.name for p in checkpoints(run)] == ["policy_1000.npz", "policy_2000.npz"]
    assert [p.name for p in checkpoints(run, min_steps=1500)] == ["policy_2000.npz"]
    code = main(["select", str(run), "--episodes", "1", "--workers", "1"])
    assert code == 0
    summary = json.loads((run / "selection.json").read_text())
    assert len(summary["candidates"]) == 2
    # both succeed nowhere on the tests; the one that never collides wins the tie-break
    assert summary["selected"] == "policy_1000.npz"
    assert (run / "selected.npz").read_bytes() == (run / "checkpoints" / "policy_1000.npz").read_bytes()


def test_select_without_checkpoints_is_a_one_line_error(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "run.json").write_text(json.dumps({"config": {"scenario": "train"}}))
    assert main(["select", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no checkpoints" in err[0]


def test_ship_installs_the_selected_policy_with_provenance(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from risknav.agents.policy import load_policy

    pretrained = _pretrained_dir(tmp_path, monkeypatch)
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    (run / "run.json").write_text(json.dumps({"config": {"scenario": "empty"}, "git_commit": "abc"}))
    (run / "validation.csv").write_text("timesteps,score\n1000,0.5\n")
    _policy(run / "checkpoints" / "policy_1000.npz", -5.0)
    assert main(["select", str(run), "--episodes", "1", "--workers", "1", "--ship", "demo"]) == 0
    meta = json.loads((pretrained / "demo.json").read_text())
    assert meta["git_commit"] == "abc" and meta["selection"]["selected"] == "policy_1000.npz"
    assert (pretrained / "demo_validation.csv").read_text().startswith("timesteps")
    assert load_policy("pretrained:demo").observation.scan_sectors == 36
    assert "teacher" not in meta
    # a run warm-started from a teacher ships its phase's figures too
    (run / "teacher.json").write_text(json.dumps({"teacher": "range-mpc", "total_s": 1.0}))
    assert main(["select", str(run), "--episodes", "1", "--workers", "1", "--ship", "demo"]) == 0
    assert json.loads((pretrained / "demo.json").read_text())["teacher"]["teacher"] == "range-mpc"
    assert main(["select", str(run), "--episodes", "1", "--ship", "Bad Name"]) == 2


def _run_with_selected(run: Path, forward_bias: float, commit: str) -> None:
    (run / "checkpoints").mkdir(parents=True)
    (run / "run.json").write_text(
        json.dumps({"config": {"scenario": "empty"}, "git_commit": commit, "command": f"train {commit}"})
    )
    (run / "validation.csv").write_text(f"timesteps,score\n1000,{commit}\n")
    _policy(run / "selected.npz", forward_bias)


def _runs(tmp_path: Path, biases: dict[str, float]) -> list[str]:
    """Run folders ``tmp_path/NAME`` (each with a selected policy of that forward bias, its commit NAME)."""
    for name, bias in biases.items():
        _run_with_selected(tmp_path / name, bias, name)
    return [str(tmp_path / name) for name in biases]


def test_pool_chooses_among_runs_on_one_validation_set(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from risknav.agents.policy import load_policy

    pretrained = _pretrained_dir(tmp_path, monkeypatch)
    still, forward = tmp_path / "still", tmp_path / "forward"
    _run_with_selected(still, -5.0, "aaa")  # stands still: never arrives
    _run_with_selected(forward, 5.0, "bbb")  # drives straight on: arrives when nothing is in the way
    _policy(pretrained / "old.npz", -5.0)
    from dataclasses import replace

    from risknav.sim.scenario import scenario_to_toml
    from risknav.sim.scenarios import get_scenario

    straight = tmp_path / "straight.toml"  # the goal straight ahead of the start, nothing in the way
    room = replace(
        get_scenario("empty"),
        name="straight",
        random_start_goal=False,
        robot_start=(-1.0, 0.0),
        goal=(1.0, 0.0),
    )
    straight.write_text(scenario_to_toml(room))
    out = tmp_path / "pool"
    args = ["select", "--pool", str(still), str(forward), "pretrained:old", "--out", str(out)]
    args += ["--tests", str(straight), "generated-stream", "--rooms", "2", "--room-episodes", "1"]
    assert main([*args, "--episodes", "4", "--workers", "1", "--ship", "best"]) == 0
    summary = json.loads((out / "selection.json").read_text())
    assert [c["source"] for c in summary["candidates"]] == [str(still), str(forward), "pretrained:old"]
    assert summary["validation"] == ["gen-stream-900000", "gen-stream-900001", "straight"]
    scores = {c["source"]: c["score"] for c in summary["candidates"]}
    assert scores[str(forward)] > scores[str(still)] == scores["pretrained:old"] == 0.0
    assert summary["selected"] == str(forward)
    assert (out / "selected.npz").read_bytes() == (forward / "selected.npz").read_bytes()
    meta = json.loads((pretrained / "best.json").read_text())  # the winner's own provenance, and the pool's
    assert meta["git_commit"] == "bbb" and meta["command"] == "train bbb" and meta["source"] == str(forward)
    assert meta["pool"]["selected"] == str(forward) and len(meta["pool"]["candidates"]) == 3
    assert "success" not in meta["pool"]["candidates"][0] and meta["pool"]["validation_rooms"] == 3
    assert (pretrained / "best_validation.csv").read_text().endswith("1000,bbb\n")
    assert load_policy("pretrained:best").observation.scan_sectors == 36


def test_pool_refuses_bad_sources_and_test_scenarios(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    (run / "run.json").write_text(json.dumps({"config": {"scenario": "empty"}}))
    out = str(tmp_path / "pool")
    cases = [
        (["--pool", str(run), "--out", out], "has no selected.npz"),
        (["--pool", "pretrained:no-such-policy", "--out", out], "no shipped policy"),
        (["--pool", "pretrained:k1", "pretrained:k1", "--out", out], "named twice"),
        (["--pool", str(tmp_path), "--out", out], "neither pretrained:NAME nor a run folder"),
        (["--pool", "pretrained:k1"], "needs --out"),
        (["--pool", "pretrained:k1", "--out", out, "--tests", "crossing-20"], "only evaluated"),
        ([], "name a run folder"),
    ]
    for extra, message in cases:
        assert main(["select", *extra, "--episodes", "1", "--workers", "1"]) == 2, extra
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], (extra, err)


def _scored(checkpoint: str, score: float, plan: list | None = None) -> dict[str, object]:  # type: ignore[type-arg]
    """What score_on_set returns, for a stand-in scorer: one group at ``score``, no collisions (and
    ``score`` on each scenario of ``plan``)."""
    groups = {"g": score}
    success = {scen.name: score for _, scen, _ in plan or []}
    return {"checkpoint": checkpoint, "groups": groups, "score": score, "worst_group": score,
            "collision_rate_sum": 0.0, "success": success}  # fmt: skip


def test_pool_scores_only_the_groups_a_kept_row_lacks(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import risknav.evaluation.select as select_mod

    calls: list[tuple[str, list[str]]] = []
    rate = {"train": 1.0, "train-fast": 0.5}

    def fake(path: Path, plan: list, workers: int, shield: bool = False, seed: int = 0) -> dict:  # type: ignore[type-arg]
        calls.append((path.parent.name, [scen.name for _, scen, _ in plan]))
        success = {scen.name: rate[group] for group, scen, _ in plan}
        return {"groups": {g: rate[g] for g, _, _ in plan}, "score": 0.0, "worst_group": 0.0,
                "collision_rate_sum": 0.25 * len(plan), "success": success}  # fmt: skip

    monkeypatch.setattr(select_mod, "score_on_set", fake)
    _run_with_selected(tmp_path / "a", 1.0, "a")
    out = tmp_path / "pool"
    select_mod.select_pool([str(tmp_path / "a")], out, 1, 1, ("train",), 1, 1)
    summary = select_mod.select_pool([str(tmp_path / "a")], out, 1, 1, ("train", "train-fast"), 1, 1)
    assert calls == [("a", ["train"]), ("a", ["train-fast"])]  # the new group only
    row = summary["candidates"][0]
    assert row["groups"] == {"train": 1.0, "train-fast": 0.5} and row["score"] == 0.75
    assert row["worst_group"] == 0.5 and row["collision_rate_sum"] == 0.5
    assert set(row["success"]) == {"train", "train-fast"} and summary["dynamics"] == DYNAMICS_REVISION
    select_mod.select_pool([str(tmp_path / "a")], out, 1, 1, ("train", "train-fast"), 1, 1)
    assert len(calls) == 2  # nothing left to score
    select_mod.select_pool([str(tmp_path / "a")], out, 1, 1, ("train-fast",), 1, 1)
    assert calls[2:] == [("a", ["train-fast"])]  # a set that lost a group: scored again
    # rows scored on another revision of the simulator are stale, whatever else matches
    old = json.loads((out / "selection.json").read_text())
    (out / "selection.json").write_text(json.dumps({**old, "dynamics": DYNAMICS_REVISION - 1}))
    select_mod.select_pool([str(tmp_path / "a")], out, 1, 1, ("train-fast",), 1, 1)
    assert len(calls) == 4


def test_rows_scored_under_another_revision_of_the_route_memory_are_stale(
    tmp_path: Path, monkeypatch
) -> None:  # type: ignore[no-untyped-def]
    import risknav.evaluation.select as select_mod
    from risknav.agents.route import REVISION
    from risknav.agents.shield import ShieldConfig

    calls: list[str] = []

    def fake(path: Path, plan: list, workers: int, shield: object = False, seed: int = 0) -> dict:  # type: ignore[type-arg]
        calls.append(path.parent.name)
        return _scored(path.name, 0.5, plan)

    monkeypatch.setattr(select_mod, "score_on_set", fake)
    _run_with_selected(tmp_path / "a", 1.0, "a")
    out = tmp_path / "pool"
    routed = ShieldConfig(route=True)
    summary = select_mod.select_pool([str(tmp_path / "a")], out, 1, 1, ("train",), 1, 1, shield=routed)
    assert summary["route_revision"] == REVISION and calls == ["a"]
    select_mod.select_pool([str(tmp_path / "a")], out, 1, 1, ("train",), 1, 1, shield=routed)
    assert calls == ["a"]  # the same memory: kept
    old = json.loads((out / "selection.json").read_text())
    del old["route_revision"]  # a file from before the revision was recorded: the first memory's rows
    (out / "selection.json").write_text(json.dumps(old))
    select_mod.select_pool([str(tmp_path / "a")], out, 1, 1, ("train",), 1, 1, shield=routed)
    assert calls == ["a", "a"]
    plain = select_mod.select_pool(
        [str(tmp_path / "a")], tmp_path / "plain", 1, 1, ("train",), 1, 1, shield=True
    )
    assert "route_revision" not in plain  # no route, nothing to record


def test_pool_keeps_rows_already_scored_on_the_same_set(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import risknav.evaluation.select as select_mod

    scored: list[str] = []

    def fake(path: Path, plan: list, workers: int, shield: bool = False, seed: int = 0) -> dict:  # type: ignore[type-arg]
        scored.append(path.parent.name)
        score = 1.0 if path.parent.name == "b" else 0.5
        return _scored(path.name, score, plan)

    monkeypatch.setattr(select_mod, "score_on_set", fake)
    runs = _runs(tmp_path, {"a": -5.0, "b": 5.0, "c": 1.0})
    out = tmp_path / "pool"
    select_mod.select_pool(runs[:2], out, 1, 1, ("train",), 1, 1)
    assert scored == ["a", "b"]
    summary = select_mod.select_pool(
        runs, out, 1, 1, ("train",), 1, 1
    )  # a third run joins: only it is scored
    assert scored == ["a", "b", "c"] and summary["selected"] == runs[1]
    _policy(tmp_path / "b" / "selected.npz", 4.0)  # a changed file is scored again
    select_mod.select_pool(runs, out, 1, 1, ("train",), 1, 1)
    assert scored == ["a", "b", "c", "b"]
    select_mod.select_pool(runs, out, 2, 1, ("train",), 1, 1)  # other episodes: everything again
    assert scored[4:] == ["a", "b", "c"]


def test_a_pool_stopped_half_way_resumes_with_what_it_had_scored(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import risknav.evaluation.select as select_mod

    scored: list[str] = []

    def fake(path: Path, plan: list, workers: int, shield: bool = False, seed: int = 0) -> dict:  # type: ignore[type-arg]
        if path.parent.name == "c" and "c" not in scored:
            scored.append("c")
            raise KeyboardInterrupt  # the session stops while c is being scored
        scored.append(path.parent.name)
        return _scored(path.name, 0.5, plan)

    monkeypatch.setattr(select_mod, "score_on_set", fake)
    runs = _runs(tmp_path, dict.fromkeys("abc", 1.0))
    out = tmp_path / "pool"
    select_mod.select_pool(runs[:1], out, 1, 1, ("train",), 1, 1)  # a is scored and kept
    with pytest.raises(KeyboardInterrupt):
        select_mod.select_pool([runs[1], runs[2], runs[0]], out, 1, 1, ("train",), 1, 1)
    partial = json.loads((out / "selection.json").read_text())
    assert partial["complete"] is False and {c["source"] for c in partial["candidates"]} == {runs[0], runs[1]}
    summary = select_mod.select_pool(runs, out, 1, 1, ("train",), 1, 1)
    assert scored == ["a", "b", "c", "c"] and "complete" not in summary  # only c again
    assert [c["source"] for c in summary["candidates"]] == runs


def test_pool_finalists_are_scored_again_on_more_rooms_and_decide(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import risknav.evaluation.select as select_mod

    calls: list[tuple[str, int]] = []
    first = {"a": 0.5, "b": 1.0, "c": 0.1}  # the first round's scores; the final round reverses a and b
    final = {"a": 0.9, "b": 0.6}

    def fake(path: Path | str, plan: list, workers: int, shield: bool = False, seed: int = 0) -> dict:  # type: ignore[type-arg]
        name = path if isinstance(path, str) else path.parent.name
        calls.append((name, len(plan)))
        if isinstance(path, str):  # a reference planner: better than every candidate, never chosen
            return _scored(path, 2.0, plan)
        score = first[name] if len(plan) == 2 else final[name]  # 1 room + train, or 3 rooms + train
        return _scored(path.name, score, plan)

    monkeypatch.setattr(select_mod, "score_on_set", fake)
    runs = _runs(tmp_path, dict.fromkeys("abc", 1.0))
    out = tmp_path / "pool"
    refs = ("baseline:go-to-goal",)
    summary = select_mod.select_pool(runs, out, 2, 1, ("generated", "train"), 1, 1, 2, None, refs)
    assert calls == [("a", 2), ("b", 2), ("c", 2), ("a", 4), ("b", 4), ("baseline:go-to-goal", 4)]
    assert summary["references"] == [
        {
            "source": "baseline:go-to-goal",
            "score": 2.0,
            "worst_group": 2.0,
            "collision_rate_sum": 0.0,
            "groups": {"g": 2.0},
        }  # fmt: skip
    ]
    assert summary["selected"] == runs[0] and summary["episodes_per_scenario"] == 6  # 2 x (3 rooms / 1)
    assert [c["source"] for c in summary["candidates"]] == runs[:2]
    assert summary["first_round"]["selected"] == runs[1] and len(summary["first_round"]["candidates"]) == 3
    assert (out / "selected.npz").read_bytes() == (tmp_path / "a" / "selected.npz").read_bytes()
    assert json.loads((out / "provenance.json").read_text())["git_commit"] == "a"
    with pytest.raises(ValueError, match="finalists"):
        select_mod.select_pool(runs, out, 2, 1, ("train",), 1, 1, finalists=-1)
    with pytest.raises(ValueError, match="baseline:NAME"):
        select_mod.select_pool(runs, out, 2, 1, ("train",), 1, 1, references=("pretrained:k1",))
    with pytest.raises(ValueError, match="unknown baseline"):
        select_mod.select_pool(runs, out, 2, 1, ("train",), 1, 1, references=("baseline:no-such",))


def test_pool_with_shield_scores_behind_it_and_ships_it(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import risknav.evaluation.select as select_mod
    from risknav.agents.policy import load_policy
    from risknav.agents.shield import ShieldedPolicy
    from risknav.agents.td3 import weights_digest

    pretrained = _pretrained_dir(tmp_path, monkeypatch)
    shielded: list[bool] = []

    def fake(path: Path, plan: list, workers: int, shield: bool = False, seed: int = 0) -> dict:  # type: ignore[type-arg]
        shielded.append(shield)
        return _scored(path.name, 1.0 if path.parent.name == "b" else 0.5, plan)

    monkeypatch.setattr(select_mod, "score_on_set", fake)
    runs = _runs(tmp_path, {"a": -5.0, "b": 5.0})
    out = tmp_path / "pool"
    select_mod.select_pool(runs, out, 1, 1, ("train",), 1, 1)
    summary = select_mod.select_pool(runs, out, 1, 1, ("train",), 1, 1, shield=True)
    assert shielded == [False, False, True, True]  # rows scored without the filter are not reused
    assert summary["shield"]["horizon_s"] > 0 and summary["selected"] == runs[1]
    select_mod.select_pool(runs, out, 1, 1, ("train",), 1, 1, shield=True)
    assert len(shielded) == 4  # ... but rows scored behind the same filter are
    select_mod.ship_pool(out, "guarded", summary, "risknav select --pool a b --shield")
    pol = load_policy("pretrained:guarded")
    assert isinstance(pol, ShieldedPolicy) and pol.name == "pretrained:guarded"
    assert weights_digest(pretrained / "guarded.npz") == weights_digest(tmp_path / "b" / "selected.npz")
    row = next(c for c in summary["candidates"] if c["source"] == runs[1])
    assert row["weights_sha256"] == weights_digest(pretrained / "guarded.npz")
    meta = json.loads((pretrained / "guarded.json").read_text())
    assert meta["pool"]["shield"] == summary["shield"]
    with pytest.raises(Exception, match="already drives behind"):
        load_policy("shield:pretrained:guarded")


def test_a_file_trained_behind_the_filter_is_scored_behind_it(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import risknav.evaluation.select as select_mod
    from risknav.agents.shield import ShieldConfig, ShieldedPolicy
    from risknav.agents.td3 import with_header
    from risknav.sim.scenarios import get_scenario

    _policy(tmp_path / "bare.npz", 5.0)
    with_header(tmp_path / "bare.npz", tmp_path / "guarded.npz", {"shield": ShieldConfig().record()})
    seen: list[str] = []

    def fake_many(policy, scenarios, episodes, seed, **kw):  # type: ignore[no-untyped-def]
        seen.append(type(policy).__name__)
        return [{"scenario": s.name, "success_rate": 1.0, "collision_rate": 0.0} for s in scenarios]

    monkeypatch.setattr(select_mod, "evaluate_many", fake_many)
    plan = [("g", get_scenario("empty"), 1)]
    for path, shield in ((tmp_path / "bare.npz", False), (tmp_path / "guarded.npz", False)):
        select_mod.score_on_set(path, plan, 1, shield=shield)
    select_mod.score_on_set(tmp_path / "guarded.npz", plan, 1, shield=True)  # not a second filter
    select_mod.score_on_set(tmp_path / "bare.npz", plan, 1, shield=True)
    assert seen == ["MlpPolicy", ShieldedPolicy.__name__, ShieldedPolicy.__name__, ShieldedPolicy.__name__]


def test_cli_shield_options_reach_the_pool(tmp_path: Path, monkeypatch, capsys) -> None:  # type: ignore[no-untyped-def]
    import risknav.evaluation.select as select_mod
    from risknav.agents.shield import ShieldConfig

    seen: list[object] = []

    def fake_pool(*args: object) -> dict:  # type: ignore[type-arg]
        seen.append(args[-3])  # the filter (then the goal horizon and the validation seed)
        horizons.append(args[-2])
        seeds.append(args[-1])
        return {"selected": "x"}

    seeds: list[object] = []

    horizons: list[object] = []

    monkeypatch.setattr(select_mod, "select_pool", fake_pool)
    out = str(tmp_path / "o")
    assert main(["select", "--pool", "a", "--out", out, "--shield", "--shield-horizon", "2.0"]) == 0
    assert main(["select", "--pool", "a", "--out", out, "--shield", "--shield-escape", "2.4"]) == 0
    assert main(["select", "--pool", "a", "--out", out, "--shield", "--shield-spread", "0.03"]) == 0
    assert main(["select", "--pool", "a", "--out", out, "--shield", "--shield-keep-off-static"]) == 0
    assert main(["select", "--pool", "a", "--out", out]) == 0
    assert main(["select", "--pool", "a", "--out", out, "--goal-horizon", "3"]) == 0
    assert seen == [
        ShieldConfig(horizon_s=2.0),
        ShieldConfig(escape_s=2.4),
        ShieldConfig(spread_mps=0.03),
        ShieldConfig(keep_off_static=True),
        False,
        False,
    ]
    assert horizons == [None] * 5 + [3.0] and seeds == [900_000] * 6
    assert main(["select", "--pool", "a", "--out", out, "--validation-seed", "900192"]) == 0
    assert seeds[-1] == 900_192
    assert main(["select", "--pool", "a", "--out", out, "--shield-horizon", "2.0"]) != 0
    assert "need --shield" in capsys.readouterr().err
    assert main(["select", "--pool", "a", "--out", out, "--shield-keep-off-static"]) != 0
    assert "need --shield" in capsys.readouterr().err


def test_shipping_the_same_network_behind_another_filter_keeps_how_it_was_chosen(
    tmp_path: Path,
    monkeypatch,  # type: ignore[no-untyped-def]
) -> None:
    import risknav.evaluation.select as select_mod
    from risknav.agents.policy import load_policy
    from risknav.agents.shield import ShieldConfig
    from risknav.agents.td3 import weights_digest

    pretrained = _pretrained_dir(tmp_path, monkeypatch)

    def fake(path: Path, plan: list, workers: int, shield: object = False, seed: int = 0) -> dict:  # type: ignore[type-arg]
        return _scored(path.name, 1.0 if path.parent.name == "b" else 0.5, plan)

    monkeypatch.setattr(select_mod, "score_on_set", fake)
    runs = _runs(tmp_path, {"a": -5.0, "b": 5.0})
    first = select_mod.select_pool(runs, tmp_path / "pool", 1, 1, ("train",), 1, 1, shield=True)
    select_mod.ship_pool(tmp_path / "pool", "guarded", first, "risknav select --pool a b --shield")
    select_mod.ship_pool(tmp_path / "pool", "own", first, "risknav select --pool a b --shield")
    spread = ShieldConfig(spread_mps=0.03)
    again = select_mod.select_pool(
        ["pretrained:own"], tmp_path / "filter", 1, 1, ("train",), 1, 1, shield=spread
    )
    select_mod.ship_pool(tmp_path / "filter", "guarded", again, "risknav select --pool pretrained:own ...")
    meta = json.loads((pretrained / "guarded.json").read_text())
    assert (
        meta["pool"]["selected"] == runs[1] and len(meta["pool"]["candidates"]) == 2
    )  # how the network was chosen
    assert (
        meta["filter_pool"]["shield"] == spread.record()
        and meta["filter_pool"]["selected"] == "pretrained:own"
    )
    policy = load_policy("pretrained:guarded")
    assert policy.config == spread  # type: ignore[attr-defined]
    assert weights_digest(pretrained / "guarded.npz") == weights_digest(tmp_path / "b" / "selected.npz")
    # a different network shipped under the name replaces the record as before
    select_mod.ship_pool(tmp_path / "pool", "own", first, "x")
    other = select_mod.select_pool([runs[0]], tmp_path / "other", 1, 1, ("train",), 1, 1, shield=True)
    select_mod.ship_pool(tmp_path / "other", "guarded", other, "y")
    meta = json.loads((pretrained / "guarded.json").read_text())
    assert "filter_pool" not in meta and meta["pool"]["selected"] == runs[0]


def test_a_goal_horizon_caps_the_goal_distance_the_actor_reads(tmp_path: Path) -> None:
    from risknav.agents.td3 import load_policy_file, with_header
    from risknav.config import ConfigError

    # the first layer copies the goal-distance slot (index 36 after 36 sectors) to the first action
    w0 = np.zeros((4, 47))
    w0[0, 36] = 1.0
    weights = [(w0, np.zeros(4)), (np.eye(2, 4), np.zeros(2))]
    plain = save_policy_file(tmp_path / "p.npz", weights, ObservationSpec(scan_sectors=36), {})
    capped = with_header(plain, tmp_path / "h.npz", {"goal_horizon_m": 3.0})
    obs = np.zeros(47, np.float32)
    obs[37] = 0.3  # a bearing's sine: must pass unchanged
    far, near = obs.copy(), obs.copy()
    far[36], near[36] = 1.0, 0.4  # 5 m or more; 2 m (the distance over 5 m)
    assert load_policy_file(plain).act(far)[0] == pytest.approx(np.tanh(1.0))
    policy = load_policy_file(capped)
    assert policy.act(far)[0] == pytest.approx(np.tanh(0.6))  # read as 3 m away
    assert policy.act(near)[0] == pytest.approx(np.tanh(0.4))  # nearer than the horizon: as it is
    assert far[36] == 1.0  # the caller's observation is not touched
    for bad in (0.0, -1.0, "3", True, float("inf")):
        with_header(plain, tmp_path / "bad.npz", {"goal_horizon_m": bad})
        with pytest.raises(ConfigError, match="goal_horizon_m must be a positive number"):
            load_policy_file(tmp_path / "bad.npz")


def test_pool_with_a_goal_horizon_scores_and_ships_copies_with_it(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import risknav.evaluation.select as select_mod
    from risknav.agents.policy import load_policy
    from risknav.agents.td3 import load_policy_file, weights_digest

    pretrained = _pretrained_dir(tmp_path, monkeypatch)
    scored: list[Path] = []

    def fake(path: Path, plan: list, workers: int, shield: bool = False, seed: int = 0) -> dict:  # type: ignore[type-arg]
        scored.append(path)
        return _scored(path.name, 1.0 if "b" in path.name else 0.5, plan)

    monkeypatch.setattr(select_mod, "score_on_set", fake)
    runs = _runs(tmp_path, {"a": -5.0, "b": 5.0})
    out = tmp_path / "pool"
    select_mod.select_pool(runs, out, 1, 1, ("train",), 1, 1)
    summary = select_mod.select_pool(runs, out, 1, 1, ("train",), 1, 1, goal_horizon_m=3.0)
    assert len(scored) == 4  # a row scored without the horizon is not reused: the file differs
    assert all(load_policy_file(p).meta["goal_horizon_m"] == 3.0 for p in scored[2:])
    assert summary["goal_horizon_m"] == 3.0 and summary["selected"] == runs[1]
    assert json.loads((out / "selection.json").read_text())["goal_horizon_m"] == 3.0
    select_mod.ship_pool(out, "far", summary, "risknav select --pool a b --goal-horizon 3")
    shipped = load_policy("pretrained:far")
    assert shipped.meta["goal_horizon_m"] == 3.0  # type: ignore[attr-defined]
    assert weights_digest(pretrained / "far.npz") == weights_digest(tmp_path / "b" / "selected.npz")
    assert json.loads((pretrained / "far.json").read_text())["pool"]["goal_horizon_m"] == 3.0
    with pytest.raises(ValueError, match="goal_horizon_m must be a positive number"):
        select_mod.select_pool(runs, out, 1, 1, ("train",), 1, 1, goal_horizon_m=-1.0)


def test_goal_horizon_is_a_pool_option(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["select", str(tmp_path), "--goal-horizon", "3"]) != 0
    assert "--goal-horizon is a --pool option" in capsys.readouterr().err
    assert main(["select", str(tmp_path), "--validation-seed", "900192"]) != 0
    assert "--validation-seed is a --pool option" in capsys.readouterr().err


def test_a_pool_on_another_block_of_validation_seeds_scores_it_afresh(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """``--validation-seed``: the rooms and episodes of a block no selection on the first rooms has seen;
    rows scored from another seed are never kept, and the seed is recorded."""
    import risknav.evaluation.select as select_mod

    calls: list[tuple[int, list[str]]] = []

    def fake(path: Path, plan: list, workers: int, shield: bool = False, seed: int = 0) -> dict:  # type: ignore[type-arg]
        calls.append((seed, sorted(s.name for _, s, _ in plan)))
        return _scored(path.name, 0.5, plan)

    monkeypatch.setattr(select_mod, "score_on_set", fake)
    _run_with_selected(tmp_path / "a", 1.0, "a")
    out = tmp_path / "pool"
    first = select_mod.select_pool([str(tmp_path / "a")], out, 1, 1, ("generated", "train"), 2, 1)
    assert calls == [(900_000, ["gen-900000", "gen-900001", "train"])]
    assert first["validation_seed"] == 900_000
    fresh = select_mod.select_pool(
        [str(tmp_path / "a")], out, 1, 1, ("generated", "train"), 2, 1, seed=900_002
    )
    assert calls[1:] == [(900_002, ["gen-900002", "gen-900003", "train"])]  # not kept from the first block
    assert fresh["validation_seed"] == 900_002
    select_mod.select_pool([str(tmp_path / "a")], out, 1, 1, ("generated", "train"), 2, 1, seed=900_002)
    assert len(calls) == 2  # the same block again: kept
    for bad in (899_999, 999_999):  # a training seed; rooms running into the evaluation seeds
        with pytest.raises(ConfigError, match="validation seeds"):
            select_mod.select_pool([str(tmp_path / "a")], out, 1, 1, ("generated",), 2, 1, seed=bad)
