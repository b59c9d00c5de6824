"""Training a TD3 crowd-navigation policy, top to bottom (cleanrl-style), on Stable-Baselines3.

A run trains on one ``scenario``, or across crowds: ``scenarios`` (names, TOML files and generator presets
such as ``"generated"``, with ``scenario_weights``) is a distribution each episode's world is drawn from,
and checkpoints are then chosen on the ``validation`` set (generated rooms from ``VALIDATION_SEED`` and
training scenarios on validation seeds, never a test suite: docs/design.md, "Training across crowds").

A run folder ``runs/{scenario or "mix"}__{exp}__{seed}__{time}/`` holds the resolved config, the git commit,
package versions, logs (CSV, TensorBoard when installed), periodic validation results, checkpoints for
resuming after a kill, and the exported policies (``policy.npz`` = best on validation, ``final.npz``).
A run with a ``teacher`` also holds ``demonstrations.npz`` and ``teacher.json``
(``risknav.agents.imitation``). A run with an ``init_policy`` starts its actor from that policy's layers
(fine-tuning); ``teacher = "init"`` then makes the same policy its teacher, so the critic learns that
actor's values before the actor moves and a fading cloning term holds it near where it started.
"""

from __future__ import annotations

import csv
import json
import platform
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from risknav.agents.imitation import (
    Demonstrations,
    Guide,
    clone,
    collect,
    fill_replay_buffer,
    guided_td3_class,
    warm_critic,
)
from risknav.agents.policy import ObservationSpec, bind_policy, load_policy
from risknav.agents.shield import ShieldConfig, ShieldedEnv, ShieldedPolicy
from risknav.agents.td3 import MlpPolicy, actor_weights, save_policy_file, set_actor_weights, weights_digest
from risknav.config import VALIDATION_SEED, ConfigError, ObservationConfig, from_mapping, read_toml
from risknav.env import CrowdNavEnv
from risknav.env.crowd_nav_env import PERCEPTIONS
from risknav.env.reward import REWARD_PRESETS
from risknav.sim.generator import GENERATOR_PRESETS, GeneratorParams, room_prefix
from risknav.sim.mix import ScenarioMix, check_weights, validation_set
from risknav.sim.scenario import Scenario
from risknav.sim.scenarios import PAPER_TESTS

DEFAULT_VALIDATION = ("generated", "train")
"""The validation set of a run across crowds unless ``validation`` says otherwise."""


@dataclass(frozen=True)
class TrainConfig:
    """Every choice of a training run. The defaults are the shipped ``pretrained:k1`` recipe's base."""

    scenario: str = "train"
    scenarios: tuple[str, ...] = ()
    """Training across crowds: the sources each episode is drawn from (empty: ``scenario`` alone)."""
    scenario_weights: tuple[float, ...] = ()
    """Relative weight of each of ``scenarios`` (empty: equal)."""
    curriculum_steps: tuple[int, ...] = ()
    """A curriculum: from ``curriculum_steps[i]`` environment steps on, episodes are drawn with
    ``curriculum_weights[i]`` (over ``scenarios``) instead of ``scenario_weights``; strictly increasing."""
    curriculum_weights: tuple[tuple[float, ...], ...] = ()
    curriculum_rewards: tuple[str, ...] = ()
    """The reward preset in force from each of ``curriculum_steps`` on (empty: ``reward`` throughout);
    either list of a curriculum may be empty, not both."""
    generator: GeneratorParams = GeneratorParams()
    """Base settings of the generated rooms (the ``[generator]`` table); presets override some."""
    validation: tuple[str, ...] = ()
    """Checkpoint selection set (empty: ``DEFAULT_VALIDATION`` across crowds, else the legacy ``scenario``
    plus the paper tests); a generator preset stands for ``validation_rooms`` fixed rooms."""
    validation_rooms: int = 16
    exp_name: str = "td3"
    seed: int = 0
    total_steps: int = 300_000
    n_envs: int = 4
    vec_env: str = "dummy"  # dummy: envs stepped in the learner's process; subproc: one process each
    k: int = 1
    cp: str = "full"
    perception: str = "lidar"
    scan_sectors: int = 360
    reward: str = "paper"
    net_arch: tuple[int, ...] = (256, 256)
    learning_rate: float = 3e-4
    gamma: float = 0.99
    tau: float = 0.005
    batch_size: int = 256
    buffer_size: int = 300_000
    learning_starts: int = 5_000
    train_freq: int = 1
    gradient_steps: int = 1
    policy_delay: int = 2
    target_noise: float = 0.2
    target_noise_clip: float = 0.5
    action_noise_std: float = 0.2
    fused_adam: bool = True
    torch_threads: int = 1
    eval_every_steps: int = 20_000
    eval_train_episodes: int = 30
    eval_test_episodes: int = 10
    eval_max_steps: int = 600
    checkpoint_every_steps: int = 50_000
    teacher: str = ""
    """Warm start from a teacher (a ``baseline:`` name such as ``"range-mpc"``, or ``"init"``: the
    ``init_policy`` itself; empty: none): demonstrations, cloning, DAgger, a critic warm-up, then a held
    and guided actor (``risknav.agents.imitation``)."""
    init_policy: str = ""
    """Fine-tuning: the actor and its target start from this policy's layers (``pretrained:NAME`` or a
    ``.npz`` file written by ``risknav train``, with this config's observation and ``net_arch``; a file
    shipped behind the safety filter gives its layers). Empty: a fresh actor. The critic starts fresh, so
    pair it with ``teacher = "init"`` and ``teacher_hold_steps`` to let the critic learn before the actor
    moves."""
    teacher_steps: int = 50_000
    """Environment steps the teacher drives (in the mix of the curriculum's last phase)."""
    teacher_noise: float = 0.1
    """Standard deviation of the Gaussian noise added to every executed action of the teacher's phase."""
    teacher_rounds: int = 0
    """DAgger rounds: the cloned actor drives ``teacher_round_steps`` steps, the teacher labels them."""
    teacher_round_steps: int = 25_000
    teacher_bc_steps: int = 20_000
    """Cloning steps after the demonstrations and after each DAgger round."""
    teacher_lr: float = 3e-4
    """The cloning optimiser's learning rate."""
    teacher_critic_steps: int = 10_000
    teacher_hold_steps: int = 0
    """TD3 environment steps during which the actor is held (only the critic learns)."""
    teacher_bc_weight: float = 1.0
    """Weight of the cloning term in the actor's loss at step 0 (falls to 0 at ``teacher_fade_steps``)."""
    teacher_fade_steps: int = 100_000
    shield: bool = False
    """Train behind the scan-only safety filter (``risknav.agents.shield``): the filter is part of the
    environment the actor acts in (the replay buffer keeps the actor's own action), validation scores the
    checkpoints behind it, and every exported file carries it in its header (so loads behind it)."""

    def __post_init__(self) -> None:
        if self.total_steps < 1 or self.n_envs < 1 or self.batch_size < 1:
            raise ValueError("total_steps, n_envs and batch_size must be >= 1")
        if self.vec_env not in ("dummy", "subproc"):
            raise ValueError(f"vec_env must be 'dummy' or 'subproc', got {self.vec_env!r}")
        if not all(h > 0 for h in self.net_arch):
            raise ValueError("net_arch sizes must be > 0")
        if self.seed < 0 or self.seed + self.n_envs > VALIDATION_SEED:
            raise ValueError(f"seed must lie in [0, {VALIDATION_SEED - self.n_envs}] (training seed range)")
        if self.scenario_weights and len(self.scenario_weights) != len(self.scenarios):
            raise ValueError(
                f"{len(self.scenario_weights)} scenario_weights for {len(self.scenarios)} scenarios"
            )
        if self.scenario_weights:
            check_weights(self.scenario_weights, "scenario_weights")
        self._check_curriculum()
        if not all(isinstance(n, str) and n for n in (*self.scenarios, *self.validation)):
            raise ValueError("scenarios and validation must be lists of names")
        if not 1 <= self.validation_rooms <= 1000:
            raise ValueError(f"validation_rooms must lie in [1, 1000], got {self.validation_rooms}")
        # the environment's own checks, at load time rather than when the first env is built
        ObservationConfig(k=self.k, cp=self.cp, scan_sectors=self.scan_sectors)
        if self.perception not in PERCEPTIONS:
            raise ValueError(f"perception must be one of {sorted(PERCEPTIONS)}, got {self.perception!r}")
        if self.reward not in REWARD_PRESETS:
            raise ValueError(f"reward must be one of {sorted(REWARD_PRESETS)}, got {self.reward!r}")
        self._check_teacher()

    def _check_teacher(self) -> None:
        if not isinstance(self.init_policy, str):
            raise ValueError(f"init_policy must be a policy spec (a string), got {self.init_policy!r}")
        if not self.teacher:
            return
        from risknav.agents.baselines import BASELINES

        if self.teacher == "init":
            if not self.init_policy:
                raise ValueError('teacher = "init" needs an init_policy (the policy that teaches itself)')
        elif self.teacher not in BASELINES:
            known = ", ".join(sorted(BASELINES))
            raise ValueError(f'teacher must be a baseline name ({known}) or "init", got {self.teacher!r}')
        if self.teacher_steps < self.n_envs:
            raise ValueError(f"teacher_steps must be >= n_envs ({self.n_envs}), got {self.teacher_steps}")
        counts = {
            "teacher_rounds": self.teacher_rounds,
            "teacher_round_steps": self.teacher_round_steps,
            "teacher_bc_steps": self.teacher_bc_steps,
            "teacher_critic_steps": self.teacher_critic_steps,
            "teacher_hold_steps": self.teacher_hold_steps,
            "teacher_fade_steps": self.teacher_fade_steps,
        }
        for name, value in counts.items():
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
        if not 0.0 <= self.teacher_noise <= 1.0:
            raise ValueError(f"teacher_noise must lie in [0, 1], got {self.teacher_noise}")
        if not self.teacher_lr > 0.0:
            raise ValueError(f"teacher_lr must be > 0, got {self.teacher_lr}")
        if not 0.0 <= self.teacher_bc_weight < float("inf"):
            raise ValueError(f"teacher_bc_weight must be finite and >= 0, got {self.teacher_bc_weight}")
        from risknav.agents.imitation import teacher_seed

        teacher_seed(self.seed)

    def _check_curriculum(self) -> None:
        steps, phases, rewards = self.curriculum_steps, self.curriculum_weights, self.curriculum_rewards
        if not steps and not phases and not rewards:
            return
        if not phases and not rewards:
            raise ValueError(
                f"{len(steps)} curriculum_steps for 0 curriculum_weights and 0 curriculum_rewards"
            )
        if rewards:
            if len(steps) != len(rewards):
                raise ValueError(f"{len(steps)} curriculum_steps for {len(rewards)} curriculum_rewards")
            unknown = [r for r in rewards if not isinstance(r, str) or r not in REWARD_PRESETS]
            if unknown:
                known = ", ".join(sorted(REWARD_PRESETS))
                raise ValueError(f"curriculum_rewards: unknown reward {unknown[0]!r} (known: {known})")
            object.__setattr__(self, "curriculum_rewards", tuple(rewards))
        if phases and not self.scenarios:
            raise ValueError("a curriculum needs a scenarios list to re-weight")
        if phases and len(steps) != len(phases):
            raise ValueError(f"{len(steps)} curriculum_steps for {len(phases)} curriculum_weights")
        if not all(isinstance(n, int) and not isinstance(n, bool) for n in steps):
            raise ValueError(f"curriculum_steps must be integers, got {list(steps)}")
        if any(n <= 0 for n in steps) or any(b <= a for a, b in zip(steps, steps[1:], strict=False)):
            raise ValueError(f"curriculum_steps must be positive and strictly increasing, got {list(steps)}")
        normal: list[tuple[float, ...]] = []
        for i, phase in enumerate(phases):
            if not isinstance(phase, list | tuple) or len(phase) != len(self.scenarios):
                raise ValueError(f"curriculum_weights[{i}] must list one weight per scenario")
            if not all(isinstance(w, int | float) and not isinstance(w, bool) for w in phase):
                raise ValueError(f"curriculum_weights[{i}] must be numbers")
            w = tuple(float(x) for x in phase)
            check_weights(w, f"curriculum_weights[{i}]")
            normal.append(w)
        object.__setattr__(self, "curriculum_steps", tuple(steps))
        object.__setattr__(self, "curriculum_weights", tuple(normal))

    def phase_at(self, timesteps: int) -> int:
        """The curriculum phase after ``timesteps`` environment steps: -1 before the first step count,
        else the index of the last ``curriculum_steps`` entry reached."""
        return sum(timesteps >= start for start in self.curriculum_steps) - 1

    def weights_at(self, timesteps: int) -> tuple[float, ...]:
        """The scenario weights in force after ``timesteps`` environment steps (the curriculum's phase)."""
        phase = self.phase_at(timesteps)
        if phase >= 0 and self.curriculum_weights:
            return self.curriculum_weights[phase]
        return self.scenario_weights or tuple(1.0 for _ in self.scenarios)

    def reward_at(self, timesteps: int) -> str:
        """The reward preset in force after ``timesteps`` environment steps (the curriculum's phase)."""
        phase = self.phase_at(timesteps)
        return self.curriculum_rewards[phase] if phase >= 0 and self.curriculum_rewards else self.reward

    @property
    def mixed(self) -> bool:
        """True when training across crowds (a ``scenarios`` list)."""
        return bool(self.scenarios)

    @property
    def validation_names(self) -> tuple[str, ...] | None:
        """The validation set by name, or None for the legacy set (``scenario`` plus the paper tests)."""
        if self.validation:
            return self.validation
        return DEFAULT_VALIDATION if self.mixed else None

    @property
    def run_label(self) -> str:
        return "mix" if self.mixed else self.scenario

    @property
    def observation(self) -> ObservationSpec:
        return ObservationSpec(
            k=self.k, cp=self.cp, scan_sectors=self.scan_sectors, perception=self.perception
        )


def load_train_config(path: str | Path | None, overrides: dict[str, Any] | None = None) -> TrainConfig:
    """A config from a TOML file (strict keys) with command-line overrides applied on top."""
    data: dict[str, Any] = {}
    where = "train config"
    if path is not None:
        where = str(path)
        data = read_toml(path)
    data.update({k: v for k, v in (overrides or {}).items() if v is not None})
    return from_mapping(TrainConfig, data, where)


def training_mix(cfg: TrainConfig) -> ScenarioMix:
    """The distribution a run across crowds draws its episodes from (test scenarios are refused)."""
    return ScenarioMix.from_names(cfg.scenarios, cfg.scenario_weights or None, cfg.generator)


def load_init_policy(cfg: TrainConfig) -> MlpPolicy:
    """The layers a fine-tuning run starts from (``init_policy``), checked against the run's observation
    and network; a mismatch is a one-line :class:`ConfigError`."""
    spec = cfg.init_policy
    if not spec.startswith("pretrained:") and not spec.endswith(".npz") and not Path(spec).is_dir():
        raise ConfigError(f"init_policy '{spec}': want pretrained:NAME, a .npz policy file or a run folder")
    policy: Any = load_policy(spec)
    inner = getattr(policy, "inner", policy)  # a file shipped behind its filter: the filter is not a layer
    if not isinstance(inner, MlpPolicy):
        raise ConfigError(
            f"init_policy '{spec}' is not a learned policy file (it has no layers to start from)"
        )
    if inner.observation != cfg.observation:
        raise ConfigError(
            f"init_policy '{spec}' was trained on the observation {inner.observation.env_kwargs()}, "
            f"this run uses {cfg.observation.env_kwargs()}"
        )
    hidden = tuple(int(w.shape[0]) for w, _ in inner.weights[:-1])
    if hidden != tuple(cfg.net_arch):
        raise ConfigError(
            f"init_policy '{spec}' has hidden layers {list(hidden)}, this run's net_arch is "
            f"{list(cfg.net_arch)}"
        )
    return inner


def init_policy_record(cfg: TrainConfig) -> dict[str, Any]:
    """What ``run.json`` says of the policy a fine-tuning run started from: its spec, file, layer digest,
    timesteps and, for a shipped policy, how it was itself trained (its provenance file's command and
    commit)."""
    from risknav.agents.policy import PRETRAINED_DIR

    inner = load_init_policy(cfg)
    spec = cfg.init_policy
    if spec.startswith("pretrained:"):
        path = PRETRAINED_DIR / f"{spec.split(':', 1)[1]}.npz"
    else:
        path = Path(spec) / "policy.npz" if Path(spec).is_dir() else Path(spec)
    record: dict[str, Any] = {
        "spec": spec,
        "file": str(path),
        "weights_sha256": weights_digest(path),
        "timesteps": inner.meta.get("timesteps"),
    }
    side = path.with_suffix(".json")
    if spec.startswith("pretrained:") and side.is_file():
        prov = json.loads(side.read_text())
        record["provenance"] = {k: prov[k] for k in ("command", "git_commit") if k in prov}
    return record


def validation_scenarios(cfg: TrainConfig, rooms: int | None = None) -> list[tuple[str, Scenario]]:
    """The run's validation set as ``(group, scenario)`` pairs (a preset's rooms share its group);
    ``rooms`` overrides ``validation_rooms``. Only for runs with a validation set (not the legacy one)."""
    names = cfg.validation_names
    if names is None:
        raise ValueError("this run uses the legacy validation set (its scenario and the paper tests)")
    return validation_set(names, cfg.validation_rooms if rooms is None else rooms, cfg.generator)


def make_env(cfg: TrainConfig, scenario: str | Scenario | None = None) -> CrowdNavEnv:
    source: str | Scenario | ScenarioMix = cfg.scenario
    if scenario is not None:
        source = scenario
    elif cfg.mixed:
        source = training_mix(cfg)
    return CrowdNavEnv(
        scenario=source,
        k=cfg.k,
        cp=cfg.cp,
        perception=cfg.perception,
        scan_sectors=cfg.scan_sectors,
        reward=cfg.reward,
    )


def _success_rate(policy: MlpPolicy, cfg: TrainConfig, scenario: str | Scenario, episodes: int) -> float:
    env = make_env(cfg, scenario)
    driver: Any = ShieldedPolicy(policy) if cfg.shield else policy
    wins = 0
    for i in range(episodes):
        obs, _ = env.reset(seed=VALIDATION_SEED + i)
        bind_policy(driver, env)
        for _ in range(cfg.eval_max_steps):
            obs, _, terminated, truncated, info = env.step(driver.act(obs))
            if terminated or truncated:
                break
        wins += info["outcome"] == "success"
    return wins / episodes


def validate_set(policy: MlpPolicy, cfg: TrainConfig) -> dict[str, float]:
    """Success rates on the run's validation set (validation seeds): each generated room
    (``eval_test_episodes`` episodes), each preset's mean over its rooms (``<prefix>_mean``), each named
    scenario (``eval_train_episodes``), and ``score``: the mean over the presets' means and the named."""
    out: dict[str, float] = {}
    groups: dict[str, list[float]] = {}
    for group, scenario in validation_scenarios(cfg):
        generated = group in GENERATOR_PRESETS
        episodes = cfg.eval_test_episodes if generated else cfg.eval_train_episodes
        if episodes <= 0:
            continue
        rate = _success_rate(policy, cfg, scenario, episodes)
        out[scenario.name] = rate
        groups.setdefault(f"{room_prefix(group)}_mean" if generated else group, []).append(rate)
    means = {key: float(np.mean(rates)) for key, rates in groups.items()}
    out.update({key: value for key, value in means.items() if key.endswith("_mean")})
    out["score"] = float(np.mean(list(means.values()))) if means else 0.0
    return out


def validate(policy: MlpPolicy, cfg: TrainConfig) -> dict[str, float]:
    """Success rate on held-out validation seeds: the run's validation set (:func:`validate_set`), or
    for a legacy run (no ``scenarios``, no ``validation``) the training crowd and the four paper tests."""
    if cfg.validation_names is not None:
        return validate_set(policy, cfg)
    out: dict[str, float] = {}
    plan = [(cfg.scenario, cfg.eval_train_episodes)] + [(s, cfg.eval_test_episodes) for s in PAPER_TESTS]
    for scenario, episodes in plan:
        if episodes <= 0:
            continue
        out[scenario] = _success_rate(policy, cfg, scenario, episodes)
    tests = [out[s] for s in PAPER_TESTS if s in out]
    if tests:
        out["tests_mean"] = float(np.mean(tests))
    # the score that picks policy.npz: mean success over the scenarios and the tests' mean
    out["score"] = float(np.mean(list(out.values())))
    return out


def config_dict(cfg: TrainConfig) -> dict[str, Any]:
    """The config as plain JSON data (tuples as lists, nested tables too), as ``run.json`` records it."""
    data: dict[str, Any] = json.loads(json.dumps(asdict(cfg)))
    return data


def provenance(cfg: TrainConfig) -> dict[str, Any]:
    import gymnasium
    import stable_baselines3
    import torch

    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            cwd=Path(__file__).parent,
            timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    out: dict[str, Any] = {
        "config": config_dict(cfg),
        "git_commit": commit,
        "command": " ".join(sys.argv),
        "versions": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "torch": torch.__version__,
            "stable_baselines3": stable_baselines3.__version__,
            "gymnasium": gymnasium.__version__,
        },
        "machine": platform.platform(),
    }
    if cfg.init_policy:
        out["init_policy"] = init_policy_record(cfg)
    return out


def record_validation(
    model: Any,
    cfg: TrainConfig,
    run_dir: Path,
    timesteps: int,
    wall_s: float,
    train_success_recent: float,
    best: float,
) -> tuple[dict[str, float], dict[str, Any], float]:
    """Validate the model's actor, append the row to ``validation.csv``, export it as
    ``checkpoints/policy_<timesteps>.npz`` and, when it beats ``best``, as ``policy.npz`` (with
    ``best.json``); returns the result, the row and the new best score."""
    policy = MlpPolicy(actor_weights(model), cfg.observation, "validation", {})
    t0 = time.perf_counter()
    result = validate(policy, cfg)
    row = {
        "timesteps": timesteps,
        "wall_s": round(wall_s, 1),
        "train_success_recent": train_success_recent,
        "validate_s": round(time.perf_counter() - t0, 1),
        **result,
    }
    path = run_dir / "validation.csv"
    new = not path.exists()
    with path.open("a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(row))
        if new:
            w.writeheader()
        w.writerow(row)
    extra = {"timesteps": timesteps, "validation": result}
    export_policy(model, cfg, run_dir / "checkpoints" / f"policy_{timesteps}.npz", extra)
    if result["score"] > best:
        best = result["score"]
        export_policy(model, cfg, run_dir / "policy.npz", extra)
        (run_dir / "best.json").write_text(json.dumps({"score": best, **row}))
    return result, row, best


def _callback_class() -> type:
    from stable_baselines3.common.callbacks import BaseCallback

    class RunCallback(BaseCallback):  # type: ignore[misc]
        """Progress bar, periodic validation with best-policy export, and resumable checkpoints."""

        def __init__(
            self,
            cfg: TrainConfig,
            run_dir: Path,
            start_wall: float,
            wall_before: float = 0.0,
        ) -> None:
            super().__init__()
            self.cfg, self.run_dir, self.start_wall = cfg, run_dir, start_wall
            self.wall_before = wall_before  # seconds a resumed run had trained up to its checkpoint
            self.next_eval = cfg.eval_every_steps
            self.next_ckpt = cfg.checkpoint_every_steps
            self.best = -1.0
            self.bar: Any = None
            self.outcomes: list[str] = []
            self.phase: int | None = None  # the curriculum phase the envs are in (None: no curriculum)

        def _on_training_start(self) -> None:
            from tqdm import tqdm

            self.next_eval = (self.num_timesteps // self.cfg.eval_every_steps + 1) * self.cfg.eval_every_steps
            self.next_ckpt = (
                self.num_timesteps // self.cfg.checkpoint_every_steps + 1
            ) * self.cfg.checkpoint_every_steps
            state = self.run_dir / "best.json"
            if state.is_file():
                self.best = float(json.loads(state.read_text())["score"])
            self.bar = tqdm(
                total=self.cfg.total_steps,
                initial=self.num_timesteps,
                unit="step",
                desc="train",
                file=sys.stderr,
                mininterval=2.0,
            )
            if self.cfg.curriculum_steps:
                self.phase = -1
                self._follow_curriculum()  # a resumed run picks up its phase

        def _follow_curriculum(self) -> None:
            """Switch every env to the curriculum phase of the current step count (effective at each
            env's next reset), once per phase change: its scenario weights and/or its reward."""
            phase = self.cfg.phase_at(self.num_timesteps)
            if phase == self.phase:
                return
            self.phase = phase
            if self.cfg.curriculum_weights:
                weights = self.cfg.weights_at(self.num_timesteps)
                self.training_env.env_method("set_mix_weights", weights)
                self.bar.write(f"[{self.num_timesteps} steps] curriculum: scenario weights {list(weights)}")
            if self.cfg.curriculum_rewards:
                reward = self.cfg.reward_at(self.num_timesteps)
                self.training_env.env_method("set_reward", reward)
                self.bar.write(f"[{self.num_timesteps} steps] curriculum: reward {reward!r}")

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                if info.get("outcome") in ("success", "collision", "timeout"):
                    self.outcomes.append(info["outcome"])
            self.bar.update(self.model.n_envs)
            if self.phase is not None:
                self._follow_curriculum()
            if self.num_timesteps >= self.next_eval:
                self.next_eval += self.cfg.eval_every_steps
                self._evaluate()
            if self.num_timesteps >= self.next_ckpt:
                self.next_ckpt += self.cfg.checkpoint_every_steps
                self._checkpoint()
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

        def _evaluate(self) -> None:
            recent = self.outcomes[-200:]
            result, row, self.best = record_validation(
                self.model,
                self.cfg,
                self.run_dir,
                self.num_timesteps,
                self._wall_s(),
                (recent.count("success") / len(recent)) if recent else 0.0,
                self.best,
            )
            for key, value in result.items():
                self.logger.record(f"validation/{key}", value)
            self.bar.write(
                f"[{self.num_timesteps} steps, {row['wall_s']:.0f} s] validation "
                + " ".join(f"{k}={v:.2f}" for k, v in result.items())
            )

        def _checkpoint(self) -> None:
            ck = self.run_dir / "checkpoints"
            model: Any = self.model
            model.save(ck / "latest_model.zip")
            model.save_replay_buffer(ck / "latest_replay.pkl")
            (ck / "latest.json").write_text(
                json.dumps({"timesteps": self.num_timesteps, "wall_s": self._wall_s()})
            )

        def _wall_s(self) -> float:
            """Wall-clock of training so far, across resumes (the part after a checkpoint that a killed
            attempt lost is not counted)."""
            return self.wall_before + time.time() - self.start_wall

    return RunCallback


def checkpoint_wall_s(run_dir: Path) -> float:
    """Training wall-clock up to a run's last checkpoint (0 for a checkpoint from before it was kept)."""
    path = run_dir / "checkpoints" / "latest.json"
    try:
        return float(json.loads(path.read_text()).get("wall_s", 0.0))
    except (OSError, ValueError, TypeError, AttributeError):
        return 0.0


def export_policy(model: Any, cfg: TrainConfig, path: Path, extra: dict[str, Any]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = {
        "algorithm": "TD3",
        "net_arch": list(cfg.net_arch),
        "train_config": config_dict(cfg),
        **extra,
    }
    if cfg.shield:  # trained behind the filter: every file of the run loads behind it
        meta["shield"] = ShieldConfig().record()
    return save_policy_file(path, actor_weights(model), cfg.observation, meta)


def teach(model: Any, cfg: TrainConfig, run_dir: Path) -> Demonstrations:
    """The teacher's phase of a fresh run (``risknav.agents.imitation``): demonstrations in the training
    mix of the curriculum's last phase, cloning, ``teacher_rounds`` DAgger rounds (each cloned actor
    validated, as ``teacher.json`` records), the data set saved to ``demonstrations.npz``, the critic's
    warm-up and the data set into the replay buffer; the last cloned actor is validated as step 0
    (``checkpoints/policy_0.npz``, row 0 of ``validation.csv``)."""
    from tqdm import tqdm

    t0 = time.time()
    env = make_env(cfg)
    if cfg.mixed:
        env.set_mix_weights(cfg.weights_at(cfg.total_steps))
    rounds: list[dict[str, Any]] = []
    parts: list[Demonstrations] = []
    episodes = 0
    teacher: str | MlpPolicy = load_init_policy(cfg) if cfg.teacher == "init" else cfg.teacher
    for r in range(cfg.teacher_rounds + 1):
        steps = cfg.teacher_steps if r == 0 else cfg.teacher_round_steps
        driver = None
        if r > 0:
            driver = MlpPolicy(actor_weights(model), cfg.observation, f"student-{r}", {}).act
        who = cfg.teacher if r == 0 else f"DAgger round {r}"
        with tqdm(total=steps, unit="step", desc=who, file=sys.stderr, mininterval=2.0) as bar:
            part = collect(env, teacher, steps, cfg.teacher_noise, cfg.seed, bar.update, driver, episodes)
        episodes += part.episodes
        parts.append(part)
        demos = Demonstrations.concat(parts)
        t1 = time.time()
        loss = clone(model, demos, cfg.teacher_bc_steps, cfg.batch_size, cfg.teacher_lr, cfg.seed + r)
        t2 = time.time()
        rounds.append(
            {
                "round": r,
                "driver": "teacher" if r == 0 else "student",
                "collected": part.summary(),
                "data_steps": len(demos),
                "clone_loss": loss,
                "clone_s": round(t2 - t1, 1),
            }
        )
        message = f"{who}: driver success {part.summary()['success_rate']:.2f}; cloned on {len(demos)} steps"
        if loss:
            message += f", loss {loss[0]:.3f} -> {loss[-1]:.3f}"
        if r < cfg.teacher_rounds:  # the last cloned actor is validated below, as step 0
            rounds[-1]["validation_score"] = validate(
                MlpPolicy(actor_weights(model), cfg.observation, "cloned", {}), cfg
            )["score"]
            message += f"; validation score {rounds[-1]['validation_score']:.2f}"
        sys.stderr.write(message + "\n")
    demos.save(run_dir / "demonstrations.npz")
    t3 = time.time()
    critic_loss = warm_critic(model, demos, cfg.teacher_critic_steps, cfg.batch_size, cfg.seed)
    critic_s = time.time() - t3
    fill_replay_buffer(model, demos)
    # the critic's warm-up leaves the actor as the last round cloned it: this is that actor's score
    result, _, _ = record_validation(model, cfg, run_dir, 0, time.time() - t0, 0.0, -1.0)
    rounds[-1]["validation_score"] = result["score"]
    sys.stderr.write(f"cloned actor (step 0): validation score {result['score']:.2f}\n")
    summary = {
        "teacher": cfg.teacher,
        "rounds": rounds,
        "demonstrations": demos.summary(),
        "critic_loss": critic_loss,
        "critic_s": round(critic_s, 1),
        "total_s": round(time.time() - t0, 1),
        "validation": result,
    }
    (run_dir / "teacher.json").write_text(json.dumps(summary, indent=2))
    return demos


def train(
    cfg: TrainConfig,
    runs_dir: str | Path = "runs",
    resume: str | Path | None = None,
    total_steps: int | None = None,
) -> Path:
    """Run (or resume) training; returns the run folder.

    Resuming reads the run's own config from ``run.json``; ``total_steps`` (if given) extends its budget.
    """
    import torch
    from stable_baselines3 import TD3
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.noise import NormalActionNoise
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    torch.set_num_threads(cfg.torch_threads)
    if resume is not None:
        run_dir = Path(resume)
        saved = json.loads((run_dir / "run.json").read_text())
        cfg = from_mapping(TrainConfig, saved["config"], str(run_dir / "run.json"))
        if total_steps is not None:
            cfg = replace(cfg, total_steps=total_steps)
    else:
        if cfg.mixed:
            training_mix(cfg)  # refuse a test scenario before anything is written
        if cfg.validation_names is not None:
            validation_scenarios(cfg)
        if cfg.init_policy:
            load_init_policy(cfg)  # refuse a missing or mismatched policy before anything is written
        stamp = time.strftime("%Y%m%d-%H%M%S")
        run_dir = Path(runs_dir) / f"{cfg.run_label}__{cfg.exp_name}__{cfg.seed}__{stamp}"
        run_dir.mkdir(parents=True, exist_ok=False)
        (run_dir / "run.json").write_text(json.dumps(provenance(cfg), indent=2))
    (run_dir / "checkpoints").mkdir(exist_ok=True)

    def factory(i: int) -> Any:
        if cfg.shield:  # the filter between the actor and the wheels, as part of the environment
            return lambda: Monitor(ShieldedEnv(make_env(cfg)))
        return lambda: Monitor(make_env(cfg))

    factories = [factory(i) for i in range(cfg.n_envs)]
    # the env step is ~20x cheaper than a gradient step here, so processes rarely pay on 2 cores
    venv = DummyVecEnv(factories) if cfg.vec_env == "dummy" else SubprocVecEnv(factories, "spawn")
    venv.seed(cfg.seed)
    formats = ["csv"]
    try:
        import tensorboard  # noqa: F401

        formats.append("tensorboard")
    except ImportError:
        pass
    logger = configure(str(run_dir / "logs"), formats)
    ckpt = run_dir / "checkpoints" / "latest_model.zip"
    algorithm: Any = guided_td3_class() if cfg.teacher else TD3
    if resume is not None and ckpt.is_file():
        model = algorithm.load(str(ckpt), env=venv, device="cpu")
        model.load_replay_buffer(run_dir / "checkpoints" / "latest_replay.pkl")
        reset = False
    else:
        n_actions = 2  # (v, w)
        model = algorithm(
            "MlpPolicy",
            venv,
            learning_rate=cfg.learning_rate,
            buffer_size=cfg.buffer_size,
            learning_starts=cfg.learning_starts,
            batch_size=cfg.batch_size,
            tau=cfg.tau,
            gamma=cfg.gamma,
            train_freq=cfg.train_freq,
            gradient_steps=cfg.gradient_steps,
            policy_delay=cfg.policy_delay,
            target_policy_noise=cfg.target_noise,
            target_noise_clip=cfg.target_noise_clip,
            action_noise=NormalActionNoise(np.zeros(n_actions), cfg.action_noise_std * np.ones(n_actions)),
            policy_kwargs={
                "net_arch": list(cfg.net_arch),
                "optimizer_kwargs": {"fused": True} if cfg.fused_adam else {},
            },
            seed=cfg.seed,
            device="cpu",
            verbose=0,
        )
        if cfg.init_policy:  # fine-tuning: the actor and its target start from the given layers
            set_actor_weights(model, load_init_policy(cfg).weights)
        reset = True
    model.set_logger(logger)
    start = time.time()
    wall_before = 0.0 if reset else checkpoint_wall_s(run_dir)
    if cfg.teacher:
        if reset:
            demos = teach(model, cfg, run_dir)
            wall_before = time.time() - start  # the teacher's phase counts towards the run's cost
            start = time.time()
        else:
            demos = Demonstrations.load(run_dir / "demonstrations.npz")
        model.guide = Guide(
            demos, cfg.teacher_hold_steps, cfg.teacher_bc_weight, cfg.teacher_fade_steps, cfg.seed
        )
    callback = _callback_class()(cfg, run_dir, start, wall_before)
    remaining = cfg.total_steps - (0 if reset else model.num_timesteps)
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=callback, reset_num_timesteps=reset, log_interval=10)
    export_policy(model, cfg, run_dir / "final.npz", {"timesteps": int(model.num_timesteps)})
    if not (run_dir / "policy.npz").exists():
        export_policy(model, cfg, run_dir / "policy.npz", {"timesteps": int(model.num_timesteps)})
    venv.close()
    return run_dir
