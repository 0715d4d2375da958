"""planning layer of autoski (DESIGN.md section 2): gates and obstacles to a ruckig-smoothed curvature command.

``Planner(planner=..., robot=..., ski=..., snow=..., max_edging_rad=..., dt_s=...).step(PlannerInput) ->
PlannerOutput`` is the layer's interface; the messages live in ``planning.messages``, the layer's config
sections in ``planning.config``.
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
