"""Every shipped policy carries its provenance: the command, commit and config that trained it."""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import pytest

from risknav.agents.policy import PRETRAINED_DIR, load_policy, pretrained_names
from risknav.agents.shield import ShieldedPolicy
from risknav.agents.td3 import weights_digest
from risknav.agents.train import TrainConfig, config_dict, load_train_config


def test_the_crowd_policy_and_the_papers_are_shipped() -> None:
    assert {"k1", "k1-fast", "crowd"} <= set(pretrained_names())


@pytest.mark.parametrize("name", pretrained_names())
def test_provenance_names_command_commit_and_config(name: str) -> None:
    prov = json.loads((PRETRAINED_DIR / f"{name}.json").read_text())
    assert "risknav train" in prov["command"]
    assert re.fullmatch(r"[0-9a-f]{40}", prov["git_commit"])
    cfg = prov["config"]
    # the observation the shipped file expects is the one its config trained
    spec = load_policy(f"pretrained:{name}").observation
    assert (spec.k, spec.cp, spec.scan_sectors, spec.perception) == (
        cfg["k"],
        cfg["cp"],
        cfg["scan_sectors"],
        cfg["perception"],
    )
    assert prov["selection"]["selected"].startswith("policy_")
    assert (PRETRAINED_DIR / f"{name}_validation.csv").is_file()


def _agrees(recorded: dict[str, object], current: dict[str, object], default: dict[str, object]) -> list[str]:
    """Keys where the config file, loaded today, differs from what the run recorded; a key the record
    lacks (a field added after the run) must be at its default in the file."""
    bad = []
    for key, value in current.items():
        if key not in recorded:
            if value != default[key]:
                bad.append(key)
        elif isinstance(value, dict):
            bad += [f"{key}.{k}" for k in _agrees(recorded[key], value, default[key])]  # type: ignore[arg-type]
        elif value != recorded[key]:
            bad.append(key)
    return bad + [key for key in recorded if key not in current]


@pytest.mark.parametrize("name", pretrained_names())
def test_the_recorded_command_rebuilds_the_recorded_config(name: str) -> None:
    """Running the shipped command again trains the config the policy was trained with."""
    prov = json.loads((PRETRAINED_DIR / f"{name}.json").read_text())
    args = shlex.split(prov["command"])
    overrides = {"seed": int(args[args.index("--seed") + 1])} if "--seed" in args else None
    path = Path(__file__).resolve().parents[1] / args[args.index("--config") + 1]
    current = config_dict(load_train_config(path, overrides))
    assert _agrees(prov["config"], current, config_dict(TrainConfig())) == []


def test_the_crowd_policy_was_chosen_among_runs_on_validation() -> None:
    """`pretrained:crowd` is the pool's winner: its file is the winner's, scored on the pool's validation
    set (every candidate on the same groups, none of them a test scenario)."""
    import hashlib

    from risknav.sim.mix import suite_membership

    prov = json.loads((PRETRAINED_DIR / "crowd.json").read_text())
    pool = prov["pool"]
    assert "risknav select --pool" in pool["command"] and "--ship crowd" in pool["command"]
    assert prov["source"] == pool["selected"] and len(pool["first_round"]["candidates"]) >= 30
    crowd = PRETRAINED_DIR / "crowd.npz"
    winner = next(c for c in pool["candidates"] if c["source"] == pool["selected"])
    assert winner["score"] == max(c["score"] for c in pool["candidates"])
    if pool.get("shield") is None:  # shipped as chosen: the winner's very file
        assert winner["sha256"] == hashlib.sha256(crowd.read_bytes()).hexdigest()
    else:  # chosen behind the safety filter, shipped with it: the winner's layers, the filter in the header
        assert winner["weights_sha256"] == weights_digest(crowd)
        policy = load_policy("pretrained:crowd")
        # the filter it drives behind: the actor's pool's, or one chosen later for the same network
        chooser = prov.get("filter_pool", pool)
        assert isinstance(policy, ShieldedPolicy) and policy.config.record() == chooser["shield"]
        if "filter_pool" in prov:
            assert "risknav select --pool" in chooser["command"] and "--ship crowd" in chooser["command"]
            best = next(c for c in chooser["candidates"] if c["source"] == chooser["selected"])
            assert best["weights_sha256"] == weights_digest(crowd)
            assert not {g for c in chooser["candidates"] for g in c["groups"]} & set(suite_membership())
            # the goal horizon in its header is the one that pool scored it with (absent: none)
            assert policy.inner.meta.get("goal_horizon_m") == chooser.get("goal_horizon_m")  # type: ignore[attr-defined]
    if pool["selected"].startswith("pretrained:"):  # still shipped under its own name: the same network
        own = PRETRAINED_DIR / f"{pool['selected'].split(':', 1)[1]}.npz"
        assert weights_digest(own) == weights_digest(crowd)
    groups = {g for c in pool["candidates"] for g in c["groups"]}
    assert {"gen-fast_mean", "gen-corridor-blind_mean", "gen-crowd-blind_mean", "train-fast"} <= groups
    assert not groups & set(suite_membership())
