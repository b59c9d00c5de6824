"""Training across crowds: the scenario mix in the env, seeded mixed training, and the honest split."""

from __future__ import annotations

import csv
import json
import warnings
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from risknav.agents.policy import ObservationSpec
from risknav.agents.td3 import load_policy_file, save_policy_file
from risknav.agents.train import (
    TrainConfig,
    load_train_config,
    make_env,
    train,
    training_mix,
    validation_scenarios,
)
from risknav.cli import main
from risknav.config import EVALUATION_SEED, VALIDATION_SEED, ConfigError
from risknav.env import CrowdNavEnv
from risknav.evaluation.select import POOL_VALIDATION
from risknav.sim.generator import TRAINING_REPLAYS, GeneratorParams
from risknav.sim.mix import TRAINING_ROOM_SEEDS, ScenarioMix, check_held_out, validation_set
from risknav.sim.scenario import ReplaySpec, scenario_to_toml
from risknav.sim.scenarios import SCENARIO_DIR, SUITES, get_scenario

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
MIX = ("generated", "empty", "generated-reactive")
TINY_MIX: dict[str, Any] = {
    "scenarios": MIX,
    "scenario_weights": (0.5, 0.25, 0.25),
    "validation": ("generated", "generated-reactive", "empty"),
    "validation_rooms": 2,
    "perception": "oracle",
    "scan_sectors": 36,
    "net_arch": (32, 32),
    "batch_size": 32,
    "learning_starts": 100,
    "total_steps": 600,
    "n_envs": 2,
    "eval_every_steps": 600,
    "eval_train_episodes": 1,
    "eval_test_episodes": 1,
    "eval_max_steps": 20,
    "checkpoint_every_steps": 10_000,
    "buffer_size": 5000,
}


def _mix_env(time_limit_s: float | None = 3.0) -> CrowdNavEnv:
    mix = ScenarioMix.from_names(MIX, (0.5, 0.25, 0.25))
    return CrowdNavEnv(scenario=mix, perception="oracle", scan_sectors=36, k=4, time_limit_s=time_limit_s)


def _rollout(env: CrowdNavEnv, seed: int, n: int = 400) -> tuple[list[Any], list[str]]:
    rng = np.random.default_rng(0)
    obs, info = env.reset(seed=seed)
    out: list[Any] = [obs.copy()]
    names = [info["scenario"]]
    for _ in range(n):
        obs, reward, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        out.append((obs.copy(), reward, term, trunc))
        if term or trunc:
            obs, info = env.reset()
            out.append(obs.copy())
            names.append(info["scenario"])
    return out, names


def _weights(path: Path) -> list[np.ndarray]:
    return [w for pair in load_policy_file(path).weights for w in pair]


# ------------------------------------------------------------------------------------------------ env
def test_env_with_a_mix_is_seeded_and_passes_the_checker() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(_mix_env(), skip_render_check=True)
    a, names = _rollout(_mix_env(), seed=5)
    b, names_b = _rollout(_mix_env(), seed=5)
    assert names == names_b and len(set(names)) >= 3  # episodes draw different worlds
    assert any(n.startswith("gen-reactive-") for n in names) and "empty" in names
    for x, y in zip(a, b, strict=True):
        if isinstance(x, tuple):
            np.testing.assert_array_equal(x[0], y[0])
            assert x[1:] == y[1:]
        else:
            np.testing.assert_array_equal(x, y)
    c, names_c = _rollout(_mix_env(), seed=6)
    assert names_c != names


def test_env_follows_the_drawn_scenario() -> None:
    env = _mix_env(time_limit_s=None)
    shape = env.observation_space.shape
    for seed in range(6):
        _, info = env.reset(seed=seed)
        assert env.scenario.name == info["scenario"] and env.world.scenario is env.scenario
        assert env.max_steps == env.scenario.max_steps(env.robot_cfg.dt_s)
        assert env.perception.world is env.world  # type: ignore[attr-defined]  (oracle perception)
        assert env.observation_space.shape == shape
    capped = CrowdNavEnv(
        scenario=ScenarioMix.from_names(["generated"]), perception="oracle", time_limit_s=3.0
    )
    capped.reset(seed=0)
    assert capped.scenario.time_limit_s == 3.0 and capped.max_steps == 20


def test_a_fixed_scenario_does_not_draw() -> None:
    env = CrowdNavEnv(scenario="train", perception="oracle")
    _, info = env.reset(seed=3)
    assert env.mix is None and "scenario" not in info and env.scenario.name == "train"


# ------------------------------------------------------------------------------------------- training
def test_mixed_training_is_bit_identical_for_a_seed(tmp_path: Path) -> None:
    cfg = TrainConfig(**TINY_MIX)
    a = train(cfg, runs_dir=tmp_path / "a")
    b = train(cfg, runs_dir=tmp_path / "b")
    assert a.name.startswith("mix__td3__0__")
    for wa, wb in zip(_weights(a / "final.npz"), _weights(b / "final.npz"), strict=True):
        np.testing.assert_array_equal(wa, wb)
    rows = list(csv.DictReader((a / "validation.csv").open()))
    assert {"gen-900000", "gen-900001", "gen_mean", "gen-reactive_mean", "empty", "score"} <= set(rows[0])
    assert not set(rows[0]) & {n for names in SUITES.values() for n in names}
    meta = json.loads((a / "run.json").read_text())["config"]
    assert meta["scenarios"] == list(MIX) and meta["generator"]["count"] == [0, 14]
    c = train(replace(cfg, seed=1), runs_dir=tmp_path / "c")
    assert any(
        not np.array_equal(x, y)
        for x, y in zip(_weights(a / "final.npz"), _weights(c / "final.npz"), strict=True)
    )


def test_set_mix_weights_changes_what_resets_draw() -> None:
    env = _mix_env(time_limit_s=None)
    env.set_mix_weights((0.0, 1.0, 0.0))
    names = {env.reset(seed=s)[1]["scenario"] for s in range(8)}
    assert names == {"empty"}
    with pytest.raises(ConfigError, match="2 weights for a mix of 3"):
        env.set_mix_weights((1.0, 1.0))
    with pytest.raises(ValueError, match="not a mix"):
        CrowdNavEnv(scenario="train", perception="oracle").set_mix_weights((1.0,))


def test_curriculum_config_is_checked() -> None:
    cfg = TrainConfig(**{**TINY_MIX, "curriculum_steps": (300,), "curriculum_weights": ([0, 1, 0],)})
    assert cfg.curriculum_weights == ((0.0, 1.0, 0.0),)
    assert cfg.weights_at(0) == (0.5, 0.25, 0.25) and cfg.weights_at(299) == (0.5, 0.25, 0.25)
    assert cfg.weights_at(300) == (0.0, 1.0, 0.0) and cfg.weights_at(10**6) == (0.0, 1.0, 0.0)
    bad: list[tuple[dict[str, Any], str]] = [
        ({"curriculum_steps": (300,), "curriculum_weights": ()}, "1 curriculum_steps for 0"),
        ({"curriculum_steps": (300, 200), "curriculum_weights": ([1, 1, 1], [1, 1, 1])}, "increasing"),
        ({"curriculum_steps": (0,), "curriculum_weights": ([1, 1, 1],)}, "positive"),
        ({"curriculum_steps": (300,), "curriculum_weights": ([1, 1],)}, "one weight per scenario"),
        ({"curriculum_steps": (300,), "curriculum_weights": ([0, 0, 0],)}, "positive sum"),
        ({"curriculum_steps": (300,), "curriculum_weights": ([1, -1, 1],)}, "positive sum"),
    ]
    for extra, message in bad:
        with pytest.raises(ValueError, match=message):
            TrainConfig(**{**TINY_MIX, **extra})
    with pytest.raises(ValueError, match="needs a scenarios list"):
        TrainConfig(curriculum_steps=(10,), curriculum_weights=((1.0,),))
    with pytest.raises(ConfigError, match="curriculum_steps must be integers"):
        load_train_config(None, {**TINY_MIX, "curriculum_steps": [1.5], "curriculum_weights": [[1, 1, 1]]})


def test_reward_curriculum_config_is_checked() -> None:
    cfg = TrainConfig(**{**TINY_MIX, "curriculum_steps": (300,), "curriculum_rewards": ("cautious",)})
    assert cfg.phase_at(299) == -1 and cfg.phase_at(300) == 0
    assert cfg.reward_at(0) == "paper" and cfg.reward_at(299) == "paper" and cfg.reward_at(300) == "cautious"
    assert cfg.weights_at(10**6) == (0.5, 0.25, 0.25)  # no weights in the curriculum: the mix's own
    both = TrainConfig(
        **{
            **TINY_MIX,
            "curriculum_steps": (300,),
            "curriculum_weights": ([0, 1, 0],),
            "curriculum_rewards": ["cautious"],
        }
    )
    assert both.weights_at(300) == (0.0, 1.0, 0.0) and both.reward_at(300) == "cautious"
    assert TrainConfig(curriculum_steps=(10,), curriculum_rewards=("cautious",)).reward_at(10) == "cautious"
    for extra, message in (
        ({"curriculum_steps": (300,), "curriculum_rewards": ()}, "1 curriculum_steps for 0"),
        (
            {"curriculum_steps": (300,), "curriculum_rewards": ("cautious", "paper")},
            "1 curriculum_steps for 2",
        ),
        ({"curriculum_steps": (300,), "curriculum_rewards": ("careful",)}, "unknown reward 'careful'"),
        ({"curriculum_steps": (300,), "curriculum_rewards": (1,)}, "unknown reward 1"),
    ):
        with pytest.raises(ValueError, match=message):
            TrainConfig(**{**TINY_MIX, **extra})
    with pytest.raises(ConfigError, match="unknown reward 'careful'"):
        load_train_config(None, {**TINY_MIX, "curriculum_steps": [300], "curriculum_rewards": ["careful"]})


def test_reward_curriculum_switches_each_env_at_its_next_reset(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # a 2 s scenario, so that episodes end on both sides of the change; each reset records its reward
    path = tmp_path / "short.toml"
    path.write_text(scenario_to_toml(replace(get_scenario("train"), name="short", time_limit_s=2.0)))
    events: list[tuple[int, float]] = []
    reset = CrowdNavEnv.reset

    def recording_reset(self: CrowdNavEnv, **kwargs: Any) -> Any:
        out = reset(self, **kwargs)
        if self.mix is not None:
            events.append((id(self), self.reward_fn.cfg.collision))
        return out

    monkeypatch.setattr(CrowdNavEnv, "reset", recording_reset)
    cfg = TrainConfig(
        **{
            **TINY_MIX,
            "scenarios": (str(path),),
            "scenario_weights": (),
            "validation": ("empty",),
            "curriculum_steps": (300,),
            "curriculum_rewards": ("cautious",),
        }
    )
    a = train(cfg, runs_dir=tmp_path / "a")
    envs = {e for e, _ in events}
    assert len(envs) == cfg.n_envs
    for env_id in envs:
        seen = [c for e, c in events if e == env_id]
        cut = seen.index(-1000.0)  # paper's -200 up to the change, the cautious -1000 from it on
        assert set(seen[:cut]) == {-200.0} and set(seen[cut:]) == {-1000.0}, seen
    b = train(cfg, runs_dir=tmp_path / "b")  # (a 2 s episode rarely collides: the weights need not differ)
    for wa, wb in zip(_weights(a / "final.npz"), _weights(b / "final.npz"), strict=True):
        np.testing.assert_array_equal(wa, wb)
    assert json.loads((a / "run.json").read_text())["config"]["curriculum_rewards"] == ["cautious"]


def test_set_reward_refuses_an_unknown_preset() -> None:
    env = CrowdNavEnv("empty", perception="oracle")
    with pytest.raises(ConfigError, match="reward must be one of"):
        env.set_reward("careful")
    env.set_reward("cautious")
    assert env.reward_fn.cfg.collision == -200.0  # not before the next reset
    env.reset(seed=0)
    assert env.reward_fn.cfg.collision == -1000.0


def test_curriculum_training_switches_phase_and_is_deterministic(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # two short (2 s) training scenarios, so that episodes end on both sides of the phase change
    files = []
    for name, base in (("short-a", "empty"), ("short-b", "train")):
        path = tmp_path / f"{name}.toml"
        path.write_text(scenario_to_toml(replace(get_scenario(base), name=name, time_limit_s=2.0)))
        files.append(str(path))
    events: list[tuple[str, int, str]] = []
    set_weights, reset = CrowdNavEnv.set_mix_weights, CrowdNavEnv.reset

    def recording_set(self: CrowdNavEnv, weights: Any) -> None:
        events.append(("switch", id(self), str(tuple(weights))))
        set_weights(self, weights)

    def recording_reset(self: CrowdNavEnv, **kwargs: Any) -> Any:
        out = reset(self, **kwargs)
        if self.mix is not None and len(self.mix.entries) == 2:
            events.append(("reset", id(self), out[1]["scenario"]))
        return out

    monkeypatch.setattr(CrowdNavEnv, "set_mix_weights", recording_set)
    monkeypatch.setattr(CrowdNavEnv, "reset", recording_reset)
    cfg = TrainConfig(
        **{
            **TINY_MIX,
            "scenarios": tuple(files),
            "scenario_weights": (1.0, 0.0),
            "validation": ("empty",),
            "curriculum_steps": (300,),
            "curriculum_weights": ((0.0, 1.0),),
        }
    )
    a = train(cfg, runs_dir=tmp_path / "a")
    switches = [e for e in events if e[0] == "switch"]
    assert [e[2] for e in switches] == [str((0.0, 1.0))] * cfg.n_envs  # once per env, at the change
    for _, env_id, _ in switches:
        drawn = [e[0] if e[0] == "switch" else e[2] for e in events if e[1] == env_id]
        cut = drawn.index("switch")
        assert set(drawn[:cut]) == {"short-a"} and set(drawn[cut + 1 :]) == {"short-b"}, drawn
    b = train(cfg, runs_dir=tmp_path / "b")
    plain = train(replace(cfg, curriculum_steps=(), curriculum_weights=()), runs_dir=tmp_path / "c")
    for wa, wb in zip(_weights(a / "final.npz"), _weights(b / "final.npz"), strict=True):
        np.testing.assert_array_equal(wa, wb)
    assert any(
        not np.array_equal(x, y)
        for x, y in zip(_weights(a / "final.npz"), _weights(plain / "final.npz"), strict=True)
    )
    meta = json.loads((a / "run.json").read_text())["config"]
    assert meta["curriculum_steps"] == [300] and meta["curriculum_weights"] == [[0.0, 1.0]]


def test_old_configs_keep_their_behaviour() -> None:
    for path in sorted(CONFIGS.glob("*.toml")):
        cfg = load_train_config(path)
        if path.stem.startswith("crowd"):  # the recipes trained across crowds (crowd, crowd-v2 to v4)
            continue
        assert not cfg.mixed and cfg.validation_names is None and cfg.run_label == cfg.scenario
        env = make_env(cfg)
        assert env.mix is None and env.scenario == get_scenario(cfg.scenario)


def test_crowd_recipe_loads() -> None:
    cfg = load_train_config(CONFIGS / "crowd.toml")
    assert cfg.mixed and cfg.generator == GeneratorParams()
    mix = training_mix(cfg)
    assert abs(sum(mix.probabilities) - 1.0) < 1e-12
    assert len(validation_scenarios(cfg)) == 2 * cfg.validation_rooms + 1


# ---------------------------------------------------------------------------------------------- split
def _test_files() -> set[str]:
    files = {str((SCENARIO_DIR / f"{n}.toml").resolve()) for names in SUITES.values() for n in names}
    for names in SUITES.values():
        for n in names:
            replay = get_scenario(n).replay
            if replay is not None:
                files.add(str(replay.path().resolve()))
    return files


@pytest.mark.parametrize(
    "config",
    [
        TrainConfig(scenarios=("generated",)),
        TrainConfig(validation=POOL_VALIDATION),
        "crowd.toml",
        "crowd-v17.toml",
    ],
)
def test_validation_never_holds_a_test_scenario(config: TrainConfig | str) -> None:
    cfg = config if isinstance(config, TrainConfig) else load_train_config(CONFIGS / config)
    tests = {n for names in SUITES.values() for n in names}
    files = _test_files()
    assert {"crossing-20", "random-4-fast", "doorway", "replay-zara"} <= tests
    pairs = validation_scenarios(cfg)
    assert pairs
    for _, s in pairs:
        assert s.name not in tests
        assert not s.source or str(Path(s.source).resolve()) not in files
        if s.replay is not None:
            assert s.replay.file in TRAINING_REPLAYS and str(s.replay.path().resolve()) not in files
        if s.name.startswith("gen"):
            seed = int(s.name.rsplit("-", 1)[1])
            assert VALIDATION_SEED <= seed < EVALUATION_SEED  # never a training room, never an evaluation one
    assert TRAINING_ROOM_SEEDS[1] <= VALIDATION_SEED


def test_test_scenarios_are_refused(tmp_path: Path) -> None:
    for name in ("crossing-20", "towards-8-slow", "static-clutter", "replay-students"):
        with pytest.raises(ConfigError, match="only evaluated"):
            validation_scenarios(TrainConfig(scenarios=("generated",), validation=(name,)))
    with pytest.raises(ConfigError, match="only evaluated"):
        training_mix(TrainConfig(scenarios=("generated", "doorway")))
    assert TrainConfig(scenarios=("generated",)).validation_names == ("generated", "train")
    with pytest.raises(ConfigError, match="only evaluated"):  # the shipped file, by path
        validation_set([str(SCENARIO_DIR / "ahead-20.toml")], 1)
    copy = tmp_path / "mine.toml"  # a renamed copy of a test layout
    copy.write_text(scenario_to_toml(replace(get_scenario("crossing-20"), name="mine")))
    with pytest.raises(ConfigError, match="copy of the test scenario 'crossing-20'"):
        validation_set([str(copy)], 1)
    tested = get_scenario("replay-hotel").replay
    assert tested is not None
    with pytest.raises(ConfigError, match="recording of the test suites"):
        check_held_out(replace(get_scenario("train"), name="x", replay=tested), "validation")
    bad = GeneratorParams(replay_files=("ethucy/students003.txt",))
    with pytest.raises(ConfigError, match="replayed by a test scenario"):
        validation_set(["generated"], 1, bad)
    check_held_out(replace(get_scenario("train"), name="y", replay=ReplaySpec(file=TRAINING_REPLAYS[0])), "x")
    with pytest.raises(ConfigError, match="only evaluated"):
        train(TrainConfig(**{**TINY_MIX, "validation": ("crossing-20",)}), runs_dir=tmp_path / "runs")
    assert not (tmp_path / "runs").exists()


def test_select_defaults_to_the_validation_set(tmp_path: Path) -> None:
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    config = {"scenarios": ["generated"], "validation": ["generated", "empty"], "validation_rooms": 2}
    (run / "run.json").write_text(json.dumps({"config": config}))
    for steps, bias in ((1000, -5.0), (2000, 5.0)):  # stands still / drives straight
        weights = [(np.zeros((4, 47)), np.zeros(4)), (np.zeros((2, 4)), np.array([bias, 0.0]))]
        spec = ObservationSpec(scan_sectors=36, perception="oracle")
        save_policy_file(run / "checkpoints" / f"policy_{steps}.npz", weights, spec, {})
    args = ["select", str(run), "--episodes", "1", "--room-episodes", "1", "--workers", "1"]
    assert main(args) == 0
    summary = json.loads((run / "selection.json").read_text())
    assert summary["validation"] == ["empty", "gen-900000", "gen-900001"]
    assert set(summary["candidates"][0]["groups"]) == {"gen_mean", "empty"}
    assert main([*args, "--tests", "crossing-20"]) == 2
