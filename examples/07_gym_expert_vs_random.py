"""07: the Gymnasium environment autoski/Slalom-v0 with its two baselines (autoski.gym.policies).

Makes the environment through Gymnasium's registry (``gymnasium.make("autoski.gym:autoski/Slalom-v0")``: the
module part registers it), then skis the courses of seeds 0..N-1 with the stack's planner as the policy of the
curvature action (the expert) and with uniform random curvatures, at the default 10 Hz decision rate with the
``state`` observation, and prints each policy's mean return, gates and how the episodes ended. The scores of
docs/gym.md are ``07_gym_expert_vs_random.py 20``.

    .venv/bin/python examples/07_gym_expert_vs_random.py [N_SEEDS [GATES]]
"""

from __future__ import annotations

import statistics
import sys
from collections import Counter
from typing import Any

import gymnasium

from autoski.gym.policies import ExpertPolicy, Policy, RandomPolicy, Score, evaluate


def report(name: str, scores: list[Score]) -> None:
    returns = [s.episode_return for s in scores]
    passed = sum(s.gates_passed for s in scores)
    total = sum(s.gates_total for s in scores)
    ends = ", ".join(f"{n} {status}" for status, n in sorted(Counter(s.status for s in scores).items()))
    spread = statistics.stdev(returns) if len(returns) > 1 else 0.0
    print(f"{name}: return {statistics.mean(returns):.2f} +- {spread:.2f}, gates {passed}/{total} "
          f"({100.0 * passed / total:.1f} %), {ends}")


def main(seeds: int = 3, gates: int = 8) -> None:
    runs: dict[str, tuple[gymnasium.Env[Any, Any], Policy]] = {}
    expert_env = gymnasium.make("autoski.gym:autoski/Slalom-v0", gates=gates)
    runs["expert"] = (expert_env, ExpertPolicy(expert_env))
    random_env = gymnasium.make("autoski.gym:autoski/Slalom-v0", gates=gates)
    runs["random"] = (random_env, RandomPolicy(random_env.unwrapped.action_space, seed=0))
    print(f"autoski/Slalom-v0: curvature action, state observation, 10 Hz, seeds 0-{seeds - 1}, {gates} gates")
    for name, (env, policy) in runs.items():
        report(name, evaluate(env, policy, range(seeds)))
        env.close()


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3, int(sys.argv[2]) if len(sys.argv) > 2 else 8)
