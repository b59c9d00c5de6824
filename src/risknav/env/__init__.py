"""The Gymnasium environment, its observation builder and reward."""

from risknav.env.crowd_nav_env import CrowdNavEnv
from risknav.env.registration import ENV_ID

__all__ = ["ENV_ID", "CrowdNavEnv"]
