"""Registration of ``autoski/Slalom-v0`` with Gymnasium: ``register_envs`` is the callable the package's
``gymnasium.envs`` entry point names (pyproject.toml) and ``import autoski.gym`` calls; calling it again changes
nothing. The environment is built lazily (the entry point is a string): registering imports neither pybullet
nor the stack."""

from __future__ import annotations

import gymnasium

ENV_ID = "autoski/Slalom-v0"


def register_envs() -> None:
    """Register ``autoski/Slalom-v0`` (``autoski.gym.env:SlalomEnv``) unless it is registered."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="autoski.gym.env:SlalomEnv", disable_env_checker=False)
