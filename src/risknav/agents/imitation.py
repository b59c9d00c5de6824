"""Warm-starting TD3 from a teacher: demonstrations, DAgger, a critic warm-up, a held then guided actor.

A run with ``teacher = "range-mpc"`` (any ``baseline:`` name) starts with a teacher's phase, before TD3's
first step, in the run's own training mix and through the robot's own observation (scan perception,
SPEC 6):

1. **Demonstrations.** The teacher drives ``teacher_steps`` environment steps, with Gaussian noise of
   ``teacher_noise`` on the executed action (the label is its clean action), so the data also show how
   it recovers after a push off its path.
2. **Behaviour cloning**: ``teacher_bc_steps`` Adam steps of mean squared error between the actor's
   action and the teacher's (labels clipped to ``LABEL_LIMIT`` so ``tanh`` is not driven into saturation
   by full-speed commands).
3. **DAgger** (Ross, Gordon and Bagnell, 2011), ``teacher_rounds`` times: the cloned actor drives
   ``teacher_round_steps`` steps (with the same noise) while the teacher labels every state it reaches;
   the labelled states join the data set and the actor is cloned again on all of it. A cloned actor
   only ever sees the teacher's states; DAgger shows it the states its own mistakes lead to.
4. **Critic warm-up**: ``teacher_critic_steps`` steps of TD3's critic regression (clipped double-Q target
   with target-policy smoothing, soft target updates) on the data set with the actor fixed.
5. All these transitions join the replay buffer with their executed actions. TD3 then runs as
   :func:`guided_td3_class`: for its first ``teacher_hold_steps`` environment steps the actor is held
   (only the critic learns, on the actor's own exploration), so the first actor updates follow a
   critic that has learned the value of what the actor does; after that the actor's loss is TD3's
   ``-Q`` normalised by its mean magnitude (as in TD3+BC, Fujimoto and Gu, 2021) plus ``w(t)`` times the
   cloning error on a batch of the teacher's labels, with ``w`` falling linearly from
   ``teacher_bc_weight`` at step 0 to 0 at ``teacher_fade_steps``.

The teacher plans on the true world (``range-mpc`` sees only the obstacles within the laser's 0.6 m, with
their true velocities, and the walls); the student sees only its observation, so it can learn from the
teacher what to do with what it sees, not what the teacher knows. Episodes use seeds from
``TEACHER_SEED`` (training range, below ``VALIDATION_SEED``); the data set is saved in the run folder
(``demonstrations.npz``) so a resumed run keeps its guide. Design and results: docs/design.md
("Teachers", "A fourteenth recipe: a teacher").
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from risknav.agents.policy import Policy, bind_policy, check_observation_size, load_policy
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

    @classmethod
    def concat(cls, parts: list[Demonstrations]) -> Demonstrations:
        """One data set of several collections (rows in order; counts and wall-clock summed)."""
        arrays: dict[str, Any] = {
            f.name: np.concatenate([getattr(d, f.name) for d in parts])
            for f in fields(cls)
            if isinstance(getattr(parts[0], f.name), np.ndarray)
        }
        counts: dict[str, Any] = {
            name: sum(getattr(d, name) for d in parts)
            for name in ("episodes", "finished", "successes", "collisions", "wall_s")
        }
        return cls(**arrays, **counts)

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
    teacher: str | Policy,
    steps: int,
    noise: float,
    seed: int,
    progress: Callable[[int], None] | None = None,
    driver: Callable[[NDArray[np.float32]], NDArray[np.float32]] | None = None,
    first_episode: int = 0,
) -> Demonstrations:
    """Drive ``steps`` environment steps (whole episodes, the last one cut short at ``steps``) and label
    each state with ``baseline:<teacher>``'s action (or, given a policy rather than a name, that policy's:
    a fine-tuning run's ``teacher = "init"``). The teacher drives, or ``driver`` (the student, for
    DAgger) does; either way ``noise`` is added to the executed action. Episode ``i`` resets with
    ``teacher_seed(seed) + first_episode + i``; ``rng`` of the noise is seeded with both."""
    if isinstance(teacher, str):
        o = env.obs_cfg  # the teacher is built for the env's observation (the planners ignore it)
        spec = f"baseline:{teacher}?k={o.k}&scan_sectors={o.scan_sectors}&perception={env.perception_name}"
        policy = load_policy(spec)
    else:
        policy = teacher
        check_observation_size(policy, int(env.observation_space.shape[0]))  # type: ignore[index]
    who = policy.name
    rng = np.random.default_rng((seed, first_episode))
    first = teacher_seed(seed) + first_episode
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
        if first_episode + episodes >= TEACHER_SEED_STRIDE:
            raise ValueError(f"the teacher's phase needs more than {TEACHER_SEED_STRIDE} episodes")
        obs, _ = env.reset(seed=first + episodes)
        bind_policy(policy, env)
        episodes += 1
        done = False
        while not done and n < steps:
            a = np.asarray(policy.act(obs), np.float32)
            if not np.all(np.isfinite(a)):
                raise ValueError(f"teacher {who} gave a non-finite action {a.tolist()}")
            drive = a if driver is None else np.asarray(driver(obs), np.float32)
            exe = (
                np.clip(drive + rng.normal(0.0, noise, 2), -1.0, 1.0).astype(np.float32)
                if noise > 0
                else drive
            )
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


def critic_step(
    model: Any, obs: Any, actions: Any, rewards: Any, not_done: Any, next_obs: Any, eps: Any
) -> float:
    """One step of TD3's critic regression on a batch (``eps``: the target-policy noise, before its clip);
    returns the loss. Target: ``r + gamma * not_done * min_i Q'_i(s', clip(pi'(s') + clip(eps)))``."""
    import torch

    with torch.no_grad():
        eps = eps.clamp(-model.target_noise_clip, model.target_noise_clip)
        next_action = (model.actor_target(next_obs) + eps).clamp(-1.0, 1.0)
        q_next = torch.min(torch.cat(model.critic_target(next_obs, next_action), dim=1), dim=1, keepdim=True)
        y = rewards + model.gamma * not_done * q_next.values
    loss = sum(torch.nn.functional.mse_loss(q, y) for q in model.critic(obs, actions))
    model.critic.optimizer.zero_grad()
    loss.backward()  # type: ignore[union-attr]
    model.critic.optimizer.step()
    return float(loss.detach())  # type: ignore[union-attr]


def warm_critic(model: Any, demos: Demonstrations, steps: int, batch_size: int, seed: int) -> list[float]:
    """:func:`critic_step` on the demonstrations with the actor fixed, the target critics following by
    ``tau`` each step; returns the loss every 100 steps."""
    import torch
    from stable_baselines3.common.utils import polyak_update

    data = _tensors(demos)
    rng = np.random.default_rng(seed + 1)
    generator = torch.Generator().manual_seed(seed)
    losses: list[float] = []
    for step in range(steps):
        idx = torch.as_tensor(rng.integers(0, len(demos), batch_size))
        eps = torch.randn(batch_size, 2, generator=generator) * model.target_policy_noise
        loss = critic_step(
            model,
            data["obs"][idx],
            data["executed"][idx],
            data["reward"][idx],
            1.0 - data["terminated"][idx],
            data["next_obs"][idx],
            eps,
        )
        polyak_update(model.critic.parameters(), model.critic_target.parameters(), model.tau)
        if step % 100 == 0 or step == steps - 1:
            losses.append(loss)
    return losses


class Guide:
    """What a guided TD3 run holds on to: the teacher's labels and the schedule of their weight."""

    def __init__(
        self, demos: Demonstrations, hold_steps: int, bc_weight: float, fade_steps: int, seed: int
    ) -> None:
        self.data = _tensors(demos)
        self.n = len(demos)
        self.hold_steps, self.bc_weight, self.fade_steps = hold_steps, bc_weight, fade_steps
        self.rng = np.random.default_rng(seed + 2)

    def holding(self, timesteps: int) -> bool:
        """True while the actor is held (only the critic learns)."""
        return timesteps < self.hold_steps

    def weight(self, timesteps: int) -> float:
        """The cloning term's weight: ``bc_weight`` at step 0, falling linearly to 0 at ``fade_steps``."""
        if self.fade_steps <= 0:
            return 0.0
        return self.bc_weight * max(0.0, 1.0 - timesteps / self.fade_steps)

    def clone_loss(self, actor: Any, batch_size: int) -> Any:
        """The actor's mean squared error to the teacher's labels on a random batch of the data set."""
        import torch

        idx = torch.as_tensor(self.rng.integers(0, self.n, batch_size))
        return torch.nn.functional.mse_loss(actor(self.data["obs"][idx]), self.data["label"][idx])


def guided_td3_class() -> type:
    """Stable-Baselines3's TD3 with the teacher's guide in its update (``model.guide``; None: plain TD3).

    The update is TD3's (Fujimoto et al., 2018): each gradient step is a :func:`critic_step`, regressing
    both critics on ``r + gamma * (1 - done) * min_i Q'_i(s', clip(pi'(s') + clip(eps)))``; every
    ``policy_delay`` steps the target critics move by ``tau`` and, unless the guide holds the actor, the
    actor descends
    ``-Q_1(s, pi(s)) / mean|Q_1| + w(t) * |pi(s_T) - a_T|^2`` (``s_T, a_T``: the teacher's labels) and its
    target moves by ``tau``."""
    import torch
    from stable_baselines3 import TD3
    from stable_baselines3.common.utils import polyak_update

    class GuidedTD3(TD3):  # type: ignore[misc]
        guide: Guide | None = None

        def _excluded_save_params(self) -> list[str]:
            # the guide is rebuilt from demonstrations.npz on resume, not pickled into every checkpoint
            return [*super()._excluded_save_params(), "guide"]

        def train(self, gradient_steps: int, batch_size: int = 100) -> None:
            guide = self.guide
            if guide is None:
                super().train(gradient_steps, batch_size)
                return
            self.policy.set_training_mode(True)
            self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])
            critic_losses, actor_losses, clone_losses = [], [], []
            for _ in range(gradient_steps):
                self._n_updates += 1
                assert self.replay_buffer is not None
                data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
                eps = torch.randn_like(data.actions) * self.target_policy_noise
                critic_losses.append(
                    critic_step(
                        self,
                        data.observations,
                        data.actions,
                        data.rewards,
                        1.0 - data.dones,
                        data.next_observations,
                        eps,
                    )
                )
                if self._n_updates % self.policy_delay != 0:
                    continue
                if not guide.holding(self.num_timesteps):
                    q = self.critic.q1_forward(data.observations, self.actor(data.observations))
                    actor_loss = -q.mean() / q.abs().mean().detach().clamp_min(1e-6)
                    w = guide.weight(self.num_timesteps)
                    if w > 0.0:
                        clone_loss = guide.clone_loss(self.actor, batch_size)
                        actor_loss = actor_loss + w * clone_loss
                        clone_losses.append(float(clone_loss.detach()))
                    self.actor.optimizer.zero_grad()
                    actor_loss.backward()
                    self.actor.optimizer.step()
                    actor_losses.append(float(actor_loss.detach()))
                    polyak_update(self.actor.parameters(), self.actor_target.parameters(), self.tau)
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
            self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
            self.logger.record("train/critic_loss", float(np.mean(critic_losses)))
            if actor_losses:
                self.logger.record("train/actor_loss", float(np.mean(actor_losses)))
            if clone_losses:
                self.logger.record("teacher/clone_loss", float(np.mean(clone_losses)))
            self.logger.record("teacher/holding", float(guide.holding(self.num_timesteps)))

    return GuidedTD3
