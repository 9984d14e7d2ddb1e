"""Regressor libraries (issue 15): simulate-and-recover of every rotor-level term, user terms,
selection and identifiability.

The flights are equation-level: smooth random body velocities, rates, attitudes and rotor
speeds (what an agile quadrotor flies: up to ~9 m/s, ~3 rad/s, 450-2000 rad/s), the
accelerations the model of eqs. (5), (7) gives with the rotor-level wrench of
:mod:`spinid.model.rotor_aero` (written here from those functions, not from the library's
features), plus sensor noise that is white and autocorrelated (AR(1), 0.1 s), so the HAC
intervals have something to do. Tolerance: the issue's 5 % for every term whose standard
error is below 1.25 % of its value (k_d, the inflow terms k_z, k_h, their moments k_d_m,
k_z_m, the hub moment k_f and the body drag c_b: 4 SE < 5 %), and every recovered value within
4 of its own standard errors (k_h_m, the moment of the translational lift, is only excited
through omega x r_i: its SE is ~4 % here, so 5 % would be a coin toss, not a test).
"""

from __future__ import annotations

import numpy as np
import pytest

from spinid.errors import IdentificationError
from spinid.identify.aero_model import AeroModelEstimator, stlsq
from spinid.identify.data import SEGMENT_STRIDE, FlightData
from spinid.identify.features import (
    PaperLibrary,
    RotorAeroLibrary,
    UserLibrary,
    library_from_dict,
    resolve_library,
)
from spinid.model import dynamics as dyn
from spinid.model import rotor_aero as ra
from spinid.model.airframe import airframe_from_dict
from spinid.model.allocation import allocation_matrix
from spinid.model.rotations import rotate_body_to_world

ARM = 0.0919
QUAD = {
    "name": "quad",
    "body": {"mass_kg": 0.772, "inertia_kg_m2": [0.0025, 0.0021, 0.0043]},
    "rotors": {"layout": "custom",
               "positions_m": [[-ARM, -ARM, 0.02], [ARM, -ARM, 0.02], [-ARM, ARM, 0.02],
                               [ARM, ARM, 0.02]],
               "spin_directions": [-1, 1, 1, -1], "thrust_coefficient_n_s2": 1.6e-6,
               "torque_coefficient_m": 0.01, "motor_time_constant_s": 0.03,
               "thrust_min_n": 0.0, "thrust_max_n": 8.0},
}
#: NeuroBEM-sized rotor-level coefficients (orders of magnitude of the fits on the real data)
TRUTH = {"k_d": 6.5e-5, "k_z": 6.0e-5, "k_h": 2.0e-3, "c_b": 0.01, "k_d_m": 6.5e-5,
         "k_z_m": 6.0e-5, "k_h_m": 2.0e-3, "k_f": 2.0e-6}


def smooth(rng, n, dt, scale, cols, period_s=(0.7, 6.0)):
    """Sums of random sinusoids: smooth signals of RMS ~ ``scale``."""
    t = np.arange(n) * dt
    out = np.zeros((n, cols))
    for c in range(cols):
        for _ in range(6):
            f = 1.0 / rng.uniform(*period_s)
            out[:, c] += rng.normal() * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
    return scale * out / np.sqrt(3.0)


def ar1(rng, n, sigma, rho):
    e = rng.normal(0.0, sigma * np.sqrt(1 - rho**2), n)
    out = np.empty(n)
    out[0] = rng.normal(0.0, sigma)
    for k in range(1, n):
        out[k] = rho * out[k - 1] + e[k]
    return out


def flights(af, truth, seeds=(1, 2), duration_s=30.0, rate_hz=200.0):
    """FlightData of ``len(seeds)`` logs whose accelerations follow the rotor-level truth."""
    parts = []
    for k, seed in enumerate(seeds):
        rng = np.random.default_rng(seed)
        n, dt = int(duration_s * rate_hz), 1.0 / rate_hz
        v_b = smooth(rng, n, dt, 5.0, 3) * np.array([1.0, 1.0, 0.4])
        omega = smooth(rng, n, dt, 1.5, 3, (0.3, 3.0))
        tilt = smooth(rng, n, dt, 0.25, 2)
        half = 0.5 * np.column_stack([tilt, np.zeros(n)])
        q = np.column_stack([np.sqrt(1 - np.sum(half**2, 1)), half])
        rs = np.clip(1100.0 + smooth(rng, n, dt, 400.0, 4, (0.2, 4.0)), 450.0, 2000.0)
        ra_dot = np.gradient(rs, dt, axis=0)
        pos = af.rotor_positions_m
        vb, w = ra.components(v_b), ra.components(omega)
        f_aero = truth["c_b"] * ra.stacked(ra.body_quadratic_drag(vb))
        t_aero = np.zeros((n, 3))
        for i, r in enumerate(pos):                 # per rotor, from the primitives
            v_i = ra.rotor_air_velocity(vb, w, r)
            per = {"k_d": ra.rotor_drag_force(rs[:, i], v_i),
                   "k_z": ra.inflow_thrust_force(rs[:, i], v_i),
                   "k_h": ra.edgewise_thrust_force(v_i)}
            for c, f in per.items():
                f_aero = f_aero + truth[c] * ra.stacked(f)
                t_aero = t_aero + truth[c + "_m"] * np.cross(r, ra.stacked(f))
            t_aero = t_aero + truth["k_f"] * ra.stacked(ra.hub_moment(rs[:, i], v_i))
        terms = dyn.numeric_terms(mass_kg=af.mass_kg, inertia=af.inertia_kg_m2,
                                  allocation=allocation_matrix(af))
        acc_w, wd, _ = dyn.rates(terms, q, rotate_body_to_world(q, v_b), omega,
                                 af.thrust_coefficient_n_s2 * rs**2,
                                 resisting=(-f_aero / af.mass_kg, -t_aero))
        acc_w += np.column_stack([rng.normal(0, 0.3, n) + ar1(rng, n, 0.1, 0.95)
                                  for _ in range(3)])
        wd += np.column_stack([rng.normal(0, 2.0, n) + ar1(rng, n, 0.5, 0.95)
                               for _ in range(3)])
        parts.append(dict(t=np.arange(n) * dt, segment=np.full(n, k * SEGMENT_STRIDE), q=q,
                          v_world=rotate_body_to_world(q, v_b), v_body=v_b, omega=omega,
                          acc_world=acc_w, omega_dot=wd, rotor_speed=rs, rotor_accel=ra_dot))
    cat = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
    return FlightData(source=", ".join(f"sim{s}" for s in seeds), omega_dot_logged=None,
                      thrust_cmd=None, **cat)


@pytest.fixture(scope="module")
def quad():
    return airframe_from_dict(QUAD)


@pytest.fixture(scope="module")
def fitted(quad):
    data = flights(quad, TRUTH)
    return AeroModelEstimator(quad, RotorAeroLibrary()).fit(data), data


def test_every_rotor_level_term_is_recovered(fitted):
    est, _ = fitted
    got = {t.name: t for t in est.terms_}
    for name, true in TRUTH.items():
        t = got[name]
        assert t.selected, (name, t.reason)
        assert abs(t.value - true) < 4.0 * t.stderr, (name, t.value, true, t.stderr)
        if name != "k_h_m":
            assert 4.0 * t.stderr < 0.05 * abs(true), (name, t.stderr)   # 5 % is meaningful
            assert abs(t.value / true - 1.0) < 0.05, (name, t.value, true)
        assert t.ci95_low < t.value < t.ci95_high
    assert est.cv_.method.startswith("leave-one-log-out over 2 logs")
    assert len(est.cv_.folds) == 2 and all(set(TRUTH) <= set(sel) for _, sel in est.cv_.folds)


def test_terms_absent_from_the_truth_are_dropped_or_insignificant(fitted):
    est, data = fitted
    for t in est.terms_:
        if t.name in TRUTH:
            continue
        if t.selected:        # a zero coefficient may survive the threshold, but not as signal
            assert abs(t.value) < 4.0 * t.stderr, (t.name, t.value, t.stderr)
    r2 = est.score(data)
    assert r2 > 0.5


def test_user_terms_reproduce_the_built_in_rotor_drag(quad, tmp_path):
    path = tmp_path / "terms.toml"
    path.write_text('base = "none"\n'
                    '[[terms]]\nname = "kd_user"\nunit = "N s/m"\nper_rotor = true\n'
                    'force = "-varpi * perp(vr)"\n'
                    '[[terms]]\nname = "kz_user"\nper_rotor = true\n'
                    'force = "-varpi * vr[2] * e3"\n'
                    '[[terms]]\nname = "cb_user"\nforce = "-speed * v"\n')
    lib = UserLibrary.from_toml(path)
    data = flights(quad, TRUTH, seeds=(3,), duration_s=5.0)
    feats = lib.features(data, quad)
    ref = RotorAeroLibrary().features(data, quad)
    names = RotorAeroLibrary().names
    for mine, built_in in (("kd_user", "k_d"), ("kz_user", "k_z"), ("cb_user", "c_b")):
        a = feats[:, :3, lib.names.index(mine)]
        b = ref[:, :3, names.index(built_in)]
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    # per_rotor forces bring their moments at the rotor positions
    moment = feats[:, 3:, lib.names.index("kd_user")]
    np.testing.assert_allclose(moment, ref[:, 3:, names.index("k_d_m")], rtol=1e-12,
                               atol=1e-15)
    again = library_from_dict(lib.describe(), "params")
    np.testing.assert_array_equal(again.features(data, quad), feats)


@pytest.mark.parametrize("expr, what", [
    ("__import__('os').system('true')", "only the functions"),
    ("v.__class__", "not allowed"),
    ("open('x')", "only the functions"),
    ("[v for v in e3]", "not allowed"),
    ("norm(v, ord=2) * e3", "only the functions"),
    ("varpi * e3", "unknown name 'varpi'"),
    ("v ** speed", "exponent"),
    ("v[3]", "indexing"),
    ("'a' * e3", "not a number"),
    ("v +", "not a valid expression"),
])
def test_user_expressions_are_checked_not_executed(tmp_path, expr, what):
    path = tmp_path / "bad.toml"
    path.write_text(f"[[terms]]\nname = 'x'\nforce = '''{expr}'''\n")
    with pytest.raises(IdentificationError, match=what) as info:
        UserLibrary.from_toml(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_user_term_of_the_wrong_shape_names_the_term(quad, tmp_path):
    path = tmp_path / "scalar.toml"
    path.write_text('[[terms]]\nname = "s"\nforce = "speed"\n')
    lib = UserLibrary.from_toml(path)
    with pytest.raises(IdentificationError, match=r"\(s\)\.force: must be a vector"):
        lib.features(flights(quad, TRUTH, seeds=(4,), duration_s=1.0), quad)


def test_confounded_terms_are_reported_not_fitted(quad):
    """D/m_zz's feature (-m v_Bz e3) and k_z's (-sum varpi_i v_i,z e3) are nearly collinear at
    constant rotor speed; one of them must be reported as not separable."""
    data = flights(quad, TRUTH, seeds=(5, 6), duration_s=10.0)
    data = FlightData(**{**data.__dict__, "rotor_speed": np.full_like(data.rotor_speed, 1100.0),
                         "rotor_accel": np.zeros_like(data.rotor_accel)})
    est = AeroModelEstimator(quad, RotorAeroLibrary()).fit(data)
    bad = {t.name: t.reason for t in est.terms_ if t.reason and "separated" in t.reason}
    assert {"D_over_m_zz", "k_z"} & set(bad), bad
    for t in est.terms_:
        if t.name in bad:
            assert t.value is None


def test_stlsq_drops_small_coefficients_and_refits():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(500, 4))
    y = X @ np.array([1.0, 0.0, 0.05, -2.0]) + 0.01 * rng.normal(size=500)
    G, h = X.T @ X / 500, X.T @ y / 500
    theta = stlsq(G, h, np.ones(4, bool), 0.1)
    assert theta[1] == 0.0 and theta[2] == 0.0
    np.testing.assert_allclose(theta[[0, 3]], [1.0, -2.0], atol=0.01)


def test_resolve_library_names():
    assert isinstance(resolve_library("paper"), PaperLibrary)
    assert resolve_library("rotor-aero").names[-1] == "dk_t_4"
    with pytest.raises(IdentificationError, match="paper, rotor-aero or a FILE.toml"):
        resolve_library("bem")


def test_fit_text_lists_the_selected_terms(fitted):
    from spinid.cli.fit import _aero_model_text

    est, _ = fitted
    text = _aero_model_text(est)
    assert text.startswith(f"regressors rotor-aero: {len(est.selected())} of")
    assert "leave-one-log-out over 2 logs" in text
    for name in TRUTH:
        assert f"  {name} " in text
