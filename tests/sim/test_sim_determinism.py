"""The same course, config and seed give the same episode: twice in one process and in another process."""

from __future__ import annotations

import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent("""
    import hashlib, math, sys
    import numpy as np
    from autoski.config import Config
    from sim.course import generate_course
    from sim.messages import JointCommand, EpisodeStatus
    from sim.simulator import Simulator

    def episode(seed):
        course = generate_course(11)
        sim = Simulator()
        res = sim.reset(course, Config().simulator_setup, seed=seed, render=True)
        h = hashlib.sha256()
        q = 0.0
        for k in range(120):
            q = min(q + 0.0004, 0.03) if k < 60 else max(q - 0.0004, -0.03)
            res = sim.step(JointCommand(-q, q, 0.05 * math.sin(0.1 * k)))
            t, o = res.truth, res.observation
            h.update(np.array([t.x_m, t.y_m, t.heading_rad, t.speed_mps, t.f_left_n, t.f_right_n, t.zmp_y_m,
                               o.odometry.x_m, o.odometry.y_m, o.speed_mps, *o.imu_accel_mps2]).tobytes())
            if o.frame is not None:
                h.update(o.frame.rgb.tobytes())
        sim.close()
        return h.hexdigest()

    print(episode(int(sys.argv[1])))
""")


def _run(seed: int) -> str:
    out = subprocess.run([sys.executable, "-c", SCRIPT, str(seed)], capture_output=True, text=True, check=True)
    return out.stdout.strip().splitlines()[-1]


def test_same_seed_same_trace_in_process_and_across_processes() -> None:
    namespace: dict[str, object] = {}
    exec(compile(SCRIPT.replace("print(episode(int(sys.argv[1])))", ""), "episode", "exec"), namespace)
    episode = namespace["episode"]
    assert callable(episode)
    a = episode(5)
    b = episode(5)
    assert a == b
    assert _run(5) == a
    assert episode(6) != a  # the seed matters (sensor noise)

