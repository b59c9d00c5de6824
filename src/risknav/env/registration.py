"""Gymnasium registration of the risknav environment ids."""

from __future__ import annotations

ENV_ID = "risknav/CrowdNav-v0"


def register_envs() -> None:
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="risknav.env.crowd_nav_env:CrowdNavEnv")
