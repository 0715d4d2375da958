"""04: the stability controller alone (control.controller.StabilityController; paper section 3).

Steps the controller with a constant curvature command at 4 m/s, feeding back its own joint targets as if the
joints followed them exactly, and prints the edging it commands, the Newton-Euler ZMP estimate (eqs. 9-13), the
stability index (eq. 14) and the trunk angle the fuzzy regulator chooses (section 3.3).

    .venv/bin/python examples/04_stability_controller.py [KAPPA_1PM]
"""

from __future__ import annotations

import math
import sys

from autoski.autonomy import build_controller
from autoski.config import Config
from control.messages import ControllerInput


def main(kappa_1pm: float = 0.12) -> None:
    config = Config()
    controller = build_controller(config)
    dt = 1.0 / config.sim.control_hz
    legs = (0.0, 0.0)
    trunk = 0.0
    for k in range(int(2.0 / dt) + 1):
        edging = math.atan2(legs[1] - legs[0], config.robot.leg_spacing_m)
        out = controller.step(ControllerInput(
            t_s=k * dt, kappa_cmd_1pm=kappa_1pm, speed_mps=4.0, kappa_meas_1pm=kappa_1pm, leg_left_m=legs[0],
            leg_right_m=legs[1], trunk_rad=trunk, leg_left_rate_mps=0.0, leg_right_rate_mps=0.0,
            trunk_rate_radps=0.0, edging_rad=edging, phi_rad=0.0))
        legs, trunk = (out.leg_left_m, out.leg_right_m), out.trunk_rad
        if k % 25 == 0:
            print(f"t {k * dt:4.2f} s  edging {math.degrees(out.edging_cmd_rad):5.1f} deg  "
                  f"ZMP {100 * out.zmp_y_est_m:+5.1f} cm  index {out.stability_index:+.2f}  "
                  f"trunk {math.degrees(out.trunk_rad):+5.1f} deg")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 0.12)
