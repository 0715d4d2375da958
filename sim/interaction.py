"""Ski-snow interaction model (paper 2.2, DESIGN.md section 4): from edging and ski loads to the
skier's motion on the terrain, the effective gravity the robot feels and the energy the snow and
the air take.

Per physics step, given the measured edging theta, the two ski normal loads F_l, F_r and their
lateral positions y_l, y_r in the skier frame S:

- penetration depth of each ski d_i = min(F_i / k_snow, d_max) (linear snow stiffness,
  ``autoski.foundation.physics.penetration_depth_m``);
- each ski's carving curvature from Howe's radius, eq. (2), with the 0-5 deg inverse region
  (``autoski.foundation.physics``);
- the turn centre acts at the force-weighted point between the skis,
  y_w = (F_l y_l + F_r y_r) / (F_l + F_r), with the force-weighted curvature there; the curvature of
  the mid-ski point (the origin of S) and of every body at lateral offset y_i follow from the
  common centre: kappa_i = kappa_w / (1 + kappa_w (y_w - y_i)); the radial acceleration of body i
  is v^2 kappa_i (eq. 4 with R_i = 1 / kappa_i);
- speed: dv/dt = g . u - mu_k N / m - rho CdA v^2 / (2 m) - (skid braking), u the direction of travel,
  N the resultant of the snow-normal and the lateral (edge) loads;
- the terrain's normal curvature k_n along the heading adds v^2 k_n to the normal load;
- effective gravity in S (the co-moving frame's acceleration removed): true gravity in S minus the
  acceleration of the mid-ski point, expressed on the skis' axes.

**Carving and skidding: a Coulomb sideslip model.** The state carries the sideslip beta, the angle in
the snow plane from the skis' heading to the velocity (positive left). While the skis carve (beta = 0)
the edges hold whatever lateral force the carved line needs, F = m (v^2 kappa_carve - g_y), the skis
and the velocity turn together at v kappa_carve. When that force would exceed the edge grip,
|F| > edge_grip N_n (N_n the snow-normal load), the edges let go and the skis slide sideways: the
lateral edge force is then the Coulomb sliding force edge_grip N_n across the skis, opposing the
slip velocity v sin(beta). This is the full-sliding regime of the brush tyre model (Pacejka, "Tyre
and Vehicle Dynamics", ch. 3: past the adhesion limit the lateral force saturates at mu Fz and acts
against the slip), applied to the ski edge as in skidded turns (Komissarov 2018, "Modelling of carving
turns in alpine skiing", arXiv:1812.02539: pure carving only below a critical slope, hybrid partly
skidded turns above). During a skid:
- the velocity turns at (g_perp + F_e cos beta) / v and the edge force brakes it by F_e sin beta
  (F_e sin beta <= 0): braking and turning share one friction circle;
- the skis keep turning as their edged, bent shape steers them, at v cos(beta) kappa_carve (an assumption:
  the robot has no yaw actuator, and the sidecut's steering is the only yaw torque modelled), so beta
  grows while the demand exceeds the grip and shrinks when the demand falls (less edging, lower speed);
- the grip re-engages when beta returns through zero (or the skier nearly stops); |beta| <= 90 deg.
The lateral friction's work on the slip velocity, F_e v sin(beta), is the power the skid dissipates:
carved turns keep their speed, skidded turns lose it.

**Energy.** Each step reports the work of base friction (mu_k N ds), of the skid (|F_e sin beta| ds)
and of drag (0.5 rho CdA v^2 ds) over the distance ds = (v + v') dt / 2 of the step (trapezoid), so
that kinetic energy gained + work dissipated = m g . u ds step by step: over a run the potential
energy lost equals the kinetic energy gained plus the three works (``tests/sim/test_sim_energy.py``).

Pure functions on immutable records: ``turn_curvature`` turns edging and loads into the carved
curvature (once per control period: the loads are measured at that rate), ``advance`` takes the
state and the turn and returns the next state and the step's outputs; ``advance_steps`` runs the
physics steps of one control period (same turn, same local snow normal) in one call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autoski.foundation.frozen import quick_init
from autoski.foundation.physics import GRAVITY_MPS2, carving_curvature, penetration_depth_m
from autoski.foundation.records import AirConfig, SkiConfig, SnowConfig
from sim.terrain import LocalFrame

MAX_SIDESLIP_RAD = 0.5 * math.pi  # sliding fully sideways
REGRIP_SPEED_MPS = 0.05  # below this speed a skid ends (the skier has all but stopped)


@quick_init
@dataclass(frozen=True)
class SkierState:
    """The skier frame S on the terrain (W horizontal coordinates), its speed along the snow and its sideslip.

    ``heading_rad`` is the skis' heading (the x axis of S, the camera's direction); the velocity points
    ``sideslip_rad`` from it in the snow plane (positive left; 0 while the skis carve)."""

    x_m: float
    y_m: float
    heading_rad: float
    speed_mps: float
    distance_m: float = 0.0
    sideslip_rad: float = 0.0


@quick_init
@dataclass(frozen=True)
class SkiContact:
    """What the robot model measures each step: edging, ski normal loads and their lateral positions in S."""

    edging_rad: float
    f_left_n: float
    f_right_n: float
    y_left_m: float
    y_right_m: float


@quick_init
@dataclass(frozen=True)
class InteractionParams:
    mass_kg: float
    ski: SkiConfig
    snow: SnowConfig
    air: AirConfig


@quick_init
@dataclass(frozen=True)
class InteractionOutput:
    kappa_1pm: float  # achieved curvature of the mid-ski point's path (signed, + left)
    kappa_carve_1pm: float  # what the edges would carve without the grip limit
    weighted_y_m: float  # lateral position of the force-weighted turn point in S
    depth_left_m: float
    depth_right_m: float
    skidding: bool
    sideslip_rad: float  # from the skis' heading to the velocity, after the period
    accel_tangential_mps2: float  # rate of the speed
    lateral_accel_mps2: float  # v^2 kappa: centripetal acceleration of the path
    normal_specific_load_mps2: float  # snow-normal load / m
    resultant_load_n: float
    gravity_s: tuple[float, float, float]  # true gravity in S
    effective_gravity_s: tuple[float, float, float]  # gravity minus the frame's acceleration, in S
    heading_rate_radps: float  # rate of the skis' horizontal heading
    work_friction_j: float  # over the period: base friction mu_k N ds
    work_skid_j: float  # the edge force's work on the slip velocity
    work_drag_j: float  # air drag

    def body_radial_accel_mps2(self, speed_mps: float, y_body_m: float) -> float:
        """Radial acceleration v^2 / R_i of a body at lateral offset y_body in S (paper eq. 4)."""
        k = self.kappa_1pm
        denom = 1.0 - k * y_body_m
        return speed_mps * speed_mps * k / denom if abs(denom) > 1e-9 else 0.0


@quick_init
@dataclass(frozen=True)
class Turn:
    """The carved turn from edging and loads: curvature of the mid-ski point, weighted point, depths."""

    kappa_1pm: float
    weighted_y_m: float
    depth_left_m: float
    depth_right_m: float


def turn_curvature(params: InteractionParams, contact: SkiContact) -> Turn:
    """The carved curvature of the mid-ski point from edging and the two ski loads (force-weighted centre)."""
    snow = params.snow
    fl = max(contact.f_left_n, 0.0)
    fr = max(contact.f_right_n, 0.0)
    dl = penetration_depth_m(snow, fl)
    dr = penetration_depth_m(snow, fr)
    kl = carving_curvature(params.ski, contact.edging_rad, dl)
    kr = carving_curvature(params.ski, contact.edging_rad, dr)
    total = fl + fr
    w = fl / total if total > 1e-6 else 0.5
    y_w = w * contact.y_left_m + (1.0 - w) * contact.y_right_m
    k_w = w * kl + (1.0 - w) * kr
    # common centre at y_w + 1/k_w; the origin (y = 0) lies at radius y_w + 1/k_w
    k0 = k_w / (1.0 + k_w * y_w)
    return Turn(kappa_1pm=k0, weighted_y_m=y_w, depth_left_m=dl, depth_right_m=dr)


def advance(state: SkierState, turn: Turn, frame: LocalFrame, params: InteractionParams,
            dt_s: float) -> tuple[SkierState, InteractionOutput]:
    """One step of the interaction model (semi-implicit Euler); ``turn`` from ``turn_curvature``."""
    new_state, out, _ = advance_steps(state, turn, frame, params, dt_s, 1)
    return new_state, out


def _plane_axes(psi: float, gx: float, gy: float, n: tuple[float, float, float],
                ) -> tuple[float, float, float, float, float, float]:
    """The skis' axis t (heading ``psi``) in the snow plane of normal ``n`` (height gradient gx, gy) and the
    lateral axis l = n x t, as (t0, t1, t2, l0, l1, l2)."""
    c, s = math.cos(psi), math.sin(psi)
    m = gx * c + gy * s  # height change per horizontal metre along the heading
    tn = math.sqrt(1.0 + m * m)
    t0, t1, t2 = c / tn, s / tn, m / tn
    n0, n1, n2 = n
    return t0, t1, t2, n1 * t2 - n2 * t1, n2 * t0 - n0 * t2, n0 * t1 - n1 * t0


def advance_steps(state: SkierState, turn: Turn, frame: LocalFrame, params: InteractionParams, dt_s: float,
                  steps: int) -> tuple[SkierState, InteractionOutput, list[tuple[float, float, float]]]:
    """``steps`` calls of ``advance`` on the same turn and local snow plane (one control period of physics
    steps): the last state and output, and every step's effective gravity (in S)."""
    m = params.mass_kg
    n = frame.normal
    nz = n[2]
    gx, gy = -n[0] / nz, -n[1] / nz
    g_n = -GRAVITY_MPS2 * nz
    k_n = frame.normal_curvature_1pm
    edge_grip = params.snow.edge_grip
    mu_k = params.snow.friction_coefficient
    drag_coef = 0.5 * params.air.density_kgpm3 * params.air.drag_area_m2
    k_carve = turn.kappa_1pm
    x, y, psi, v, dist = state.x_m, state.y_m, state.heading_rad, state.speed_mps, state.distance_m
    beta = state.sideslip_rad
    t0, t1, t2, l0, l1, l2 = _plane_axes(psi, gx, gy, n)
    gravities: list[tuple[float, float, float]] = []
    # the loop body is one step of the model; the values of the last step make the output
    a_normal = normal_load = accel = resultant = heading_rate = lateral_path = 0.0
    g_t = g_y = 0.0
    w_fric = w_skid = w_drag = 0.0
    skidding = False
    for _ in range(steps):
        g_t = -GRAVITY_MPS2 * t2
        g_y = -GRAVITY_MPS2 * l2
        a_normal = v * v * k_n
        normal_load = max(-g_n + a_normal, 0.0)  # per unit mass, pressing into the snow
        grip = edge_grip * normal_load
        cb, sb = math.cos(beta), math.sin(beta)
        g_v = g_t * cb + g_y * sb  # gravity along the velocity
        if beta == 0.0:
            needed = v * v * k_carve - g_y  # lateral edge force (per unit mass) the carved line needs
            skidding = v > 1e-6 and abs(needed) > grip
            f_edge = math.copysign(grip, needed) if skidding else needed
        else:
            skidding = True
            f_edge = -math.copysign(grip, beta)  # Coulomb: against the slip velocity v sin(beta)
        resultant = m * math.hypot(normal_load, f_edge)
        drag = drag_coef * v * v / m
        friction = mu_k * resultant / m
        # at rest, friction holds the skier unless gravity along the heading exceeds it
        accel = g_v - friction - drag + f_edge * sb if v > 1e-6 else max(g_v - friction - drag, 0.0)
        v_new = max(v + accel * dt_s, 0.0)
        ds = 0.5 * (v + v_new) * dt_s
        w_fric += m * friction * ds
        w_drag += m * drag * ds
        w_skid -= m * f_edge * sb * ds  # >= 0: the edge force opposes the slip
        if skidding:
            lateral_path = -g_t * sb + g_y * cb + f_edge * cb  # across the velocity: gravity + edge force
            v_mid2 = max(0.25 * (v + v_new) ** 2, 1e-12)
            d_chi = lateral_path / v_mid2 * ds
            d_psi = k_carve * cb * ds  # the edged, bent skis steer themselves
            new_beta = beta + d_chi - d_psi
            if (beta != 0.0 and new_beta * beta <= 0.0) or v_new < REGRIP_SPEED_MPS:
                new_beta = 0.0  # the velocity caught up with the skis: the edges grip again
            beta = min(max(new_beta, -MAX_SIDESLIP_RAD), MAX_SIDESLIP_RAD)
        else:
            lateral_path = v * v * k_carve
            d_psi = k_carve * ds
        heading_rate = d_psi / dt_s * nz / max(1.0 - t2 * t2, 1e-9)
        psi = psi + heading_rate * dt_s
        t0, t1, t2, l0, l1, l2 = _plane_axes(psi, gx, gy, n)
        # along the velocity, u = cos(beta) t + sin(beta) l, in the snow plane
        cb, sb = math.cos(beta), math.sin(beta)
        x = x + ds * (cb * t0 + sb * l0)
        y = y + ds * (cb * t1 + sb * l1)
        dist = dist + ds
        # the frame's acceleration on the skis' axes: the speed's rate along u, v^2 kappa across it
        a_t = accel * cb - lateral_path * sb
        a_l = accel * sb + lateral_path * cb
        gravities.append((g_t - a_t, g_y - a_l, g_n - a_normal))
        v = v_new
    kappa_path = lateral_path / (v * v) if skidding and v > 1e-6 else k_carve
    new_state = SkierState(x_m=x, y_m=y, heading_rad=psi, speed_mps=v, distance_m=dist, sideslip_rad=beta)
    out = InteractionOutput(
        kappa_1pm=kappa_path, kappa_carve_1pm=k_carve, weighted_y_m=turn.weighted_y_m,
        depth_left_m=turn.depth_left_m, depth_right_m=turn.depth_right_m,
        skidding=skidding, sideslip_rad=beta, accel_tangential_mps2=accel, lateral_accel_mps2=lateral_path,
        normal_specific_load_mps2=normal_load, resultant_load_n=resultant, gravity_s=(g_t, g_y, g_n),
        effective_gravity_s=gravities[-1], heading_rate_radps=heading_rate, work_friction_j=w_fric,
        work_skid_j=w_skid, work_drag_j=w_drag)
    return new_state, out, gravities
