"""The stability controller of paper section 3 (DESIGN.md section 5): curvature command to joint targets.

Each tick (``StabilityController.step``; the pure form is ``advance(state, input)``):

1. ZMP estimate: the measured joints (accelerations from their filtered rates) through the recursive
   Newton-Euler pass of the lateral pendulum on the inclined snow with per-body radial accelerations
   v^2 / R_i (eqs. 4, 9-13), moved from the pivot onto the snow under the skis' low edges; support
   region on the low edges (``control.stability``) and stability index Phi (eq. 14).
2. Edging, the legs' chain. It never reads the torso mode, so ``locked`` and ``controlled`` carve the
   same turns (paper: "In both cases performed turns were the same"). The curvature command goes
   through the inverse interaction model (eq. 2; penetration depth from the nominal ski load), clipped
   at max edging and the leg stroke. In Howe's region (command at or above the 5 deg curvature) the
   radius is nearly flat (8.7 m at 5 deg, 6.5 m at 35 deg) while the lean that balances a turn grows
   with v^2 (7.5 deg at 2 m/s, 16 at 4, 23.5 at 5, on the edges): the edging is chosen within the band
   [kappa, (1 + edging_curvature_tolerance) kappa] to put the upright robot's ZMP on the MSP
   (``balanced_edging``; the paper's redundancy: "turn radius depends only on inclination of skies").
   Below 5 deg the curvature is linear in edging and nothing is gained: the gentle turn at speed leans
   short of its radial load and the trunk carries the unbalance ("transition from straight to turn
   phase when at high speed large radial force appear, but the skier is still in almost upright
   position"). Then the edging is capped where the turn it carves at this speed would leave the
   standing-still index below ``edging_index_floor`` on the inner side (low speed, gravity dominated).
   The snow gives under the more loaded ski and the base rolls short of the leg kinematics (0.1-0.5
   deg; the carve follows the roll): the low-passed deficit is added to the leg targets, otherwise the
   better balanced controlled robot would carve ~2 % wider and the tracks drift apart.
3. Need: the index the legs alone give (trunk upright and still), in the states the trunk must be ready
   for: now (the estimate with the trunk's static share and its acceleration's reaction removed), where
   the legs' reference will be ``trunk_preview_s`` later (moving on at its rate, up to its target or,
   when it cannot stop there, its stopping point; with the ZMP shift of its braking, -0.16 m per
   m/s^2), and on the way, the 5 deg lean if the legs cross it (Howe's curvature is still full there: a
   turn left or entered at speed has its worst moment at 5 deg). Phi_need, the lowest, is the fuzzy
   regulator's index; the trunk lean that keeps all of these states furthest inside (minimax of
   |e_i + k_i q|, e = (y_ZMP - y_MSP) / b_sr, k its trunk sensitivity) is the balancing lean. The
   trunk is slow, and every trunk acceleration first pushes the ZMP the wrong way (an inverted pendulum
   is non-minimum phase): it has to start before the need arrives, and not toward one side when the
   next state needs the other.
4. Fuzzy regulator (section 3.3, rules as data in ``FuzzyConfig``, the paper's 0.5 threshold): the trunk
   authority w from Phi_need, its rate, |movement| and the torso saturation (the balancing lean over
   the trunk's range); the leg correction u from the same rules read at what the trunk's best lean
   leaves of the goal's instability ("in cases when with torso we can not compensate excessive external
   forces, we have to use legs"). None of these inputs depends on the torso mode (a locked torso is not
   "saturated": its legs act as if it were free, so the turns stay the same). w is released slowly
   (``trunk_release_s``): a need flickering above the threshold within a turn does not send the trunk
   back and forth.
5. Trunk: ``locked`` holds 0; ``controlled`` heads for w x (balancing lean), within +-trunk_max, along a
   critically damped second-order reference (``trunk_omega_radps``, rate/accel/jerk limited): index
   below 0.5, w ~ 1, slow motion toward stability; above 0.5, w ~ 0, back to zero (the legs keep
   stability). Its trunk inertia about the snow is ~1 kg m^2: 1 rad/s^2 moves the ZMP 0.6 cm the wrong
   way, so small moves are gentle and only large ones use the 3 rad/s^2 limit (a time-optimal profile
   would kick the ZMP by 2 cm for any move, however small).
6. Legs: the fuzzy legs take u x edging_correction_max off the edging's magnitude ("torso saturated,
   the legs reduce edging"); inverse kinematics theta -> (q_l, q_r) = (-delta, +delta),
   delta = (s/2) tan theta, l kept constant; a jerk-, acceleration- and rate-limited reference (every
   leg acceleration moves the ZMP: a 0.5 m/s leg-speed step throws the robot).

Every target lies within the joint limits: legs +-leg_stroke, trunk +-min(trunk_max, trunk_range).
The controller reads no clock: time comes with each input (t_s).

Regime where the paper's comparison holds in the simulator (tests/control/test_control_closed_sim.py):
kappa = 0.13 sin(2 pi t / 6 s) on a constant 5.5 deg slope, start 2 m/s (heading -18 deg, centring the
sine's swing), 105 m: speed 2 -> 4.8 m/s, first turns carved at ~22 deg with the outer ski at ~14 %
(locked); locked reaches index 0 in the exits at speed, controlled keeps ~0.2; tracks within 5 cm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

from autoski.foundation.frozen import quick_init
from autoski.foundation.physics import GRAVITY_MPS2, INVERSE_REGION_RAD, carving_curvature
from autoski.foundation.records import RobotConfig, SkiConfig, SnowConfig
from control.config import ControllerConfig
from control.estimation import filtered_rate
from control.fuzzy import FuzzyRegulator, FuzzyStatus
from control.inverse_model import EdgingStatus, InverseInteractionModel, edging_for_curvature_fast
from control.lateral_model import LateralModel, leg_offset_for_edging, pendulum_state
from control.messages import ControllerInput, ControllerOutput, ControlStatus
from control.motion import AxisLimits, AxisState, CriticallyDampedAxis, JerkLimitedAxis
from control.stability import (
    SupportRegion,
    balanced_edging,
    stability_index,
    stable_edging,
    static_offset,
    static_zmp_y,
    support_region,
    trunk_sensitivity,
    zmp_on_snow,
)
from control.zmp import ZmpStatus, lateral_gravity, newton_euler

# the status bits as plain ints while a tick runs (``ControlStatus`` once, at the end: Flag arithmetic is slow)
_EDGING_BALANCED = ControlStatus.EDGING_BALANCED.value
_EDGING_CAPPED = ControlStatus.EDGING_CAPPED.value
_EDGING_MISMATCH = ControlStatus.EDGING_MISMATCH.value
_EDGING_REDUCED = ControlStatus.EDGING_REDUCED.value
_EDGING_SATURATED = ControlStatus.EDGING_SATURATED.value
_FUZZY_NO_RULE = ControlStatus.FUZZY_NO_RULE.value
_LEGS_RATE_LIMITED = ControlStatus.LEGS_RATE_LIMITED.value
_NO_SUPPORT = ControlStatus.NO_SUPPORT.value
_TIME_STEP_INVALID = ControlStatus.TIME_STEP_INVALID.value
_TORSO_SATURATED = ControlStatus.TORSO_SATURATED.value
_TRUNK_RATE_LIMITED = ControlStatus.TRUNK_RATE_LIMITED.value
_ZMP_OUTSIDE = ControlStatus.ZMP_OUTSIDE.value
_control_status = lru_cache(maxsize=None)(ControlStatus)  # the Flag of a tick's bits (the Enum call costs 1.5 us)
NO_SUPPORT_STABILITY_INDEX = -1.0  # reported when the estimated normal force is not positive
MAX_STEP_S = 1.0                   # a larger (or non-positive) time step is replaced by the nominal one


@quick_init
@dataclass(frozen=True)
class ControllerState:
    """All the controller carries from one tick to the next.

    ``legs`` is the reference of delta = q_right = -q_left (m, m/s, m/s^2), ``trunk`` the trunk
    reference; the ``*_rate_*`` fields are the previous measured joint rates, the ``*_acc_*`` fields
    their filtered differences; then the fuzzy regulator's index (Phi_need) and the radial
    acceleration with their filtered rates.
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
    need_index: float
    need_index_rate_1ps: float
    radial_accel_mps2: float
    radial_jerk_mps3: float
    roll_deficit_rad: float
    trunk_authority: float


INITIAL_STATE = ControllerState(
    started=False, t_s=0.0, legs=AxisState(0.0, 0.0, 0.0), trunk=AxisState(0.0, 0.0, 0.0),
    leg_left_rate_mps=0.0, leg_right_rate_mps=0.0, trunk_rate_radps=0.0,
    leg_left_acc_mps2=0.0, leg_right_acc_mps2=0.0, trunk_acc_radps2=0.0,
    need_index=1.0, need_index_rate_1ps=0.0, radial_accel_mps2=0.0, radial_jerk_mps3=0.0,
    roll_deficit_rad=0.0, trunk_authority=0.0,
)


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


def _minimax_lean(es: list[float], ks: list[float]) -> float:
    """argmin over q of max_i |e_i + k_i q| (all k_i > 0): the trunk lean that keeps every state furthest inside.

    Linear in q (the trunk's static share, to first order: 4.5 % short at 30 deg); the optimum is a root
    -e_i / k_i or a crossing e_i + k_i q = -(e_j + k_j q) of the highest and the lowest line.
    """
    best_q = 0.0
    best = math.inf
    n = len(es)
    for i in range(n):
        cands = [-es[i] / ks[i]]
        for j in range(i + 1, n):
            cands.append(-(es[i] + es[j]) / (ks[i] + ks[j]))
        for q in cands:
            worst = 0.0
            for e, k in zip(es, ks):
                x = abs(e + k * q)
                if x > worst:
                    worst = x
            if worst < best - 1e-12:
                best, best_q = worst, q
    return best_q


class StabilityController:
    """Curvature command -> leg and trunk targets, with the paper's ZMP-based torso/leg regulation."""

    def __init__(self, *, controller: ControllerConfig, robot: RobotConfig, ski: SkiConfig, snow: SnowConfig,
                 dt_s: float) -> None:
        """``controller``: its section; the robot on its skis (the lateral model), the snow (the inverse model's
        penetration depth); ``dt_s``: the nominal control period."""
        ctl = controller
        self.model = LateralModel.from_config(robot, ski, math.radians(ctl.edge_contact_deg))
        self.ski = ski
        self.locked = ctl.torso == "locked"
        self.max_edging_rad = min(math.radians(ctl.max_edging_deg), self.model.max_edging_rad)
        self.inverse = InverseInteractionModel(ski, snow, self.model.mass_kg, self.max_edging_rad)
        self.fuzzy = FuzzyRegulator(ctl.fuzzy)
        self.nominal_dt_s = dt_s
        self.stroke_m = robot.leg_stroke_m
        self.leg_speed_mps = min(ctl.leg_speed_mps, robot.leg_speed_limit_mps)
        self.trunk_speed_radps = min(ctl.trunk_speed_radps, robot.trunk_speed_limit_radps)
        self.trunk_limit_rad = min(math.radians(ctl.trunk_max_deg), self.model.trunk_range_rad)
        self.correction_max_rad = math.radians(ctl.edging_correction_max_deg)
        self.tolerance = ctl.edging_curvature_tolerance
        self.preview_s = ctl.trunk_preview_s
        self.release_s = ctl.trunk_release_s
        self.index_floor = ctl.edging_index_floor
        self.rate_tau_s = ctl.rate_filter_tau_s
        self.accel_tau_s = ctl.accel_filter_tau_s
        self.mismatch_rad = math.radians(ctl.edging_mismatch_deg)
        self.compliance_tau_s = ctl.roll_compliance_tau_s
        self.deficit_max_rad = math.radians(ctl.roll_deficit_max_deg)
        self.legs_accel_mps2 = ctl.leg_accel_mps2
        # the ZMP's shift per unit acceleration of the leg offset delta, standing upright (Newton-Euler)
        still = newton_euler(self.model, pendulum_state(self.model, 0.0, 0.0, 0.0), 0.0, GRAVITY_MPS2, 0.0, 0.0)
        moving = newton_euler(self.model, pendulum_state(self.model, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 1.0),
                              0.0, GRAVITY_MPS2, 0.0, 0.0)
        self.zmp_per_leg_accel_m = moving.zmp_y_m - still.zmp_y_m
        turning = newton_euler(self.model, pendulum_state(self.model, 0.0, 0.0, 0.0, trunk_acc_radps2=1.0),
                               0.0, GRAVITY_MPS2, 0.0, 0.0)
        self.zmp_per_trunk_accel_m = turning.zmp_y_m - still.zmp_y_m
        self.legs_axis = JerkLimitedAxis(AxisLimits(self.leg_speed_mps, ctl.leg_accel_mps2, ctl.leg_jerk_mps3,
                                                    -self.stroke_m, self.stroke_m), self.nominal_dt_s)
        self.trunk_axis = CriticallyDampedAxis(AxisLimits(self.trunk_speed_radps, ctl.trunk_accel_radps2,
                                                          ctl.trunk_jerk_radps3, -self.trunk_limit_rad,
                                                          self.trunk_limit_rad), ctl.trunk_omega_radps)
        self.state = INITIAL_STATE

    def reset(self) -> None:
        """Forget everything: the next step starts the references from the measured joints."""
        self.state = INITIAL_STATE

    def step(self, inp: ControllerInput) -> ControllerOutput:
        """One control tick: advance the held state and return the joint targets."""
        self.state, out = self.advance(self.state, inp)
        return out

    def edging_for_command(self, kappa_1pm: float, speed_mps: float, gravity_y_mps2: float,
                           gravity_z_mps2: float) -> tuple[float, float, float, float, ControlStatus]:
        """The legs' chain before the fuzzy correction: (feed-forward, balanced, capped, depth, status)."""
        ff, balanced, capped, depth, status = _edging(self.inverse, self.model, self.ski, self.tolerance,
                                                      self.max_edging_rad, self.index_floor, kappa_1pm, speed_mps,
                                                      gravity_y_mps2, gravity_z_mps2)
        return ff, balanced, capped, depth, ControlStatus(status)

    def advance(self, state: ControllerState, inp: ControllerInput) -> tuple[ControllerState, ControllerOutput]:
        """The pure tick: (state, input) -> (next state, output); ``self`` holds only constants."""
        model = self.model
        limit = self.trunk_limit_rad
        started = state.started
        status = 0
        dt = inp.t_s - state.t_s
        if not started:
            dt = self.nominal_dt_s
        elif not 0.0 < dt <= MAX_STEP_S:
            dt = self.nominal_dt_s
            status = _TIME_STEP_INVALID
        # ---- 1.-4. ZMP estimate, edging, need, fuzzy regulator (the functions below the class)
        est = _zmp_estimate(model, state, inp, dt, self.accel_tau_s, self.rate_tau_s, self.mismatch_rad,
                            self.compliance_tau_s, self.deficit_max_rad, self.zmp_per_trunk_accel_m)
        ff, balanced, capped, depth, edging_status = _edging(self.inverse, model, self.ski, self.tolerance,
                                                             self.max_edging_rad, self.index_floor,
                                                             inp.kappa_cmd_1pm, inp.speed_mps, est.gy, est.gz)
        need = _need(model, self.ski, limit, self.legs_accel_mps2, self.preview_s, self.zmp_per_leg_accel_m,
                     self.rate_tau_s, state, inp, dt, est, capped, depth)
        saturation, w_trunk, u_legs, fuzzy_status = _regulate(self.fuzzy, limit, self.release_s,
                                                              state.trunk_authority, dt, need, est.jerk)
        status |= est.status | edging_status | need.status | fuzzy_status
        # ---- 5. trunk
        trunk = state.trunk if started else AxisState(_clip(inp.trunk_rad, -limit, limit),
                                                      _clip(inp.trunk_rate_radps, -self.trunk_speed_radps,
                                                            self.trunk_speed_radps), 0.0)
        trunk_target = 0.0 if self.locked else w_trunk * need.trunk_balance
        trunk = self.trunk_axis.step(trunk, trunk_target, dt)
        if abs(trunk.value - trunk_target) > 1e-9:
            status |= _TRUNK_RATE_LIMITED
        # ---- 6. legs: fuzzy correction, inverse kinematics
        reduced = max(0.0, abs(capped) - u_legs * self.correction_max_rad)
        target = math.copysign(reduced, capped)
        if reduced < abs(capped):
            status |= _EDGING_REDUCED
        stroke = self.stroke_m
        if started:
            legs = state.legs
        else:
            legs = AxisState(_clip(0.5 * (inp.leg_right_m - inp.leg_left_m), -stroke, stroke),
                             _clip(0.5 * (inp.leg_right_rate_mps - inp.leg_left_rate_mps),
                                   -self.leg_speed_mps, self.leg_speed_mps), 0.0)
        delta_target = _clip(leg_offset_for_edging(model, target), -stroke, stroke)
        # ---- 7. smooth references
        legs = self.legs_axis.step(legs, delta_target, dt)
        if abs(legs.value - delta_target) > 1e-9:
            status |= _LEGS_RATE_LIMITED
        delta = _clip(legs.value + 0.5 * model.spacing_m * est.roll_deficit, -stroke, stroke)
        new_state = ControllerState(
            started=True, t_s=inp.t_s, legs=legs, trunk=trunk,
            leg_left_rate_mps=inp.leg_left_rate_mps, leg_right_rate_mps=inp.leg_right_rate_mps,
            trunk_rate_radps=inp.trunk_rate_radps,
            leg_left_acc_mps2=est.acc_l, leg_right_acc_mps2=est.acc_r, trunk_acc_radps2=est.acc_t,
            need_index=need.need, need_index_rate_1ps=need.need_rate,
            radial_accel_mps2=est.a_r, radial_jerk_mps3=est.jerk,
            roll_deficit_rad=est.roll_deficit, trunk_authority=w_trunk,
        )
        return new_state, _output(inp, model.spacing_m, est, ff, balanced, capped, depth, need, saturation, w_trunk,
                                  u_legs, trunk, legs, target, delta, status)


# ------------------------------------------------------------------------------------------ the sections of a tick
# Sections 1-4 of ``StabilityController.advance``, in order: each a function of the previous state, the input,
# the sections before it and the controller's constants (passed in), its status bits plain ints. Sections 5-7
# (a few lines each) stay inline in ``advance``: as functions their call overhead cost the tick ~1.5 % more. The
# records are plain slotted dataclasses (a NamedTuple's fields read slower, a frozen dataclass builds slower).


@dataclass(slots=True)
class _Estimate:
    """Section 1: the measured state's ZMP and stability index, and what the next state keeps of it."""

    acc_l: float  # filtered accelerations of the measured joints
    acc_r: float
    acc_t: float
    theta: float  # the edging of the leg kinematics
    roll_deficit: float  # low-passed: how far the base rolls short of theta
    gy: float  # gravity in the lateral plane
    gz: float
    a_r: float  # radial acceleration v^2 kappa_meas
    jerk: float  # its filtered rate
    supported: bool  # positive normal force (else the indices are NO_SUPPORT_STABILITY_INDEX)
    normal_force_n: float
    region: SupportRegion
    zmp_y: float
    upright_y: float  # the ZMP of the same robot with its trunk upright and still
    phi: float  # stability index (eq. 14)
    phi_upright: float  # and with the trunk upright and still
    status: int


@dataclass(slots=True)
class _Need:
    """Section 3: the index the legs alone give and the trunk lean that serves it best."""

    e_goal: float  # (y_ZMP - y_MSP) / b_sr where the legs are heading, trunk upright
    need: float  # Phi_need: the lowest index now, on the way and at the preview
    need_rate: float  # its filtered rate
    q_free: float  # the balancing lean (minimax), unlimited
    trunk_balance: float  # the balancing lean within the trunk's limit
    q_goal: float  # the lean that centres the goal's ZMP, unlimited
    index_best: float  # the goal's index with the trunk's best lean within its limit
    status: int


def _zmp_estimate(model: LateralModel, state: ControllerState, inp: ControllerInput, dt: float, accel_tau_s: float,
                  rate_tau_s: float, mismatch_rad: float, compliance_tau_s: float, deficit_max_rad: float,
                  zmp_per_trunk_accel_m: float) -> _Estimate:
    """Section 1: the measured joints through Newton-Euler (eqs. 4, 9-13), the ZMP moved onto the snow, the
    support region and the stability index (eq. 14); the roll deficit and the radial jerk (movement)."""
    status = 0
    started = state.started
    if started:
        tau = accel_tau_s
        acc_l = filtered_rate(state.leg_left_rate_mps, inp.leg_left_rate_mps, state.leg_left_acc_mps2, dt, tau)
        acc_r = filtered_rate(state.leg_right_rate_mps, inp.leg_right_rate_mps, state.leg_right_acc_mps2, dt, tau)
        acc_t = filtered_rate(state.trunk_rate_radps, inp.trunk_rate_radps, state.trunk_acc_radps2, dt, tau)
    else:
        acc_l = acc_r = acc_t = 0.0
    st = pendulum_state(model, inp.leg_left_m, inp.leg_right_m, inp.trunk_rad,
                        inp.leg_left_rate_mps, inp.leg_right_rate_mps, inp.trunk_rate_radps,
                        acc_l, acc_r, acc_t)
    theta = st.edging_rad
    # the snow gives under the more loaded ski: the base rolls short of the leg kinematics (and the
    # carve follows the roll); a low-passed estimate of the deficit is added to the leg targets
    deficit = theta - inp.edging_rad
    roll_deficit = state.roll_deficit_rad
    if abs(deficit) > mismatch_rad:
        status |= _EDGING_MISMATCH
    elif started:
        roll_deficit += dt / (compliance_tau_s + dt) * (_clip(deficit, -deficit_max_rad, deficit_max_rad)
                                                        - roll_deficit)
    gy, gz = lateral_gravity(inp.phi_rad, inp.slope_rad)
    v = inp.speed_mps
    a_r = v * v * inp.kappa_meas_1pm
    ne = newton_euler(model, st, gy, gz, a_r, inp.kappa_meas_1pm)
    region = support_region(model, inp.leg_left_m, inp.leg_right_m)
    supported = ne.status is ZmpStatus.OK
    if supported:
        zmp_y = zmp_on_snow(ne.zmp_y_m, theta, model, ne.lateral_force_n / ne.normal_force_n)
        index = stability_index(zmp_y, region)
        # the same robot with its trunk upright and still (the trunk's static share of the ZMP and the
        # reaction of its acceleration removed)
        upright_y = zmp_y - (static_zmp_y(model, theta, inp.trunk_rad, gy, gz, a_r)
                             - static_zmp_y(model, theta, 0.0, gy, gz, a_r)) - zmp_per_trunk_accel_m * acc_t
        index_upright = stability_index(upright_y, region)
    else:
        zmp_y = upright_y = region.msp_y_m
        index = index_upright = NO_SUPPORT_STABILITY_INDEX
        status |= _NO_SUPPORT
    if index < 0.0:
        status |= _ZMP_OUTSIDE
    jerk = filtered_rate(state.radial_accel_mps2, a_r, state.radial_jerk_mps3, dt, rate_tau_s) if started else 0.0
    return _Estimate(acc_l, acc_r, acc_t, theta, roll_deficit, gy, gz, a_r, jerk, supported, ne.normal_force_n,
                     region, zmp_y, upright_y, index, index_upright, status)


def _edging(inverse: InverseInteractionModel, model: LateralModel, ski: SkiConfig, tolerance: float,
            max_edging_rad: float, index_floor: float, kappa_1pm: float, speed_mps: float, gravity_y_mps2: float,
            gravity_z_mps2: float) -> tuple[float, float, float, float, int]:
    """Section 2: the curvature command through the inverse interaction model (eq. 2), balanced within the
    curvature tolerance in Howe's region, capped at the standing-still index floor: (feed-forward, balanced,
    capped, penetration depth, status)."""
    status = 0
    cmd = inverse.edging(kappa_1pm, speed_mps, gravity_z_mps2)
    if cmd.status is EdgingStatus.SATURATED:
        status |= _EDGING_SATURATED
    ff = cmd.edging_rad
    balanced = ff
    if tolerance > 0.0 and abs(ff) >= INVERSE_REGION_RAD and cmd.status is EdgingStatus.OK:
        hi = edging_for_curvature_fast(ski, (1.0 + tolerance) * kappa_1pm, cmd.depth_m, max_edging_rad)
        balanced = balanced_edging(model, ski, ff, hi, speed_mps, cmd.depth_m, gravity_y_mps2, gravity_z_mps2)
        if balanced != ff:
            status |= _EDGING_BALANCED
    capped = stable_edging(model, ski, balanced, speed_mps, cmd.depth_m, gravity_y_mps2, gravity_z_mps2, index_floor)
    if capped != balanced:
        status |= _EDGING_CAPPED
    return ff, balanced, capped, cmd.depth_m, status


def _legs_preview(legs_now: float, legs_rate: float, legs_goal: float, accel_mps2: float,
                  preview_s: float) -> tuple[float, float]:
    """(where the legs' reference will be ``preview_s`` later, its acceleration on arrival there).

    It moves on at its rate as far as the target or as far as it needs to stop (a reference moving away
    from its target, or too fast to stop on it, runs on), braking on arrival; at rest, it accelerates
    toward the target."""
    legs_brake = 0.0
    if legs_rate != 0.0:
        legs_stop = legs_now + legs_rate * abs(legs_rate) / (2.0 * accel_mps2)
        if (legs_goal - legs_now) * legs_rate > 0.0 and abs(legs_goal - legs_now) > abs(legs_stop - legs_now):
            legs_stop = legs_goal
        ahead = legs_now + legs_rate * preview_s
        legs_pred = _clip(ahead, min(legs_now, legs_stop), max(legs_now, legs_stop))
        if legs_pred != ahead:
            run = abs(legs_stop - legs_now)
            need_brake = legs_rate * legs_rate / (2.0 * run) if run > 0.0 else accel_mps2
            legs_brake = -math.copysign(min(need_brake, accel_mps2), legs_rate)
    else:
        reach = 0.5 * accel_mps2 * preview_s * preview_s
        legs_pred = _clip(legs_goal, legs_now - reach, legs_now + reach)
    return legs_pred, legs_brake


def _need(model: LateralModel, ski: SkiConfig, limit: float, legs_accel_mps2: float, preview_s: float,
          zmp_per_leg_accel_m: float, rate_tau_s: float, state: ControllerState, inp: ControllerInput, dt: float,
          est: _Estimate, capped: float, depth: float) -> _Need:
    """Section 3: the index the legs alone give (trunk upright) now, on the way and where the legs are heading;
    the lowest is Phi_need, and the trunk lean that keeps all of them furthest inside the balancing lean.

    e = (y_ZMP - y_MSP) / b_sr (Phi = 1 - e^2) at each state, and its sensitivity k to the trunk."""
    v = inp.speed_mps
    gy, gz, theta = est.gy, est.gz, est.theta
    a_goal = v * v * carving_curvature(ski, capped, depth)
    e_goal = static_offset(model, capped, 0.0, gy + a_goal, gz)
    k_goal = trunk_sensitivity(model, capped, gy + a_goal, gz)
    region = est.region
    e_now = (est.upright_y - region.msp_y_m) / region.half_width_m
    k_now = trunk_sensitivity(model, theta, gy + est.a_r, gz)
    # where the legs will be when a trunk motion started now takes effect
    started = state.started
    legs_now = state.legs.value if started else 0.5 * (inp.leg_right_m - inp.leg_left_m)
    legs_rate = state.legs.rate if started else 0.0
    legs_pred, legs_brake = _legs_preview(legs_now, legs_rate, leg_offset_for_edging(model, capped),
                                          legs_accel_mps2, preview_s)
    theta_pred = math.atan2(2.0 * legs_pred, model.spacing_m)
    lat_pred = gy + v * v * carving_curvature(ski, theta_pred, depth)
    # braking the lean moves the ZMP too (an inverted pendulum): -0.16 m per m/s^2 of delta at 0 deg
    cp = math.cos(theta_pred)
    e_brake = zmp_per_leg_accel_m * cp * cp * legs_brake * cp / (0.5 * model.spacing_m)
    es = [e_now, static_offset(model, theta_pred, 0.0, lat_pred, gz) + e_brake]
    ks = [k_now, trunk_sensitivity(model, theta_pred, lat_pred, gz)]
    # on the way: Howe's curvature stays near its 5 deg value down to 5 deg of edging, so a turn left
    # (or entered) at speed passes the lean of 5 deg with the full radial load
    for bound in (INVERSE_REGION_RAD, -INVERSE_REGION_RAD):
        if (theta - bound) * (theta_pred - bound) < 0.0:
            lat = gy + v * v * carving_curvature(ski, bound, depth)
            es.append(static_offset(model, bound, 0.0, lat, gz))
            ks.append(trunk_sensitivity(model, bound, lat, gz))
    worst = max(abs(e) for e in es)
    need = 1.0 - worst * worst if est.supported else NO_SUPPORT_STABILITY_INDEX
    # the trunk lean that keeps all of them furthest inside (minimax of |e + k q|, k > 0)
    q_free = _minimax_lean(es, ks)
    trunk_balance = _clip(q_free, -limit, limit)
    status = _TORSO_SATURATED if trunk_balance != q_free else 0
    need_rate = filtered_rate(state.need_index, need, state.need_index_rate_1ps, dt, rate_tau_s) if started else 0.0
    # what the trunk's best lean (within its range) leaves of the goal's instability: the legs' business
    q_goal = -e_goal / k_goal
    e_best = e_goal + k_goal * _clip(q_goal, -limit, limit)
    return _Need(e_goal, need, need_rate, q_free, trunk_balance, q_goal, 1.0 - e_best * e_best, status)


def _regulate(fuzzy: FuzzyRegulator, limit: float, release_s: float, trunk_authority: float, dt: float,
              need: _Need, jerk: float) -> tuple[float, float, float, int]:
    """Section 4: the fuzzy regulator (section 3.3), its inputs independent of the torso mode: (torso saturation,
    trunk authority w, leg correction u, status). w comes from the need (trunk upright) and is released slowly
    from ``trunk_authority``; u from what even the trunk's best lean at the goal leaves ("when with torso we can
    not compensate ... we have to use legs")."""
    saturation = 1.0 if limit <= 0.0 else min(abs(need.q_free) / limit, 1.0)
    saturation_goal = 1.0 if limit <= 0.0 else min(abs(need.q_goal) / limit, 1.0)
    movement = abs(jerk)
    fz = fuzzy.evaluate_split((need.need, need.need_rate, movement, saturation),
                              (need.index_best, need.need_rate, movement, saturation_goal))
    status = _FUZZY_NO_RULE if fz.status is not FuzzyStatus.OK else 0
    # released slowly: a need that flickers above the threshold within a turn does not send the trunk back
    # and forth (each start pushes the ZMP the wrong way)
    w_fuzzy = _clip(fz.trunk, 0.0, 1.0)
    w_trunk = max(w_fuzzy, trunk_authority - dt / release_s) if release_s > 0.0 else w_fuzzy
    return saturation, w_trunk, _clip(fz.legs, 0.0, 1.0), status


def _output(inp: ControllerInput, spacing_m: float, est: _Estimate, ff: float, balanced: float, capped: float,
            depth: float, need: _Need, saturation: float, w_trunk: float, u_legs: float, trunk: AxisState,
            legs: AxisState, target: float, delta: float, status: int) -> ControllerOutput:
    """The joint targets and what the tick found on the way."""
    return ControllerOutput(
        t_s=inp.t_s,
        leg_left_m=-delta,
        leg_right_m=delta,
        trunk_rad=trunk.value,
        leg_left_rate_mps=-legs.rate,
        leg_right_rate_mps=legs.rate,
        trunk_rate_radps=trunk.rate,
        edging_cmd_rad=math.atan2(2.0 * delta, spacing_m),
        edging_target_rad=target,
        edging_ff_rad=ff,
        edging_balanced_rad=balanced,
        edging_stable_rad=capped,
        edging_correction_rad=capped - target,
        penetration_m=depth,
        zmp_y_est_m=est.zmp_y,
        msp_y_m=est.region.msp_y_m,
        support_half_width_m=est.region.half_width_m,
        stability_index=est.phi,
        stability_index_upright=est.phi_upright,
        stability_index_goal=1.0 - need.e_goal * need.e_goal,
        stability_index_need=need.need,
        stability_index_need_rate_1ps=need.need_rate,
        stability_index_best=need.index_best,
        normal_force_n=est.normal_force_n,
        radial_accel_mps2=est.a_r,
        radial_jerk_mps3=est.jerk,
        trunk_balance_rad=need.trunk_balance,
        torso_saturation=saturation,
        fuzzy_trunk=w_trunk,
        fuzzy_legs=u_legs,
        status=_control_status(status),
    )
