"""Docs drift: files that the configs and READMEs name exist, and the benchmark targets are SPEC 11's."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# a repository path as written in prose or comments (placeholders such as <time> and globs are skipped)
PATH = re.compile(r"(?<![\w/.-])((?:src|docs|configs|benchmarks|tests)/[\w./<>*-]+)")
DOCS = sorted(
    [
        *ROOT.glob("configs/*.toml"),
        *ROOT.glob("docs/*.md"),
        ROOT / "README.md",
        ROOT / "benchmarks" / "README.md",
    ]
)


def _named_paths(path: Path) -> list[str]:
    found = (m.group(1).rstrip(".,:;") for m in PATH.finditer(path.read_text(encoding="utf-8")))
    return [p for p in found if "<" not in p and "*" not in p]


@pytest.mark.parametrize("doc", DOCS, ids=[str(d.relative_to(ROOT)) for d in DOCS])
def test_named_files_exist(doc: Path) -> None:
    missing = [p for p in _named_paths(doc) if not (ROOT / p).exists()]
    assert missing == [], f"{doc.relative_to(ROOT)} names missing files: {missing}"


def test_the_path_finder_sees_comment_paths() -> None:
    text = "# see src/risknav/agents/pretrained/k1.md for the run, or runs/train__k1__0__<time>.\n"
    assert [m.group(1).rstrip(".") for m in PATH.finditer(text)] == ["src/risknav/agents/pretrained/k1.md"]


def test_k1_config_names_its_provenance_file() -> None:
    text = (ROOT / "configs" / "k1.toml").read_text(encoding="utf-8")
    assert "src/risknav/agents/pretrained/k1.json" in text and "k1.md" not in text


def _bench_rows() -> dict[str, str]:
    rows = {}
    for line in (ROOT / "benchmarks" / "README.md").read_text(encoding="utf-8").splitlines():
        m = re.match(r"\| `python (benchmarks/\w+\.py)` \|", line)
        if m:
            rows[m.group(1)] = line
    return rows


def test_benchmark_readme_lists_every_script() -> None:
    scripts = {f"benchmarks/{p.name}" for p in (ROOT / "benchmarks").glob("bench_*.py")}
    assert scripts == set(_bench_rows())


def test_benchmark_targets_are_spec_11() -> None:
    rows = _bench_rows()
    sim = rows["benchmarks/bench_sim.py"]
    # SPEC 11: >= 5,000 full env steps/s with perception, risk and observation, also for reactive crowds
    assert ">= 5,000 full env steps/s" in sim and "3,000" not in sim
    assert "perception" in sim and "social-force" in sim and "orca" in sim and "replay" in sim
    assert "30 minutes" in rows["benchmarks/bench_train.py"] and "99%" in rows["benchmarks/bench_train.py"]
    assert "< 2 minutes" in rows["benchmarks/bench_evaluate.py"]
    assert "1,000,000" in rows["benchmarks/bench_fuzz.py"]


def test_readme_install_commands() -> None:
    import tomllib

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    # the two commands of the README, and the runtime-only install beside them
    assert 'pip install -e ".[video,train]" && risknav evaluate --policy pretrained:crowd' in text
    # the test command installs what CI installs (.ci/run's pip line), then runs the same pytest
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    extras_ci = next(line.split('-e "')[1].split('"')[0] for line in ci.splitlines() if "pip install" in line)
    assert f'pip install -e "{extras_ci}" && python -m pytest -q' in text
    assert "python -m pytest -q" in ci
    assert "pip install . && risknav evaluate --policy pretrained:k1" in text
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    for extra in ("train", "video", "cluster", "ros2", "dev"):
        assert f"`{extra}`" in text and extra in extras


def test_the_outside_table_is_the_one_its_json_renders() -> None:
    """benchmarks/results/outside.md is generated from outside.json by the bench, not written by hand."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_outside", ROOT / "benchmarks" / "bench_outside.py")
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    results = ROOT / "benchmarks" / "results"
    doc = json.loads((results / "outside.json").read_text(encoding="utf-8"))
    assert (results / "outside.md").read_text(encoding="utf-8") == bench.table(doc)
    assert len({r["scenario"] for r in doc["rows"]}) == len(
        list((ROOT / "benchmarks/scenarios/outside").glob("*.toml"))
    )
