"""The episode runner: the one place that wires the loop (DESIGN.md section 2).

``run_episode`` resets the simulator on a course, then each control tick hands the step result
(observation and truth) to a ``Driver`` (the open-loop drivers of ``autoski.openloop`` or the
autonomy stack), applies the joint command it returns, and records a ``TraceRow``. It ends when
the simulator says finished, fell, off_course or timeout; an exception inside the loop or a numerical
blow-up ends it with status ``error`` and the trace so far kept. Ctrl-C ends it at the next tick with status
``interrupted`` (``EpisodeInterrupted`` carries the episode so far). Metrics follow from the trace and the
last truth (``autoski.metrics``).
"""

from __future__ import annotations

import signal
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from tqdm import tqdm

from autoski.config import Config, for_course
from autoski.foundation.frozen import quick_init
from autoski.metrics import episode_metrics
from autoski.trace import TraceRow, trace_row
from perception.messages import Detections, TrackList
from planning.messages import Passage
from sim.course import Course
from sim.messages import EpisodeStatus, JointCommand, StepResult
from sim.simulator import Simulator

NAN = float("nan")


@quick_init
@dataclass(frozen=True)
class DriverInfo:
    """What a driver reports each tick for the trace (NaN where it does not produce a value)."""

    kappa_cmd_1pm: float = NAN
    edging_cmd_rad: float = NAN
    zmp_y_est_m: float = NAN
    stability_index: float = NAN
    planner_status: str = ""
    tracks_confirmed: int = 0
    # what the autonomy saw and planned this tick, for the hooks (video, Rerun): the frame's detections (vision,
    # on camera ticks), the track list in force and the passages of the plan
    detections: Detections | None = None
    tracks: TrackList | None = None
    passages: tuple[Passage, ...] = ()


class Driver(Protocol):
    """Turns each step result into the next joint command; ``needs_camera`` says whether it reads the trunk
    camera's frames under ``config`` (the episode then renders them)."""

    def needs_camera(self, config: Config) -> bool: ...

    def reset(self, course: Course, config: Config, seed: int) -> None: ...

    def act(self, result: StepResult) -> tuple[JointCommand, DriverInfo]: ...

    def summary(self) -> dict[str, Any]: ...


@dataclass
class EpisodeResult:
    status: EpisodeStatus
    metrics: dict[str, Any]
    rows: list[TraceRow] = field(default_factory=list)
    error: str = ""


FrameHook = Callable[[StepResult, DriverInfo], None]
EndHook = Callable[[StepResult], None]


class _InterruptAtTick:
    """Ctrl-C deferred to the next control tick while an episode runs (in the main thread, where Python's own
    SIGINT handler is in force): the tick in progress completes, so the trace, the hooks (video, telemetry
    counters) and the metrics stay consistent. A second Ctrl-C interrupts at once."""

    def __init__(self) -> None:
        self.requested = False
        self._previous: Any = None

    def __enter__(self) -> _InterruptAtTick:
        if (threading.current_thread() is threading.main_thread()
                and signal.getsignal(signal.SIGINT) is signal.default_int_handler):
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum: int, frame: Any) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __exit__(self, *exc: object) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)


class EpisodeInterrupted(KeyboardInterrupt):
    """Ctrl-C during ``run_episode``: still a KeyboardInterrupt for callers that only stop, but it carries the
    episode so far (status ``interrupted``, the trace up to the last tick, its metrics) for callers that keep it."""

    def __init__(self, result: EpisodeResult) -> None:
        super().__init__("episode interrupted")
        self.result = result


def _row(result: StepResult, cmd: JointCommand, info: DriverInfo) -> TraceRow:
    tr = result.truth
    ob = result.observation
    return trace_row({
        "t_s": tr.t_s, "x_m": tr.x_m, "y_m": tr.y_m, "heading_rad": tr.heading_rad, "speed_mps": tr.speed_mps,
        "edging_rad": tr.edging_rad, "trunk_rad": tr.trunk_rad, "kappa_cmd_1pm": info.kappa_cmd_1pm,
        "radius_m": tr.radius_m, "f_left_n": tr.f_left_n, "f_right_n": tr.f_right_n, "zmp_y_true_m": tr.zmp_y_m,
        "zmp_y_est_m": info.zmp_y_est_m, "stability_index": info.stability_index,
        "stability_index_true": tr.stability_index, "kappa_1pm": tr.kappa_1pm, "leg_left_m": ob.leg_left_m,
        "leg_right_m": ob.leg_right_m, "leg_left_cmd_m": cmd.leg_left_m, "leg_right_cmd_m": cmd.leg_right_m,
        "trunk_cmd_rad": cmd.trunk_rad, "edging_cmd_rad": info.edging_cmd_rad,
        "lateral_accel_mps2": tr.lateral_accel_mps2, "skidding": int(tr.skidding), "next_gate": tr.next_gate,
        "planner_status": info.planner_status, "tracks_confirmed": info.tracks_confirmed, "z_m": tr.z_m,
        "sideslip_rad": tr.sideslip_rad, "power_friction_w": tr.power_friction_w, "power_skid_w": tr.power_skid_w,
        "power_drag_w": tr.power_drag_w})


class EpisodeLoop:
    """One episode stepped a control tick at a time: the simulator, the driver and the trace. ``run_episode`` runs
    it to the end; the Gymnasium environment (``autoski.gym``) steps it between an agent's decisions. One tick:
    the driver turns the last step result into a joint command, the trace records the row, ``on_tick`` sees the
    result with the driver's info, and the simulator advances one control period under the command."""

    def __init__(self, course: Course, config: Config, seed: int, driver: Driver, *, render: bool,
                 on_tick: FrameHook | None = None) -> None:
        self.course = course
        self.config = config
        self.seed = seed
        self.driver = driver
        self.render = render
        self.on_tick = on_tick
        self.sim = Simulator()
        self.rows: list[TraceRow] = []
        self._result: StepResult | None = None

    @property
    def result(self) -> StepResult:
        """The last step result (the observation the next tick acts on)."""
        if self._result is None:
            raise RuntimeError("call start() first")
        return self._result

    @property
    def last(self) -> StepResult | None:
        """The last step result; None before ``start`` (or when the simulator's reset failed)."""
        return self._result

    def start(self, on_reset: Callable[[Simulator], None] | None = None) -> StepResult:
        """Reset the simulator on the course, hand it to ``on_reset``, then reset the driver."""
        result = self.sim.reset(self.course, self.config.simulator_setup, self.seed, render=self.render)
        self._result = result
        if on_reset is not None:
            on_reset(self.sim)
        self.driver.reset(self.course, self.config, self.seed)
        return result

    def tick(self) -> StepResult:
        """One control period (the episode must be running)."""
        result = self.result
        cmd, info = self.driver.act(result)
        self.rows.append(_row(result, cmd, info))
        if self.on_tick is not None:
            self.on_tick(result, info)
        self._result = self.sim.step(cmd)
        return self._result

    def end_row(self) -> None:
        """The trace's last row: the final step result under the targets in force (once the episode is over)."""
        if self._result is not None:
            self.rows.append(_row(self._result, self.sim.dynamics.targets, DriverInfo()))

    def metrics(self, status: EpisodeStatus, wall_time_s: float) -> dict[str, Any]:
        """``metrics.json``'s entries of the episode so far (``autoski.metrics``)."""
        last = self._result
        return episode_metrics(self.course, self.config, status, self.rows, last.truth if last else None,
                               wall_time_s, self.driver.summary())

    def close(self) -> None:
        self.sim.close()


def run_episode(course: Course, config: Config, seed: int, driver: Driver, *, render: bool,
                progress: bool = False, on_tick: FrameHook | None = None,
                on_reset: Callable[[Simulator], None] | None = None, on_end: EndHook | None = None) -> EpisodeResult:
    """Ski ``course`` with ``driver``; ``render`` turns the camera on (vision needs it).

    ``on_tick`` sees every step result with the driver's info (video, telemetry, frame recording);
    ``on_reset`` gets the simulator once it is reset (for hooks that read the scene); ``on_end`` gets the last
    step result once the episode is over (finished, fell, ..., interrupted), before the simulator closes.
    Ctrl-C raises ``EpisodeInterrupted`` with the episode so far. A course that names its snow is skied on it
    (``autoski.config.for_course``).
    """
    config = for_course(config, course)
    loop = EpisodeLoop(course, config, seed, driver, render=render, on_tick=on_tick)
    wall0 = time.perf_counter()
    status = EpisodeStatus.ERROR
    error = ""
    interrupted = False
    last: StepResult | None = None
    bar = tqdm(total=round(course.finish_x_m - course.start.x_m), unit="m", disable=not progress,
               desc=course.name, leave=False)
    with _InterruptAtTick() as stop:
        try:
            result = loop.start(on_reset)
            last = result
            status = result.status
            done_m = 0
            while result.status is EpisodeStatus.RUNNING:
                if stop.requested:
                    break
                result = loop.tick()
                last = result
                status = result.status
                ahead = int(result.truth.x_m - course.start.x_m)
                if ahead > done_m:
                    bar.update(ahead - done_m)
                    done_m = ahead
            loop.end_row()
            if status is EpisodeStatus.RUNNING:  # the loop stopped on Ctrl-C
                status, interrupted = EpisodeStatus.INTERRUPTED, True
            if status is EpisodeStatus.ERROR:
                error = last.truth.end_reason if last is not None else "error"
        except KeyboardInterrupt:
            status = EpisodeStatus.INTERRUPTED
            interrupted = True
        except Exception as exc:  # an episode's failure is its result, never the caller's crash
            status = EpisodeStatus.ERROR
            error = f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=4)}"
        finally:
            bar.close()
            last = loop.last  # also when the driver's reset failed after the simulator's
            try:
                if on_end is not None and last is not None:
                    on_end(last)
            finally:
                loop.close()
    wall = time.perf_counter() - wall0
    metrics = loop.metrics(status, wall)
    rows = loop.rows
    if error:
        metrics["error"] = error.splitlines()[0] if error else ""
    episode = EpisodeResult(status=status, metrics=metrics, rows=rows, error=error)
    if interrupted:
        raise EpisodeInterrupted(episode)
    return episode

