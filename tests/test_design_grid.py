"""Sweep grid parsing and validation: every bad argument is one DesignError line."""

import pytest

from spinid.design.grid import (
    airframes_for,
    parse_alpha_list,
    parse_alpha_range,
    parse_speeds,
)
from spinid.design.plan import RunKey, SweepPlan, derive_seed
from spinid.errors import DesignError
from spinid.model.airframe import PROTOTYPE_DIR, load_airframe
from spinid.model.allocation import normalized_residual_torque


def test_alpha_list_and_range_values():
    assert parse_alpha_list("0.5,0.65, 0.75") == (0.5, 0.65, 0.75)
    grid = parse_alpha_range("0.40:0.90:0.05")
    assert len(grid) == 11 and grid[0] == 0.4 and grid[-1] == 0.9
    assert grid[5] == 0.65            # exact key, no 0.6500000000000001
    assert len(parse_alpha_range("0.40:0.90:0.025")) == 21
    assert parse_alpha_range("0.5:0.5:0.1") == (0.5,)
    assert parse_alpha_range("0.4:0.92:0.05")[-1] == 0.9     # stop off the grid: not passed
    assert parse_speeds("5,2,3,4") == (2.0, 3.0, 4.0, 5.0)


@pytest.mark.parametrize("text,message", [
    ("0.5,1.2", "--alpha: alpha 1.2 is outside (0, 1)"),
    ("0,0.5", "--alpha: alpha 0 is outside (0, 1)"),
    ("-0.3", "--alpha: alpha -0.3 is outside (0, 1)"),
    ("0.5,,0.7", "--alpha: empty entry"),
    ("", "--alpha: empty alpha list"),
    ("0.5,abc", "--alpha: 'abc' is not a number"),
    ("0.5,nan", "not a finite number"),
    ("0.5,0.5", "--alpha: 0.5 is given twice"),
])
def test_bad_alpha_lists(text, message):
    with pytest.raises(DesignError, match=message.replace("(", r"\(").replace(")", r"\)")):
        parse_alpha_list(text)


@pytest.mark.parametrize("text,message", [
    ("0.4:0.9", "is not of the form start:stop:step"),
    ("0.4:0.9:0.05:1", "is not of the form start:stop:step"),
    ("0.4::0.05", "is not of the form start:stop:step"),
    ("0.4:0.9:0", "step must be > 0"),
    ("0.4:0.9:-0.1", "step must be > 0"),
    ("0.9:0.4:0.05", "stop 0.4 is below start 0.9"),
    ("0.0:0.5:0.1", "alpha 0 is outside"),
    ("0.5:1.0:0.25", "alpha 1 is outside"),
    ("0.1:0.9:1e-6", "at most 1000"),
    ("a:0.9:0.1", "'a' is not a number"),
])
def test_bad_alpha_ranges(text, message):
    with pytest.raises(DesignError, match=message):
        parse_alpha_range(text)


@pytest.mark.parametrize("text,message", [
    ("", "--speeds: empty speed list"),
    (" , ", "--speeds: empty speed list"),
    ("2,-3", "reference speed -3 m/s must be > 0"),
    ("2,0", "reference speed 0 m/s must be > 0"),
    ("2,2", "2 is given twice"),
])
def test_bad_speeds(text, message):
    with pytest.raises(DesignError, match=message):
        parse_speeds(text)


def test_tau_n_exact_for_every_alpha_of_a_range():
    for af in airframes_for(load_airframe("II"), parse_alpha_range("0.05:0.95:0.05")):
        a = af.alpha
        assert normalized_residual_torque(af) == pytest.approx((1 - a) / (1 + a), abs=1e-14)


def test_allocation_that_cannot_hover_is_refused(tmp_path):
    weak = tmp_path / "weak.toml"
    text = (PROTOTYPE_DIR / "prototype_II.toml").read_text()
    weak.write_text(text.replace("thrust_max_n = 7.0", "thrust_max_n = 5.0"))
    base = load_airframe(weak)
    assert len(airframes_for(base, (0.5, 0.65))) == 2
    with pytest.raises(DesignError, match=r"alpha 0.9: .*cannot hover: rotor 1 would need "
                                          r"5.22\d N, outside \[0.001, 5.0\] N"):
        airframes_for(base, (0.5, 0.9))


def test_plan_validation_and_keys():
    base = load_airframe("II")
    with pytest.raises(DesignError, match="--speeds: empty speed list"):
        SweepPlan(base, (0.5,), ())
    with pytest.raises(DesignError, match="--seeds: must be >= 1"):
        SweepPlan(base, (0.5,), (2.0,), n_seeds=0)
    with pytest.raises(DesignError, match="--hover-duration: 10 s leaves no 12 s"):
        SweepPlan(base, (0.5,), (2.0,), hover_duration_s=10.0)
    plan = SweepPlan(base, (0.5, 0.65), (2.0, 5.0), n_seeds=2)
    tasks = plan.survey_tasks()
    assert len(tasks) == 2 * 2 * (1 + 2)
    assert len({t.key for t in tasks}) == len(tasks) and len({t.seed for t in tasks}) == len(tasks)
    assert {t.airframe.alpha for t in tasks} == {0.5, 0.65}
    gates = plan.gate_tasks(0.65)
    assert [t.key.task for t in gates] == ["gates"] * 4


def test_seed_is_a_function_of_the_key_only():
    k = RunKey("lemniscate", 0.65, 5.0, 1)
    assert derive_seed(k) == derive_seed(RunKey("lemniscate", 0.65, 5.0, 1))
    others = [RunKey("lemniscate", 0.65, 5.0, 0), RunKey("lemniscate", 0.7, 5.0, 1),
              RunKey("lemniscate", 0.65, 4.0, 1), RunKey("gates", 0.65, 5.0, 1)]
    assert all(derive_seed(o) != derive_seed(k) for o in others)
    assert derive_seed(k, base_seed=1) != derive_seed(k)
    # the same run gets the same seed in a grid of 3 points and in one of 21
    small = SweepPlan(load_airframe("II"), (0.5, 0.65, 0.75), (5.0,))
    large = SweepPlan(load_airframe("II"), parse_alpha_range("0.40:0.90:0.025"), (2.0, 5.0))
    seeds_small = {t.key: t.seed for t in small.survey_tasks()}
    seeds_large = {t.key: t.seed for t in large.survey_tasks()}
    assert all(seeds_large[k] == s for k, s in seeds_small.items())
