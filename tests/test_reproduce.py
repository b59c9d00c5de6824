"""The reproduce report is generated from result JSON files, never typed in."""

from __future__ import annotations

from pathlib import Path

from risknav.evaluation.reproduce import (
    README_BEGIN,
    README_END,
    load_paper,
    run_suite,
    suite,
    update_readme,
    write_report,
)


def test_suites_and_paper_numbers() -> None:
    assert suite("paper") == ["crossing-20", "towards-20", "ahead-20", "random-20"]
    assert len(suite("v1")) == 20 and "random-12-fast" in suite("v1")
    paper = load_paper()
    assert paper[("crossing-12", "ours_slow")]["social_score"] == 71.2
    assert paper[("ahead-12", "ours_cp_ttc")]["success_pct"] == 10


def test_scenario_option_runs_part_of_a_suite(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    from risknav.cli import main
    from risknav.evaluation.reproduce import _chosen

    assert _chosen("social", ["corridor-unaware", "corridor"]) == ["corridor", "corridor-unaware"]
    assert _chosen("paper", None) == suite("paper")
    out = tmp_path / "out"
    args = ["reproduce", "--policy", "baseline:go-to-goal", "--suite", "paper", "--episodes", "1"]
    assert main([*args, "--scenario", "towards-20", "--out", str(out), "--docs", str(tmp_path / "r.md"),
                 "--readme", str(tmp_path / "README.md"), "--workers", "1", "--no-gifs"]) == 0  # fmt: skip
    assert [p.name for p in out.glob("*.json")] == ["baseline_go-to-goal__towards-20.json"]
    capsys.readouterr()
    assert main([*args, "--scenario", "corridor", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "corridor not in the 'paper' suite" in err[0]


def test_report_and_readme_block_come_from_the_json(tmp_path: Path) -> None:
    out = tmp_path / "data"
    run_suite(["baseline:go-to-goal"], ["crossing-20", "crossing-4-slow"], 2, 1_000_000, out, 1, "oracle")
    docs = tmp_path / "docs" / "results.md"
    write_report(out, docs)
    text = docs.read_text()
    assert "| crossing-20 | baseline:go-to-goal | oracle | 2 |" in text
    assert "crossing-4-slow" in text and "100 / 12.6 / 100.0 / 92.3" in text  # the paper's v1 cell
    assert (tmp_path / "docs" / "img" / "paper_tests.png").stat().st_size > 1000
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{README_BEGIN}\nstale\n{README_END}\nrest\n")
    assert update_readme(readme, [__import__("json").loads(p.read_text()) for p in out.glob("*.json")])
    new = readme.read_text()
    assert "stale" not in new and "| crossing-20 | baseline:go-to-goal |" in new and new.endswith("rest\n")


def test_social_section_pools_the_suite_and_lists_failures(tmp_path: Path) -> None:
    assert suite("social")[0] == "frontal-single" and len(suite("social")) >= 12
    out = tmp_path / "data"
    run_suite(
        ["baseline:go-to-goal"], ["frontal-single-unaware", "static-clutter"], 3, 1_000_000, out, 1, None
    )
    docs = tmp_path / "docs" / "results.md"
    write_report(out, docs, render_gifs=False)
    text = docs.read_text()
    assert "## Generalisation: the social suite" in text
    # pooled over 2 scenarios x 3 episodes
    assert "| baseline:go-to-goal | 2 | 6 |" in text
    assert "| frontal-single-unaware |" in text and "| static-clutter |" in text
    assert "Failed episodes of `baseline:go-to-goal`" in text and "1000000 (collision)" in text


def test_learning_curves_plot_one_panel_per_run_against_wall_clock(tmp_path: Path) -> None:
    from risknav.evaluation.reproduce import _curve_columns, plot_learning_curve

    header = ["timesteps", "wall_s", "train_success_recent", "validate_s", "gen-900000", "gen-900001"]
    header += ["train", "gen_mean", "score"]
    # a run across crowds plots the preset means, the fixed scenarios and the score, not every room
    assert _curve_columns(header) == ["train", "gen_mean", "score"]
    assert _curve_columns(["timesteps", "wall_s", "crossing-20", "score"]) == ["crossing-20"]
    csvs = []
    for seed in (0, 1):
        f = tmp_path / f"run{seed}" / "validation.csv"
        f.parent.mkdir()
        f.write_text(
            ",".join(header) + "\n" + "30000,600,0.4,30,1,0,0.5,0.5,0.5\n60000,1300,0.7,30,1,1,0.9,1,0.9\n"
        )
        csvs.append(f)
    out = plot_learning_curve(csvs, tmp_path / "curve.png")
    assert out is not None and out.stat().st_size > 1000
    assert plot_learning_curve([tmp_path / "missing.csv"], tmp_path / "none.png") is None


def test_typical_failure_is_the_crowd_policys_weakest_social_scenario() -> None:
    from risknav.evaluation.reproduce import typical_failure

    def row(scenario: str, success: float, policy: str = "pretrained:crowd") -> dict[str, object]:
        return {"policy": policy, "scenario": scenario, "success_rate": success}

    results = [
        row("doorway", 0.9),
        row("blind-corner", 0.7),
        row("crossing-20", 0.1),
        row("doorway", 0.0, "x"),
    ]
    assert typical_failure(results) == [("pretrained:crowd", "blind-corner", "failure")]
    assert typical_failure([row("doorway", 1.0)]) == []
    assert typical_failure([]) == []


def test_learning_curve_panels_are_named_after_the_run() -> None:
    from risknav.evaluation.reproduce import _run_label

    assert _run_label(Path("src/risknav/agents/pretrained/crowd-seed1_validation.csv")) == "crowd-seed1"
    assert _run_label(Path("runs/mix__crowd__0__20261216/validation.csv")) == "mix__crowd__0__20261216"


def test_targets_table_marks_each_target() -> None:
    from risknav.evaluation.reproduce import targets_table
    from risknav.sim.scenarios import PAPER_TESTS, SOCIAL_TESTS

    fast = [c for c in suite("v1") if c.endswith("-fast")]
    hard = SOCIAL_TESTS[0]  # the reference planner itself reaches only 92 % here

    def row(policy: str, scenario: str, rate: float) -> dict[str, object]:
        return {"policy": policy, "scenario": scenario, "success_rate": rate, "episodes": 100}

    results = [row("baseline:oracle-mpc", s, 0.92 if s == hard else 1.0) for s in SOCIAL_TESTS]
    results += [row("baseline:cp-avoid", s, 0.5) for s in SOCIAL_TESTS]
    for s in SOCIAL_TESTS:  # good: 90 % where the planner gets 92 (within 3 points); bad: 90 % everywhere
        results += [row("pretrained:good", s, 0.90 if s == hard else 0.96), row("pretrained:bad", s, 0.90)]
    for s in PAPER_TESTS:
        results += [
            row("pretrained:good", s, 1.0),
            row("pretrained:bad", s, 0.98 if s == PAPER_TESTS[0] else 1.0),
        ]
    for s in fast:
        results += [row("pretrained:good", s, 0.96), row("pretrained:bad", s, 0.5)]
    lines = {line.split(" | ")[0]: line for line in targets_table(results)[2:]}
    n = len(SOCIAL_TESTS)
    good, bad = lines["| pretrained:good"].split(" | ")[1:], lines["| pretrained:bad"].split(" | ")[1:]
    assert good[0] == "100 (yes)" and good[1] == f"{n} of {n} (yes)" and good[2].endswith("(yes)")
    assert good[3].strip(" |") == "96 (yes)"
    # 90 % counts only where the planner itself stays below 95 % and within 3 points of it
    assert bad[0] == "98 (no)" and bad[1] == f"1 of {n} (no)" and bad[2].endswith("(yes)")
    assert bad[3].strip(" |") == "50 (no)"
    assert all(not line.startswith("| baseline:") for line in lines)  # baselines are not judged


def test_collision_sides_table_pools_the_social_suite() -> None:
    from risknav.evaluation.reproduce import collision_sides_table
    from risknav.sim.scenarios import SOCIAL_TESTS

    def ep(
        outcome: str, side: str | None = None, speed: float | None = None, fault: str | None = None
    ) -> dict:
        return {
            "outcome": outcome,
            "collision_side": side,
            "collider_speed_mps": speed,
            "collision_fault": fault,
        }

    a, b = SOCIAL_TESTS[0], SOCIAL_TESTS[1]
    results = [
        {
            "policy": "p",
            "scenario": a,
            "per_episode": [ep("collision", "back", 0.3, "obstacle"), ep("success")],
        },
        {
            "policy": "p",
            "scenario": b,
            "per_episode": [ep("collision", "front", 0.0, "robot"), ep("timeout")],
        },
        # an evaluation from before the field: left out rather than counted as no collision
        {
            "policy": "old",
            "scenario": a,
            "per_episode": [{"outcome": "collision", "collision_fault": "robot"}],
        },
        {"policy": "calm", "scenario": a, "per_episode": [ep("success")]},
        {"policy": "p", "scenario": "crossing-20", "per_episode": [ep("collision", "side", 0.1, "robot")]},
    ]
    lines = collision_sides_table(results)
    assert "faster than the robot (0.22 m/s)" in lines[0]
    rows = {line.split(" | ")[0]: line for line in lines[2:]}
    assert set(rows) == {"| p", "| calm"}
    # of p's 2 social collisions: 1 front, 0 side, 1 back, 0 wall; 1 faster; 1 the obstacle's fault
    assert rows["| p"] == "| p | 2 of 4 | 50 | 0 | 50 | 0 | 50 | 50 |"
    assert rows["| calm"].startswith("| calm | 0 of 1 |")
    assert collision_sides_table(results[2:3]) == []


def test_range_table_lists_the_scenarios_below_target() -> None:
    from risknav.evaluation.reproduce import range_table
    from risknav.sim.scenarios import SOCIAL_TESTS

    def row(policy: str, scenario: str, rate: float) -> dict[str, object]:
        return {"policy": policy, "scenario": scenario, "success_rate": rate, "episodes": 100}

    a, b, c = SOCIAL_TESTS[:3]
    results = [row("baseline:oracle-mpc", s, 0.92 if s == c else 1.0) for s in SOCIAL_TESTS]
    assert range_table(results) == []  # nothing without the range-held planner
    results += [row("baseline:range-mpc", s, 0.6 if s == a else 1.0) for s in SOCIAL_TESTS]
    results += [row("pretrained:x", s, 0.8 if s == b else 0.97) for s in SOCIAL_TESTS]
    results += [row("pretrained:y", s, 0.85 if s == b else 0.9) for s in SOCIAL_TESTS]
    results += [row("pretrained:z", c, 0.8)]
    # c: the planner reaches 92 there, so the target is within 3 points of it; the range-held planner
    # and the best policy are both above 95 on every other scenario, which the table leaves out
    assert range_table(results)[2:] == [
        f"| {a} | 100 | 60 | 97 (pretrained:x) | 95 |",
        f"| {b} | 100 | 100 | 85 (pretrained:y) | 95 |",
    ]
    results = [r for r in results if r["policy"] != "pretrained:x" or r["scenario"] != c]
    results += [row("pretrained:x", c, 0.5)]
    assert range_table(results)[-1] == f"| {c} | 92 | 100 | 90 (pretrained:y) | 89 |"
    # with baseline:sight-mpc results the table gains its column ("-" where it has none)
    results += [row("baseline:sight-mpc", s, 0.98) for s in SOCIAL_TESTS if s != b]
    table = range_table(results)
    assert table[0].split(" | ")[3] == "baseline:sight-mpc %" and table[1].count("|") == 7
    assert table[2:] == [
        f"| {a} | 100 | 60 | 98 | 97 (pretrained:x) | 95 |",
        f"| {b} | 100 | 100 | - | 85 (pretrained:y) | 95 |",
        f"| {c} | 92 | 100 | 98 | 90 (pretrained:y) | 89 |",
    ]
