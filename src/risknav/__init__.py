"""risknav: risk-aware mapless crowd navigation (Anas, Ong, Malik), fast and reproducible.

Importing the package registers the Gymnasium environment ids (``risknav/CrowdNav-v0``).
"""

from __future__ import annotations

__version__ = "0.1.0"

from risknav.env.registration import register_envs as _register_envs

_register_envs()

__all__ = ["__version__"]
