"""The teacher's warm start: demonstrations, cloning, the critic's warm-up and the fading pull."""

from __future__ import annotations

import csv
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from risknav.agents.imitation import (
    TEACHER_SEED,
    Demonstrations,
    Guide,
    collect,
    teacher_seed,
)
from risknav.agents.td3 import load_policy_file
from risknav.agents.train import TrainConfig, load_train_config, make_env, train
from risknav.config import VALIDATION_SEED, ConfigError
from risknav.env import CrowdNavEnv

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
TINY: dict[str, Any] = {
    "scenarios": ("generated", "train"),
    "validation": ("generated", "train"),
    "validation_rooms": 1,
    "scan_sectors": 36,
    "net_arch": (32, 32),
    "batch_size": 32,
    "learning_starts": 50,
    "total_steps": 300,
    "n_envs": 2,
    "eval_every_steps": 300,
    "eval_train_episodes": 1,
    "eval_test_episodes": 1,
    "eval_max_steps": 20,
    "checkpoint_every_steps": 10_000,
    "buffer_size": 2000,
    "teacher": "range-mpc",
    "teacher_steps": 200,
    "teacher_bc_steps": 50,
    "teacher_critic_steps": 30,
    "teacher_rounds": 1,
    "teacher_round_steps": 60,
    "teacher_hold_steps": 100,
    "teacher_fade_steps": 200,
}


def _weights(path: Path) -> list[np.ndarray]:
    return [w for pair in load_policy_file(path).weights for w in pair]


def test_collect_is_seeded_labels_the_teacher_and_stays_in_the_training_range() -> None:
    env = CrowdNavEnv(scenario="train", scan_sectors=36)
    a = collect(env, "range-mpc", 150, 0.1, seed=3)
    b = collect(env, "range-mpc", 150, 0.1, seed=3)
    c = collect(env, "range-mpc", 150, 0.0, seed=3)
    assert len(a) == 150 and a.obs.shape == (150, env.observation_space.shape[0])
    for name in ("obs", "next_obs", "executed", "label", "reward"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    # noise moves the executed action off the label; without noise they are the same
    assert np.abs(a.executed - a.label).max() > 0.01
    np.testing.assert_array_equal(c.executed, c.label)
    assert np.all(np.abs(a.executed) <= 1.0)
    # consecutive rows chain: the next observation is the following row's observation within an episode
    ends = a.terminated | a.truncated
    for i in np.flatnonzero(~ends[:-1])[:20]:
        np.testing.assert_array_equal(a.next_obs[i], a.obs[i + 1])
    first = teacher_seed(3)
    assert first >= TEACHER_SEED and first + 10_000 <= VALIDATION_SEED
    with pytest.raises(ValueError, match="training seed range"):
        teacher_seed(40)


def test_demonstrations_round_trip(tmp_path: Path) -> None:
    env = CrowdNavEnv(scenario="train", scan_sectors=36)
    demos = collect(env, "go-to-goal", 60, 0.0, seed=0)
    back = Demonstrations.load(demos.save(tmp_path / "d.npz"))
    np.testing.assert_array_equal(back.obs, demos.obs)
    assert back.summary() == demos.summary()
    (tmp_path / "bad.npz").write_bytes(b"not an npz")
    with pytest.raises(ConfigError, match="not a demonstrations file"):
        Demonstrations.load(tmp_path / "bad.npz")


def test_teacher_config_is_checked() -> None:
    for extra, message in [
        ({"teacher": "nobody"}, "teacher must be a baseline"),
        ({"teacher_steps": 1}, "teacher_steps"),
        ({"teacher_noise": -0.1}, "teacher_noise"),
        ({"teacher_fade_steps": -1}, "teacher_fade_steps must be an integer >= 0"),
        ({"teacher_rounds": 1.5}, "teacher_rounds must be an integer"),
        ({"teacher_bc_weight": float("inf")}, "teacher_bc_weight"),
        ({"teacher_lr": 0.0}, "teacher_lr"),
        ({"seed": 40}, "training seed range"),
    ]:
        with pytest.raises(ValueError, match=message):
            TrainConfig(**{**TINY, **extra})
    assert TrainConfig(**{**TINY, "teacher": "", "seed": 40}).teacher == ""


def test_guide_holds_then_fades() -> None:
    import torch

    env = CrowdNavEnv(scenario="train", scan_sectors=36)
    demos = collect(env, "go-to-goal", 20, 0.0, seed=0)
    guide = Guide(demos, hold_steps=50, bc_weight=2.0, fade_steps=100, seed=0)
    assert guide.holding(49) and not guide.holding(50)
    assert guide.weight(0) == pytest.approx(2.0) and guide.weight(50) == pytest.approx(1.0)
    assert guide.weight(100) == 0.0 and guide.weight(500) == 0.0
    assert Guide(demos, 0, 1.0, 0, 0).weight(0) == 0.0
    actor = torch.nn.Sequential(torch.nn.Linear(demos.obs.shape[1], 2), torch.nn.Tanh())
    assert float(guide.clone_loss(actor, 8).detach()) >= 0.0


def test_concat_keeps_rows_and_sums_counts() -> None:
    env = CrowdNavEnv(scenario="train", scan_sectors=36)
    a = collect(env, "go-to-goal", 30, 0.0, seed=0)
    b = collect(env, "go-to-goal", 20, 0.0, seed=0, first_episode=a.episodes)
    both = Demonstrations.concat([a, b])
    assert len(both) == 50 and both.episodes == a.episodes + b.episodes
    np.testing.assert_array_equal(both.obs[30:], b.obs)


def test_dagger_lets_the_student_drive_and_the_teacher_label() -> None:
    env = CrowdNavEnv(scenario="train", scan_sectors=36)

    def still(obs: np.ndarray) -> np.ndarray:
        return np.array([-1.0, 0.0], np.float32)  # stands still

    d = collect(env, "range-mpc", 40, 0.0, seed=0, driver=still)
    np.testing.assert_array_equal(d.executed, np.tile([-1.0, 0.0], (40, 1)))
    assert np.abs(d.label - d.executed).max() > 0.5  # the teacher would have driven
    # the robot stood still: the goal part of the observation (after 36 sectors) did not change
    ends = np.flatnonzero(d.terminated | d.truncated)
    last = int(ends[0]) if ends.size else 39
    np.testing.assert_allclose(d.obs[: last + 1, 36:39], np.tile(d.obs[0, 36:39], (last + 1, 1)), atol=1e-5)


def test_training_with_a_teacher_is_deterministic_and_records_the_cloned_actor(tmp_path: Path) -> None:
    cfg = TrainConfig(**TINY)
    a = train(cfg, runs_dir=tmp_path / "a")
    b = train(cfg, runs_dir=tmp_path / "b")
    for wa, wb in zip(_weights(a / "final.npz"), _weights(b / "final.npz"), strict=True):
        np.testing.assert_array_equal(wa, wb)
    summary = json.loads((a / "teacher.json").read_text())
    assert summary["teacher"] == "range-mpc" and summary["demonstrations"]["steps"] == 260
    assert [r["driver"] for r in summary["rounds"]] == ["teacher", "student"]
    assert summary["rounds"][0]["clone_loss"][-1] < summary["rounds"][0]["clone_loss"][0]
    # every round's cloned actor has its validation score; the last one's is step 0's row
    assert all(0.0 <= r["validation_score"] <= 1.0 for r in summary["rounds"])
    assert summary["rounds"][-1]["validation_score"] == summary["validation"]["score"]
    rows = list(csv.DictReader((a / "validation.csv").open()))
    assert [int(r["timesteps"]) for r in rows] == [0, 300]
    assert float(rows[0]["wall_s"]) > 0 and float(rows[1]["wall_s"]) > float(rows[0]["wall_s"])
    assert (a / "checkpoints" / "policy_0.npz").is_file() and (a / "demonstrations.npz").is_file()
    # the cloned actor, not a fresh one, is what TD3 starts from
    cloned = _weights(a / "checkpoints" / "policy_0.npz")
    untaught = train(
        replace(cfg, teacher="", total_steps=2, eval_every_steps=10_000), runs_dir=tmp_path / "c"
    )
    assert any(
        not np.array_equal(x, y) for x, y in zip(cloned, _weights(untaught / "final.npz"), strict=True)
    )


@pytest.mark.parametrize("recipe", ["crowd-v14.toml", "crowd-v15.toml", "crowd-v16.toml"])
def test_teacher_recipe_loads_and_demonstrates_in_its_mix(recipe: str) -> None:
    cfg = load_train_config(CONFIGS / recipe)
    assert cfg.teacher in ("range-mpc", "oracle-mpc") and cfg.teacher_steps >= 40_000
    env = make_env(cfg)
    env.set_mix_weights(cfg.weights_at(cfg.total_steps))
    demos = collect(env, cfg.teacher, 300, cfg.teacher_noise, cfg.seed)
    assert demos.finished >= 1 and np.all(np.isfinite(demos.obs))


def test_a_held_actor_does_not_move(tmp_path: Path) -> None:
    """While the guide holds the actor only the critic learns: the actor TD3 ends with is the cloned one."""
    cfg = TrainConfig(**{**TINY, "teacher_hold_steps": 10_000})
    run = train(cfg, runs_dir=tmp_path)
    for x, y in zip(_weights(run / "checkpoints" / "policy_0.npz"), _weights(run / "final.npz"), strict=True):
        np.testing.assert_array_equal(x, y)
    released = train(cfg.__class__(**{**TINY, "teacher_hold_steps": 0}), runs_dir=tmp_path / "r")
    moved = zip(
        _weights(released / "checkpoints" / "policy_0.npz"), _weights(released / "final.npz"), strict=True
    )
    assert any(not np.array_equal(x, y) for x, y in moved)


def test_a_taught_run_resumes_with_its_guide(tmp_path: Path) -> None:
    import zipfile

    cfg = TrainConfig(**{**TINY, "checkpoint_every_steps": 300})
    run = train(cfg, runs_dir=tmp_path)
    with zipfile.ZipFile(run / "checkpoints" / "latest_model.zip") as z:
        assert "guide" not in z.read("data").decode()  # rebuilt from demonstrations.npz, not pickled
    resumed = train(cfg, resume=run, total_steps=500)
    assert resumed == run
    rows = list(csv.DictReader((run / "validation.csv").open()))
    assert [int(r["timesteps"]) for r in rows] == [0, 300]  # the teacher's phase was not run again
    assert json.loads((run / "teacher.json").read_text())["demonstrations"]["steps"] == 260
    assert load_policy_file(run / "final.npz").meta["timesteps"] == 500


def _fine_tune(source: str | Path, **over: Any) -> TrainConfig:
    fields: dict[str, Any] = {
        **TINY,
        "init_policy": str(source),
        "teacher": "init",
        "teacher_bc_steps": 0,
        "teacher_rounds": 0,
        "teacher_steps": 120,
        **over,
    }
    return TrainConfig(**fields)


def test_fine_tuning_starts_from_the_given_layers_and_records_them(tmp_path: Path) -> None:
    from risknav.agents.td3 import weights_digest

    base = train(TrainConfig(**{**TINY, "teacher": ""}), runs_dir=tmp_path / "base")
    source = base / "final.npz"
    held = train(_fine_tune(source, teacher_hold_steps=10_000), runs_dir=tmp_path / "held")
    # step 0 is the given actor, bit for bit; held throughout, the run ends with it too
    assert weights_digest(held / "checkpoints" / "policy_0.npz") == weights_digest(source)
    assert weights_digest(held / "final.npz") == weights_digest(source)
    record = json.loads((held / "run.json").read_text())["init_policy"]
    assert record["spec"] == str(source) and record["weights_sha256"] == weights_digest(source)
    summary = json.loads((held / "teacher.json").read_text())
    assert summary["teacher"] == "init" and summary["demonstrations"]["steps"] == 120
    # released, it moves from there, and the same seed moves it the same way
    a = train(_fine_tune(source, teacher_hold_steps=0), runs_dir=tmp_path / "a")
    b = train(_fine_tune(source, teacher_hold_steps=0), runs_dir=tmp_path / "b")
    assert weights_digest(a / "final.npz") == weights_digest(b / "final.npz") != weights_digest(source)


def test_fine_tuning_refuses_a_policy_that_does_not_fit(tmp_path: Path) -> None:
    from risknav.agents.train import load_init_policy

    with pytest.raises(ValueError, match="needs an init_policy"):
        TrainConfig(**{**TINY, "teacher": "init"})
    with pytest.raises(ConfigError, match="net_arch"):  # 256 x 256 against the tiny run's 32 x 32
        load_init_policy(_fine_tune("pretrained:crowd-v16-seed1"))
    with pytest.raises(ConfigError, match="observation"):
        load_init_policy(_fine_tune("pretrained:crowd-v16-seed1", net_arch=(256, 256), k=2))
    with pytest.raises(ConfigError, match="want pretrained:NAME"):
        load_init_policy(_fine_tune("baseline:range-mpc"))
    with pytest.raises(ConfigError, match="unknown pretrained policy"):
        load_init_policy(_fine_tune("pretrained:no-such-policy"))
    with pytest.raises(ConfigError, match="not found"):
        train(_fine_tune(tmp_path / "missing.npz"), runs_dir=tmp_path / "runs")
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").iterdir())


def test_the_fine_tuning_recipe_loads_its_actor() -> None:
    from risknav.agents.td3 import weights_digest
    from risknav.agents.train import init_policy_record, load_init_policy

    cfg = load_train_config(CONFIGS / "crowd-v21.toml")
    assert cfg.teacher == "init" and cfg.teacher_bc_steps == 0
    inner = load_init_policy(cfg)
    assert inner.observation == cfg.observation
    record = init_policy_record(cfg)
    assert record["weights_sha256"] == weights_digest(Path(record["file"]))
    assert record["provenance"]["command"]
