"""Messages of the control layer: what the stability controller reads and writes each tick (paper section 3).

Frames and signs (DESIGN.md section 3): skier frame S, x along the skis, z the snow normal, y to the
left. Edging theta > 0: the robot leans left (left leg shorter), edged for a left turn; trunk > 0 leans
left relative to the base; curvature > 0 turns left. Leg joint values are q = l - leg_length
(extension positive), as in ``RobotConfig``'s URDF layout.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Flag, auto

from autoski.foundation.frozen import quick_init


@quick_init
@dataclass(frozen=True)
class ControllerInput:
    """One control tick's measurements and command.

    ``kappa_meas_1pm`` is the curvature of the mid-ski point's actual track (e.g. gyro yaw rate over the
    speed); it sets the radial accelerations of the Newton-Euler ZMP estimate (eq. 4). ``edging_rad`` is
    the measured base roll on the snow; the model uses the leg kinematics and flags a disagreement
    (a ski off the snow). ``phi_rad`` is the local lateral inclination of the snow plane: phi > 0 when
    the skier's left is uphill, so gravity in S has the component -g sin(phi) along y.
    ``slope_rad`` is the snow's inclination along the skis (downhill positive; only shortens the
    normal component of gravity).
    """

    t_s: float
    kappa_cmd_1pm: float
    speed_mps: float
    kappa_meas_1pm: float
    leg_left_m: float
    leg_right_m: float
    trunk_rad: float
    leg_left_rate_mps: float
    leg_right_rate_mps: float
    trunk_rate_radps: float
    edging_rad: float
    phi_rad: float
    slope_rad: float = 0.0


class ControlStatus(Flag):
    """What limited or worried the controller this tick (combinable; ``OK`` when none)."""

    OK = 0
    EDGING_SATURATED = auto()    # the curvature command needs more than the maximum edging
    EDGING_BALANCED = auto()     # the edging was raised within the curvature tolerance to balance the turn
    EDGING_CAPPED = auto()       # the edging was capped by the standing-still stability of the turn
    EDGING_REDUCED = auto()      # the fuzzy regulator's legs took edging off
    LEGS_RATE_LIMITED = auto()   # the leg reference is still moving toward its target
    TRUNK_RATE_LIMITED = auto()  # the trunk reference is still moving toward its target
    TORSO_SATURATED = auto()     # the balancing trunk lean is beyond the allowed range
    ZMP_OUTSIDE = auto()         # stability index < 0: the estimated ZMP is outside the skis
    NO_SUPPORT = auto()          # estimated normal force <= 0: ZMP undefined
    EDGING_MISMATCH = auto()     # measured base roll and leg kinematics disagree (a ski off the snow)
    TIME_STEP_INVALID = auto()   # t_s did not advance by a sane step: the nominal period was used
    FUZZY_NO_RULE = auto()       # no fuzzy rule fired for an output: that output was 0


@quick_init
@dataclass(frozen=True)
class ControllerOutput:
    """Joint targets (always within the joint limits) and diagnostics of one tick.

    Targets: ``leg_left_m``, ``leg_right_m`` (q, l_left + l_right = 2 leg_length), ``trunk_rad``, and
    their reference rates (feed-forward for the joint position controllers).
    Edging chain: ``edging_ff_rad`` (inverse interaction model, the least edging for the command),
    ``edging_balanced_rad`` (the edging within the curvature tolerance that balances the turn), capped by
    stability to ``edging_stable_rad``, minus ``edging_correction_rad`` (fuzzy legs) =
    ``edging_target_rad``; ``edging_cmd_rad`` is the smoothed edging the leg targets carry.
    Stability: ``zmp_y_est_m`` (Newton-Euler, eq. 13, moved onto the snow), ``msp_y_m``,
    ``support_half_width_m`` (b_sr; the skis' low edges), ``stability_index`` (eq. 14);
    ``stability_index_upright`` the index now with the trunk upright and still, ``stability_index_goal``
    the standing-still index (trunk upright) at the target edging, ``stability_index_need`` the lowest
    of the states the trunk gets ready for (now, the legs' preview, the 5 deg lean on the way: the fuzzy
    regulator's index for the trunk) and its filtered rate; ``stability_index_best`` the goal's index
    with the trunk at its balancing lean within range (the fuzzy regulator's index for the legs).
    Fuzzy: ``radial_jerk_mps3`` (movement), ``torso_saturation`` (the balancing lean over the trunk's
    range); outputs ``fuzzy_trunk`` (trunk authority 0..1, released slowly) and ``fuzzy_legs`` (leg
    correction 0..1); ``trunk_balance_rad`` is the lean that keeps those states furthest inside (within
    range).
    """

    t_s: float
    leg_left_m: float
    leg_right_m: float
    trunk_rad: float
    leg_left_rate_mps: float
    leg_right_rate_mps: float
    trunk_rate_radps: float
    edging_cmd_rad: float
    edging_target_rad: float
    edging_ff_rad: float
    edging_balanced_rad: float
    edging_stable_rad: float
    edging_correction_rad: float
    penetration_m: float
    zmp_y_est_m: float
    msp_y_m: float
    support_half_width_m: float
    stability_index: float
    stability_index_upright: float
    stability_index_goal: float
    stability_index_need: float
    stability_index_need_rate_1ps: float
    stability_index_best: float
    normal_force_n: float
    radial_accel_mps2: float
    radial_jerk_mps3: float
    trunk_balance_rad: float
    torso_saturation: float
    fuzzy_trunk: float
    fuzzy_legs: float
    status: ControlStatus
