"""Every shipped policy carries its provenance: the command, commit and config that trained it."""

from __future__ import annotations

import json
import re

import pytest

from risknav.agents.policy import PRETRAINED_DIR, load_policy, pretrained_names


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
