"""``SlalomEnv``: the Gymnasium environment ``autoski/Slalom-v0``, a thin layer over the stack's own episode loop.

Each ``step`` holds the agent's action for ``control_hz / decision_hz`` control ticks of ``autoski.runner.EpisodeLoop``
(the loop ``autoski run`` uses: the same simulator, the same trace and metrics), the physics at its own rate
between them. The action:

- ``curvature`` (``Box(-k, k, (1,), float64)``, 1/m, k = the ski's tightest carve, ``planning.limits``): the
  curvature command, clipped each tick to the stability bound at the speed estimate (v^2 kappa <= the planner's
  lateral-acceleration bound), handed to the stack's stability controller (``autoski.autonomy.build_controller``:
  inverse interaction model, ZMP estimate, fuzzy torso/leg regulator), which keeps the robot up as in the stack.
  float64, so that the planner's command passes unrounded (``autoski.gym.policies.ExpertPolicy``);
- ``joints`` (``Box(3,)``, float64: left and right leg extension in m, within the stroke, and the trunk lean in
  rad, within its range): the joint targets, no controller: the whole balance problem.

Observations: ``autoski.gym.observation``. Reward: ``autoski.gym.reward``. An episode ends ``terminated`` when the
robot finishes, falls, leaves the slope or the simulation blows up (status ``error``), ``truncated`` on the timeout
(``max_time_s``, or stopped on the slope for 3 s). ``info`` carries the status, the gates passed and missed, the
collisions and the decision's reward terms; at the end ``info["metrics"]``, the episode's ``metrics.json`` entries
(``autoski.metrics`` and the reference scores, as ``autoski run`` writes them).

``reset(seed=s)`` generates the course of seed s (``autoski.course_tiers.generate``: the tier, gates and obstacles of
the options, which ``reset(options=...)`` may override for one episode) unless a course file is given, and seeds the
episode's noise with s: ``autoski run --seed s`` with ``run.seed: s`` skis the same episode. Without a seed the
course seed is drawn from ``self.np_random``. ``render_mode="rgb_array"``: ``render()`` returns the top view or the
last trunk-camera frame (``render_view``).
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path
from typing import Any, Protocol

import gymnasium
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from autoski.autonomy import (
    PerceptionStage,
    build_controller,
    control_info,
    controller_input,
    joint_command,
    odometry_pose,
    reads_camera,
)
from autoski.config import Config, for_course, load_config, replace_path
from autoski.course_tiers import generate
from autoski.foundation.schema import SEED_MAX
from autoski.gym import observation as ob
from autoski.gym import reward
from autoski.gym.options import SOURCE, CourseOptions, EnvOptions, course_options, env_options
from autoski.gym.topview import top_view
from autoski.reference_score import reference_scores
from autoski.runner import DriverInfo, EpisodeLoop
from control.controller import StabilityController
from planning.limits import CurvatureBounds, ski_kappa_max_1pm
from sim.course import Course, check_closed_loop_course, load_course
from sim.messages import EpisodeStatus, JointCommand, StepResult

TERMINAL = (EpisodeStatus.FINISHED, EpisodeStatus.FELL, EpisodeStatus.OFF_COURSE, EpisodeStatus.ERROR)
Action = NDArray[np.float64]


class TickListener(Protocol):
    """Sees every step result of the episode as soon as the simulator returns it (the reset's first, then one per
    control tick, before the action acts on it): the expert policy's perception and planner run on these, every
    control tick as in the stack. ``needs_camera``: the episode renders the trunk camera for it."""

    def needs_camera(self, config: Config) -> bool: ...

    def reset(self, course: Course, config: Config, seed: int) -> None: ...

    def observe(self, result: StepResult) -> None: ...


def curvature_bounds(config: Config) -> CurvatureBounds:
    """The planner's curvature bounds under ``config``: the ski's and the stability bound (``planning.limits``)."""
    return CurvatureBounds.from_config(config.planner, robot=config.robot, ski=config.ski, snow=config.snow,
                                       max_edging_rad=math.radians(config.controller.max_edging_deg))


class ActionDriver:
    """The runner's ``Driver`` of the environment: the held action, through the stability controller (curvature)
    or straight to the joints."""

    def __init__(self, action: str) -> None:
        self.action_kind = action
        self.action: Action = np.zeros(1 if action == "curvature" else 3)
        self._controller: StabilityController | None = None
        self._bounds: CurvatureBounds | None = None
        self.summary_source: Any = None  # whose perception summary the metrics carry (tracks, or the expert's)

    def needs_camera(self, config: Config) -> bool:
        return False

    def reset(self, course: Course, config: Config, seed: int) -> None:
        if self.action_kind == "curvature":
            self._controller = build_controller(config)
            self._bounds = curvature_bounds(config)

    def act(self, result: StepResult) -> tuple[JointCommand, DriverInfo]:
        a = self.action
        if self.action_kind == "joints":
            return JointCommand(float(a[0]), float(a[1]), float(a[2])), DriverInfo(planner_status="gym_joints")
        assert self._controller is not None and self._bounds is not None
        obs = result.observation
        bound = self._bounds.kappa_max_1pm(abs(obs.speed_mps))
        kappa = float(a[0])
        kappa = bound if kappa > bound else (-bound if kappa < -bound else kappa)
        out = self._controller.step(controller_input(obs, kappa))
        return joint_command(out), control_info(out, kappa, planner_status="gym_curvature")

    def summary(self) -> dict[str, Any]:
        source = self.summary_source
        return dict(source.summary()) if source is not None else {"mode": "none"}


def _config(given: Config | None, options: EnvOptions) -> Config:
    """The config of the options: ``given``, else the file ``options.config``, else the defaults; with the
    perception mode and the timeout of the options."""
    config = given if given is not None else load_config(Path(options.config) if options.config else None)
    config = replace_path(config, "perception.mode", options.perception, "perception")
    if options.max_time_s is not None:
        config = dataclasses.replace(config, sim=dataclasses.replace(config.sim, max_time_s=options.max_time_s))
    if config.sim.control_hz % options.decision_hz:
        raise ValueError(f"{SOURCE}: decision_hz: {options.decision_hz} does not divide sim.control_hz "
                         f"{config.sim.control_hz}")
    return config


class SlalomEnv(gymnasium.Env[dict[str, NDArray[Any]], Action]):
    """The slalom as a Gymnasium environment (see the module's docstring). Options: ``autoski.gym.options``
    (keyword arguments; ``config`` may be a ``Config`` and ``course`` a ``Course``)."""

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012 (gymnasium's)

    def __init__(self, render_mode: str | None = None, *, config: Config | str | Path | None = None,
                 course: Course | str | Path | None = None, **options: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"{SOURCE}: render_mode: {render_mode!r} is not one of rgb_array|None")
        self._course_given = course if isinstance(course, Course) else None
        if course is not None and not isinstance(course, Course):
            options["course"] = str(course)
        if isinstance(config, (str, Path)):
            options["config"] = str(config)
        self.options = env_options(options)
        self.config = _config(config if isinstance(config, Config) else None, self.options)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": self.options.decision_hz}
        opts = self.options
        cfg = self.config
        self.ticks_per_decision = cfg.sim.control_hz // opts.decision_hz
        if opts.action == "curvature":
            k = ski_kappa_max_1pm(robot=cfg.robot, ski=cfg.ski, snow=cfg.snow,
                                  max_edging_rad=math.radians(cfg.controller.max_edging_deg))
            box = spaces.Box(-k, k, shape=(1,), dtype=np.float64)
        else:
            stroke, trunk = cfg.robot.leg_stroke_m, math.radians(cfg.robot.trunk_range_deg)
            box = spaces.Box(np.array([-stroke, -stroke, -trunk]), np.array([stroke, stroke, trunk]), dtype=np.float64)
        self.action_box = box
        self.action_space = box
        self.observation_dict = ob.observation_space(opts.observation, cfg, opts.observed_gates,
                                                     opts.observed_obstacles)
        self.observation_space = self.observation_dict  # type: ignore[assignment]
        self._listeners: list[TickListener] = []
        self._loop: EpisodeLoop | None = None
        self._driver = ActionDriver(opts.action)
        self._perception: PerceptionStage | None = None
        self._episode_config = cfg
        self._course: Course | None = None
        self._course_seed = -1
        self._rgb = np.zeros((cfg.camera.height_px, cfg.camera.width_px, 3), dtype=np.uint8)
        self._wall0 = 0.0
        self._done = False

    # ---- hooks ----------------------------------------------------------------------------
    def add_tick_listener(self, listener: TickListener) -> None:
        """``listener`` sees every step result from the next reset on (see ``TickListener``)."""
        self._listeners.append(listener)

    @property
    def course(self) -> Course:
        """The course of the current episode."""
        if self._course is None:
            raise RuntimeError("call reset() first")
        return self._course

    @property
    def episode_config(self) -> Config:
        """The config of the current episode (the course's snow and conditions applied)."""
        return self._episode_config

    @property
    def last_result(self) -> StepResult:
        """The simulator's last step result (observation and truth)."""
        if self._loop is None:
            raise RuntimeError("call reset() first")
        return self._loop.result

    # ---- episode --------------------------------------------------------------------------
    def _make_course(self, seed: int, opts: CourseOptions) -> Course:
        if self._course_given is not None and opts.course is None:
            return self._course_given
        if opts.course is not None:
            return load_course(Path(opts.course))
        return generate(seed, opts.tier, gates=opts.gates, obstacles=opts.obstacles, config=Config())

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[dict[str, NDArray[Any]], dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None and not 0 <= seed <= SEED_MAX:
            raise ValueError(f"{SOURCE}: seed: {seed} is outside the allowed range [0, {SEED_MAX}]")
        given = dict(options or {})
        course_obj = given.pop("course", None) if isinstance(given.get("course"), Course) else None
        copts = course_options(self.options.course, given)
        episode_seed = seed if seed is not None else int(self.np_random.integers(0, SEED_MAX))
        course = course_obj if course_obj is not None else self._make_course(episode_seed, copts)
        check_closed_loop_course(course, f"{SOURCE} course")
        config = for_course(self.config, course)
        self.close()
        self._course, self._course_seed, self._episode_config = course, episode_seed, config
        renders = (self.options.observation == "camera" or (self.render_mode == "rgb_array"
                   and self.options.render_view == "camera")
                   or (self.options.observation == "tracks" and reads_camera(config))
                   or any(lst.needs_camera(config) for lst in self._listeners))
        self._perception = PerceptionStage() if self.options.observation == "tracks" else None
        self._driver = ActionDriver(self.options.action)
        self._driver.summary_source = self._perception or next(
            (lst for lst in self._listeners if callable(getattr(lst, "summary", None))), None)
        self._loop = EpisodeLoop(course, config, episode_seed, self._driver, render=renders)
        self._rgb = np.zeros_like(self._rgb)
        self._done = False
        self._wall0 = time.perf_counter()
        if self._perception is not None:
            self._perception.reset(course, config, episode_seed)
        for listener in self._listeners:
            listener.reset(course, config, episode_seed)
        result = self._loop.start()
        self._on_result(result)
        return self._observe(result), self._info(result, reward.zero_terms())

    def _on_result(self, result: StepResult) -> None:
        frame = result.observation.frame
        if frame is not None:
            self._rgb = frame.rgb
        if self._perception is not None:
            self._perception.update(result, odometry_pose(result.observation))
        for listener in self._listeners:
            listener.observe(result)

    def step(self, action: Action) -> tuple[dict[str, NDArray[Any]], float, bool, bool, dict[str, Any]]:
        loop = self._loop
        if loop is None or self._done:
            raise RuntimeError("the episode is over (or not started): call reset()")
        box = self.action_box
        a = np.asarray(action, dtype=np.float64).reshape(box.shape)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{SOURCE}: action {a.tolist()} is not finite")
        self._driver.action = np.clip(a, box.low, box.high)
        terms = reward.zero_terms()
        weights = self.options.reward
        dt = 1.0 / self._episode_config.sim.control_hz
        result = loop.result
        for _ in range(self.ticks_per_decision):
            before = result.truth
            result = loop.tick()
            self._on_result(result)
            reward.add_tick(terms, weights, before, result.truth, dt)
            if result.status is not EpisodeStatus.RUNNING:
                break
        status = result.status
        reward.add_end(terms, weights, status)
        terminated = status in TERMINAL
        truncated = status is EpisodeStatus.TIMEOUT
        info = self._info(result, terms)
        if terminated or truncated:
            self._done = True
            loop.end_row()
            info["metrics"] = self._episode_metrics(status)
        return self._observe(result), float(sum(terms.values())), terminated, truncated, info

    def _episode_metrics(self, status: EpisodeStatus) -> dict[str, Any]:
        """``metrics.json``'s entries, as ``autoski.episode.run_autonomy`` writes them."""
        assert self._loop is not None
        loop = self._loop
        metrics = loop.metrics(status, time.perf_counter() - self._wall0)
        metrics.update(reference_scores(loop.course, loop.config, loop.rows, metrics["gates_missed"]))
        metrics["conditions"] = loop.config.sim.conditions.name
        metrics["course_seed"] = self._course_seed
        return metrics

    def _observe(self, result: StepResult) -> dict[str, NDArray[Any]]:
        opts = self.options
        if opts.observation == "camera":
            return ob.camera_observation(result, self._rgb)
        if opts.observation == "tracks":
            assert self._perception is not None
            return ob.tracks_observation(result, self._perception.tracks, opts.observed_gates, opts.observed_obstacles)
        return ob.state_observation(result, self.course, opts.observed_gates, opts.observed_obstacles)

    def _info(self, result: StepResult, terms: dict[str, float]) -> dict[str, Any]:
        tr = result.truth
        return {"status": result.status.value, "t_s": tr.t_s, "x_m": tr.x_m, "speed_mps": tr.speed_mps,
                "gates_passed": len(tr.gates_passed), "gates_missed": len(tr.gates_missed),
                "next_gate": tr.next_gate, "gates_total": len(self.course.gates),
                "obstacle_collisions": tr.obstacle_collisions, "course_seed": self._course_seed,
                "reward_terms": terms}

    # ---- render and close -------------------------------------------------------------------
    def render(self) -> NDArray[np.uint8] | None:
        if self.render_mode is None:
            gymnasium.logger.warn("render() without render_mode: SlalomEnv(render_mode='rgb_array')")
            return None
        if self.options.render_view == "camera":
            return self._rgb.copy()
        if self._loop is None:
            raise RuntimeError("call reset() first")
        rows = self._loop.rows
        track = [(r.x_m, r.y_m) for r in rows]
        last = self._loop.result.truth
        track.append((last.x_m, last.y_m))
        return top_view(self.course, track, last.heading_rad)

    def close(self) -> None:
        if self._loop is not None:
            self._loop.close()
            self._loop = None
        super().close()
