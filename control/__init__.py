"""control layer of autoski (DESIGN.md section 2): the paper's section 3 stability controller.

Lateral double-inverted-pendulum model (``lateral_model``), recursive Newton-Euler and closed-form ZMP
(``zmp``, eqs. 6-13), stability index (``stability``, eq. 14), fuzzy torso/leg regulator (``fuzzy``,
section 3.3), inverse interaction model (``inverse_model``, eq. 2), smooth joint references
(``motion``), and the controller that wires them (``controller``) behind the messages of ``messages``.
"""

from control.controller import INITIAL_STATE, ControllerState, StabilityController
from control.messages import ControllerInput, ControllerOutput, ControlStatus

__all__ = [
    "INITIAL_STATE",
    "ControlStatus",
    "ControllerInput",
    "ControllerOutput",
    "ControllerState",
    "StabilityController",
]
