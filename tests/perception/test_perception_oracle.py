"""Oracle perception: field of view and range, dropout, delay and noise behave as configured (statistics)."""

from __future__ import annotations

import math

import numpy as np

from autoski.config import OracleConfig
from perception.messages import GateColor, PerceptionMode, Pose2D, TrackStatus
from perception.oracle import OracleSource, TruthGate

GATES = [(10.0 + 5.0 * i, 1.0 if i % 2 else -1.0, 4.0, "red" if i % 2 else "blue") for i in range(6)]  # 10..35 m
POSE = Pose2D(0.0, 0.0, 0.0)


def test_field_of_view_and_range() -> None:
    cfg = OracleConfig(max_range_m=22.0, hfov_deg=70.0, position_sigma_m=0.0, position_sigma_per_m=0.0,
                       width_sigma_m=0.0)
    gates = [*GATES, (8.0, 9.0, 4.0, "red")]  # 48 deg to the left: outside the field of view
    src = OracleSource(gates, cfg, np.random.default_rng(0))
    tl = src.update(0.0, POSE)
    assert tl.source is PerceptionMode.ORACLE
    assert [t.track_id for t in tl.tracks] == [0, 1, 2]  # 10, 15, 20 m; not 25+ nor the one off to the side
    for t in tl.tracks:
        g = TruthGate.from_tuple(gates[t.track_id])
        assert t.status is TrackStatus.CONFIRMED and t.center_w_m == (g.x_m, g.y_m) and t.width_m == 4.0
        assert t.color is g.color
    assert tl.tracks[1].color is GateColor.RED


def test_gates_are_remembered_then_forgotten_behind() -> None:
    cfg = OracleConfig(max_range_m=12.0, forget_behind_m=3.0)
    src = OracleSource(GATES[:1], cfg, np.random.default_rng(0))
    assert src.update(0.0, Pose2D(0.0, 0.0, 0.0)).tracks[0].track_id == 0
    # beside the gate (out of the field of view) it is still reported, from memory
    tl = src.update(0.1, Pose2D(10.0, 3.0, 0.0))
    assert tl.tracks[0].status is TrackStatus.CONFIRMED and tl.tracks[0].last_seen_s == 0.0
    tl = src.update(0.2, Pose2D(13.5, 0.0, 0.0))
    assert tl.tracks[0].status is TrackStatus.DELETED
    assert src.update(0.3, Pose2D(14.0, 0.0, 0.0)).tracks == ()


def test_dropout_rate() -> None:
    p = 0.3
    cfg = OracleConfig(dropout_probability=p)
    src = OracleSource(GATES[:3], cfg, np.random.default_rng(1))
    n = 3000
    seen = 0
    for k in range(n):
        t = 0.1 * k
        tl = src.update(t, POSE)
        seen += sum(1 for tr in tl.tracks if tr.last_seen_s == t)
    trials = 3 * n
    rate = seen / trials
    sd = math.sqrt(p * (1 - p) / trials)
    assert abs(rate - (1 - p)) < 4 * sd, rate


def test_delay() -> None:
    cfg = OracleConfig(delay_s=0.3, position_sigma_m=0.0, position_sigma_per_m=0.0)
    src = OracleSource(GATES[:2], cfg, np.random.default_rng(2))
    out = [src.update(0.1 * k, Pose2D(0.1 * k, 0.0, 0.0)) for k in range(20)]
    assert all(tl.tracks == () for tl in out[:3])  # nothing is due before 0.3 s
    for k in range(3, 20):
        assert math.isclose(out[k].t_s, 0.1 * (k - 3), abs_tol=1e-9)
        assert all(t.last_seen_s <= out[k].t_s + 1e-9 for t in out[k].tracks)


def test_noise_grows_with_range_as_configured() -> None:
    cfg = OracleConfig(position_sigma_m=0.05, position_sigma_per_m=0.02, width_sigma_m=0.1, max_range_m=40.0)
    gates = [(10.0, 0.0, 4.0, "red"), (30.0, 0.0, 4.0, "blue")]
    src = OracleSource(gates, cfg, np.random.default_rng(3))
    samples: dict[int, list[tuple[float, float, float]]] = {0: [], 1: []}
    for k in range(2000):
        for t in src.update(0.1 * k, POSE).tracks:
            samples[t.track_id].append((t.center_w_m[0], t.center_w_m[1], t.width_m))
    for gid, rng_m in ((0, 10.0), (1, 30.0)):
        a = np.asarray(samples[gid])
        sigma = 0.05 + 0.02 * rng_m
        assert np.allclose(a[:, :2].mean(axis=0), gates[gid][:2], atol=4 * sigma / math.sqrt(len(a)))
        assert abs(a[:, 0].std() / sigma - 1.0) < 0.08 and abs(a[:, 1].std() / sigma - 1.0) < 0.08
        assert abs(a[:, 2].std() / 0.1 - 1.0) < 0.08
        assert math.isclose(src.update(1e4, POSE).tracks[gid].cov_w[0][0], sigma**2)


def test_odometry_frame_and_determinism() -> None:
    cfg = OracleConfig(position_sigma_m=0.0, position_sigma_per_m=0.0, width_sigma_m=0.0)
    truth, odo = Pose2D(5.0, 1.0, 0.1), Pose2D(5.5, 0.5, 0.15)
    tl = OracleSource(GATES, cfg, np.random.default_rng(4)).update(0.0, truth, odo)
    for t in tl.tracks:
        g = TruthGate.from_tuple(GATES[t.track_id])
        want = odo.to_world(truth.to_skier((g.x_m, g.y_m)))
        assert math.dist(t.center_w_m, want) < 1e-9
    noisy = OracleConfig(dropout_probability=0.2, position_sigma_m=0.1)
    a = [OracleSource(GATES, noisy, np.random.default_rng(9)).update(0.1 * k, truth) for k in range(1)]
    b = [OracleSource(GATES, noisy, np.random.default_rng(9)).update(0.1 * k, truth) for k in range(1)]
    assert a == b
