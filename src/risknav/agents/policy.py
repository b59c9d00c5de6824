"""Policies as the evaluator sees them, and loading one from a spec string.

A spec is a saved policy path (a ``.npz`` policy file or a run folder written by ``risknav train``, or
an SB3 ``.zip`` checkpoint), ``pretrained:NAME`` (a policy
shipped in ``risknav/agents/pretrained/``) or ``baseline:NAME`` (a hand-written controller), and any of
these behind the scan-only safety filter as ``shield:SPEC`` (``risknav.agents.shield``). Every policy
says which observation it expects, so the evaluator builds a matching environment.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from risknav.config import ConfigError

PRETRAINED_DIR = Path(__file__).with_name("pretrained")


@dataclass(frozen=True)
class ObservationSpec:
    """The observation settings a policy was trained with (environment keyword arguments)."""

    k: int = 1
    cp: str = "full"
    scan_sectors: int = 360
    perception: str = "lidar"

    def env_kwargs(self) -> dict[str, object]:
        return {"k": self.k, "cp": self.cp, "scan_sectors": self.scan_sectors, "perception": self.perception}


class Policy(Protocol):
    """What the evaluator runs. A policy may also define ``bind(env)``: whoever runs an episode calls it
    (through :func:`bind_policy`) right after ``env.reset(...)``, so a privileged planner can read the
    true world (``baseline:oracle-mpc``); ordinary policies have no ``bind``."""

    name: str
    observation: ObservationSpec
    observation_size: int | None  # None: adapts to any size

    def act(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        """A deterministic action in ``[-1, 1]^2`` for one observation."""
        ...


def bind_policy(policy: Policy, env: object) -> None:
    """Call ``policy.bind(env)`` if the policy has that optional hook (after every ``env.reset``)."""
    bind = getattr(policy, "bind", None)
    if bind is not None:
        bind(env)


def pretrained_names() -> list[str]:
    return sorted(p.stem for p in PRETRAINED_DIR.glob("*.npz"))


def load_policy(spec: str) -> Policy:
    """Resolve ``spec`` to a policy; unknown names and missing files raise :class:`ConfigError`."""
    if spec.startswith(("shield:", "shield?")):
        from risknav.agents.shield import ShieldConfig, ShieldedPolicy

        head, _, inner = spec.partition(":")
        if not inner or inner.startswith(("shield:", "shield?")):
            raise ConfigError(f"'{spec}': shield: takes one policy spec (shield:pretrained:k1, say)")
        config = ShieldConfig.from_query(head.partition("?")[2], spec)
        policy = load_policy(inner)
        if isinstance(policy, ShieldedPolicy):
            raise ConfigError(f"'{spec}': {inner} already drives behind its own shield (its file says so)")
        return ShieldedPolicy(policy, config, name=spec)
    if spec.startswith("baseline:"):
        from risknav.agents.baselines import make_baseline

        return make_baseline(spec.split(":", 1)[1])
    if spec.startswith("pretrained:"):
        name = spec.split(":", 1)[1]
        path = PRETRAINED_DIR / f"{name}.npz"
        if not path.is_file():
            raise ConfigError(
                f"unknown pretrained policy '{name}' (shipped: {', '.join(pretrained_names())})"
            )
        spec_path = path
    else:
        spec_path = Path(spec)
        if spec_path.is_dir():
            spec_path = spec_path / "policy.npz"
        if not spec_path.is_file():
            raise ConfigError(f"policy file not found: {spec}")
    from risknav.agents.td3 import load_td3_policy

    policy = load_td3_policy(spec_path, name=spec)
    shield = policy.meta.get("shield")
    if shield is not None:  # a policy shipped with its safety filter (pretrained:crowd): always behind it
        from risknav.agents.shield import ShieldConfig, ShieldedPolicy

        try:
            config = ShieldConfig.from_record(shield)
        except (TypeError, AttributeError) as exc:
            raise ConfigError(f"{spec}: bad shield header ({exc})") from None
        return ShieldedPolicy(policy, config, name=spec)
    return policy


def check_observation_size(policy: Policy, size: int) -> None:
    """One-line error when a policy's input does not match the environment's observation."""
    if policy.observation_size is not None and policy.observation_size != size:
        raise ConfigError(
            f"policy {policy.name} expects observations of size {policy.observation_size}, but the "
            f"environment gives {size} (k={policy.observation.k}, scan_sectors="
            f"{policy.observation.scan_sectors}); evaluate with the settings it was trained with"
        )
