"""Studies (SPEC 12): a tiny study end to end in-process and on Ray, resuming, the report, bad configs."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from risknav import cli
from risknav.agents.td3 import load_policy_file
from risknav.config import ConfigError
from risknav.studies import stats
from risknav.studies.grid import load_study
from risknav.studies.report import BEGIN, END, paper_comparison, write_report
from risknav.studies.runner import Layout, build_summary, plan, run_study

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = "crossing-4-slow"

TINY = f"""
name = "tiny"
seeds = [0, 2]
scenarios = ["{SCENARIO}"]
episodes = 3
eval_max_steps = 40

[train]
total_steps = 800
learning_starts = 200
n_envs = 2
net_arch = [32, 32]
batch_size = 32
buffer_size = 2000
scan_sectors = 36
perception = "oracle"
eval_every_steps = 400
eval_train_episodes = 1
eval_test_episodes = 0
eval_max_steps = 30
checkpoint_every_steps = 100000

[variants.k1]
k = 1

[variants.scan-only]
k = 0
"""


def _figures(summary: dict[str, Any]) -> list[tuple[Any, ...]]:
    """What must not depend on where the tasks ran (no timings, no paths of the study folder)."""
    return [
        (
            r["variant"],
            r["seed"],
            json.dumps(r["config"], sort_keys=True),
            r["timesteps"],
            json.dumps(r["results"], sort_keys=True),
        )
        for r in summary["runs"]
    ]


def _run(root: Path, log: list[str] | None = None, **kwargs: Any) -> tuple[dict[str, Any], Layout]:
    config = root / "tiny.toml"
    if not config.exists():
        config.write_text(TINY)
    study = load_study(config)
    layout = Layout.of(study, root=root)
    lines = log if log is not None else []
    return run_study(study, layout, log=lines.append, **kwargs), layout


@pytest.fixture(scope="module")
def in_process(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], Layout]:
    return _run(tmp_path_factory.mktemp("inproc"), use_ray=False)


@pytest.fixture(scope="module")
def ray_session() -> Any:
    ray = pytest.importorskip("ray")
    from risknav.studies.on_ray import start_local_ray

    start_local_ray(2)  # what `--workers 2` starts, with its retries
    yield ray
    ray.shutdown()


def test_tiny_study_writes_the_summary(in_process: tuple[dict[str, Any], Layout]) -> None:
    summary, layout = in_process
    assert summary["complete"] and len(summary["runs"]) == 4
    assert json.loads((layout.study_dir / "summary.json").read_text())["runs"] == summary["runs"]
    for run in summary["runs"]:
        assert run["policy"] == f"studies/tiny/runs/{run['variant']}__s{run['seed']}/policy.npz"
        policy = load_policy_file(layout.root / run["policy"])
        assert policy.observation.k == run["config"]["k"] == (1 if run["variant"] == "k1" else 0)
        result = run["results"][SCENARIO]
        assert result["episodes"] == 3 and result["seed"] == 1_000_000 and 0 <= result["success_rate"] <= 1
        assert "per_episode" not in result and "wall_time_s" not in result
        assert run["config"]["seed"] == run["seed"] and run["config"]["total_steps"] == 800
    assert not (layout.study_dir / ".scratch").exists() or not any((layout.study_dir / ".scratch").iterdir())
    # the driver's wall-clock and the tasks' own time, kept apart from the figures
    (record,) = summary["invocations"]
    assert record["workers"] == 1 and record["ray"] is False and record["stopped_early"] is False
    assert record["tasks_planned"] == record["tasks_finished"] == 8
    task_s = sum(
        r["timing"]["train_wall_s"] + sum(r["timing"]["eval_wall_s"].values()) for r in summary["runs"]
    )
    assert abs(record["task_s"] - task_s) < 1e-6 and 0 < record["task_s"] <= record["wall_s"] + 1e-6


def test_ray_gives_the_same_figures(
    in_process: tuple[dict[str, Any], Layout], ray_session: Any, tmp_path: Path
) -> None:
    log: list[str] = []
    summary, layout = _run(tmp_path, log, workers=2, use_ray=True)
    assert summary["complete"]
    assert _figures(summary) == _figures(in_process[0])
    for ours, theirs in zip(summary["runs"], in_process[0]["runs"], strict=True):
        a = load_policy_file(layout.root / ours["policy"]).weights
        b = load_policy_file(in_process[1].root / theirs["policy"]).weights
        assert all(
            np.array_equal(x, y)
            for pair_a, pair_b in zip(a, b, strict=True)
            for x, y in zip(pair_a, pair_b, strict=True)
        )
    assert sum("trained" in line for line in log) == 4 and sum("evaluated" in line for line in log) == 4


def test_resume_skips_finished_work(in_process: tuple[dict[str, Any], Layout], tmp_path: Path) -> None:
    root = tmp_path / "copy"
    shutil.copytree(in_process[1].root, root)
    study = load_study(root / "tiny.toml")
    layout = Layout.of(study, root=root)
    kept = {
        p: p.stat().st_mtime_ns
        for p in layout.study_dir.rglob("*")
        if p.is_file() and p.name not in ("summary.json", "invocations.json")
    }
    log: list[str] = []
    run_study(study, layout, log=log.append)
    assert "0 training runs and 0 evaluations to do" in log[0] and len(log) == 1
    # a killed study: one evaluation missing, one run never finished training
    first, second = study.runs[0], study.runs[1]
    layout.eval_json(first, SCENARIO).unlink()
    layout.train_json(second).unlink()
    todo = plan(study, layout)
    assert [r.run_id for r in todo.train] == [second.run_id]
    assert {(r.run_id, s) for r, s in todo.evaluate} == {(first.run_id, SCENARIO), (second.run_id, SCENARIO)}
    log.clear()
    summary = run_study(study, layout, log=log.append)
    assert sum("trained" in line for line in log) == 1 and sum("evaluated" in line for line in log) == 2
    for path, mtime in kept.items():
        redone = path in (layout.eval_json(first, SCENARIO), layout.eval_json(second, SCENARIO))
        redone |= path.parent == layout.run_dir(second)
        if not redone:
            assert path.stat().st_mtime_ns == mtime, path
    assert _figures(summary) == _figures(in_process[0])  # same seed, same figures after the restart


def test_a_killed_study_leaves_a_summary_of_what_it_finished(
    in_process: tuple[dict[str, Any], Layout], tmp_path: Path
) -> None:
    """summary.json holds what finished when the driver is interrupted, so ``--report`` works on a study
    stopped part-way, and is kept current while tasks finish."""
    root = tmp_path / "killed"
    root.mkdir()
    (root / "tiny.toml").write_text(TINY)
    study = load_study(root / "tiny.toml")
    layout = Layout.of(study, root=root)
    summaries: list[int] = []

    def log(line: str) -> None:
        path = layout.study_dir / "summary.json"
        if path.is_file():  # rewritten after every task here (summary_every_s = 0)
            summaries.append(len(json.loads(path.read_text())["runs"]))
        if line.startswith("[5/"):  # interrupted as the first evaluation finishes (after 4 trainings)
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_study(study, layout, log=log, use_ray=False, summary_every_s=0.0)
    assert summaries == [1, 2, 3, 4]  # read at tasks 2-5: written after each training
    summary = json.loads((layout.study_dir / "summary.json").read_text())
    assert summary["complete"] is False
    assert len(summary["runs"]) == len(study.runs)
    assert sum(len(r["results"]) for r in summary["runs"]) == 1  # of 4 evaluations
    (record,) = summary["invocations"]
    assert record["stopped_early"] is True and record["tasks_finished"] == 5
    assert _figures(summary)[0][:4] == _figures(in_process[0])[0][:4]
    report = write_report(layout.study_dir / "summary.json", tmp_path / "studies.md", tmp_path / "img")
    assert "not complete" in report.read_text()


def test_sigterm_stops_the_study_command_with_a_summary(tmp_path: Path) -> None:
    import os
    import signal
    import subprocess
    import sys
    import time

    (tmp_path / "tiny.toml").write_text(TINY)
    cmd = [sys.executable, "-c", "import sys; from risknav.cli import main; sys.exit(main())"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [*cmd, "study", "--config", "tiny.toml", "--workers", "1"],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    assert proc.stdout is not None
    lines = []
    deadline = time.monotonic() + 300
    for line in proc.stdout:  # wait for the first finished task, then stop the driver like `kill PID`
        lines.append(line)
        if line.startswith("[1/") or time.monotonic() > deadline:
            break
    proc.send_signal(signal.SIGTERM)
    rest, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, "".join(lines) + rest
    assert "interrupted" in rest and "Traceback" not in rest
    summary = json.loads((tmp_path / "studies" / "tiny" / "summary.json").read_text())
    assert summary["complete"] is False and len(summary["runs"]) >= 1


def test_a_failed_ray_task_is_named_and_the_others_finish(
    in_process: tuple[dict[str, Any], Layout], ray_session: Any, tmp_path: Path
) -> None:
    from risknav.studies.runner import StudyError

    root = tmp_path / "copy"
    shutil.copytree(in_process[1].root, root)
    study = load_study(root / "tiny.toml")
    layout = Layout.of(study, root=root)
    broken, fine = study.runs[0], study.runs[3]
    layout.policy(broken).write_bytes(b"not a policy")
    layout.eval_json(broken, SCENARIO).unlink()
    layout.eval_json(fine, SCENARIO).unlink()
    log: list[str] = []
    with pytest.raises(StudyError, match=f"evaluate {broken.run_id} on {SCENARIO}: .*not a risknav policy"):
        run_study(study, layout, workers=2, use_ray=True, log=log.append)
    assert layout.eval_json(fine, SCENARIO).is_file() and not layout.eval_json(broken, SCENARIO).exists()
    assert sum("evaluated" in line for line in log) == 1


def test_dry_run_uses_the_figures_of_finished_tasks(in_process: tuple[dict[str, Any], Layout]) -> None:
    from risknav.studies.command import dry_run

    study = load_study(in_process[1].root / "tiny.toml")
    text = dry_run(study, in_process[1], 2)
    assert "estimate (measured by finished tasks)" in text and "4 done, 0 to do" in text


def test_report_from_summary_alone(in_process: tuple[dict[str, Any], Layout], tmp_path: Path) -> None:
    summary_path = tmp_path / "summary.json"
    shutil.copyfile(in_process[1].study_dir / "summary.json", summary_path)  # no run folders beside it
    out = tmp_path / "docs" / "studies.md"
    out.parent.mkdir()
    out.write_text(f"# Studies\n\nDesign notes.\n\n{BEGIN}\nold\n{END}\n\nMore notes.\n")
    write_report(summary_path, out, tmp_path / "docs" / "img")
    text = out.read_text()
    assert "Design notes." in text and "More notes." in text and "\nold\n" not in text
    assert "| k1 | 2 |" in text and "| scan-only | 2 |" in text and "success vs k1" in text
    assert "did not evaluate the `v1` suite" in text
    assert "### Cost" in text and "CPU-hours for 4 runs" in text and "4 evaluations" in text
    assert "Driver wall-clock, as recorded for 1 invocation(s)" in text and "--workers 1" in text
    assert (tmp_path / "docs" / "img" / "study_tiny_variants.png").is_file()
    first = text
    write_report(summary_path, out, tmp_path / "docs" / "img")
    assert out.read_text() == first  # regenerating is idempotent


def _v1_summary(success: dict[str, list[float]]) -> dict[str, Any]:
    from risknav.sim.scenarios import suite

    cells = list(suite("v1"))
    runs = []
    for variant, rates in success.items():
        for seed, rate in enumerate(rates):
            result = {"episodes": 100, "success_rate": rate, "social_score_in_range": 95.0}
            runs.append({"variant": variant, "seed": seed, "results": {c: result for c in cells}})
    return {"study": {"variants": list(success)}, "suites": {"v1": cells}, "runs": runs}


def test_paper_comparison_sentences_follow_the_figures() -> None:
    agree = "\n".join(
        paper_comparison(_v1_summary({"k1": [1.0, 0.99, 1.0], "scan-only": [0.80, 0.84, 0.82]}))
    )
    assert "`k1` vs the paper's `ours_slow/fast`: success: paper 100.0%" in agree and "agree." in agree
    assert "success (points) minus k1: paper -18.0" in agree and "same direction: agree." in agree
    disagree = "\n".join(
        paper_comparison(_v1_summary({"k1": [0.5, 0.52, 0.48], "scan-only": [0.9, 0.92, 0.94]}))
    )
    assert "ours is lower: disagree." in disagree and "opposite direction: disagree." in disagree


def test_k_plot_takes_the_variants_that_differ_only_in_k(tmp_path: Path) -> None:
    from risknav.studies.plots import k_variants, plot_vs_k

    summary = _v1_summary({"k1": [0.9, 0.95], "k8": [0.97, 0.99], "cp-ttc": [0.5, 0.6]})
    for run in summary["runs"]:
        k = 8 if run["variant"] == "k8" else 1
        cp = "ttc" if run["variant"] == "cp-ttc" else "full"
        run["config"] = {"k": k, "cp": cp, "reward": "paper", "perception": "lidar"}
        for result in run["results"].values():
            result["social_score"] = 90.0
    summary["study"]["name"] = "synthetic"
    assert k_variants(summary) == [(1, "k1"), (8, "k8")]
    assert (
        plot_vs_k(summary, tmp_path / "k.png") == tmp_path / "k.png"
        and (tmp_path / "k.png").stat().st_size > 0
    )


def test_intervals_match_known_values() -> None:
    from scipy import stats as sps

    a, b = [0.9, 0.95, 0.85, 0.92], [0.7, 0.8, 0.75]
    ci = sps.ttest_ind(a, b, equal_var=False).confidence_interval()
    est = stats.welch(a, b)
    assert est.ci is not None and np.allclose(est.ci, (ci.low, ci.high))
    d, lo, hi = stats.newcombe(56, 70, 48, 80) or (0, 0, 0)  # Newcombe (1998), example (a)
    assert round(d, 4) == 0.2 and round(lo, 4) == 0.0524 and round(hi, 4) == 0.3339


def test_seed_intervals_stay_inside_what_a_figure_can_be() -> None:
    runs = [
        {"results": {"s": {"success_rate": r, "collision_rate": 1 - r, "social_score": 100 * r}}}
        for r in (0.97, 1.0, 1.0)
    ]
    for key, (lo, hi) in (("success_rate", (0, 1)), ("collision_rate", (0, 1)), ("social_score", (0, 100))):
        est = stats.across_seeds(runs, ["s"], key)
        assert est.ci is not None and lo <= est.ci[0] <= est.mean <= est.ci[1] <= hi, (key, est)
    raw = stats.mean_interval([0.97, 1.0, 1.0])[1]
    assert raw is not None and raw[1] > 1.0  # the plain t interval passes 100 %; the clipped one does not


def test_dry_run_of_the_paper_study(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["study", "--config", str(ROOT / "configs" / "studies" / "paper.toml"), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "k1, k4, k8, k12, k16, cp-ttc, cp-none, scan-only, ego-social, oracle" in out
    from risknav.sim.scenarios import SUITES

    evaluations = 30 * sum(len(names) for names in SUITES.values())
    # the committed study folder may already hold finished runs: the plan counts them as done
    runs_dir = ROOT / "studies" / "paper" / "runs"
    trained = len(list(runs_dir.glob("*/train.json")))
    evaluated = len(list(runs_dir.glob("*/eval/*.json")))
    assert f"training runs: 30 ({trained} done, {30 - trained} to do)" in out
    assert f"evaluations: {evaluations} ({evaluated} done, {evaluations - evaluated} to do)" in out
    assert "wall-clock with 1 worker" in out


@pytest.mark.parametrize(
    ("edit", "cause"),
    [
        ("name = 'tiny'\nbogus = 1\n", "unknown key 'bogus'"),
        ("[variants.k3]\nk = 3\n", "k must be one of"),
        ("seeds = [0, 1]\n", "share training env seeds"),
        ("suites = ['nope']\n", "unknown suite 'nope'"),
        ("eval_seed = 5\n", "eval_seed must be >= 1000000"),
        ("[variants.mixed]\nscenarios = ['train']\nvalidation = ['crossing-20']\n", "variants.mixed"),
    ],
)
def test_bad_config_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], edit: str, cause: str
) -> None:
    text = TINY
    key = edit.split("=")[0].strip().split("\n")[0]
    if key in ("seeds", "eval_seed"):
        text = "\n".join(line for line in text.splitlines() if not line.startswith(key))
    text = edit + text if not edit.startswith("[") else text + edit
    if edit.startswith("name"):
        text = text.replace('name = "tiny"\n', "", 1)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert cli.main(["study", "--config", str(path), "--dry-run"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("risknav: error: ") and cause in err[0], err


def test_workers_without_ray_names_the_extra(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import risknav.studies.command as command

    real = command.find_spec
    monkeypatch.setattr(command, "find_spec", lambda name: None if name == "ray" else real(name))
    (tmp_path / "tiny.toml").write_text(TINY)
    assert cli.main(["study", "--config", str(tmp_path / "tiny.toml"), "--workers", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'risknav[cluster]'" in err[0]


def test_missing_summary_is_one_line(tmp_path: Path) -> None:
    (tmp_path / "tiny.toml").write_text(TINY)
    with pytest.raises(ConfigError, match="run the study first"):
        write_report(tmp_path / "summary.json", tmp_path / "s.md", tmp_path / "img")
    assert (
        build_summary(
            load_study(tmp_path / "tiny.toml"), Layout.of(load_study(tmp_path / "tiny.toml"), root=tmp_path)
        )["runs"]
        == []
    )


def test_summary_flag_rebuilds_the_summary_from_the_folder(
    in_process: tuple[dict[str, Any], Layout], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root = tmp_path / "copy"
    shutil.copytree(in_process[1].root, root)
    (root / "studies" / "tiny" / "summary.json").unlink()
    config = str(root / "tiny.toml")
    study_dir = str(root / "studies" / "tiny")
    assert cli.main(["study", "--config", config, "--study-dir", study_dir, "--summary"]) == 0
    assert "summary (complete, 4 runs)" in capsys.readouterr().out
    rebuilt = json.loads((root / "studies" / "tiny" / "summary.json").read_text())
    assert _figures(rebuilt) == _figures(in_process[0])


def test_a_killed_training_resumes_only_from_a_checkpoint(tmp_path: Path) -> None:
    from risknav.studies.tasks import _resumable

    with_ckpt = tmp_path / "train__a__0__1"
    without = tmp_path / "train__a__0__2"
    for run_dir in (with_ckpt, without):
        (run_dir / "checkpoints").mkdir(parents=True)
        (run_dir / "run.json").write_text("{}")
    (with_ckpt / "checkpoints" / "latest_model.zip").write_bytes(b"model")
    assert _resumable(tmp_path) == with_ckpt
    assert with_ckpt.is_dir() and not without.exists()  # an attempt without a checkpoint starts afresh
    (with_ckpt / "checkpoints" / "latest_model.zip").unlink()
    assert _resumable(tmp_path) is None and not with_ckpt.exists()
