"""What moves in the scene besides the robot: gate panels in the wind and skiers on the slope.

**Wind-blown panels.** Each panel is fastened along its pole and has two degrees of freedom, each a damped
pendulum: the twist psi about the pole (a flag on its pole, held by its fastening's stiffness) and the swing
theta about its top edge (a hanging sign, held by gravity and the fastening). The wind drives both through the
dynamic pressure on the panel, a flat plate: the normal force is F = Cd q A with q = rho (w . n) |w . n| / 2, w
the air's velocity and n the panel's normal; its torques act at the panel's centre, w/2 from the pole and h/2
below the top edge. The speed of the air at each panel is the mean wind plus a gust, a first-order
(Ornstein-Uhlenbeck) process per panel of standard deviation ``gust_intensity`` x mean and correlation time
``gust_time_s``, advanced exactly; the pendulums are advanced exactly over 20 ms sub-steps with the wind's torque
held over each (a zero-order hold: the linear part's transition matrix is computed once). The panel's mass
(0.15 kg), drag coefficient (1.2, a flat plate) and fastening stiffnesses (twist 8 N m/rad; swing 60 N m/rad: the
panel is fastened along its pole, at its top and bottom, which holds it against swinging about its top edge) are
chosen, not measured: with them an 8 m/s wind blowing at the panel twists it by about 25 deg and swings it by
about 5 deg, a gust of 11 m/s (twice the dynamic pressure) by 37 and 7 deg. (A panel held at its top edge only,
a hanging sign of 20 N m/rad, swings by 13 deg at 8 m/s and by about 25 deg at 11 m/s: its apparent height, from
which the detector takes a panel's range, then shrinks by up to a tenth, and precision on saved frames fell to
0.81-0.94 on the courses tried.)

**Moving skiers.** Figures with a dark lower body and a red or blue jacket that ski across the course (a
traverse bouncing between the slope's edges while drifting downhill) or along it (downhill with sinusoidal
turns), each at a seeded speed; positions are closed-form functions of time (no state), wrapped over the course's
length. They are seen by the camera only: the robot cannot touch them.

Both draw from their own generator (the episode's seed, an own stream: conditions off, nothing is drawn and the
episode is the same as without them). No equation of the paper is implemented here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

from sim.conditions import Skiers, Wind

PANEL_MASS_KG = 0.15
PANEL_DRAG_COEFFICIENT = 1.2
TWIST_STIFFNESS_NMPRAD = 8.0
SWING_STIFFNESS_NMPRAD = 60.0
AIR_DENSITY_KGPM3 = 1.2
SUBSTEP_S = 0.02
MAX_ANGLE_RAD = math.radians(80.0)


def _transition(stiffness: float, inertia: float, damping_ratio: float, h: float) -> tuple[NDArray[np.float64],
                                                                                             NDArray[np.float64]]:
    """Exact discretisation of J x'' + c x' + k x = tau over ``h`` with tau held: (Phi, Gamma) for the state
    (x, x') and the input tau."""
    c = 2.0 * damping_ratio * math.sqrt(stiffness * inertia)
    a = np.array([[0.0, 1.0, 0.0], [-stiffness / inertia, -c / inertia, 1.0 / inertia], [0.0, 0.0, 0.0]])
    m = expm(a * h)
    return m[:2, :2], m[:2, 2]


@dataclass(frozen=True)
class PanelGeometry:
    """The panels' hinge points and rest frames (one row per panel)."""

    hinge_w: NDArray[np.float64]  # (n, 3) top of the pole-side edge
    inward: NDArray[np.float64]  # (n,) +1: the panel extends toward +y from its pole, -1 toward -y
    width_m: float
    height_m: float


class PanelWind:
    """Twist and swing of every panel under a gusty wind; ``advance(dt)`` then ``poses()``."""

    def __init__(self, geometry: PanelGeometry, wind: Wind, rng: np.random.Generator) -> None:
        self.geometry = geometry
        self.wind = wind
        self.rng = rng
        n = len(geometry.inward)
        w, h = geometry.width_m, geometry.height_m
        self._j_twist = PANEL_MASS_KG * w * w / 3.0
        self._j_swing = PANEL_MASS_KG * h * h / 3.0
        self._k_swing = SWING_STIFFNESS_NMPRAD + PANEL_MASS_KG * 9.81 * h / 2.0  # gravity restores too (small angles)
        self._steps: dict[float, tuple[tuple[NDArray[np.float64], NDArray[np.float64]],
                                       tuple[NDArray[np.float64], NDArray[np.float64]], float, float]] = {}
        self.psi = np.zeros((n, 2))  # angle, rate
        self.theta = np.zeros((n, 2))
        self._gust_sigma = wind.gust_intensity * wind.mean_speed_mps
        self.gust = self._gust_sigma * rng.standard_normal(n)  # stationary start
        d = math.radians(wind.direction_deg)
        self._dir = (math.cos(d), math.sin(d))

    def air_velocity(self) -> NDArray[np.float64]:
        """(n, 2) the air's horizontal velocity at each panel."""
        u = np.maximum(self.wind.mean_speed_mps + self.gust, 0.0)
        return np.stack([u * self._dir[0], u * self._dir[1]], axis=1)

    def _torques(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        g = self.geometry
        psi, theta = self.psi[:, 0], self.theta[:, 0]
        air = self.air_velocity()
        # the panel's normal: +x at rest, turned by the twist about z; the swing tilts it about the width axis
        nx, ny = np.cos(psi) * np.cos(theta), np.sin(psi) * np.cos(theta)
        wn = air[:, 0] * nx + air[:, 1] * ny
        force = PANEL_DRAG_COEFFICIENT * 0.5 * AIR_DENSITY_KGPM3 * wn * np.abs(wn) * g.width_m * g.height_m
        # twist: the force along n at w/2 from the pole; the width direction is inward * (-sin psi, cos psi)
        tau_twist = -g.inward * 0.5 * g.width_m * force
        # swing: the force at h/2 below the top edge pushes the bottom along n (toward -theta: Ry(theta) takes the
        # bottom toward -x)
        tau_swing = -0.5 * g.height_m * force * np.cos(theta)
        return tau_twist, tau_swing

    def _step(self, h: float) -> tuple[tuple[NDArray[np.float64], NDArray[np.float64]],
                                         tuple[NDArray[np.float64], NDArray[np.float64]], float, float]:
        """The pendulums' transitions and the gusts' decay and kick over a sub-step of ``h`` (cached: the camera's
        period gives one)."""
        if h not in self._steps:
            zeta = self.wind.panel_damping_ratio
            decay = math.exp(-h / self.wind.gust_time_s)
            self._steps[h] = (_transition(TWIST_STIFFNESS_NMPRAD, self._j_twist, zeta, h),
                              _transition(self._k_swing, self._j_swing, zeta, h), decay,
                              self._gust_sigma * math.sqrt(1.0 - decay * decay))
        return self._steps[h]

    def advance(self, dt_s: float) -> None:
        """Advance by ``dt_s`` in equal sub-steps of at most ``SUBSTEP_S``."""
        if dt_s <= 0.0:
            return
        steps = math.ceil(dt_s / SUBSTEP_S - 1e-9)
        (pt, gt), (ps, gs), decay, kick = self._step(round(dt_s / steps, 12))
        n = len(self.gust)
        for _ in range(steps):
            tau_t, tau_s = self._torques()
            self.psi = self.psi @ pt.T + np.outer(tau_t, gt)
            self.theta = self.theta @ ps.T + np.outer(tau_s, gs)
            np.clip(self.psi[:, 0], -MAX_ANGLE_RAD, MAX_ANGLE_RAD, out=self.psi[:, 0])
            np.clip(self.theta[:, 0], -MAX_ANGLE_RAD, MAX_ANGLE_RAD, out=self.theta[:, 0])
            self.gust = self.gust * decay + kick * self.rng.standard_normal(n)

    def poses(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(n, 3) centres and (n, 3, 3) rotations (columns: the box's thickness, width, height axes) in W."""
        g = self.geometry
        psi, theta = self.psi[:, 0], self.theta[:, 0]
        cp, sp, ct, st = np.cos(psi), np.sin(psi), np.cos(theta), np.sin(theta)
        n = len(psi)
        rot = np.zeros((n, 3, 3))
        # R = Rz(psi) Ry(theta): the swing about the width axis (y at rest), then the twist about the pole
        rot[:, 0, 0], rot[:, 0, 1], rot[:, 0, 2] = cp * ct, -sp, cp * st
        rot[:, 1, 0], rot[:, 1, 1], rot[:, 1, 2] = sp * ct, cp, sp * st
        rot[:, 2, 0], rot[:, 2, 1], rot[:, 2, 2] = -st, 0.0, ct
        local = np.stack([np.zeros(n), g.inward * 0.5 * g.width_m, np.full(n, -0.5 * g.height_m)], axis=1)
        centres = g.hinge_w + np.einsum("nij,nj->ni", rot, local)
        return centres, rot


@dataclass(frozen=True)
class SkierPath:
    """One moving skier: where it starts, how fast, which way."""

    across: bool
    x0_m: float
    y0_m: float
    speed_mps: float
    direction: float  # across: +1 toward +y first, -1 toward -y; along: the phase of its turns (rad)


def skier_paths(skiers: Skiers, x_range: tuple[float, float], half_width_m: float,
                rng: np.random.Generator) -> tuple[SkierPath, ...]:
    """The skiers' seeded paths on a course spanning ``x_range`` downhill and +-``half_width_m`` across."""
    out = []
    x0, x1 = x_range
    for _ in range(skiers.count):
        across = bool(rng.random() < skiers.across_fraction)
        x, y = float(rng.uniform(x0, x1)), float(rng.uniform(-half_width_m, half_width_m))
        speed = float(rng.uniform(skiers.min_speed_mps, skiers.max_speed_mps))
        direction = float(rng.choice((-1.0, 1.0))) if across else float(rng.uniform(0, 2 * math.pi))
        out.append(SkierPath(across=across, x0_m=x, y0_m=y, speed_mps=speed, direction=direction))
    return tuple(out)


TRAVERSE_ANGLE_RAD = math.radians(20.0)  # a traverse's heading below the horizontal across the slope
TURN_AMPLITUDE_M = 3.0
TURN_PERIOD_S = 3.0


def skier_position(path: SkierPath, t_s: float, x_range: tuple[float, float],
                   half_width_m: float) -> tuple[float, float, float]:
    """(x, y, heading) of a skier at ``t_s``: closed form, wrapped over the course's length."""
    x0, x1 = x_range
    length = x1 - x0
    if path.across:
        vx = path.speed_mps * math.sin(TRAVERSE_ANGLE_RAD)
        vy = path.speed_mps * math.cos(TRAVERSE_ANGLE_RAD)
        span = 2.0 * half_width_m
        s = (path.y0_m + half_width_m + path.direction * vy * t_s) % (2.0 * span)  # triangle wave over the width
        y = -half_width_m + (s if s < span else 2.0 * span - s)
        heading = math.atan2(path.direction * vy * (1.0 if s < span else -1.0), vx)
    else:
        vx = path.speed_mps
        w = 2.0 * math.pi / TURN_PERIOD_S
        y = path.y0_m + TURN_AMPLITUDE_M * math.sin(w * t_s + path.direction)
        y = max(-half_width_m, min(half_width_m, y))
        heading = math.atan2(TURN_AMPLITUDE_M * w * math.cos(w * t_s + path.direction), vx)
    x = x0 + (path.x0_m - x0 + vx * t_s) % length
    return x, y, heading
