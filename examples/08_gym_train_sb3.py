"""08: train a policy for autoski/Slalom-v0 with Stable-Baselines3's PPO (the optional extra ``sb3``:
``pip install -e '.[sb3]'``; not part of ``make test``).

The curvature action (rescaled to [-1, 1] for the Gaussian policy), the ``state`` observation flattened to one
vector, 10 Hz decisions, generated easy courses of ``GATES`` gates (a new course each episode, drawn from the
environment's seeded generator), two environments in worker processes. After ``STEPS`` environment steps the
deterministic policy is scored on the held-out courses of seeds 1000-1004 beside the random policy, and the
time the training took is printed. docs/gym.md gives the result on this machine.

    python examples/08_gym_train_sb3.py [STEPS [GATES [MODEL_FILE]]]
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium.wrappers import FlattenObservation, RescaleAction
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv

import autoski.gym
from autoski.gym.policies import RandomPolicy, Score, run_policy

EVAL_SEEDS = range(1000, 1005)


def make_env(gates: int) -> gymnasium.Env[Any, Any]:
    env = gymnasium.make(autoski.gym.ENV_ID, gates=gates)
    return RescaleAction(FlattenObservation(env), np.float64(-1.0), np.float64(1.0))


def summary(name: str, scores: list[Score]) -> str:
    passed = sum(s.gates_passed for s in scores)
    total = sum(s.gates_total for s in scores)
    finished = sum(s.status == "finished" for s in scores)
    return (f"{name}: return {statistics.mean(s.episode_return for s in scores):.2f}, gates {passed}/{total} "
            f"({100.0 * passed / total:.1f} %), {finished}/{len(scores)} finished")


def main(steps: int = 50_000, gates: int = 4, model_file: Path | None = None) -> None:
    torch.set_num_threads(1)  # a small MLP: the two cores go to the two environments
    venv = make_vec_env(make_env, n_envs=2, seed=0, vec_env_cls=SubprocVecEnv, env_kwargs={"gates": gates})
    model = PPO("MlpPolicy", venv, n_steps=512, batch_size=128, learning_rate=3e-4, gamma=0.99, seed=0, verbose=0,
                device="cpu")
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    train_s = time.perf_counter() - t0
    venv.close()
    if model_file is not None:
        model.save(model_file)
    print(f"PPO, {steps} steps on {gates}-gate courses: {train_s:.0f} s ({steps / train_s:.0f} steps/s)")
    env = make_env(gates)

    def trained(obs: Any) -> np.ndarray[Any, Any]:
        action, _ = model.predict(obs, deterministic=True)
        return np.asarray(action)

    print(summary("trained", [run_policy(env, trained, s)[0] for s in EVAL_SEEDS]))
    print(summary("random", [run_policy(env, RandomPolicy(env.action_space, seed=s), s)[0] for s in EVAL_SEEDS]))
    env.close()


if __name__ == "__main__":
    args = sys.argv[1:]
    main(int(args[0]) if args else 50_000, int(args[1]) if len(args) > 1 else 4,
         Path(args[2]) if len(args) > 2 else None)
