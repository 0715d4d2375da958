"""planning layer of autoski (DESIGN.md section 2): gates and obstacles to a ruckig-smoothed curvature command.

``Planner(planner=..., robot=..., ski=..., snow=..., air=..., max_edging_rad=..., dt_s=..., terrain=...)
.step(PlannerInput) -> PlannerOutput`` is the layer's interface; the messages live in ``planning.messages``, the
layer's config sections in ``planning.config``; the speed along a line in ``planning.speed``, the terrain map in
``planning.terrain``; the omniscient reference line in ``planning.reference``.
"""

from planning.messages import (
    NO_GATE_ID,
    CommandLimits,
    LimitCheck,
    Passage,
    PlannerInput,
    PlannerOutput,
    PlannerStatus,
)
from planning.planner import Planner

__all__ = [
    "NO_GATE_ID",
    "CommandLimits",
    "LimitCheck",
    "Passage",
    "Planner",
    "PlannerInput",
    "PlannerOutput",
    "PlannerStatus",
]
