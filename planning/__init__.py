"""planning layer of autoski (DESIGN.md section 2): gates and obstacles to a ruckig-smoothed curvature command.

``Planner(config).step(PlannerInput) -> PlannerOutput`` is the layer's interface; the messages live in
``planning.messages``.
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
