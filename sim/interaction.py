"""Ski-snow interaction model (paper 2.2, DESIGN.md section 4): from edging and ski loads to the
skier's motion on the terrain and the effective gravity the robot feels.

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
- lateral grip: the snow's lateral force m (v^2 kappa - g_y) is limited to edge_grip times the
  normal load; past it the skis skid and the curvature falls to the grip limit;
- speed: dv/dt = g . t - mu_k N / m - rho CdA v^2 / (2 m), N the resultant of the snow-normal and
  the lateral (centripetal) loads;
- heading: the heading turns in the snow plane at v kappa; its horizontal angle psi changes at
  v kappa n_z / (1 - t_z^2) (exact for a heading vector t in the plane of normal n);
- effective gravity in S (the co-moving frame's acceleration removed): g_S - (dv/dt, v^2 kappa, v^2 k_n),
  k_n the terrain's normal curvature along the heading.

Pure functions on immutable records: ``turn_curvature`` turns edging and loads into the carved
curvature (once per control period: the loads are measured at that rate), ``advance`` takes the
state and the turn and returns the next state and the step's outputs; ``advance_steps`` runs the
physics steps of one control period (same turn, same local frame) in one call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autoski.foundation.physics import GRAVITY_MPS2, carving_curvature, penetration_depth_m
from autoski.foundation.records import AirConfig, SkiConfig, SnowConfig
from sim.terrain import LocalFrame


@dataclass(frozen=True)
class SkierState:
    """The skier frame S on the terrain (W horizontal coordinates) and its speed along the snow."""

    x_m: float
    y_m: float
    heading_rad: float
    speed_mps: float
    distance_m: float = 0.0


@dataclass(frozen=True)
class SkiContact:
    """What the robot model measures each step: edging, ski normal loads and their lateral positions in S."""

    edging_rad: float
    f_left_n: float
    f_right_n: float
    y_left_m: float
    y_right_m: float


@dataclass(frozen=True)
class InteractionParams:
    mass_kg: float
    ski: SkiConfig
    snow: SnowConfig
    air: AirConfig


@dataclass(frozen=True)
class InteractionOutput:
    kappa_1pm: float  # achieved curvature of the mid-ski point (signed, + left)
    kappa_carve_1pm: float  # what the edges would carve without the grip limit
    weighted_y_m: float  # lateral position of the force-weighted turn point in S
    depth_left_m: float
    depth_right_m: float
    skidding: bool
    accel_tangential_mps2: float
    lateral_accel_mps2: float  # v^2 kappa
    normal_specific_load_mps2: float  # snow-normal load / m
    resultant_load_n: float
    gravity_s: tuple[float, float, float]  # true gravity in S
    effective_gravity_s: tuple[float, float, float]  # gravity minus the frame's acceleration, in S
    heading_rate_radps: float

    def body_radial_accel_mps2(self, speed_mps: float, y_body_m: float) -> float:
        """Radial acceleration v^2 / R_i of a body at lateral offset y_body in S (paper eq. 4)."""
        k = self.kappa_1pm
        denom = 1.0 - k * y_body_m
        return speed_mps * speed_mps * k / denom if abs(denom) > 1e-9 else 0.0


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


def advance_steps(state: SkierState, turn: Turn, frame: LocalFrame, params: InteractionParams, dt_s: float,
                  steps: int) -> tuple[SkierState, InteractionOutput, list[tuple[float, float, float]]]:
    """``steps`` calls of ``advance`` on the same turn and local frame (one control period of physics steps):
    the last state and output, and every step's effective gravity (in S)."""
    m = params.mass_kg
    t, lat, n = frame.tangent, frame.lateral, frame.normal
    g_t = -GRAVITY_MPS2 * t[2]
    g_y = -GRAVITY_MPS2 * lat[2]
    g_n = -GRAVITY_MPS2 * n[2]
    k_n = frame.normal_curvature_1pm
    edge_grip = params.snow.edge_grip
    mu_k = params.snow.friction_coefficient
    drag_coef = 0.5 * params.air.density_kgpm3 * params.air.drag_area_m2
    k_carve = turn.kappa_1pm
    tz = t[2]
    heading_div = max(1.0 - tz * tz, 1e-9)
    nz = n[2]
    cos_pitch = math.cos(frame.pitch_rad)
    x, y, psi, v, dist = state.x_m, state.y_m, state.heading_rad, state.speed_mps, state.distance_m
    gravities: list[tuple[float, float, float]] = []
    # the loop body is one step of the model; the values of the last step make the output
    a_normal = normal_load = kappa = accel = resultant = heading_rate = v_prev = 0.0
    skidding = False
    for _ in range(steps):
        a_normal = v * v * k_n
        normal_load = max(-g_n + a_normal, 0.0)  # per unit mass, pressing into the snow
        kappa = k_carve
        skidding = False
        grip = edge_grip * normal_load
        if v > 1e-6:
            lateral_needed = v * v * kappa - g_y
            if abs(lateral_needed) > grip:
                skidding = True
                kappa = (g_y + math.copysign(grip, lateral_needed)) / (v * v)
        lateral_force = v * v * kappa - g_y
        resultant = m * math.hypot(normal_load, lateral_force)
        drag = drag_coef * v * v / m
        friction = mu_k * resultant / m
        accel = g_t - drag
        if v > 1e-6:
            accel -= friction
        else:
            # at rest, friction holds the skier unless gravity along the heading exceeds it
            accel = max(accel - friction, 0.0)
        v_new = max(v + accel * dt_s, 0.0)
        heading_rate = v_new * kappa * nz / heading_div
        psi = psi + heading_rate * dt_s
        # horizontal displacement along the new heading; v is along the snow, so scale by cos(pitch)
        horiz = v_new * dt_s * cos_pitch
        x = x + horiz * math.cos(psi)
        y = y + horiz * math.sin(psi)
        dist = dist + v_new * dt_s
        gravities.append((g_t - accel, g_y - v * v * kappa, g_n - a_normal))
        v_prev = v
        v = v_new
    new_state = SkierState(x_m=x, y_m=y, heading_rad=psi, speed_mps=v, distance_m=dist)
    out = InteractionOutput(
        kappa_1pm=kappa, kappa_carve_1pm=k_carve, weighted_y_m=turn.weighted_y_m,
        depth_left_m=turn.depth_left_m, depth_right_m=turn.depth_right_m,
        skidding=skidding, accel_tangential_mps2=accel, lateral_accel_mps2=v_prev * v_prev * kappa,
        normal_specific_load_mps2=normal_load, resultant_load_n=resultant, gravity_s=(g_t, g_y, g_n),
        effective_gravity_s=gravities[-1], heading_rate_radps=heading_rate)
    return new_state, out, gravities
