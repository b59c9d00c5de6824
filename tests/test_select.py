"""Checkpoint selection on validation seeds."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from risknav.agents.policy import ObservationSpec
from risknav.agents.td3 import save_policy_file
from risknav.cli import main
from risknav.evaluation.select import checkpoints


def _policy(path: Path, forward_bias: float) -> None:
    # a constant-action policy: zero weights, the bias sets the action (tanh of it)
    weights = [(np.zeros((4, 47)), np.zeros(4)), (np.zeros((2, 4)), np.array([forward_bias, 0.0]))]
    save_policy_file(path, weights, ObservationSpec(scan_sectors=36, perception="oracle"), {})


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
    import risknav.agents.policy as policy_mod
    from risknav.agents.policy import load_policy

    pretrained = tmp_path / "pretrained"
    pretrained.mkdir()
    monkeypatch.setattr(policy_mod, "PRETRAINED_DIR", pretrained)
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
