"""Training: reproducibility, run-folder contents, resume, policy files and their errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from risknav.agents.policy import ObservationSpec, check_observation_size, load_policy
from risknav.agents.td3 import load_policy_file, save_policy_file
from risknav.agents.train import TrainConfig, load_train_config, train, validate
from risknav.config import ConfigError
from risknav.env import CrowdNavEnv

TINY = {
    "scenario": "empty",
    "perception": "oracle",
    "scan_sectors": 36,
    "net_arch": (32, 32),
    "batch_size": 32,
    "learning_starts": 100,
    "total_steps": 400,
    "n_envs": 2,
    "eval_every_steps": 400,
    "eval_train_episodes": 1,
    "eval_test_episodes": 0,
    "eval_max_steps": 20,
    "checkpoint_every_steps": 200,
    "buffer_size": 5000,
}


def _weights(path: Path) -> list[np.ndarray]:
    policy = load_policy_file(path)
    return [w for pair in policy.weights for w in pair]


def test_same_seed_gives_identical_training(tmp_path: Path) -> None:
    cfg = TrainConfig(**TINY)  # type: ignore[arg-type]
    a = train(cfg, runs_dir=tmp_path / "a")
    b = train(cfg, runs_dir=tmp_path / "b")
    for wa, wb in zip(_weights(a / "final.npz"), _weights(b / "final.npz"), strict=True):
        np.testing.assert_array_equal(wa, wb)
    c = train(TrainConfig(**{**TINY, "seed": 1}), runs_dir=tmp_path / "c")  # type: ignore[arg-type]
    assert any(
        not np.array_equal(x, y)
        for x, y in zip(_weights(a / "final.npz"), _weights(c / "final.npz"), strict=True)
    )


def test_subprocess_envs_train_like_in_process_envs(tmp_path: Path) -> None:
    a = train(TrainConfig(**TINY), runs_dir=tmp_path / "a")  # type: ignore[arg-type]
    b = train(TrainConfig(**{**TINY, "vec_env": "subproc"}), runs_dir=tmp_path / "b")  # type: ignore[arg-type]
    for wa, wb in zip(_weights(a / "final.npz"), _weights(b / "final.npz"), strict=True):
        np.testing.assert_array_equal(wa, wb)


def test_run_folder_and_resume(tmp_path: Path) -> None:
    run = train(TrainConfig(**TINY), runs_dir=tmp_path)  # type: ignore[arg-type]
    meta = json.loads((run / "run.json").read_text())
    assert meta["config"]["scenario"] == "empty" and "torch" in meta["versions"]
    assert (run / "validation.csv").read_text().startswith("timesteps,")
    assert (run / "logs" / "progress.csv").is_file()
    assert (run / "checkpoints" / "latest_model.zip").is_file()
    # resume to a larger budget continues from the checkpoint rather than starting over
    latest = run / "checkpoints" / "latest.json"
    before = json.loads(latest.read_text())
    assert before["timesteps"] == 400 and before["wall_s"] > 0
    before["wall_s"] = 1000.0  # as if the first attempt had taken that long up to its checkpoint
    latest.write_text(json.dumps(before))
    resumed = train(TrainConfig(**TINY), resume=run, total_steps=800)  # type: ignore[arg-type]
    assert resumed == run
    # the wall-clock of a resumed run goes on from the checkpoint's, in the checkpoint and the curve
    assert json.loads(latest.read_text())["wall_s"] > 1000.0
    rows = (run / "validation.csv").read_text().splitlines()
    assert float(rows[-1].split(",")[1]) > 1000.0
    header = load_policy_file(run / "final.npz").meta
    assert header["timesteps"] == 800
    policy = load_policy(str(run))
    assert policy.observation == ObservationSpec(k=1, cp="full", scan_sectors=36, perception="oracle")


def test_config_file_is_strict(tmp_path: Path) -> None:
    path = tmp_path / "cfg.toml"
    path.write_text("total_stepz = 10\n")
    with pytest.raises(ConfigError, match="total_stepz"):
        load_train_config(path)
    path.write_text('total_steps = "many"\n')
    with pytest.raises(ConfigError, match="total_steps"):
        load_train_config(path)
    cfg = load_train_config(None, {"k": 4, "seed": None})
    assert cfg.k == 4 and cfg.seed == 0
    with pytest.raises(ConfigError, match="seed"):
        load_train_config(None, {"seed": 950_000})


def test_policy_file_roundtrip_and_bad_files(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    weights = [(rng.normal(size=(8, 47)), rng.normal(size=8)), (rng.normal(size=(2, 8)), rng.normal(size=2))]
    path = save_policy_file(tmp_path / "p.npz", weights, ObservationSpec(scan_sectors=36), {"note": "x"})
    policy = load_policy_file(path)
    obs = rng.normal(size=47).astype(np.float32)
    expected = np.tanh(weights[1][0] @ np.maximum(weights[0][0] @ obs + weights[0][1], 0) + weights[1][1])
    np.testing.assert_allclose(policy.act(obs), expected, rtol=1e-5, atol=1e-5)
    (tmp_path / "junk.npz").write_bytes(b"not a policy")
    with pytest.raises(ConfigError, match="not a risknav policy file"):
        load_policy_file(tmp_path / "junk.npz")
    with pytest.raises(ConfigError, match="not found"):
        load_policy(str(tmp_path / "missing.npz"))
    with pytest.raises(ConfigError, match="unknown pretrained"):
        load_policy("pretrained:nope")


def test_observation_size_mismatch_is_one_line_error(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    weights = [(rng.normal(size=(4, 47)), np.zeros(4)), (rng.normal(size=(2, 4)), np.zeros(2))]
    policy = load_policy_file(save_policy_file(tmp_path / "p.npz", weights, ObservationSpec(), {}))
    env = CrowdNavEnv(scenario="empty", perception="oracle")  # 360 beams: 371 inputs, policy wants 47
    with pytest.raises(ConfigError, match="expects observations of size 47") as info:
        check_observation_size(policy, env.observation_space.shape[0])
    assert "\n" not in str(info.value)


def test_validate_counts_successes() -> None:
    class Straight:
        name = "straight"
        observation = ObservationSpec(perception="oracle", scan_sectors=36)
        observation_size = None

        def act(self, obs: np.ndarray) -> np.ndarray:
            s, c = obs[37], obs[38]  # sin, cos of goal bearing: steer at the goal
            return np.array([1.0 if c > 0.9 else -1.0, np.clip(3 * np.arctan2(s, c), -1, 1)], np.float32)

    cfg = TrainConfig(**{**TINY, "eval_train_episodes": 5, "eval_max_steps": 400})  # type: ignore[arg-type]
    result = validate(Straight(), cfg)  # type: ignore[arg-type]
    assert result["empty"] == 1.0
    assert result["score"] == 1.0 and "tests_mean" not in result  # no test episodes: no NaN score


@pytest.mark.slow
def test_td3_learns_the_empty_arena(tmp_path: Path) -> None:
    """TD3 reaches the goal in an obstacle-free arena within a fixed budget (about 3-5 minutes)."""
    cfg = TrainConfig(
        scenario="empty",
        perception="oracle",
        scan_sectors=36,
        total_steps=24_000,
        n_envs=4,
        eval_every_steps=8_000,
        eval_train_episodes=20,
        eval_test_episodes=0,
        learning_starts=2_000,
        checkpoint_every_steps=100_000,
    )
    run = train(cfg, runs_dir=tmp_path)
    best = json.loads((run / "best.json").read_text())
    assert best["empty"] >= 0.9, best


@pytest.mark.parametrize(
    ("field", "value", "cause"),
    [
        ("k", 3, "k must be one of"),
        ("cp", "half", "cp must be one of"),
        ("perception", "radar", "perception"),
        ("reward", "nice", "reward"),
    ],
)
def test_config_checks_the_environment_settings_at_load(field: str, value: object, cause: str) -> None:
    # a typo in a study's variant table fails when the config loads, not hours later in a worker
    with pytest.raises(ConfigError, match=cause):
        load_train_config(None, {field: value})


def test_training_behind_the_filter_is_deterministic_and_ships_it(tmp_path: Path) -> None:
    from risknav.agents.shield import ShieldedEnv, ShieldedPolicy

    cfg = TrainConfig(**{**TINY, "scenario": "towards-20", "perception": "lidar", "shield": True})  # type: ignore[arg-type]
    a = train(cfg, runs_dir=tmp_path / "a")
    b = train(cfg, runs_dir=tmp_path / "b")
    for wa, wb in zip(_weights(a / "final.npz"), _weights(b / "final.npz"), strict=True):
        np.testing.assert_array_equal(wa, wb)
    for name in ("final.npz", "policy.npz"):  # every file of the run loads behind the filter
        assert isinstance(load_policy(str(a / name)), ShieldedPolicy)
    plain = train(
        TrainConfig(**{**TINY, "scenario": "towards-20", "perception": "lidar"}), runs_dir=tmp_path / "c"
    )  # type: ignore[arg-type]
    assert not isinstance(load_policy(str(plain / "final.npz")), ShieldedPolicy)
    assert any(  # the filter changed what the actor learned from
        not np.array_equal(x, y)
        for x, y in zip(_weights(a / "final.npz"), _weights(plain / "final.npz"), strict=True)
    )
    # the wrapper filters each action on the scan and tracks of the observation it answers
    env = ShieldedEnv(CrowdNavEnv(scenario="towards-20", scan_sectors=36))
    env.reset(seed=3)
    full = np.array([1.0, 0.0], dtype=np.float32)
    for _ in range(200):
        _, _, terminated, truncated, _ = env.step(full)
        if terminated or truncated:
            break
    assert env.shield.interventions > 0
