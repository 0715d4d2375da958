"""Baseline policies of ``autoski/Slalom-v0`` and a scorer.

- ``ExpertPolicy``: the stack's own perception and planner (``autoski.autonomy.Guidance``: what ``autoski run``
  drives with) as a policy for the ``curvature`` action. It sees every
  control tick's step result through the environment's tick listener and steps the planner on each, as the stack
  does; its action is the planner's curvature command at the decision. At ``decision_hz`` = ``sim.control_hz``
  (100 Hz) the episode is the one ``autoski run`` skis on the same course and seed; at 10 Hz each command is held
  for 10 control ticks (the planner keeps running between decisions, its commands in between unused).
- ``RandomPolicy``: uniform actions in the action space from its own seeded generator (``gymnasium.utils.seeding``).
- ``evaluate``: a policy's scores over seeds (return, gates, status).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np
from gymnasium.utils import seeding
from numpy.typing import NDArray

from autoski.autonomy import Guidance, reads_camera
from autoski.config import Config
from autoski.gym.env import SlalomEnv
from sim.course import Course
from sim.messages import StepResult

Policy = Callable[[dict[str, NDArray[Any]]], NDArray[np.float64]]


def base_env(env: gymnasium.Env[Any, Any]) -> SlalomEnv:
    inner = env.unwrapped
    if not isinstance(inner, SlalomEnv):
        raise TypeError(f"not an autoski/Slalom-v0 environment: {type(inner).__name__}")
    return inner


class ExpertPolicy:
    """The stack's planner as the policy of the ``curvature`` action (attach it before the first ``reset``)."""

    def __init__(self, env: gymnasium.Env[Any, Any]) -> None:
        inner = base_env(env)
        if inner.options.action != "curvature":
            raise ValueError(f"the expert gives the curvature action, not {inner.options.action!r}")
        self._low, self._high = inner.action_box.low, inner.action_box.high
        self._guidance = Guidance()
        self.kappa_cmd_1pm = 0.0
        inner.add_tick_listener(self)

    def needs_camera(self, config: Config) -> bool:
        return reads_camera(config)

    def reset(self, course: Course, config: Config, seed: int) -> None:
        self._guidance.reset(course, config, seed)
        self.kappa_cmd_1pm = 0.0

    def observe(self, result: StepResult) -> None:
        self.kappa_cmd_1pm = self._guidance.step(result)[0].kappa_cmd_1pm

    def __call__(self, observation: dict[str, NDArray[Any]]) -> NDArray[np.float64]:
        return np.asarray(np.clip(np.array([self.kappa_cmd_1pm]), self._low, self._high), dtype=np.float64)

    def summary(self) -> dict[str, Any]:
        """Its perception's numbers (the metrics' ``perception`` entry)."""
        return self._guidance.perception.summary()


class RandomPolicy:
    """Uniform random actions in ``action_space``, drawn from a generator seeded with ``seed``."""

    def __init__(self, action_space: gymnasium.Space[Any], seed: int | None = None) -> None:
        if not isinstance(action_space, gymnasium.spaces.Box):
            raise TypeError(f"a Box action space, not {type(action_space).__name__}")
        self.action_space = action_space
        self.np_random, _ = seeding.np_random(seed)

    def __call__(self, observation: dict[str, NDArray[Any]]) -> NDArray[np.float64]:
        space = self.action_space
        return np.asarray(self.np_random.uniform(space.low, space.high), dtype=np.float64)


@dataclass(frozen=True)
class Score:
    """One episode's score."""

    seed: int
    episode_return: float
    gates_passed: int
    gates_total: int
    status: str
    steps: int
    sim_time_s: float


def run_policy(env: gymnasium.Env[Any, Any], policy: Policy, seed: int,
               options: dict[str, Any] | None = None) -> tuple[Score, dict[str, Any]]:
    """One episode of ``policy`` from ``reset(seed=seed)``; its score and its metrics."""
    obs, info = env.reset(seed=seed, options=options)
    total, steps = 0.0, 0
    while True:
        obs, r, terminated, truncated, info = env.step(policy(obs))
        total += float(r)
        steps += 1
        if terminated or truncated:
            break
    m = info["metrics"]
    return Score(seed, total, m["gates_passed"], m["gates_total"], m["status"], steps, m["sim_time_s"]), m


def evaluate(env: gymnasium.Env[Any, Any], policy: Policy, seeds: Iterable[int]) -> list[Score]:
    """``policy``'s score on the episode of each seed."""
    return [run_policy(env, policy, s)[0] for s in seeds]
