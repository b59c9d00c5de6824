"""Where TD3 training time goes (issue 4): environment steps vs gradient updates.

Measures, in one process on this machine: the vectorised environment step (4 envs, scan perception,
36 sectors), SB3's action selection, and one TD3 gradient step (batch 256, 256-256 networks) with plain
and fused Adam and 1 or 2 torch threads. Writes benchmarks/results/train_cost.json; the ratio of the
update to the environment step is what decides the update-to-data setting in configs/k1.toml.
"""

from __future__ import annotations

import json
import time

import numpy as np
import torch
from stable_baselines3 import TD3
from stable_baselines3.common.vec_env import DummyVecEnv

from risknav.env import CrowdNavEnv


def make() -> CrowdNavEnv:
    return CrowdNavEnv(scenario="train", perception="lidar", scan_sectors=36)


def timed(fn, repeats: int) -> float:  # type: ignore[no-untyped-def]
    fn()
    t0 = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - t0) / repeats


def main() -> None:
    out: dict[str, object] = {}
    venv = DummyVecEnv([make] * 4)
    venv.seed(0)
    venv.reset()
    actions = np.zeros((4, 2), np.float32)
    out["vec_env_step_4_envs_ms"] = 1e3 * timed(lambda: venv.step(actions), 500)
    for fused in (False, True):
        for threads in (1, 2):
            torch.set_num_threads(threads)
            model = TD3(
                "MlpPolicy",
                venv,
                batch_size=256,
                learning_starts=0,
                device="cpu",
                seed=0,
                policy_kwargs={"net_arch": [256, 256], "optimizer_kwargs": {"fused": fused}},
            )
            model.learn(total_timesteps=600)  # fills the buffer; compiles nothing
            key = f"gradient_step_ms_fused{int(fused)}_threads{threads}"
            out[key] = 1e3 * timed(lambda m=model: m.train(gradient_steps=1, batch_size=256), 200)
            obs = venv.reset()
            out[f"predict_4_envs_ms_threads{threads}"] = 1e3 * timed(
                lambda m=model, o=obs: m.predict(o, deterministic=False), 500
            )
    step = float(out["vec_env_step_4_envs_ms"])  # type: ignore[arg-type]
    grad = float(out["gradient_step_ms_fused1_threads1"])  # type: ignore[arg-type]
    out["update_over_env_step"] = grad / step
    out["transitions_per_s_one_update_per_vec_step"] = 4 / ((grad + step) / 1e3)
    out["transitions_per_s_one_update_per_transition"] = 4 / ((4 * grad + step) / 1e3)
    with open("benchmarks/results/train_cost.json", "w") as f:
        json.dump(out, f, indent=1)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
