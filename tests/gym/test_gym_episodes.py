"""Episodes through the Gymnasium environment: the same seed gives the same episode, two environments step in
worker processes (``gymnasium.make_vec(..., vectorization_mode="async")``), the stack's planner through the
environment at the control rate skis the episode ``autoski run`` skis on the same course and seed, and the reward
adds up the terms it documents."""

from __future__ import annotations

import math
from typing import Any

import gymnasium
import numpy as np
import pytest

import autoski.gym
from autoski.config import Config, replace_path
from autoski.course_tiers import generate
from autoski.episode import run_autonomy
from autoski.gym.env import SlalomEnv, curvature_bounds
from autoski.gym.policies import ExpertPolicy, RandomPolicy, run_policy
from autoski.gym.reward import TERMS

ENV_ID = autoski.gym.ENV_ID


def _rollout(env: SlalomEnv, seed: int, steps: int) -> list[tuple[Any, ...]]:
    policy = RandomPolicy(env.action_box, seed=seed)
    obs, _ = env.reset(seed=seed)
    out: list[tuple[Any, ...]] = [tuple(v.tobytes() for v in obs.values())]
    for _ in range(steps):
        obs, r, terminated, truncated, info = env.step(policy(obs))
        out.append((*(v.tobytes() for v in obs.values()), r, terminated, truncated, info["status"]))
        if terminated or truncated:
            break
    return out


def test_the_same_seed_gives_the_same_episode() -> None:
    env = SlalomEnv(action="curvature", observation="tracks", gates=2)
    first = _rollout(env, 5, 30)
    again = _rollout(env, 5, 30)
    assert len(first) == 31 and first == again  # in one process the same bits
    other = _rollout(env, 6, 30)
    assert other[0] != first[0]  # another seed, another course
    # no seed: the course seed is drawn from the environment's generator, seeded by the first reset
    env.reset(seed=11)
    _, a = env.reset()
    env.reset(seed=11)
    _, b = env.reset()
    assert a["course_seed"] == b["course_seed"] != 11
    env.close()


def test_two_environments_step_in_worker_processes() -> None:
    envs = gymnasium.make_vec(ENV_ID, num_envs=2, vectorization_mode="async", gates=2)
    try:
        obs, info = envs.reset(seed=[1, 2])
        assert obs["proprio"].shape == (2, 21) and obs["proprio"].dtype == np.float32
        assert list(info["course_seed"]) == [1, 2]
        actions = np.zeros((2, 1))
        for _ in range(5):
            obs, reward, terminated, truncated, info = envs.step(actions)
        assert reward.shape == (2,) and not terminated.any() and not truncated.any()
        assert list(info["t_s"]) == pytest.approx([0.5, 0.5])  # 5 decisions at 10 Hz
        assert (obs["gates"][0] != obs["gates"][1]).any()  # two courses
    finally:
        envs.close()


def test_the_expert_at_the_control_rate_skis_the_episode_of_autoski_run() -> None:
    seed = 4
    config = replace_path(Config(), "perception.mode", "oracle")
    course = generate(seed, "easy", gates=3, obstacles=1, config=Config())
    episode, _ = run_autonomy(course, config, seed)
    env = SlalomEnv(decision_hz=config.sim.control_hz, config=config, course=course)
    expert = ExpertPolicy(env)
    score, metrics = run_policy(env, expert, seed)
    env.close()
    ref = episode.metrics
    assert ref["status"] == "finished" and ref["gates_passed"] == 3  # the stack passes them
    for key in ("status", "gates_passed", "gates_missed", "obstacle_collisions", "fell"):
        assert metrics[key] == ref[key], key
    for key in ("finish_time_s", "mean_speed_mps", "max_speed_mps", "min_stability_index",
                "min_obstacle_clearance_m"):
        assert metrics[key] == pytest.approx(ref[key], rel=1e-3, abs=1e-3), key
    assert score.steps == round(ref["sim_time_s"] * config.sim.control_hz)  # one decision per control tick


def test_the_expert_at_ten_hertz_passes_the_gates_and_the_reward_adds_up() -> None:
    env = SlalomEnv(gates=3)
    expert = ExpertPolicy(env)
    obs, _ = env.reset(seed=2)
    total, terms_total = 0.0, dict.fromkeys(TERMS, 0.0)
    while True:
        obs, r, terminated, truncated, info = env.step(expert(obs))
        total += r
        assert r == pytest.approx(sum(info["reward_terms"].values()))
        for k in terms_total:
            terms_total[k] += info["reward_terms"][k]
        if terminated or truncated:
            break
    m = info["metrics"]
    end_x_m = env.last_result.truth.x_m
    env.close()
    assert terminated and not truncated and m["status"] == "finished" and m["gates_passed"] == 3
    w = env.options.reward
    assert terms_total["gates_passed"] == pytest.approx(3 * w.gate_passed)
    assert terms_total["gates_missed"] == 0.0
    course = env.course
    # progress: the weight times the distance downhill from the start to where the episode ended, past the finish
    assert end_x_m >= course.finish_x_m
    assert terms_total["progress"] == pytest.approx(w.progress_per_m * (end_x_m - course.start.x_m), rel=1e-9)
    assert terms_total["fall"] == terms_total["off_course"] == terms_total["collisions"] == 0.0
    assert -1.0 < terms_total["stability"] <= 0.0  # the stack keeps the robot well on its skis
    assert total == pytest.approx(sum(terms_total.values()), abs=1e-9)


def test_the_curvature_is_clipped_to_the_stability_bound() -> None:
    env = SlalomEnv(gates=2, max_time_s=4.0)
    env.reset(seed=1)
    high = env.action_box.high
    for _ in range(10):
        env.step(high)
    bounds = curvature_bounds(env.episode_config)
    assert env._loop is not None
    rows = env._loop.rows[-100:]
    for row in rows:
        assert 0.0 < row.kappa_cmd_1pm <= bounds.kappa_max_1pm(row.speed_mps) * 1.05 + 1e-9
    # at the start's 2 m/s the ski, not the stability bound, limits: the command is the box's maximum
    assert env._loop.rows[0].kappa_cmd_1pm == pytest.approx(high[0])
    assert math.isfinite(rows[-1].stability_index)
    env.close()
