"""The options of the Gymnasium environment ``autoski/Slalom-v0`` and of its ``reset``: frozen records checked like
the config file (``autoski.foundation.schema``: every key known, every number in its range, every string one of
its choices). An unknown option is a ``ValueError`` (``ConfigError``) that names the key and lists the allowed ones.

``EnvOptions`` are the constructor's keyword arguments (``gymnasium.make("autoski/Slalom-v0", action="joints")``);
``CourseOptions`` the course part, which ``reset(options=...)`` may override for one episode; ``RewardWeights``
the reward's terms (``reward={"gate_passed": 2.0}``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, Literal

from autoski.foundation.schema import fld, from_mapping, section

Action = Literal["curvature", "joints"]
ObservationKind = Literal["state", "tracks", "camera"]
PerceptionChoice = Literal["oracle", "vision"]
RenderView = Literal["top", "camera"]
Tier = Literal["easy", "medium", "hard"]

SOURCE = "autoski/Slalom-v0"


@dataclass(frozen=True)
class RewardWeights:
    """The reward of one decision is the sum of these terms (see ``autoski.gym.reward``)."""

    progress_per_m: float = fld(0.1, lo=0.0, hi=100.0, doc="per metre travelled downhill (x of W)")
    gate_passed: float = fld(1.0, lo=0.0, hi=1000.0, doc="per gate passed")
    gate_missed: float = fld(-1.0, lo=-1000.0, hi=0.0, doc="per gate missed")
    fall: float = fld(-10.0, lo=-1000.0, hi=0.0, doc="once, when the robot falls")
    off_course: float = fld(-10.0, lo=-1000.0, hi=0.0, doc="once, when the robot leaves the slope")
    collision: float = fld(-2.0, lo=-1000.0, hi=0.0, doc="per obstacle hit (a new contact)")
    stability_per_s: float = fld(-1.0, lo=-1000.0, hi=0.0,
                                 doc="per second, scaled by how far the true stability index is below the threshold")
    stability_threshold: float = fld(0.5, lo=0.01, hi=1.0, doc="the stability index below which the term counts")


@dataclass(frozen=True)
class CourseOptions:
    """The course of an episode: a course file, or one generated from the reset's seed."""

    course: str | None = fld(None, doc="a course file (the seed then only draws the noise); None: generated")
    tier: Tier = fld("easy", doc="the generated course's difficulty tier")
    gates: int = fld(8, lo=1, hi=40, doc="gates of a generated course")
    obstacles: int = fld(0, lo=0, hi=10, doc="obstacles of a generated course")


@dataclass(frozen=True)
class EnvOptions:
    """The environment's options (constructor keyword arguments)."""

    action: Action = fld("curvature", doc="curvature: the controller keeps the robot up; joints: leg and trunk targets")
    observation: ObservationKind = fld("state", doc="state | tracks (the stack's perception) | camera (RGB + proprio)")
    decision_hz: int = fld(10, lo=1, hi=1000, unit="Hz", doc="agent decisions per second; divides sim.control_hz")
    perception: PerceptionChoice = fld("oracle", doc="perception.mode of the episode (the tracks observation)")
    config: str | None = fld(None, doc="a config file (default: the defaults); a Config may be passed instead")
    max_time_s: float | None = fld(None, lo=1.0, hi=3600.0, unit="s", doc="timeout (default: sim.max_time_s)")
    render_view: RenderView = fld("top", doc="what render() shows: a top view of the course or the trunk camera")
    observed_gates: int = fld(4, lo=1, hi=16, doc="gates in the observation (the next ones, with a mask)")
    observed_obstacles: int = fld(4, lo=1, hi=16, doc="obstacles in the observation (the nearest ahead, with a mask)")
    course: CourseOptions = section(CourseOptions)
    reward: RewardWeights = section(RewardWeights)


COURSE_KEYS = tuple(f.name for f in fields(CourseOptions))


def env_options(kwargs: Mapping[str, Any]) -> EnvOptions:
    """The options from the constructor's keyword arguments: the course's keys (``course``, ``tier``, ``gates``,
    ``obstacles``) may be given at the top level; ``reward`` is a mapping of ``RewardWeights``' keys."""
    data = dict(kwargs)
    course = {k: data.pop(k) for k in COURSE_KEYS if k in data}
    if course:
        data["course"] = course
    return from_mapping(EnvOptions, data, SOURCE)


def course_options(base: CourseOptions, options: Mapping[str, Any] | None) -> CourseOptions:
    """``base`` with the course keys ``reset(options=...)`` gives (an unknown key is a ValueError naming it)."""
    if not options:
        return base
    merged = {f.name: getattr(base, f.name) for f in fields(CourseOptions)} | dict(options)
    return from_mapping(CourseOptions, merged, f"{SOURCE} reset options")


__all__ = ["COURSE_KEYS", "CourseOptions", "EnvOptions", "RewardWeights", "course_options", "env_options"]
