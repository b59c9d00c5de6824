"""``risknav reproduce``: the paper's test tables end to end, and ``docs/results.md`` from run outputs.

It evaluates each policy on the four 20-obstacle tests and on the first version's 4/8/12-obstacle slow
and fast tests, saves one JSON per (policy, scenario), then writes a Markdown report with tables (ours
beside the paper's published numbers) and plots. The report is only ever generated from those JSON files
(``--report-only`` rebuilds it without evaluating).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path
from typing import Any

from risknav.config import EVALUATION_SEED
from risknav.evaluation.metrics import ROBOT_TOP_SPEED_MPS, SIDES
from risknav.sim.scenarios import PAPER_TESTS, SOCIAL_TESTS

V1_CELLS = (
    "crossing-4",
    "crossing-8",
    "crossing-12",
    "towards-4",
    "towards-8",
    "towards-12",
    "ahead-4",
    "ahead-8",
    "ahead-12",
    "random-12",
)
PAPER_CSV = Path(__file__).with_name("data") / "paper_results_v1.csv"


def suite(name: str) -> list[str]:
    if name == "paper":
        return list(PAPER_TESTS)
    if name == "v1":
        return [f"{c}-{speed}" for speed in ("slow", "fast") for c in V1_CELLS]
    if name == "social":
        return list(SOCIAL_TESTS)
    if name == "all":
        return suite("paper") + suite("v1") + suite("social")
    raise ValueError(f"unknown suite '{name}' (paper, v1, social, all)")


def _chosen(suite_name: str, only: list[str] | None) -> list[str]:
    """The scenarios of ``suite_name``, or of them only those in ``only`` (each of which must be one)."""
    names = suite(suite_name)
    if only is None:
        return names
    unknown = [s for s in only if s not in names]
    if unknown:
        raise ValueError(f"--scenario: {', '.join(unknown)} not in the '{suite_name}' suite")
    return [s for s in names if s in only]


def result_path(out_dir: Path, policy: str, scenario: str) -> Path:
    safe = policy.replace(":", "_").replace("/", "_")
    return out_dir / f"{safe}__{scenario}.json"


def run_suite(
    policies: list[str],
    scenarios: list[str],
    episodes: int,
    seed: int,
    out_dir: Path,
    workers: int,
    perception: str | None,
) -> list[Path]:
    from risknav.agents.policy import load_policy
    from risknav.evaluation.rollout import evaluate

    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for spec in policies:
        policy = load_policy(spec)
        for scenario in scenarios:
            result = evaluate(
                policy, scenario, episodes, seed, perception=perception, workers=workers, progress=True
            )
            path = result_path(out_dir, spec, scenario)
            tmp = path.with_suffix(".tmp")
            tmp.write_text(json.dumps(result, indent=1))
            tmp.replace(path)
            written.append(path)
            print(
                f"{spec:>24} {scenario:>18}: success {result['success_rate']:.2f} "
                f"collision {result['collision_rate']:.2f} timeout {result['timeout_rate']:.2f}"
            )
    return written


def load_results(out_dir: Path) -> list[dict[str, Any]]:
    return [json.loads(p.read_text()) for p in sorted(out_dir.glob("*.json"))]


def load_paper() -> dict[tuple[str, str], dict[str, float]]:
    rows: dict[tuple[str, str], dict[str, float]] = {}
    with PAPER_CSV.open() as f:
        for row in csv.DictReader(line for line in f if not line.startswith("#")):
            rows[(row["scenario"], row["policy"])] = {
                k: float(v) for k, v in row.items() if k not in ("scenario", "policy")
            }
    return rows


def _ci(r: dict[str, Any], key: str, scale: float = 1.0, digits: int = 1) -> str:
    value = r.get(key)
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    lo, hi = r.get(f"{key}_ci95") or (None, None)  # a single successful episode has no interval
    if lo is None or hi is None:
        return f"{value * scale:.{digits}f}"
    return f"{value * scale:.{digits}f} [{lo * scale:.{digits}f}, {hi * scale:.{digits}f}]"


def paper_table(results: list[dict[str, Any]]) -> list[str]:
    lines = [
        "| scenario | policy | perception | episodes | success % | collision % | timeout % | arrival s "
        "| ego | social | ego (in range) | social (in range) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in sorted(
        (r for r in results if r["scenario"] in PAPER_TESTS),
        key=lambda r: (PAPER_TESTS.index(r["scenario"]), r["policy"]),
    ):
        lines.append(
            f"| {r['scenario']} | {r['policy']} | {r['perception']} | {r['episodes']} | "
            f"{_ci(r, 'success_rate', 100)} | {_ci(r, 'collision_rate', 100)} | "
            f"{_ci(r, 'timeout_rate', 100)} | {_ci(r, 'arrival_time_s')} | {_ci(r, 'ego_score')} | "
            f"{_ci(r, 'social_score')} | {_ci(r, 'ego_score_in_range')} | "
            f"{_ci(r, 'social_score_in_range')} |"
        )
    return lines


def v1_table(results: list[dict[str, Any]], paper: dict[tuple[str, str], dict[str, float]]) -> list[str]:
    """Ours next to the paper's v1 bars: success % / arrival s / ego / social (in-range scores, as the
    paper divided by steps with an obstacle in view)."""
    policies = sorted({r["policy"] for r in results})
    by = {(r["policy"], r["scenario"]): r for r in results}
    head = "| scenario | paper (same speed) | " + " | ".join(policies) + " |"
    lines = [head, "|---|---|" + "---|" * len(policies)]
    for speed in ("slow", "fast"):
        for cell in V1_CELLS:
            name = f"{cell}-{speed}"
            if not any((p, name) in by for p in policies):
                continue
            pp = paper.get((cell, f"ours_{speed}"))
            paper_txt = (
                f"{pp['success_pct']:.0f} / {pp['arrival_time_s']:.1f} / {pp['ego_score']:.1f} / "
                f"{pp['social_score']:.1f}"
                if pp
                else "-"
            )
            cells = []
            for p in policies:
                r = by.get((p, name))
                if r is None:
                    cells.append("-")
                    continue
                at = r["arrival_time_s"]
                cells.append(
                    f"{100 * r['success_rate']:.0f} / {'-' if at is None else f'{at:.1f}'} / "
                    f"{r['ego_score_in_range']:.1f} / {r['social_score_in_range']:.1f}"
                )
            lines.append(f"| {name} | {paper_txt} | " + " | ".join(cells) + " |")
    return lines


def _pooled(rows: list[dict[str, Any]], key: str) -> tuple[float, float, float, int]:
    """A rate pooled over every episode of ``rows`` (each row holds ``episodes`` and ``key`` in [0, 1]),
    with its Wilson interval."""
    from risknav.evaluation.metrics import wilson_interval

    n = sum(int(r["episodes"]) for r in rows)
    k = sum(round(float(r[key]) * int(r["episodes"])) for r in rows if r.get(key) is not None)
    lo, hi = wilson_interval(k, n)
    return (k / n if n else math.nan), lo, hi, n


def social_pooled_table(results: list[dict[str, Any]]) -> list[str]:
    """One row per policy: its rates pooled over every episode of the social suite (Wilson intervals)."""
    rows = [r for r in results if r["scenario"] in SOCIAL_TESTS]
    lines = [
        "| policy | scenarios | episodes | success % | collision % | robot at fault % "
        "| pedestrian at fault % | timeout % |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for p in sorted({r["policy"] for r in rows}):
        mine = [r for r in rows if r["policy"] == p]
        cells = []
        for key in ("success_rate", "collision_rate", "robot_at_fault_rate", "obstacle_at_fault_rate"):
            v, lo, hi, n = _pooled(mine, key)
            cells.append(f"{100 * v:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]")
        v, lo, hi, n = _pooled(mine, "timeout_rate")
        cells.append(f"{100 * v:.1f}")
        lines.append(f"| {p} | {len(mine)} | {n} | " + " | ".join(cells) + " |")
    return lines


def social_tables(results: list[dict[str, Any]]) -> list[str]:
    """The generalisation report: the ``social`` suite pooled per policy, then per scenario."""
    rows = [r for r in results if r["scenario"] in SOCIAL_TESTS]
    policies = sorted({r["policy"] for r in rows})
    lines = [
        "Pooled over every episode of the suite (95% Wilson intervals):",
        "",
        *social_pooled_table(results),
    ]
    lines += [
        "",
        "Per scenario: success % [95% interval] / collision % (robot at fault %) / personal-space time % / "
        "closest gap to a pedestrian m (mean over episodes) / arrival s.",
        "",
        "| scenario | " + " | ".join(policies) + " |",
        "|---|" + "---|" * len(policies),
    ]
    by = {(r["policy"], r["scenario"]): r for r in rows}
    for name in SOCIAL_TESTS:
        if not any((p, name) in by for p in policies):
            continue
        cells = []
        for p in policies:
            r = by.get((p, name))
            if r is None:
                cells.append("-")
                continue
            at = r.get("arrival_time_s")
            fault = r.get("robot_at_fault_rate")
            ps = r.get("personal_space_fraction")
            gap = r.get("min_pedestrian_distance_m")
            cells.append(
                f"{_ci(r, 'success_rate', 100, 0)} / {100 * r['collision_rate']:.0f}"
                + (f" ({100 * fault:.0f})" if fault is not None else "")
                + (f" / {100 * ps:.0f}" if ps is not None else "")
                + (f" / {gap:.2f}" if gap is not None else "")
                + f" / {'-' if at is None else f'{at:.1f}'}"
            )
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


TARGET_PAPER = 0.99
TARGET_SOCIAL = 0.95
TARGET_SOCIAL_MARGIN = 0.03
TARGET_FAST = 0.95
REFERENCE_PLANNER = "baseline:oracle-mpc"
HAND_BASELINE = "baseline:cp-avoid"


def collision_sides_table(results: list[dict[str, Any]]) -> list[str]:
    """Where the social suite's collisions come from, pooled per policy: of all collisions, the share
    from the front, side, back or a wall, by an obstacle faster than the robot's top speed, and the
    pedestrian's fault. Only policies whose every social result records ``collision_side`` (evaluations
    since the field exists); nothing when none does."""
    rows = [r for r in results if r["scenario"] in SOCIAL_TESTS]
    lines = []
    for policy in sorted({r["policy"] for r in rows}):
        mine = [r for r in rows if r["policy"] == policy]
        episodes = [e for r in mine for e in r.get("per_episode", [])]
        if not episodes or any("collision_side" not in e for e in episodes):
            continue
        hits = [e for e in episodes if e["outcome"] == "collision"]
        if not hits:
            lines.append(f"| {policy} | 0 of {len(episodes)} | - | - | - | - | - | - |")
            continue
        shares = [sum(e["collision_side"] == side for e in hits) for side in SIDES]
        shares.append(sum((e.get("collider_speed_mps") or 0.0) > ROBOT_TOP_SPEED_MPS for e in hits))
        shares.append(sum(e.get("collision_fault") == "obstacle" for e in hits))
        cells = " | ".join(f"{100 * n / len(hits):.0f}" for n in shares)
        lines.append(f"| {policy} | {len(hits)} of {len(episodes)} | {cells} |")
    if not lines:
        return []
    return [
        "| policy | collisions | from the front % | side % | back % | wall % | by an obstacle faster than "
        f"the robot ({ROBOT_TOP_SPEED_MPS} m/s) % | the obstacle's fault % |",
        "|---|---|---|---|---|---|---|---|",
        *lines,
    ]


def targets_table(results: list[dict[str, Any]]) -> list[str]:
    """Each learned policy against the crowd policy's targets (issue 8): >= 99 % on each paper test,
    >= 95 % on each social scenario (or within 3 points of ``baseline:oracle-mpc`` where the reference
    planner itself stays below 95 %), the social suite pooled above ``baseline:cp-avoid`` (Wilson
    intervals apart) and >= 95 % on each v1 fast test. Empty without social results."""
    by = {(r["policy"], r["scenario"]): r for r in results}
    policies = sorted({r["policy"] for r in results if r["scenario"] in SOCIAL_TESTS})
    learned = [p for p in policies if not p.startswith("baseline:")]
    if not learned:
        return []
    fast = [c for c in suite("v1") if c.endswith("-fast")]
    hand = [by[(HAND_BASELINE, s)] for s in SOCIAL_TESTS if (HAND_BASELINE, s) in by]
    hand_hi = _pooled(hand, "success_rate")[2] if len(hand) == len(SOCIAL_TESTS) else None

    def social_ok(p: str, s: str) -> bool:
        rate = by[(p, s)]["success_rate"]
        ref = by.get((REFERENCE_PLANNER, s))
        if rate >= TARGET_SOCIAL:
            return True
        return (
            ref is not None
            and ref["success_rate"] < TARGET_SOCIAL
            and rate >= ref["success_rate"] - TARGET_SOCIAL_MARGIN
        )

    def mark(ok: bool) -> str:
        return "yes" if ok else "no"

    lines = [
        "| policy | paper tests: lowest % (>= 99 each) | social scenarios at target (>= 95 %, or within 3 of "
        f"{REFERENCE_PLANNER}) | social pooled % vs {HAND_BASELINE} (intervals apart) | v1 fast tests: "
        "lowest % (>= 95 each) |",
        "|---|---|---|---|---|",
    ]
    for p in learned:
        paper = [by[(p, s)]["success_rate"] for s in PAPER_TESTS if (p, s) in by]
        social = [s for s in SOCIAL_TESTS if (p, s) in by]
        fast_rates = [by[(p, s)]["success_rate"] for s in fast if (p, s) in by]
        at = sum(social_ok(p, s) for s in social)
        v, lo, hi, _ = _pooled([by[(p, s)] for s in social], "success_rate")
        cells = [
            "-"
            if len(paper) < len(PAPER_TESTS)
            else f"{100 * min(paper):.0f} ({mark(min(paper) >= TARGET_PAPER)})",
            f"{at} of {len(social)} ({mark(at == len(SOCIAL_TESTS))})",
            f"{100 * v:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]"
            + ("" if hand_hi is None or len(social) < len(SOCIAL_TESTS) else f" ({mark(lo > hand_hi)})"),
            "-"
            if not fast_rates
            else f"{100 * min(fast_rates):.0f} ({mark(min(fast_rates) >= TARGET_FAST)})",
        ]
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    return lines


RANGE_PLANNER = "baseline:range-mpc"
SIGHT_PLANNER = "baseline:sight-mpc"


def range_table(results: list[dict[str, Any]]) -> list[str]:
    """Per social scenario: the reference planner, the same planner held to the laser's range
    (``baseline:range-mpc``), held to it but given the true future of what is in range
    (``baseline:sight-mpc``, a column only when it has results), the best learned policy there (and
    which) and the issue-8 target; only the scenarios where the range-held planner or a learned policy is
    below 95 %. Empty without range-mpc results."""
    by = {(r["policy"], r["scenario"]): r for r in results}
    if not any((RANGE_PLANNER, s) in by for s in SOCIAL_TESTS):
        return []
    sight = any((SIGHT_PLANNER, s) in by for s in SOCIAL_TESTS)
    learned = sorted({r["policy"] for r in results if not r["policy"].startswith("baseline:")})
    lines = [
        f"| scenario | {REFERENCE_PLANNER} % | {RANGE_PLANNER} % | "
        + (f"{SIGHT_PLANNER} % | " if sight else "")
        + "best learned % (policy) | target % |",
        "|---|---|---|---|---|" + ("---|" if sight else ""),
    ]

    def pct(r: dict[str, Any] | None) -> str:
        return "-" if r is None else f"{100 * r['success_rate']:.0f}"

    for s in SOCIAL_TESTS:
        ref, held = by.get((REFERENCE_PLANNER, s)), by.get((RANGE_PLANNER, s))
        mine = [(by[(p, s)]["success_rate"], p) for p in learned if (p, s) in by]
        best = max(mine, key=lambda x: (x[0], x[1]), default=None)
        if held is None or (
            held["success_rate"] >= TARGET_SOCIAL and (best is None or best[0] >= TARGET_SOCIAL)
        ):
            continue
        target = TARGET_SOCIAL
        if ref is not None and ref["success_rate"] < TARGET_SOCIAL:
            target = ref["success_rate"] - TARGET_SOCIAL_MARGIN
        lines.append(
            f"| {s} | {pct(ref)} | {pct(held)} | "
            + (f"{pct(by.get((SIGHT_PLANNER, s)))} | " if sight else "")
            + ("-" if best is None else f"{100 * best[0]:.0f} ({best[1]})")
            + f" | {100 * target:.0f} |"
        )
    return lines


def failing_episodes(results: list[dict[str, Any]], policy: str, limit: int = 5) -> list[str]:
    """Per scenario of the social suite, the first seeds where ``policy`` failed (to re-run or render)."""
    lines = []
    for r in results:
        if r["policy"] != policy or r["scenario"] not in SOCIAL_TESTS:
            continue
        bad = [e for e in r.get("per_episode", []) if e["outcome"] != "success"]
        if bad:
            seeds = ", ".join(f"{e['seed']} ({e['outcome']})" for e in bad[:limit])
            lines.append(f"- `{r['scenario']}`: {len(bad)} of {r['episodes']} failed; first: {seeds}")
    return lines


HIGHLIGHTS = (
    ("pretrained:k1-fast", "crossing-traffic-unaware", "failure"),
    ("baseline:oracle-mpc", "replay-students", "success"),
)


TYPICAL_FAILURE_POLICY = "pretrained:crowd"


def typical_failure(results: list[dict[str, Any]]) -> list[tuple[str, str, str]]:
    """The crowd policy's weakest social scenario (lowest success, ties by name), for a GIF of how it
    still fails; nothing when it has no social results or never fails."""
    mine = [r for r in results if r["policy"] == TYPICAL_FAILURE_POLICY and r["scenario"] in SOCIAL_TESTS]
    worst = min(mine, key=lambda r: (r["success_rate"], r["scenario"]), default=None)
    if worst is None or worst["success_rate"] >= 1.0:
        return []
    return [(TYPICAL_FAILURE_POLICY, worst["scenario"], "failure")]


def render_highlights(results: list[dict[str, Any]], img: Path) -> list[tuple[str, Path, str]]:
    """GIFs of telling episodes, chosen from the results: the paper policy's first failure in crossing
    traffic that does not see the robot, the privileged planner's first success in the densest replayed
    scene, and the crowd policy's first failure in its weakest social scenario."""
    from risknav.evaluation.video import render_episode

    out = []
    for policy, scenario, want in (*HIGHLIGHTS, *typical_failure(results)):
        r = next((r for r in results if r["policy"] == policy and r["scenario"] == scenario), None)
        if r is None:
            continue
        pick = next(
            (e for e in r.get("per_episode", []) if (e["outcome"] == "success") == (want == "success")), None
        )
        if pick is None:
            continue
        path = img / f"social_{scenario}_{policy.split(':')[-1]}.gif"
        rendered = render_episode(policy, scenario, int(pick["seed"]), path, perception=r.get("perception"))
        out.append((f"`{policy}` on `{scenario}`, seed {pick['seed']}: {rendered['outcome']}", path, policy))
    return out


def plot_results(results: list[dict[str, Any]], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in results if r["scenario"] in PAPER_TESTS]
    policies = sorted({r["policy"] for r in rows})
    metrics = [
        ("success_rate", "success %", 100.0),
        ("ego_score", "ego score", 1.0),
        ("social_score", "social score", 1.0),
    ]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    width = 0.8 / max(1, len(policies))
    for ax, (key, label, scale) in zip(axes, metrics, strict=True):
        for j, p in enumerate(policies):
            xs, ys, errs = [], [], []
            for i, s in enumerate(PAPER_TESTS):
                r = next((r for r in rows if r["policy"] == p and r["scenario"] == s), None)
                if r is None:
                    continue
                v = r[key] * scale
                ci = r.get(f"{key}_ci95") or [r[key], r[key]]
                lo, hi = (v if c is None else c * scale for c in ci)
                xs.append(i + j * width)
                ys.append(v)
                errs.append((max(0.0, v - lo), max(0.0, hi - v)))  # float noise can put a bound past v
            ax.bar(xs, ys, width, label=p, yerr=list(zip(*errs, strict=True)) if errs else None, capsize=2)
        ax.set_xticks([i + width * (len(policies) - 1) / 2 for i in range(len(PAPER_TESTS))])
        ax.set_xticklabels(PAPER_TESTS, fontsize=8)
        ax.set_title(label)
        ax.set_ylim(0, 105)
    axes[0].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _curve_columns(header: list[str]) -> list[str]:
    """The columns worth a line: per-scenario success for a single-scenario run; for a run across crowds
    (dozens of generated rooms) only the per-preset means, the fixed scenarios and the score."""
    skip = {"timesteps", "wall_s", "validate_s", "train_success_recent"}
    cols = [c for c in header if c not in skip]
    if any(c.endswith("_mean") for c in cols):
        return [c for c in cols if not c.startswith("gen-") or c.endswith("_mean")]
    return [c for c in cols if c != "score"]


def _run_label(validation_csv: Path) -> str:
    """``pretrained/crowd_validation.csv`` -> ``crowd``; a run folder's ``validation.csv`` -> the folder."""
    stem = validation_csv.stem.removesuffix("_validation")
    return stem if stem != "validation" else validation_csv.parent.name


def plot_learning_curve(validation_csvs: Path | list[Path], path: Path) -> Path | None:
    """Validation success against wall-clock minutes of training, one panel per run (seeds side by side)."""
    csvs = [validation_csvs] if isinstance(validation_csvs, Path) else list(validation_csvs)
    runs = []
    for f in csvs:
        if f.is_file():
            with f.open() as fh:
                rows = list(csv.DictReader(fh))
            if rows:
                runs.append((f, rows))
    if not runs:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = min(3, len(runs))  # a grid, so that many runs stay readable
    n_rows = math.ceil(len(runs) / cols)
    fig, axes = plt.subplots(n_rows, cols, figsize=(6.2 * cols, 3.6 * n_rows), squeeze=False, sharey=True)
    flat = [ax for row in axes for ax in row]
    for ax in flat[len(runs) :]:
        ax.set_visible(False)
    for ax, (f, rows) in zip(flat, runs, strict=False):
        minutes = [float(r["wall_s"]) / 60 for r in rows]
        for key in _curve_columns(list(rows[0])):
            ax.plot(minutes, [100 * float(r[key]) for r in rows], marker=".", label=key)
        ax.set_xlabel("wall-clock minutes of training")
        ax.set_title(f"{_run_label(f)}: {rows[-1]['timesteps']} steps in {minutes[-1]:.0f} min", fontsize=8)
        ax.set_ylim(0, 102)
        ax.legend(fontsize=7)
    for row in axes:
        row[0].set_ylabel("success % (validation seeds)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


README_BEGIN = "<!-- results:begin (generated by risknav reproduce) -->"
README_END = "<!-- results:end -->"


def summary_table(results: list[dict[str, Any]]) -> list[str]:
    """The short table for the README: success, collisions, arrival time and scores per test."""
    lines = [
        "| scenario | policy | success % | collision % | arrival s | ego | social |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in sorted(
        (r for r in results if r["scenario"] in PAPER_TESTS),
        key=lambda r: (PAPER_TESTS.index(r["scenario"]), r["policy"]),
    ):
        at = r["arrival_time_s"]
        lines.append(
            f"| {r['scenario']} | {r['policy']} | {100 * r['success_rate']:.0f} | "
            f"{100 * r['collision_rate']:.0f} | {'-' if at is None else f'{at:.1f}'} | "
            f"{r['ego_score']:.1f} | {r['social_score']:.1f} |"
        )
    return lines


def update_readme(readme: Path, results: list[dict[str, Any]]) -> bool:
    """Replace the marked results block of the README (if it has one) with :func:`summary_table`."""
    if not readme.is_file():
        return False
    text = readme.read_text()
    if README_BEGIN not in text or README_END not in text:
        return False
    head, rest = text.split(README_BEGIN, 1)
    _, tail = rest.split(README_END, 1)
    episodes = sorted({r["episodes"] for r in results})
    block = [
        README_BEGIN,
        "",
        f"{'/'.join(map(str, episodes))} episodes per test, collisions counted as failures:",
        "",
        *summary_table(results),
        "",
    ]
    if any(r["scenario"] in SOCIAL_TESTS for r in results):
        block += [
            "The `social` suite (crowds that behave like people, never trained or selected on; per "
            "scenario in [docs/results.md](docs/results.md)):",
            "",
            *social_pooled_table(results),
            "",
        ]
    block += [README_END]
    readme.write_text(head + "\n".join(block) + tail)
    return True


def write_report(
    out_dir: Path, docs: Path, learning_curve: list[Path] | None = None, render_gifs: bool = True
) -> Path:
    results = load_results(out_dir)
    if not results:
        raise ValueError(f"no result JSON files in {out_dir}")
    img = docs.parent / "img"
    lines = [
        "# Results",
        "",
        f"Generated by `risknav reproduce --report-only --out {out_dir}"
        + (" --learning-curve " + " ".join(map(str, learning_curve)) if learning_curve else "")
        + "` from the JSON files there; do not edit by hand.",
        "",
        "Collisions end episodes and count as failures (the authors' tests let robots drive through "
        "obstacles). Rates and scores carry 95% intervals (Wilson for rates). Arrival time is simulated "
        "time (steps x 0.15 s) over successful episodes.",
        "",
    ]
    if any(r["scenario"] in PAPER_TESTS for r in results):
        plot = plot_results(results, img / "paper_tests.png")
        lines += [
            "## The paper's four 20-obstacle tests",
            "",
            *paper_table(results),
            "",
            f"![success and safety]({plot.relative_to(docs.parent).as_posix()})",
            "",
        ]
    paper = load_paper()
    if any(r["scenario"].endswith(("-slow", "-fast")) for r in results):
        lines += [
            "## First version's 4/8/12-obstacle tests beside the paper",
            "",
            "Each cell: success % / arrival time s / ego score / social score. Our scores here are "
            "the in-range ones, the paper's normalisation; the paper's arrival times are Gazebo "
            "wall-clock and its successes did not stop at collisions.",
            "",
            *v1_table(results, paper),
            "",
        ]
    if any(r["scenario"] in SOCIAL_TESTS for r in results):
        lines += [
            "## Generalisation: the social suite",
            "",
            "Crowds that behave like people (SPEC 3.6-3.7): social-force and ORCA pedestrians that see the "
            "robot or not (`-unaware`), random walkers, static clutter and replayed ETH/UCY scenes, in "
            "open rooms, a corridor, a doorway and a blind corner. None of the policies was trained or "
            "selected on these scenarios. `baseline:oracle-mpc` is privileged: it plans on a copy of the "
            "world and sees the crowd's true future, so it marks what is achievable, not a robot policy.",
            "",
            *social_tables(results),
            "",
        ]
        sides = collision_sides_table(results)
        if sides:
            lines += [
                "### Where the collisions come from",
                "",
                "The social suite's collisions pooled per policy, by the bearing of what was hit in the "
                "robot's frame at contact (front and back: within 45 degrees of the heading or its reverse) "
                "and by who moved into whom (SPEC 8); for the evaluations that record it (`collision_side` "
                "in the per-episode JSON).",
                "",
                *sides,
                "",
            ]
        targets = targets_table(results)
        if targets:
            lines += [
                "### Against the crowd policy's targets",
                "",
                "Each learned policy against what a crowd policy should reach (100 episodes per scenario, "
                "collisions counted as failures): a cell says `yes` where the target is met.",
                "",
                *targets,
                "",
            ]
        held = range_table(results)
        if held:
            lines += [
                "### What the laser's range allows",
                "",
                f"`{RANGE_PLANNER}` is `{REFERENCE_PLANNER}` held to the robot's sensing: it knows only the "
                "obstacles within the laser's 0.6 m, at their current velocity, and predicts them straight "
                "on; it keeps the map of walls. It is a comparison, not a bound: it only reacts, and a "
                "policy that has learned where pedestrians come from can do better (`docs/baselines.md`). "
                + (
                    f"`{SIGHT_PLANNER}` is held to the same range but knows the true future of everything "
                    "in it (random redraws included, which no sensor could predict): where it succeeds and "
                    f"`{RANGE_PLANNER}` does not, the prediction of what is in sight is missing, not sight; "
                    "where it fails too, the range binds. "
                    if SIGHT_PLANNER in held[0]
                    else ""
                )
                + "The social scenarios where the range-held planner or the best learned policy stays below "
                "95 %:",
                "",
                *held,
                "",
            ]
        for policy in sorted({r["policy"] for r in results if r["scenario"] in SOCIAL_TESTS}):
            fails = failing_episodes(results, policy)
            if fails:
                lines += [f"Failed episodes of `{policy}` (re-run one with `risknav render --seed S`):", ""]
                lines += [*fails, ""]
        if render_gifs:
            for caption, path, _ in render_highlights(results, img):
                lines += [f"![{caption}]({path.relative_to(docs.parent).as_posix()})", "", f"*{caption}*", ""]
    if learning_curve:
        curve = plot_learning_curve(learning_curve, img / "learning_curve.png")
        if curve is not None:
            lines += [
                "## Learning curves",
                "",
                "Validation success against wall-clock training time, from "
                + ", ".join(f"`{p}`" for p in learning_curve)
                + ".",
                "",
                f"![learning curve]({curve.relative_to(docs.parent).as_posix()})",
                "",
            ]
    docs.parent.mkdir(parents=True, exist_ok=True)
    docs.write_text("\n".join(lines))
    return docs


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--policy",
        nargs="+",
        default=["pretrained:k1", "baseline:cp-avoid"],
        help="policies to evaluate (default: pretrained:k1 baseline:cp-avoid)",
    )
    parser.add_argument(
        "--suite",
        default="all",
        choices=["paper", "v1", "social", "all"],
        help="paper: the four 20-obstacle tests; v1: 4/8/12 slow and fast; social: the social suite; "
        "all: every one",
    )
    parser.add_argument(
        "--scenario",
        nargs="+",
        default=None,
        metavar="S",
        help="run only these scenarios of --suite (to re-run what a change of the simulator touched); "
        "the report is still built from every JSON in --out",
    )
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument(
        "--seed", type=int, default=EVALUATION_SEED, help=f"first evaluation seed (default {EVALUATION_SEED})"
    )
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--perception",
        choices=["oracle", "lidar"],
        default=None,
        help="override each policy's own perception",
    )
    parser.add_argument("--out", default="runs/reproduce", help="folder for the per-run JSON files")
    parser.add_argument("--docs", default="docs/results.md", help="report to write")
    parser.add_argument(
        "--learning-curve", nargs="+", default=None, help="validation.csv of training runs, one panel each"
    )
    parser.add_argument("--report-only", action="store_true", help="rebuild the report from --out")
    parser.add_argument(
        "--no-gifs", action="store_true", help="do not render the social suite's highlight episodes"
    )
    parser.add_argument(
        "--readme",
        default="README.md",
        help="README whose marked results block is refreshed (default README.md)",
    )


def run(args: argparse.Namespace) -> int:
    out = Path(args.out)
    if not args.report_only:
        if args.episodes < 1:
            raise ValueError("--episodes must be >= 1")
        run_suite(
            args.policy,
            _chosen(args.suite, args.scenario),
            args.episodes,
            args.seed,
            out,
            args.workers,
            args.perception,
        )
    report = write_report(
        out,
        Path(args.docs),
        [Path(p) for p in args.learning_curve] if args.learning_curve else None,
        render_gifs=not args.no_gifs,
    )
    print(f"report: {report}")
    if update_readme(Path(args.readme), load_results(out)):
        print(f"results table refreshed in {args.readme}")
    return 0
