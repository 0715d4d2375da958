"""The Gymnasium environment's contract: Gymnasium's own checker passes for every action x observation, the spaces
and dtypes are the declared ones, options are checked (an unknown key is named), and the registration works
from a fresh interpreter through the package's entry point and through gymnasium's ``module:id`` form."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import warnings
from importlib import metadata
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import autoski.gym
from autoski.config import Config
from autoski.gym.env import SlalomEnv
from autoski.gym.observation import PROPRIO_FIELDS
from planning.limits import ski_kappa_max_1pm

ROOT = Path(__file__).resolve().parents[2]
ENV_ID = autoski.gym.ENV_ID
INFINITE_BOUNDS = "observation space m"  # the checker's hint on unbounded Boxes: our values are unbounded physics


@pytest.mark.parametrize("observation", ["state", "tracks", "camera"])
@pytest.mark.parametrize("action", ["curvature", "joints"])
def test_gymnasium_check_env_passes(action: str, observation: str) -> None:
    env = gymnasium.make(ENV_ID, render_mode="rgb_array", action=action, observation=observation, gates=2,
                         max_time_s=20.0, disable_env_checker=True).unwrapped  # make gives it its spec
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=False)
    others = [str(w.message) for w in caught if INFINITE_BOUNDS not in str(w.message)]
    assert others == []
    obs, _ = env.reset(seed=3)
    assert obs in env.observation_space
    for key, space in env.observation_space.spaces.items():
        assert obs[key].dtype == space.dtype and obs[key].shape == space.shape, key
    frame = env.render()
    assert frame is not None and frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    env.close()


def test_the_spaces_are_the_documented_ones() -> None:
    config = Config()
    env = SlalomEnv(gates=2, observed_gates=5, observed_obstacles=3)
    k = ski_kappa_max_1pm(robot=config.robot, ski=config.ski, snow=config.snow,
                          max_edging_rad=math.radians(config.controller.max_edging_deg))
    assert env.action_space.shape == (1,) and env.action_space.dtype == np.float64
    assert env.action_space.high[0] == pytest.approx(k) and env.action_space.low[0] == pytest.approx(-k)
    assert 1.0 / k == pytest.approx(6.5, abs=0.5)  # the ski's tightest carve, DESIGN.md section 4
    spaces = env.observation_space.spaces
    assert spaces["proprio"].shape == (len(PROPRIO_FIELDS),) and spaces["proprio"].dtype == np.float32
    assert spaces["gates"].shape == (5, 4) and spaces["gates_mask"].shape == (5,)
    assert spaces["obstacles"].shape == (3, 3) and spaces["obstacles_mask"].dtype == np.int8
    joints = SlalomEnv(action="joints", observation="camera")
    assert joints.action_space.high.tolist() == pytest.approx([0.12, 0.12, math.radians(35.0)])
    assert joints.observation_space.spaces["rgb"].shape == (240, 320, 3)
    assert joints.observation_space.spaces["rgb"].dtype == np.uint8


def test_the_state_observation_holds_the_next_gates_in_the_robots_frame() -> None:
    env = SlalomEnv(gates=3)
    obs, _ = env.reset(seed=2)
    course = env.course
    truth = env.last_result.truth
    assert obs["gates_mask"].tolist() == [1, 1, 1, 0]
    # at the start the skis point down the fall line (heading 0): ahead = dx, left = dy
    assert truth.heading_rad == pytest.approx(0.0, abs=1e-6)
    for row, gate in zip(obs["gates"], course.gates, strict=False):
        assert row[0] == pytest.approx(gate.x_m - truth.x_m, abs=1e-3)
        assert row[1] == pytest.approx(gate.y_m - truth.y_m, abs=1e-3)
        assert row[3] == (1.0 if gate.color == "red" else -1.0)
    assert obs["obstacles_mask"].sum() == 0  # the easy tier without obstacles


@pytest.mark.parametrize(("kwargs", "key"), [
    ({"acton": "curvature"}, "acton"),
    ({"action": "fly"}, "action"),
    ({"decision_hz": 0}, "decision_hz"),
    ({"decision_hz": 30}, "decision_hz"),  # does not divide the control rate (100 Hz)
    ({"reward": {"gates": 1.0}}, "reward.gates"),
    ({"tier": "extreme"}, "tier"),
])
def test_bad_options_are_refused_naming_the_key(kwargs: dict[str, object], key: str) -> None:
    with pytest.raises(ValueError, match=rf"\b{key}\b"):
        SlalomEnv(**kwargs)


def test_bad_reset_options_are_refused_naming_the_key() -> None:
    env = SlalomEnv(gates=2)
    with pytest.raises(ValueError, match=r"\bobstacle\b"):
        env.reset(seed=0, options={"obstacle": 1})
    obs, info = env.reset(seed=0, options={"gates": 3, "obstacles": 1})
    assert info["gates_total"] == 3 and obs["obstacles_mask"].sum() == 1
    env.close()


def test_the_entry_point_registers_the_environment() -> None:
    (entry,) = [e for e in metadata.entry_points(group="gymnasium.envs") if e.value.startswith("autoski.")]
    entry.load()()  # what gymnasium's plugin loader does with it; twice is harmless
    assert ENV_ID in gymnasium.registry


def test_a_fresh_interpreter_makes_the_environment_without_importing_it() -> None:
    code = ("import gymnasium, sys\n"
            "env = gymnasium.make('autoski.gym:autoski/Slalom-v0', gates=2)\n"
            "obs, info = env.reset(seed=1)\n"
            "print(type(env.unwrapped).__name__, info['gates_total'])\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          cwd=ROOT.parent, env=os.environ | {"PYTHONPATH": str(ROOT)})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["SlalomEnv", "2"]
