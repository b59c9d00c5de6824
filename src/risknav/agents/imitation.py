"""Warm-starting TD3 from a teacher: demonstrations, behaviour cloning, a critic warm-up, a fading pull.

A run with ``teacher = "range-mpc"`` (any ``baseline:`` name) first drives ``teacher_steps`` environment
steps with the teacher in the run's own training mix, through the robot's own observation (scan
perception, SPEC 6), with Gaussian noise of ``teacher_noise`` on the executed action so the demonstrations
also show how the teacher recovers from a push off its path. Each step records the observation, the
executed action, the teacher's own (clean) action, the reward and the next observation. Then:

1. **Behaviour cloning.** ``teacher_bc_steps`` Adam steps of mean squared error between the actor's action
   and the teacher's clean action (labels clipped to ``LABEL_LIMIT`` so ``tanh`` is not driven into
   saturation by full-speed commands); the target actor is copied from it.
2. **Critic warm-up.** ``teacher_critic_steps`` steps of TD3's critic regression (clipped double-Q target
   with target-policy smoothing, soft target updates) on the demonstrations, with the cloned actor fixed,
   so that the first actor updates follow a critic that values what the actor already does instead of a
   random one.
3. **The demonstrations join the replay buffer** (with the executed actions), and for the first
   ``teacher_fade_steps`` environment steps of TD3 each learner step is followed by one step of behaviour
   cloning on a batch of demonstrations, with its own Adam optimiser at a learning rate falling linearly
   from ``teacher_lr`` to 0: the actor is held near the teacher while the critic learns, then let go.

The teacher plans on the true world (``range-mpc`` sees only the obstacles within the laser's 0.6 m, with
their true velocities, and the walls); the student sees only its observation, so it can learn from the
teacher what to do with what it sees, not what the teacher knows. Demonstration episodes use seeds from
``TEACHER_SEED`` (training range, below ``VALIDATION_SEED``); they are saved in the run folder
(``demonstrations.npz``) so a resumed run keeps its fading pull. Design and results: docs/design.md
("A fourteenth recipe: a teacher").
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from risknav.agents.policy import bind_policy, load_policy
from risknav.config import VALIDATION_SEED, ConfigError
from risknav.env.crowd_nav_env import CrowdNavEnv

TEACHER_SEED = 600_000
"""First seed of the demonstration episodes; run seed ``s`` uses ``TEACHER_SEED + s * TEACHER_SEED_STRIDE``
onwards, inside the training seed range."""
TEACHER_SEED_STRIDE = 10_000
LABEL_LIMIT = 0.97
"""Behaviour-cloning labels are clipped to ``[-LABEL_LIMIT, LABEL_LIMIT]`` (tanh(2.09))."""


@dataclass(frozen=True)
class Demonstrations:
    """Transitions driven by a teacher: arrays of one row per environment step."""

    obs: NDArray[np.float32]
    next_obs: NDArray[np.float32]
    executed: NDArray[np.float32]
    """The action the environment was stepped with (the teacher's plus exploration noise)."""
    label: NDArray[np.float32]
    """The teacher's own action in the state ``obs``."""
    reward: NDArray[np.float32]
    terminated: NDArray[np.bool_]
    truncated: NDArray[np.bool_]
    episodes: int
    """Episodes begun (the last may have been cut short at the step budget)."""
    finished: int
    """Episodes that ended (success, collision or time limit) within the budget."""
    successes: int
    collisions: int
    wall_s: float

    def __len__(self) -> int:
        return int(self.obs.shape[0])

    def save(self, path: Path) -> Path:
        tmp = path.with_name(path.name + ".tmp.npz")
        arrays: dict[str, Any] = {f.name: np.asarray(getattr(self, f.name)) for f in fields(self)}
        np.savez_compressed(tmp, **arrays)
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: Path) -> Demonstrations:
        try:
            with np.load(path, allow_pickle=False) as data:
                values = {f.name: data[f.name] for f in fields(cls)}
        except (OSError, KeyError, ValueError) as exc:
            raise ConfigError(f"{path}: not a demonstrations file ({exc})") from None
        for name in ("episodes", "finished", "successes", "collisions"):
            values[name] = int(values[name])
        values["wall_s"] = float(values["wall_s"])
        return cls(**values)

    def summary(self) -> dict[str, Any]:
        return {
            "steps": len(self),
            "episodes": self.episodes,
            "finished": self.finished,
            "success_rate": self.successes / max(1, self.finished),
            "collision_rate": self.collisions / max(1, self.finished),
            "wall_s": round(self.wall_s, 1),
        }


def teacher_seed(run_seed: int) -> int:
    """The seed of a run's first demonstration episode."""
    first = TEACHER_SEED + run_seed * TEACHER_SEED_STRIDE
    if first + TEACHER_SEED_STRIDE > VALIDATION_SEED:
        raise ValueError(f"seed {run_seed} puts its demonstrations past the training seed range")
    return first


def collect(
    env: CrowdNavEnv,
    teacher: str,
    steps: int,
    noise: float,
    seed: int,
    progress: Callable[[int], None] | None = None,
) -> Demonstrations:
    """Drive ``steps`` environment steps with ``baseline:<teacher>`` (whole episodes, the last one cut
    short at ``steps``); episode ``i`` resets with ``teacher_seed(seed) + i``."""
    o = env.obs_cfg  # the teacher is built for the env's observation (the planners ignore it)
    spec = f"baseline:{teacher}?k={o.k}&scan_sectors={o.scan_sectors}&perception={env.perception_name}"
    policy = load_policy(spec)
    rng = np.random.default_rng(seed)
    first = teacher_seed(seed)
    size = int(env.observation_space.shape[0])  # type: ignore[index]
    obs_rows = np.zeros((steps, size), np.float32)
    next_rows = np.zeros((steps, size), np.float32)
    executed = np.zeros((steps, 2), np.float32)
    label = np.zeros((steps, 2), np.float32)
    reward = np.zeros(steps, np.float32)
    terminated = np.zeros(steps, bool)
    truncated = np.zeros(steps, bool)
    t0 = time.perf_counter()
    n = episodes = finished = successes = collisions = 0
    while n < steps:
        if episodes >= TEACHER_SEED_STRIDE:
            raise ValueError(f"teacher_steps {steps} needs more than {TEACHER_SEED_STRIDE} episodes")
        obs, _ = env.reset(seed=first + episodes)
        bind_policy(policy, env)
        episodes += 1
        done = False
        while not done and n < steps:
            a = np.asarray(policy.act(obs), np.float32)
            if not np.all(np.isfinite(a)):
                raise ValueError(f"teacher {teacher} gave a non-finite action {a.tolist()}")
            exe = np.clip(a + rng.normal(0.0, noise, 2), -1.0, 1.0).astype(np.float32) if noise > 0 else a
            nxt, r, term, trunc, info = env.step(exe)
            obs_rows[n], next_rows[n], executed[n], label[n] = obs, nxt, exe, a
            reward[n], terminated[n], truncated[n] = r, term, trunc
            n += 1
            obs, done = nxt, term or trunc
            if done:
                finished += 1
                successes += info.get("outcome") == "success"
                collisions += info.get("outcome") == "collision"
            if progress is not None:
                progress(1)
    return Demonstrations(
        obs_rows,
        next_rows,
        executed,
        label,
        reward,
        terminated,
        truncated,
        episodes,
        finished,
        successes,
        collisions,
        time.perf_counter() - t0,
    )


def fill_replay_buffer(model: Any, demos: Demonstrations) -> None:
    """Add the demonstrations (executed actions) to an SB3 off-policy model's replay buffer, ``n_envs``
    transitions per call as the buffer stores them (a remainder that does not fill a row is dropped).
    A time-limit cut is marked so the buffer bootstraps through it, as it does for the learner's own."""
    buffer = model.replay_buffer
    k = int(buffer.n_envs)
    rows = len(demos) // k
    for i in range(rows):
        s = slice(i * k, (i + 1) * k)
        done = demos.terminated[s] | demos.truncated[s]
        infos = [
            {"TimeLimit.truncated": bool(t and not d)}
            for t, d in zip(demos.truncated[s], demos.terminated[s], strict=True)
        ]
        buffer.add(demos.obs[s], demos.next_obs[s], demos.executed[s], demos.reward[s], done, infos)


def _tensors(demos: Demonstrations) -> dict[str, Any]:
    import torch

    return {
        "obs": torch.as_tensor(demos.obs),
        "next_obs": torch.as_tensor(demos.next_obs),
        "executed": torch.as_tensor(demos.executed),
        "label": torch.as_tensor(np.clip(demos.label, -LABEL_LIMIT, LABEL_LIMIT)),
        "reward": torch.as_tensor(demos.reward).unsqueeze(1),
        "terminated": torch.as_tensor(demos.terminated.astype(np.float32)).unsqueeze(1),
    }


def clone(
    model: Any, demos: Demonstrations, steps: int, batch_size: int, lr: float, seed: int
) -> list[float]:
    """Behaviour cloning of the model's actor on the teacher's labels; returns the loss every 100 steps."""
    import torch

    data = _tensors(demos)
    rng = np.random.default_rng(seed)
    actor = model.actor
    optimizer = torch.optim.Adam(actor.parameters(), lr=lr)
    losses: list[float] = []
    for step in range(steps):
        idx = torch.as_tensor(rng.integers(0, len(demos), batch_size))
        loss = torch.nn.functional.mse_loss(actor(data["obs"][idx]), data["label"][idx])
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        if step % 100 == 0 or step == steps - 1:
            losses.append(float(loss.detach()))
    model.actor_target.load_state_dict(actor.state_dict())
    return losses


def warm_critic(model: Any, demos: Demonstrations, steps: int, batch_size: int, seed: int) -> list[float]:
    """TD3's critic regression on the demonstrations with the actor fixed; returns the loss every 100
    steps. Target: ``r + gamma * (1 - terminated) * min_i Q'_i(s', clip(pi'(s') + clip(eps)))``."""
    import torch

    data = _tensors(demos)
    rng = np.random.default_rng(seed + 1)
    generator = torch.Generator().manual_seed(seed)
    critic, target = model.critic, model.critic_target
    losses: list[float] = []
    for step in range(steps):
        idx = torch.as_tensor(rng.integers(0, len(demos), batch_size))
        with torch.no_grad():
            next_obs = data["next_obs"][idx]
            eps = torch.randn(batch_size, 2, generator=generator) * model.target_policy_noise
            eps = eps.clamp(-model.target_noise_clip, model.target_noise_clip)
            next_action = (model.actor_target(next_obs) + eps).clamp(-1.0, 1.0)
            q_next = torch.min(torch.cat(target(next_obs, next_action), dim=1), dim=1, keepdim=True).values
            y = data["reward"][idx] + model.gamma * (1.0 - data["terminated"][idx]) * q_next
        qs = critic(data["obs"][idx], data["executed"][idx])
        loss = sum(torch.nn.functional.mse_loss(q, y) for q in qs)
        critic.optimizer.zero_grad()
        loss.backward()  # type: ignore[union-attr]
        critic.optimizer.step()
        with torch.no_grad():
            for p, p_target in zip(critic.parameters(), target.parameters(), strict=True):
                p_target.mul_(1.0 - model.tau).add_(p, alpha=model.tau)
        if step % 100 == 0 or step == steps - 1:
            losses.append(float(loss.detach()))  # type: ignore[union-attr]
    return losses


class FadingClone:
    """One behaviour-cloning step on the actor per call, at a learning rate falling linearly from ``lr``
    at step 0 to 0 at ``fade_steps`` environment steps (its own Adam optimiser, its own sampling RNG)."""

    def __init__(
        self, model: Any, demos: Demonstrations, lr: float, fade_steps: int, batch_size: int, seed: int
    ) -> None:
        import torch

        self.model, self.lr, self.fade_steps, self.batch_size = model, lr, fade_steps, batch_size
        self.data = _tensors(demos)
        self.n = len(demos)
        self.rng = np.random.default_rng(seed + 2)
        self.optimizer = torch.optim.Adam(model.actor.parameters(), lr=lr)

    def rate(self, timesteps: int) -> float:
        return self.lr * max(0.0, 1.0 - timesteps / self.fade_steps) if self.fade_steps > 0 else 0.0

    def step(self, timesteps: int) -> float | None:
        """One step at the rate for ``timesteps``; returns its loss, or None once faded out."""
        import torch

        rate = self.rate(timesteps)
        if rate <= 0.0:
            return None
        for group in self.optimizer.param_groups:
            group["lr"] = rate
        idx = torch.as_tensor(self.rng.integers(0, self.n, self.batch_size))
        loss = torch.nn.functional.mse_loss(self.model.actor(self.data["obs"][idx]), self.data["label"][idx])
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        return float(loss.detach())
