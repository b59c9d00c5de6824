"""TD3 wiring (Stable-Baselines3) and the compact, torch-free policy file.

A trained actor is exported as a ``.npz`` holding its layer weights and a JSON header (observation
settings, network shape, training provenance). Evaluating such a file needs numpy only: the forward pass
(Linear-ReLU ... Linear-tanh, SB3's TD3 actor) is reproduced exactly, so shipped policies load in
milliseconds on any CPU and evaluation never pays for importing torch.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from risknav.agents.policy import ObservationSpec
from risknav.config import ConfigError, ObservationConfig

FORMAT = "risknav-policy-v1"


GOAL_HORIZON_KEY = "goal_horizon_m"
"""A policy header's optional goal horizon: the actor reads a goal further than this many metres as if it
were this far, on the same bearing (docs/design.md, "A goal further than the rooms it learned in")."""


def goal_horizon(meta: dict[str, Any], where: str) -> float | None:
    """A header's goal horizon in metres (None: absent); anything but a positive finite number is a
    one-line :class:`ConfigError` naming ``where``."""
    value = meta.get(GOAL_HORIZON_KEY)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < float("inf"):
        raise ConfigError(f"{where}: {GOAL_HORIZON_KEY} must be a positive number of metres, got {value!r}")
    return float(value)


class MlpPolicy:
    """A deterministic actor ``a = tanh(W_n relu(... relu(W_0 o + b_0)))`` in numpy.

    With ``goal_horizon_m`` in ``meta`` the goal distance slot of the observation (``o_g``'s first entry,
    the distance over ``ObservationConfig.goal_distance_scale_m``) is capped at that distance before the
    first layer: a goal 9 m away is read as one 3 m away on the same bearing, a carrot the actor learned
    to drive to. Nothing else of the observation changes, and nearer goals are read as they are."""

    def __init__(
        self,
        weights: list[tuple[NDArray[np.float32], NDArray[np.float32]]],
        observation: ObservationSpec,
        name: str,
        meta: dict[str, Any],
    ) -> None:
        self.weights = weights
        self.observation = observation
        self.name = name
        self.meta = meta
        self.observation_size: int | None = int(weights[0][0].shape[1])
        horizon = goal_horizon(meta, name)
        self._goal_cap: float | None = None
        if horizon is not None:
            self._goal_cap = horizon / ObservationConfig().goal_distance_scale_m

    def act(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        x = np.asarray(obs, dtype=np.float32)
        slot = self.observation.scan_sectors  # o_l fills the first scan_sectors entries, then o_g
        if self._goal_cap is not None and x[slot] > self._goal_cap:
            x = x.copy()
            x[slot] = self._goal_cap
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(self.weights):
            x = w @ x + b
            x = np.tanh(x) if i == last else np.maximum(x, 0.0)
        return x.astype(np.float32)


def save_policy_file(
    path: str | Path,
    weights: list[tuple[NDArray[Any], NDArray[Any]]],
    observation: ObservationSpec,
    meta: dict[str, Any],
) -> Path:
    p = Path(path)
    header = {"format": FORMAT, "observation": observation.__dict__, **meta}
    arrays: dict[str, Any] = {"header": np.array(json.dumps(header))}
    for i, (w, b) in enumerate(weights):
        arrays[f"w{i}"] = np.asarray(w, np.float32)
        arrays[f"b{i}"] = np.asarray(b, np.float32)
    tmp = p.with_name(p.name + ".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    tmp.replace(p)
    return p


def _read(path: Path) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
    """A policy file's JSON header and its arrays (the layers)."""
    with np.load(path, allow_pickle=False) as data:
        return json.loads(str(data["header"])), {k: data[k] for k in data.files if k != "header"}


def load_policy_file(path: str | Path, name: str | None = None) -> MlpPolicy:
    """Load a ``.npz`` policy file; a malformed file is a one-line :class:`ConfigError`."""
    p = Path(path)
    try:
        header, arrays = _read(p)
        n = sum(1 for k in arrays if k.startswith("w"))
        weights = [(arrays[f"w{i}"], arrays[f"b{i}"]) for i in range(n)]
    except (OSError, KeyError, ValueError) as exc:
        raise ConfigError(f"{p}: not a risknav policy file ({exc})") from None
    if header.get("format") != FORMAT or not weights:
        raise ConfigError(f"{p}: not a risknav policy file (format {header.get('format')!r})")
    for i in range(1, len(weights)):
        if weights[i][0].shape[1] != weights[i - 1][0].shape[0]:
            raise ConfigError(f"{p}: layer {i} shape {weights[i][0].shape} does not follow layer {i - 1}")
    if weights[-1][0].shape[0] != 2:
        raise ConfigError(f"{p}: the policy outputs {weights[-1][0].shape[0]} actions, expected 2")
    try:
        obs = ObservationSpec(**header["observation"])
    except (KeyError, TypeError) as exc:
        raise ConfigError(f"{p}: bad observation header ({exc})") from None
    return MlpPolicy(weights, obs, name or str(p), header)


def weights_digest(path: str | Path) -> str:
    """SHA-256 of a policy file's layers alone (names, shapes, dtypes and bytes, in order): the same
    network whatever its header says, so a file re-saved with more provenance keeps its digest."""
    _, arrays = _read(Path(path))
    h = hashlib.sha256()
    for key in sorted(arrays):
        a = np.ascontiguousarray(arrays[key])
        h.update(f"{key}:{a.dtype.str}:{a.shape};".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def with_header(source: str | Path, target: str | Path, extra: dict[str, Any]) -> Path:
    """Copy a policy file to ``target`` with ``extra`` merged into its header (the layers unchanged)."""
    header, arrays = _read(Path(source))
    out = Path(target)
    tmp = out.with_name(out.name + ".tmp.npz")
    arrays_out: dict[str, Any] = {"header": np.array(json.dumps({**header, **extra})), **arrays}
    np.savez_compressed(tmp, **arrays_out)
    tmp.replace(out)
    return out


def actor_weights(model: Any) -> list[tuple[NDArray[np.float32], NDArray[np.float32]]]:
    """The actor's Linear layers of an SB3 TD3 model, in order, as numpy arrays."""
    import torch

    layers = [m for m in model.policy.actor.mu if isinstance(m, torch.nn.Linear)]
    return [(m.weight.detach().cpu().numpy().copy(), m.bias.detach().cpu().numpy().copy()) for m in layers]


def set_actor_weights(model: Any, weights: list[tuple[NDArray[Any], NDArray[Any]]]) -> None:
    """Copy layers (as :func:`actor_weights` gives them) into an SB3 TD3 model's actor and its target."""
    import torch

    for net in (model.policy.actor, model.policy.actor_target):
        layers = [m for m in net.mu if isinstance(m, torch.nn.Linear)]
        if len(layers) != len(weights):
            raise ValueError(f"{len(weights)} layers for an actor of {len(layers)}")
        with torch.no_grad():
            for m, (w, b) in zip(layers, weights, strict=True):
                if tuple(m.weight.shape) != tuple(np.shape(w)) or tuple(m.bias.shape) != tuple(np.shape(b)):
                    raise ValueError(
                        f"layer shape {np.shape(w)} for an actor layer of {tuple(m.weight.shape)}"
                    )
                m.weight.copy_(torch.as_tensor(np.asarray(w, np.float32)))
                m.bias.copy_(torch.as_tensor(np.asarray(b, np.float32)))


def load_td3_policy(path: Path, name: str) -> MlpPolicy:
    """A policy from a ``.npz`` policy file, or the actor of a full SB3 ``.zip`` written by training."""
    if path.suffix == ".npz":
        return load_policy_file(path, name)
    meta_path = path.with_name("policy_meta.json")
    try:
        from stable_baselines3 import TD3

        model = TD3.load(str(path), device="cpu")
    except (OSError, ValueError, KeyError, RuntimeError) as exc:
        raise ConfigError(f"{path}: cannot load as a TD3 model ({exc})") from None
    obs = ObservationSpec()
    if meta_path.is_file():
        obs = ObservationSpec(**json.loads(meta_path.read_text())["observation"])
    return MlpPolicy(actor_weights(model), obs, name, {"source": str(path)})
