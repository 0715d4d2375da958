"""The Gymnasium environment of the slalom, ``autoski/Slalom-v0`` (``autoski.gym.env.SlalomEnv``), its options
(``options``), observations (``observation``), reward (``reward``), the baseline policies (``policies``: the stack's
planner as the expert, a random policy) and its registration (``registration``; importing this package
registers it). docs/gym.md describes the spaces, the reward and the baselines' scores."""

from __future__ import annotations

from autoski.gym.registration import ENV_ID, register_envs

register_envs()

__all__ = ["ENV_ID", "register_envs"]
