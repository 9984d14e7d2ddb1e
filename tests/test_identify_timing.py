"""Attitude/velocity-stream lag against the gyro (spinid.identify.timing): estimated from
simulated logs with a known odometry latency, and its compensation restoring the coverage of
the rotational-residual intervals (the latency otherwise biases A_v by A_v R_z(Omega_z dt))."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation

from spinid.identify import FitOptions, fit_logs
from spinid.identify.timing import advance_columns, align_tables, gyro_attitude
from spinid.logs import read_log
from spinid.logs import schema as S
from spinid.model.airframe import load_airframe
from spinid.sim.logwriter import write_log
from spinid.sim.models import truth_airframe
from spinid.sim.runner import ScenarioSpec, run_scenario
from spinid.sim.sensors import SensorConfig

#: lemniscates of the bundled prototype-II fit set (speed [m/s], duration [s])
FLIGHTS = ((4.0, 8.0), (5.0, 9.0))


def _simulated_logs(tmp_path, latency_s: float, seed: int) -> list[pd.DataFrame]:
    truth = truth_airframe(load_airframe("II"))
    tables = []
    for k, (speed, duration) in enumerate(FLIGHTS):
        spec = ScenarioSpec(truth, trajectory="lemniscate", speed_mps=speed,
                            duration_s=duration, seed=seed + k,
                            sensors=SensorConfig(odom_latency_s=latency_s))
        path = tmp_path / f"lemniscate_{speed:g}.mcap"
        write_log(run_scenario(spec), path)
        tables.append(read_log(path))
    return tables


def _a_v(rep) -> tuple[np.ndarray, np.ndarray]:
    """Roll/pitch rows of A_v and their standard errors [N s]."""
    g = rep.groups["A_v"]
    return g.value[:2], g.stderr[:2]


def _roll_pitch_z(rep) -> np.ndarray:
    """(estimate - truth) / stderr of the roll/pitch rows of c, A_v, B_omega (14 entries)."""
    truth = load_airframe("II").aero
    g = rep.groups
    pairs = ((g["c"], truth.residual_bias), (g["A_v"], truth.residual_velocity),
             (g["B_omega"], truth.residual_rate))
    return np.concatenate([((e.value - t) / e.stderr)[:2].ravel() for e, t in pairs])


def test_gyro_attitude_integrates_a_constant_rate():
    t = np.arange(0.0, 2.0, 0.002)
    w = np.tile([0.3, -0.2, 7.5], (t.size, 1))
    got = Rotation.from_quat(gyro_attitude(t, w), scalar_first=True)   # scipy as the reference
    want = Rotation.from_rotvec(np.outer(t, w[0]))
    assert np.max((got.inv() * want).magnitude()) < 1e-9


def test_advance_columns_shifts_each_segment_and_leaves_the_input_alone():
    t = np.arange(0.0, 1.0, 0.002)
    seg = (t >= 0.5).astype(np.int64)
    yaw = 7.5 * t
    q = Rotation.from_euler("z", yaw[:, None]).as_quat()[:, [3, 0, 1, 2]]
    tab = pd.DataFrame({S.TIME: t, S.SEGMENT: seg, **dict(zip(S.QUATERNION, q.T, strict=True)),
                        S.VELOCITY[0]: t.copy()})
    before = tab.copy()
    out = advance_columns(tab, [*S.QUATERNION, S.VELOCITY[0]], 0.004)
    pd.testing.assert_frame_equal(tab, before)
    for s in (0, 1):
        rows = np.flatnonzero(seg == s)
        keep, tail = rows[:-2], rows[-2:]
        np.testing.assert_allclose(out[S.VELOCITY[0]].to_numpy()[keep], t[keep] + 0.004,
                                   atol=1e-12)
        assert np.all(np.isnan(out[S.VELOCITY[0]].to_numpy()[tail]))
        got = Rotation.from_quat(out[S.QUATERNION].to_numpy()[keep][:, [1, 2, 3, 0]])
        want = Rotation.from_euler("z", yaw[keep, None] + 7.5 * 0.004)
        assert np.max((got.inv() * want).magnitude()) < 1e-9


def test_odometry_latency_is_estimated_and_compensated(tmp_path):
    latency = 0.010
    tables = _simulated_logs(tmp_path, latency, seed=77)
    aligned, off = align_tables(tables)
    assert off.applied and off.topic == "/spinid/odometry"
    assert off.offset_s == pytest.approx(latency, abs=0.5e-3)
    assert 0 < off.stderr_s < 0.5e-3
    assert abs(off.offset_s - latency) < 4 * off.stderr_s
    assert all(v == pytest.approx(latency, abs=1e-3) for v in off.per_log_s)
    assert set(S.VELOCITY + S.QUATERNION + S.ACCELERATION) <= set(off.columns)
    assert S.ANGULAR_RATE[0] not in off.columns

    airframe = load_airframe("II")
    raw = fit_logs(tables, airframe, FitOptions(time_offset="off"))
    fixed = fit_logs(tables, airframe)
    # the same flights (seeds) with a latency-free odometry: what the fit should give
    twin = fit_logs(_simulated_logs(tmp_path, 0.0, seed=77), airframe,
                    FitOptions(time_offset="off"))
    a_raw, se = _a_v(raw)
    a_fixed, se_fixed = _a_v(fixed)
    a_twin, se_twin = _a_v(twin)
    # uncompensated: A_v[x, x], A_v[x, y], A_v[y, y] are many standard errors off
    # (10 ms at ~7.5 rad/s rotates v_B by 0.075 rad)
    off_by = np.abs(a_raw - a_twin) / se
    assert off_by[0, 0] > 5 and off_by[0, 1] > 5 and off_by[1, 1] > 5, off_by
    # compensated: the latency-free fit within one standard error (the twin is not the same
    # flight: its controller saw undelayed odometry), standard errors like the twin's
    assert np.all(np.abs(a_fixed - a_twin) <= se_fixed), (a_fixed - a_twin) / se_fixed
    np.testing.assert_allclose(se_fixed, se_twin, rtol=0.2)
    truth = load_airframe("II").aero.residual_velocity[:2]
    assert np.all(np.abs(a_fixed - truth) <= 0.1 * np.abs(truth).max())
    js = fixed.to_json()["time_alignment"]
    assert js["applied"] and js["offset_s"] == pytest.approx(off.offset_s)
    assert any(n.startswith("time alignment: /spinid/odometry lags the gyro") for n in
               fixed.notes)


def test_fixed_offset_and_off_are_honoured(tmp_path):
    tables = _simulated_logs(tmp_path, 0.004, seed=5)[:1]
    same, off = align_tables(tables, "off")
    assert same[0] is tables[0] and not off.applied and off.offset_s is None
    moved, given = align_tables(tables, 0.004)
    assert given.applied and given.offset_s == 0.004
    v0, v1 = tables[0][S.VELOCITY[0]].to_numpy(), moved[0][S.VELOCITY[0]].to_numpy()
    np.testing.assert_allclose(v1[:-2], v0[2:], atol=1e-12)   # 4 ms = 2 samples at 500 Hz


#: the bundled prototype-II fit set (datasets/datasets.mk): (trajectory, speed, duration, seed)
BUNDLED = (("hover", 0.0, 20.0, 200), ("lemniscate", 2.0, 6.0, 220),
           ("lemniscate", 3.0, 7.0, 230), ("lemniscate", 4.0, 8.0, 240),
           ("lemniscate", 5.0, 9.0, 250))


@pytest.mark.slow
def test_default_latency_a_v_intervals_cover_over_seeds(tmp_path):
    """Over repeated seeds of the bundled fit set (default 4 ms odometry latency), the 95 %
    intervals of the latency-sensitive A_v[x, x], A_v[x, y], A_v[y, y] cover the truth at
    about the nominal rate once aligned; unaligned they (almost) never do. With alignment and
    the consistent filtering of eq. (10), all 14 roll/pitch entries of c, A_v, B_omega cover
    at about the nominal rate too (measured 0.89 over 8 seeds; before both fixes 0.61)."""
    truth_af = truth_airframe(load_airframe("II"))
    truth = load_airframe("II").aero.residual_velocity
    entries = ((0, 0), (0, 1), (1, 1))
    covered = {"auto": 0, "off": 0}
    n = 0
    all_z = []
    for rep_seed in range(4):
        tables = []
        for traj, speed, duration, seed in BUNDLED:
            spec = ScenarioSpec(truth_af, trajectory=traj, speed_mps=speed,
                                duration_s=duration, seed=seed + 1000 * rep_seed)
            path = tmp_path / f"{rep_seed}_{traj}{speed:g}.mcap"
            write_log(run_scenario(spec), path)
            tables.append(read_log(path))
        for mode in covered:
            rep = fit_logs(tables, load_airframe("II"), FitOptions(time_offset=mode))
            g = rep.groups["A_v"]
            if mode == "auto":
                assert rep.time_alignment.offset_s == pytest.approx(0.004, abs=0.5e-3)
                all_z.append(_roll_pitch_z(rep))
                crit = float((g.ci95_high[0, 0] - g.value[0, 0]) / g.stderr[0, 0])
            covered[mode] += sum(bool(g.ci95_low[e] <= truth[e] <= g.ci95_high[e])
                                 for e in entries)
        n += len(entries)
    assert covered["auto"] >= 0.75 * n, covered
    assert covered["off"] <= 0.25 * n, covered
    all_z = np.concatenate(all_z)
    assert np.mean(np.abs(all_z) <= crit) >= 0.8, all_z
    assert abs(np.mean(all_z)) < 0.5
