"""Benchmark of one control tick of control/ (DESIGN.md section 7: <= 100 us median on one core).

One tick = ``StabilityController.step``: inverse interaction model (eq. 2), recursive Newton-Euler ZMP
(eqs. 9-13), stability index (eq. 14), preview and balancing lean, fuzzy regulator (section 3.3), IK
and the jerk-limited references. The inputs come from a closed loop with a quasi-static plant (joints
follow their targets, the carve follows Howe's radius) on a slalom-like curvature command, so every
branch (inverse region, Howe region, saturation, cap, fuzzy corrections) is exercised. Also timed
alone: the Newton-Euler pass, the fuzzy evaluation and the fast inverse. Prints one JSON object.
"""

from __future__ import annotations

import json
import math
import os
import statistics
import time

from autoski.autonomy import build_controller
from autoski.config import Config
from autoski.foundation.physics import carving_curvature
from control.fuzzy import FuzzyRegulator
from control.inverse_model import edging_for_curvature_fast
from control.lateral_model import pendulum_state
from control.messages import ControllerInput
from control.zmp import lateral_gravity, newton_euler

TICKS = 6000
REPEATS = 5


def _inputs(cfg: Config) -> list[ControllerInput]:
    """A recorded closed loop: 60 s of a slalom at speeds from 2 to 5 m/s."""
    ctl = build_controller(cfg)
    dt = 1.0 / cfg.sim.control_hz
    ql = qr = qt = 0.0
    rates = (0.0, 0.0, 0.0)
    out: list[ControllerInput] = []
    for i in range(TICKS):
        t = i * dt
        v = 2.0 + 3.0 * min(1.0, t / 30.0)
        theta = math.atan2(qr - ql, cfg.robot.leg_spacing_m)
        inp = ControllerInput(t, 0.14 * math.sin(2 * math.pi * t / 5.0), v, carving_curvature(cfg.ski, theta, 0.0035),
                              ql, qr, qt, rates[0], rates[1], rates[2], theta, 0.03 * math.sin(0.3 * t))
        out.append(inp)
        o = ctl.step(inp)
        rates = ((o.leg_left_m - ql) / dt, (o.leg_right_m - qr) / dt, (o.trunk_rad - qt) / dt)
        ql, qr, qt = o.leg_left_m, o.leg_right_m, o.trunk_rad
    return out


def _median_us(samples: list[int]) -> float:
    return statistics.median(samples) / 1000.0


def main() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})   # one core
    cfg = Config()
    inputs = _inputs(cfg)
    ctl = build_controller(cfg)
    clock = time.perf_counter_ns
    best: list[int] = []
    for _ in range(REPEATS):
        ctl.reset()
        samples = []
        for inp in inputs:
            t0 = clock()
            ctl.step(inp)
            samples.append(clock() - t0)
        if not best or statistics.median(samples) < statistics.median(best):
            best = samples
    best_sorted = sorted(best)

    model = ctl.model
    st = pendulum_state(model, -0.04, 0.04, 0.2, -0.05, 0.05, 0.3, 0.1, -0.1, 0.5)
    gy, gz = lateral_gravity(0.03)
    ne_s = []
    for _ in range(20000):
        t0 = clock()
        newton_euler(model, st, gy, gz, 2.0, 0.1)
        ne_s.append(clock() - t0)
    fuzzy = FuzzyRegulator(cfg.controller.fuzzy)
    fz_s = []
    for i in range(20000):
        x = 0.45 + 0.3 * math.sin(i * 0.01)
        t0 = clock()
        fuzzy.evaluate(x, -0.5, 1.2, 0.7)
        fz_s.append(clock() - t0)
    inv_s = []
    for i in range(20000):
        k = 0.14 * math.sin(i * 0.01)
        t0 = clock()
        edging_for_curvature_fast(cfg.ski, k, 0.0035, math.radians(35.0))
        inv_s.append(clock() - t0)

    print(json.dumps({
        "benchmark": "control_tick",
        "ticks": len(best),
        "median_us": round(_median_us(best), 2),
        "p90_us": round(best_sorted[int(0.9 * len(best_sorted))] / 1000.0, 2),
        "p99_us": round(best_sorted[int(0.99 * len(best_sorted))] / 1000.0, 2),
        "target_median_us": 100.0,
        "pass": _median_us(best) <= 100.0,
        "components_median_us": {
            "newton_euler_zmp": round(_median_us(ne_s), 2),
            "fuzzy_regulator": round(_median_us(fz_s), 2),
            "inverse_interaction_model": round(_median_us(inv_s), 2),
        },
    }))


if __name__ == "__main__":
    main()
