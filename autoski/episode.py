"""One episode, assembled in one place (DESIGN.md section 2): ``run_autonomy`` picks the driver (the
closed-loop ``Autonomy`` unless given another), decides once whether the camera is rendered
(``EpisodeSetup.renders``), runs the loop of ``autoski.runner`` with the hooks, records the passage points the
planner drew the line through, scores the episode against the course's reference line
(``autoski.reference_score``), adds what the hooks report to the metrics, and writes the run directory.
``autoski run``, ``autoski paper`` and the batch call it.

Hooks (``EpisodeHook``: the camera video, Rerun, telemetry, the passage recorder) see each tick's step result
and the driver's ``DriverInfo`` (which carries the frame's detections, the tracks and the plan's passages),
then the last step result; they never reach into the driver.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from autoski.autonomy import Autonomy
from autoski.config import Config, for_course
from autoski.reference_score import reference_scores
from autoski.rundir import write_run
from autoski.runner import Driver, DriverInfo, EpisodeInterrupted, EpisodeResult, run_episode
from planning.messages import Passage
from sim.course import Course
from sim.messages import StepResult


class EpisodeHook(Protocol):
    """What an episode shows or streams: ``needs_camera`` makes the episode render the trunk camera."""

    needs_camera: bool

    def on_tick(self, result: StepResult, info: DriverInfo) -> None: ...

    def on_end(self, last: StepResult) -> None: ...

    def close(self) -> None: ...

    def metrics(self) -> dict[str, Any]:
        """Entries the hook adds to ``metrics.json`` (e.g. ``telemetry``), read once it is closed."""
        ...


class PassageRecorder:
    """The passage point of every gate the planner drew its line through (the latest one per gate), from the
    passages each tick's ``DriverInfo`` carries: the points drawn on ``track.png``."""

    needs_camera = False

    def __init__(self) -> None:
        self._points: dict[int, tuple[float, float]] = {}
        self._last: tuple[Passage, ...] | None = None

    def on_tick(self, result: StepResult, info: DriverInfo) -> None:
        if info.passages is self._last:  # between replans a plan carries the same passages
            return
        self._last = info.passages
        for p in info.passages:
            self._points[p.gate_id] = p.passage_w_m

    def on_end(self, last: StepResult) -> None:
        return

    def close(self) -> None:
        return

    def metrics(self) -> dict[str, Any]:
        return {}

    @property
    def points(self) -> list[tuple[float, float]]:
        """The passage points in gate order."""
        return [self._points[k] for k in sorted(self._points)]


@dataclass(frozen=True)
class EpisodeSetup:
    """The parts of one episode beside the course and the seed."""

    config: Config
    driver: Driver
    hooks: tuple[EpisodeHook, ...] = ()

    @property
    def renders(self) -> bool:
        """The camera is rendered when the driver reads it (vision) or a hook shows it (the video)."""
        return self.driver.needs_camera(self.config) or any(h.needs_camera for h in self.hooks)


def run_autonomy(course: Course, config: Config, seed: int, *, out: Path | None = None,
                 hooks: Sequence[EpisodeHook] = (), driver: Driver | None = None, label: str = "",
                 passage_points: Sequence[tuple[float, float]] | None = None,
                 progress: bool = False) -> tuple[EpisodeResult, list[tuple[float, float]]]:
    """Ski ``course`` with ``driver`` (default: the full autonomy stack) and the ``hooks``; write the run
    directory into ``out`` (an existing, prepared folder) when given, drawing ``passage_points`` on its track
    plot (default: the ones the planner used). Returns the episode and the passage points recorded.

    Every hook is closed when the episode ends, however it ends. Ctrl-C: the episode so far is written to
    ``out``, then ``EpisodeInterrupted`` is raised with it. A course that names its snow is skied on it, and the
    run directory's ``config.yaml`` records that snow (``autoski.config.for_course``)."""
    config = for_course(config, course)
    recorder = PassageRecorder()
    setup = EpisodeSetup(config, driver if driver is not None else Autonomy(), (recorder, *hooks))

    def on_tick(result: StepResult, info: DriverInfo) -> None:
        for hook in setup.hooks:
            hook.on_tick(result, info)

    def on_end(last: StepResult) -> None:
        for hook in setup.hooks:
            hook.on_end(last)

    interrupted: EpisodeInterrupted | None = None
    try:
        episode = run_episode(course, config, seed, setup.driver, render=setup.renders, progress=progress,
                              on_tick=on_tick, on_end=on_end)
    except EpisodeInterrupted as stop:
        episode, interrupted = stop.result, stop
    finally:
        for hook in setup.hooks:
            hook.close()
    episode.metrics.update(reference_scores(course, config, episode.rows, episode.metrics["gates_missed"]))
    episode.metrics["conditions"] = config.sim.conditions.name  # the preset, "+" when parameters are overridden
    for hook in setup.hooks:
        episode.metrics.update(hook.metrics())
    points = recorder.points
    if out is not None:
        write_run(out, course, config, episode, label=label or default_label(config, setup.driver),
                  passage_points=list(passage_points) if passage_points is not None else points)
    if interrupted is not None:
        raise interrupted
    return episode, points


def default_label(config: Config, driver: Driver) -> str:
    """The plots' name of a run: the perception mode and torso of the autonomy, else the driver's kind."""
    torso = f"torso {config.controller.torso}"
    if isinstance(driver, Autonomy):
        return f"{config.perception.mode} perception, {torso}"
    return f"{type(driver).__name__}, {torso}"
