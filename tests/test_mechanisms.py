"""The mechanism registry: one class per imperfection, the one place profiles, the calibration
and the screen read; old profile files load; bounds hold at load."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from spinid.design.calibration import FIXED, SEARCH, Parameter, SearchSpace
from spinid.errors import SpinidError
from spinid.model.airframe import load_airframe
from spinid.resources import data_path
from spinid.sim import mechanisms as mech
from spinid.sim.mechanisms import Mechanism
from spinid.sim.models import truth_airframe
from spinid.sim.noise import named_stream
from spinid.sim.runner import ScenarioSpec, run_scenario
from spinid.sim.uncertainty import UncertaintyProfile, apply_uncertainty, load_profile, save_profile


class TruthMassRatio(Mechanism):
    """A mechanism defined in this test file alone: the truth is ``value`` times heavier than
    the controller's model (an unweighed payload); the same at every spin rate."""

    name, unit, label = "test_mass_ratio", "", "truth mass"
    default = 1.0
    bounds, prior, step, quantum = (0.9, 1.2), (1.05, 0.05), 0.05, 0.01
    source = "a payload the controller's model lacks: a few % of the take-off mass"

    def apply(self, spec, value):
        return dataclasses.replace(spec, airframe=dataclasses.replace(
            spec.airframe, mass_kg=spec.airframe.mass_kg * value))


@pytest.fixture
def test_mechanism():
    mech.register(TruthMassRatio)
    yield mech.REGISTRY["test_mass_ratio"]
    mech.unregister("test_mass_ratio")


def spec(proto="II", traj="hover", speed=0.0, duration=2.0, seed=1):
    return ScenarioSpec(truth_airframe(load_airframe(proto)), traj, speed, duration, seed=seed)


def test_a_mechanism_in_a_test_file_reaches_profile_toml_describe_search_and_truth(
        test_mechanism, tmp_path):
    prof = UncertaintyProfile(test_mass_ratio=1.1, name="heavy")
    assert prof["test_mass_ratio"] == prof.test_mass_ratio == 1.1
    assert "truth mass 1.1" in prof.describe()
    back = load_profile(save_profile(prof, tmp_path / "p.toml"))
    assert back == prof and back.values["test_mass_ratio"] == 1.1
    s = spec()
    out = apply_uncertainty(s, prof)
    assert out.airframe.mass_kg == pytest.approx(1.1 * s.airframe.mass_kg, rel=1e-15)
    assert out.resolved_nominal().mass_kg == s.resolved_nominal().mass_kg   # truth only
    # the calibration's search space takes it from the registry
    space = SearchSpace((Parameter.of(test_mechanism),), {})
    assert space.start() == {"test_mass_ratio": 1.05}
    assert space.profile({"test_mass_ratio": 1.2})["test_mass_ratio"] == 1.2
    with pytest.raises(SpinidError, match=r"test_mass_ratio = 1\.5 .*physical bounds"):
        UncertaintyProfile(test_mass_ratio=1.5)


def test_calibration_search_and_fixed_come_from_the_registry():
    assert [p.name for p in SEARCH] == [m.name for m in mech.searched()]
    for p in SEARCH:
        m = mech.REGISTRY[p.name]
        assert (p.lower, p.upper) == m.bounds and (p.prior_mean, p.prior_sd) == m.prior
        assert p.basis == m.source
    assert FIXED == {"turbulence_mps": 0.0, "attitude_latency_s": 0.004,
                     "lever_arm_compensated": False}


def test_old_profile_files_load(tmp_path):
    shipped = load_profile(data_path("uncertainty", "prototypes_I_II_III.toml"))
    assert shipped.values == {"estimator_latency_s": 0.008, "turbulence_mps": 0.0,
                              "drag_ratio": 2.75, "attitude_latency_s": 0.004,
                              "rotor_thrust_noise": 0.09, "inertia_xz_kg_m2": -0.0007,
                              "imu_lever_arm_x_m": 0.015, "lever_arm_compensated": False}
    three = tmp_path / "three.toml"
    three.write_text('[uncertainty]\nname = "old"\nestimator_latency_s = 0.02\n'
                     "turbulence_mps = 0.3\ndrag_ratio = 2\n")
    old = load_profile(three)
    assert old == UncertaintyProfile(0.02, 0.3, 2.0, name="old")
    assert old.command_delay_s == 0.0 and old.attitude_latency_s is None


@pytest.mark.parametrize("key, value", [("command_delay_s", 1e6), ("drag_ratio", 40.0),
                                        ("turbulence_mps", -0.1), ("rotor_thrust_noise", 0.5),
                                        ("imu_lever_arm_x_m", 1.0)])
def test_every_field_is_bounded_at_load(tmp_path, key, value):
    f = tmp_path / "bad.toml"
    base = {"estimator_latency_s": 0.004, "turbulence_mps": 0.0, "drag_ratio": 1.0}
    f.write_text("[uncertainty]\n" + "".join(f"{k} = {v!r}\n"
                                             for k, v in {**base, key: value}.items()))
    with pytest.raises(SpinidError, match=rf"bad\.toml: .*{key} = .* outside its physical "
                                          r"bounds \["):
        load_profile(f)


def test_every_registered_mechanism_states_its_physics():
    for m in mech.mechanisms():
        assert m.source and m.label and (type(m).__doc__ or "").strip(), m.name
        assert m.side in mech.SIDES
        if not m.flag:
            lo, hi = m.bounds
            assert lo <= m.prior[0] <= hi and m.prior[1] > 0


def test_named_streams_keep_the_runners_draws_and_differ_by_name():
    legacy = np.random.default_rng(np.random.SeedSequence(7).spawn(6)[5]).normal(size=4)
    np.testing.assert_array_equal(named_stream(7, "rotor_thrust").normal(size=4), legacy)
    a, b = named_stream(7, "stale_coverage").normal(size=4), named_stream(7, "x").normal(size=4)
    assert not np.allclose(a, b)
    np.testing.assert_array_equal(a, named_stream(7, "stale_coverage").normal(size=4))


def test_a_command_delay_off_the_nmpc_grid_arrives_within_the_period():
    """14 ms = 7 inner-loop ticks: the first NMPC command reaches the flight controller at
    tick 7, mid-period. Until then the flight is the 20 ms one's (hover thrust held); the
    first command is the same one the undelayed flight acts on at once."""
    s = spec(duration=1.0)

    def cmd(delay_s):
        r = run_scenario(dataclasses.replace(s, command_delay_s=delay_s))
        sent = r.truth[[c for c in r.truth.columns if c.startswith("thrust_cmd_")]].to_numpy()
        nmpc = r.streams["nmpc_command"]
        return sent, nmpc[[c for c in nmpc.columns if c.startswith("rotor_")]].to_numpy(), r

    sent14, nmpc14, late = cmd(0.014)
    sent20, nmpc20, _ = cmd(0.020)
    _, nmpc0, _ = cmd(0.0)
    np.testing.assert_allclose(sent14[:7], sent20[:7], rtol=0, atol=1e-12)
    assert np.abs(sent14[7] - sent20[7]).max() > 1e-6
    np.testing.assert_allclose(nmpc14[2], nmpc0[0], rtol=0, atol=1e-12)   # logged on arrival
    np.testing.assert_allclose(nmpc14[:2], nmpc20[:2], rtol=0, atol=1e-12)
    assert late.metrics["diverged"] == 0.0
    with pytest.raises(SpinidError, match="inner-loop period"):
        run_scenario(dataclasses.replace(s, command_delay_s=0.015))
