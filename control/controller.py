"""The stability controller of paper section 3 (DESIGN.md section 5): curvature command to joint targets.

Each tick (``StabilityController.step``; the pure form is ``advance(state, input)``):

1. ZMP estimate: the measured joints (accelerations from their filtered rates) through the recursive
   Newton-Euler pass of the lateral pendulum on the inclined snow with per-body radial accelerations
   v^2 / R_i (eqs. 4, 9-13); support region and stability index Phi (eq. 14), its filtered rate, and
   the filtered rate of the radial acceleration (the skier's movement).
2. Edging: the curvature command through the inverse interaction model (eq. 2; penetration depth from
   the nominal ski load), clipped at max edging and the leg stroke, then capped where the turn it
   carves at this speed would leave the standing-still index below ``edging_index_floor`` on the
   inner side ("the legs keep stability"; computed with the trunk upright, so both torso modes carve
   the same turn).
3. Preview: the standing-still index Phi_goal where the legs are heading (that edging, its turn's
   radial acceleration, the trunk where it is) and the trunk lean that would centre the ZMP there.
   The trunk is slow, and every trunk acceleration first pushes the ZMP the wrong way (an inverted
   pendulum is non-minimum phase): it has to start before the legs arrive, not when Phi has fallen.
4. Fuzzy regulator (section 3.3) on min(Phi, Phi_goal), Phi's rate, |movement| and torso saturation
   (the balancing lean over the allowed range; a ``locked`` torso counts as saturated) gives the
   trunk authority w and the leg correction u.
5. Trunk: ``locked`` holds 0; ``controlled`` heads for w x (balancing lean), within +-trunk_max:
   index below 0.5, w ~ 1, slow motion toward stability (a low acceleration limit: the trunk's
   reaction moves the ZMP the wrong way first); above 0.5, w ~ 0, back to zero.
6. Legs: the fuzzy legs take u x edging_correction_max off the edging's magnitude ("torso saturated,
   the legs reduce edging"); inverse kinematics theta -> (q_l, q_r) = (-delta, +delta),
   delta = (s/2) tan theta, l kept constant.
7. Both references follow their targets along jerk-, acceleration- and rate-limited trajectories:
   every joint acceleration moves the ZMP (a 0.5 m/s leg-speed step throws the robot).

Every target lies within the joint limits: legs +-leg_stroke, trunk +-min(trunk_max, trunk_range).
The controller reads no clock: time comes with each input (t_s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autoski.config import Config
from autoski.skigeometry import carving_curvature
from control.estimation import filtered_rate
from control.fuzzy import FuzzyRegulator, FuzzyStatus
from control.inverse_model import EdgingStatus, InverseInteractionModel
from control.lateral_model import LateralModel, leg_offset_for_edging, pendulum_state
from control.messages import ControllerInput, ControllerOutput, ControlStatus
from control.motion import AxisLimits, AxisState, JerkLimitedAxis
from control.stability import (
    BalanceStatus,
    stability_index,
    stable_edging,
    static_balancing_trunk,
    static_zmp_y,
    support_region,
)
from control.zmp import ZmpStatus, lateral_gravity, newton_euler

NO_SUPPORT_STABILITY_INDEX = -1.0  # reported when the estimated normal force is not positive
MAX_STEP_S = 1.0                   # a larger (or non-positive) time step is replaced by the nominal one


@dataclass(frozen=True, slots=True)
class ControllerState:
    """All the controller carries from one tick to the next.

    ``legs`` is the reference of delta = q_right = -q_left (m, m/s, m/s^2), ``trunk`` the trunk
    reference; the ``*_rate_*`` fields are the previous measured joint rates, the ``*_acc_*`` fields
    their filtered differences; then the index and the radial acceleration with their filtered rates.
    """

    started: bool
    t_s: float
    legs: AxisState
    trunk: AxisState
    leg_left_rate_mps: float
    leg_right_rate_mps: float
    trunk_rate_radps: float
    leg_left_acc_mps2: float
    leg_right_acc_mps2: float
    trunk_acc_radps2: float
    stability_index: float
    stability_index_rate_1ps: float
    radial_accel_mps2: float
    radial_jerk_mps3: float


INITIAL_STATE = ControllerState(False, 0.0, AxisState(0.0, 0.0, 0.0), AxisState(0.0, 0.0, 0.0),
                                0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


class StabilityController:
    """Curvature command -> leg and trunk targets, with the paper's ZMP-based torso/leg regulation."""

    def __init__(self, config: Config) -> None:
        robot = config.robot
        ctl = config.controller
        self.model = LateralModel.from_config(robot, config.ski)
        self.ski = config.ski
        self.locked = ctl.torso == "locked"
        self.max_edging_rad = min(math.radians(ctl.max_edging_deg), self.model.max_edging_rad)
        self.inverse = InverseInteractionModel(config.ski, config.snow, self.model.mass_kg, self.max_edging_rad)
        self.fuzzy = FuzzyRegulator(ctl.fuzzy)
        self.nominal_dt_s = 1.0 / config.sim.control_hz
        self.stroke_m = robot.leg_stroke_m
        self.leg_speed_mps = min(ctl.leg_speed_mps, robot.leg_speed_limit_mps)
        self.trunk_speed_radps = min(ctl.trunk_speed_radps, robot.trunk_speed_limit_radps)
        self.trunk_limit_rad = min(math.radians(ctl.trunk_max_deg), self.model.trunk_range_rad)
        self.correction_max_rad = math.radians(ctl.edging_correction_max_deg)
        self.index_floor = ctl.edging_index_floor
        self.rate_tau_s = ctl.rate_filter_tau_s
        self.accel_tau_s = ctl.accel_filter_tau_s
        self.mismatch_rad = math.radians(ctl.edging_mismatch_deg)
        self.legs_axis = JerkLimitedAxis(AxisLimits(self.leg_speed_mps, ctl.leg_accel_mps2, ctl.leg_jerk_mps3,
                                                    -self.stroke_m, self.stroke_m), self.nominal_dt_s)
        self.trunk_axis = JerkLimitedAxis(AxisLimits(self.trunk_speed_radps, ctl.trunk_accel_radps2,
                                                     ctl.trunk_jerk_radps3, -self.trunk_limit_rad,
                                                     self.trunk_limit_rad), self.nominal_dt_s)
        self.state = INITIAL_STATE

    def reset(self) -> None:
        """Forget everything: the next step starts the references from the measured joints."""
        self.state = INITIAL_STATE

    def step(self, inp: ControllerInput) -> ControllerOutput:
        """One control tick: advance the held state and return the joint targets."""
        self.state, out = self.advance(self.state, inp)
        return out

    def advance(self, state: ControllerState, inp: ControllerInput) -> tuple[ControllerState, ControllerOutput]:
        """The pure tick: (state, input) -> (next state, output); ``self`` holds only constants."""
        model = self.model
        status = ControlStatus.OK
        started = state.started
        dt = inp.t_s - state.t_s
        if not started:
            dt = self.nominal_dt_s
        elif not 0.0 < dt <= MAX_STEP_S:
            dt = self.nominal_dt_s
            status |= ControlStatus.TIME_STEP_INVALID
        v = inp.speed_mps

        # ---- 1. ZMP estimate, stability index, movement ----------------------------------------------
        if started:
            tau = self.accel_tau_s
            acc_l = filtered_rate(state.leg_left_rate_mps, inp.leg_left_rate_mps, state.leg_left_acc_mps2, dt, tau)
            acc_r = filtered_rate(state.leg_right_rate_mps, inp.leg_right_rate_mps, state.leg_right_acc_mps2,
                                  dt, tau)
            acc_t = filtered_rate(state.trunk_rate_radps, inp.trunk_rate_radps, state.trunk_acc_radps2, dt, tau)
        else:
            acc_l = acc_r = acc_t = 0.0
        st = pendulum_state(model, inp.leg_left_m, inp.leg_right_m, inp.trunk_rad,
                            inp.leg_left_rate_mps, inp.leg_right_rate_mps, inp.trunk_rate_radps,
                            acc_l, acc_r, acc_t)
        if abs(st.edging_rad - inp.edging_rad) > self.mismatch_rad:
            status |= ControlStatus.EDGING_MISMATCH
        gy, gz = lateral_gravity(inp.phi_rad, inp.slope_rad)
        a_r = v * v * inp.kappa_meas_1pm
        ne = newton_euler(model, st, gy, gz, a_r, inp.kappa_meas_1pm)
        region = support_region(model, inp.leg_left_m, inp.leg_right_m)
        if ne.status is ZmpStatus.OK:
            zmp_y = ne.zmp_y_m
            index = stability_index(zmp_y, region)
        else:
            zmp_y = region.msp_y_m
            index = NO_SUPPORT_STABILITY_INDEX
            status |= ControlStatus.NO_SUPPORT
        if index < 0.0:
            status |= ControlStatus.ZMP_OUTSIDE
        if started:
            index_rate = filtered_rate(state.stability_index, index, state.stability_index_rate_1ps, dt,
                                       self.rate_tau_s)
            jerk = filtered_rate(state.radial_accel_mps2, a_r, state.radial_jerk_mps3, dt, self.rate_tau_s)
        else:
            index_rate = 0.0
            jerk = 0.0

        # ---- 2. edging: inverse interaction model, stability cap ------------------------------------
        cmd = self.inverse.edging(inp.kappa_cmd_1pm, v, gz)
        if cmd.status is EdgingStatus.SATURATED:
            status |= ControlStatus.EDGING_SATURATED
        ff = cmd.edging_rad
        capped = stable_edging(model, self.ski, ff, v, cmd.depth_m, gy, gz, self.index_floor)
        if capped != ff:
            status |= ControlStatus.EDGING_CAPPED

        # ---- 3. preview: where the legs are heading ----------------------------------------------------
        limit = self.trunk_limit_rad
        trunk_ref = state.trunk if started else AxisState(_clip(inp.trunk_rad, -limit, limit),
                                                          _clip(inp.trunk_rate_radps, -self.trunk_speed_radps,
                                                                self.trunk_speed_radps), 0.0)
        a_goal = v * v * carving_curvature(self.ski, capped, cmd.depth_m)
        e_goal = (static_zmp_y(model, capped, trunk_ref.value, gy, gz, a_goal) * math.cos(capped)
                  / (0.5 * model.spacing_m))
        index_goal = 1.0 - e_goal * e_goal
        bal = static_balancing_trunk(model, capped, gy, gz, a_goal, limit)
        if bal.status is not BalanceStatus.OK:
            status |= ControlStatus.TORSO_SATURATED

        # ---- 4. fuzzy regulator --------------------------------------------------------------------------
        saturation = 1.0 if self.locked or limit <= 0.0 else min(abs(bal.needed_rad) / limit, 1.0)
        fz = self.fuzzy.evaluate(min(index, index_goal), index_rate, abs(jerk), saturation)
        if fz.status is not FuzzyStatus.OK:
            status |= ControlStatus.FUZZY_NO_RULE
        w_trunk = _clip(fz.trunk, 0.0, 1.0)
        u_legs = _clip(fz.legs, 0.0, 1.0)

        # ---- 5. trunk --------------------------------------------------------------------------------------
        trunk_target = 0.0 if self.locked else w_trunk * bal.trunk_rad
        trunk_ref = self.trunk_axis.step(trunk_ref, trunk_target, dt)
        if abs(trunk_ref.value - trunk_target) > 1e-9:
            status |= ControlStatus.TRUNK_RATE_LIMITED

        # ---- 6. legs: fuzzy correction, inverse kinematics ------------------------------------------
        reduced = max(0.0, abs(capped) - u_legs * self.correction_max_rad)
        target = math.copysign(reduced, capped)
        if reduced < abs(capped):
            status |= ControlStatus.EDGING_REDUCED
        stroke = self.stroke_m
        if started:
            legs_ref = state.legs
        else:
            legs_ref = AxisState(_clip(0.5 * (inp.leg_right_m - inp.leg_left_m), -stroke, stroke),
                                 _clip(0.5 * (inp.leg_right_rate_mps - inp.leg_left_rate_mps),
                                       -self.leg_speed_mps, self.leg_speed_mps), 0.0)
        delta_target = _clip(leg_offset_for_edging(model, target), -stroke, stroke)

        # ---- 7. smooth references ------------------------------------------------------------------------
        legs_ref = self.legs_axis.step(legs_ref, delta_target, dt)
        if abs(legs_ref.value - delta_target) > 1e-9:
            status |= ControlStatus.LEGS_RATE_LIMITED
        delta = legs_ref.value

        new_state = ControllerState(True, inp.t_s, legs_ref, trunk_ref,
                                    inp.leg_left_rate_mps, inp.leg_right_rate_mps, inp.trunk_rate_radps,
                                    acc_l, acc_r, acc_t, index, index_rate, a_r, jerk)
        out = ControllerOutput(
            t_s=inp.t_s,
            leg_left_m=-delta,
            leg_right_m=delta,
            trunk_rad=trunk_ref.value,
            leg_left_rate_mps=-legs_ref.rate,
            leg_right_rate_mps=legs_ref.rate,
            trunk_rate_radps=trunk_ref.rate,
            edging_cmd_rad=math.atan2(2.0 * delta, model.spacing_m),
            edging_target_rad=target,
            edging_ff_rad=ff,
            edging_stable_rad=capped,
            edging_correction_rad=capped - target,
            penetration_m=cmd.depth_m,
            zmp_y_est_m=zmp_y,
            msp_y_m=region.msp_y_m,
            support_half_width_m=region.half_width_m,
            stability_index=index,
            stability_index_rate_1ps=index_rate,
            stability_index_goal=index_goal,
            normal_force_n=ne.normal_force_n,
            radial_accel_mps2=a_r,
            radial_jerk_mps3=jerk,
            trunk_balance_rad=bal.trunk_rad,
            torso_saturation=saturation,
            fuzzy_trunk=w_trunk,
            fuzzy_legs=u_legs,
            status=status,
        )
        return new_state, out
