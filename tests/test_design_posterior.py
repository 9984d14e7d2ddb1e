"""The Bayesian calibration on the bundled profile's emulator: the posterior of a known
truth contains it, selection probabilities, the next-alpha advice and (slow) the coverage
of the leave-one-out intervals."""

import dataclasses

import numpy as np
import pytest

from spinid.design.decision import next_alpha, probability_line, profile_study, study
from spinid.design.emulator import ALPHA
from spinid.design.posterior import (
    GROUPS,
    Data,
    Model,
    coverage_study,
    explained_shares,
    model_from_profile,
    predict,
    sample,
    simulate_rows,
)
from spinid.design.selection import SelectionRule, select_alpha
from spinid.design.sweep import calibrated_profile_path
from spinid.sim.mechanisms import REGISTRY
from spinid.sim.uncertainty import load_profile

ALPHAS = (0.5, 0.65, 0.75)
GRID = tuple(np.round(np.arange(0.40, 0.901, 0.05), 2))


@pytest.fixture(scope="module")
def bundled():
    """The emulator and priors the shipped profile was calibrated with."""
    model, samples = model_from_profile(load_profile(calibrated_profile_path()))
    return model, samples


def _truth_model(bundled, alphas=ALPHAS):
    model, _ = bundled
    shell = [type("R", (), {"prototype": f"P{k}", "alpha": a, "values": {}})()
             for k, a in enumerate(alphas)]
    return Model(model.emulator, model.priors, Data.from_rows(shell, list(model.emulator.gps)),
                 model.fixed, groups=tuple(GROUPS))


def test_the_shipped_profile_carries_a_usable_posterior(bundled):
    model, samples = bundled
    assert samples.shape[1] == model.ndim and len(samples) >= 100
    lp = model(samples)
    assert np.all(np.isfinite(lp))                   # every kept sample inside the support
    p = load_profile(calibrated_profile_path())
    assert p.yaw_law.kind == "by_alpha" and len(p.yaw_law.alphas) == 3


def test_a_criterion_speed_the_emulator_lacks_gives_a_reason_not_an_error():
    """The shipped emulator models U95 and Delta f at 5 m/s only: a sweep whose highest speed
    is 3 m/s (the rule's criterion) has e_RMSE_3 but no U95_3, so no selection study."""
    profile = load_profile(calibrated_profile_path())
    rule = SelectionRule()
    study_3, reason = profile_study(profile, [0.5, 0.65], rule, "3")
    assert study_3 is None and reason == ("the emulator has no U95 at 3 m/s, the rule's "
                                          "criterion speed")
    study_5, reason = profile_study(profile, [0.5, 0.65], rule, "5")
    assert study_5 is not None and reason == ""


def test_explained_shares_recover_the_one_mechanism_that_made_the_data(bundled):
    """Data made by the emulator at a point where only the drag differs from the defaults
    (no discrepancy): the drag explains the whole departure, every other part nothing."""
    model, samples = bundled
    defaults = {p.name: float(REGISTRY[p.name].default) for p in model.priors}
    phi = samples[:1].copy()
    theta, _, sigma = model.split(phi)
    names = [p.name for p in model.priors]
    theta[0] = [defaults[n] for n in names]
    theta[0, names.index("drag_ratio")] = 2.5
    sigma[:] = 1e-3
    mean, _ = model.emulate_rows(phi)
    log_y = np.array([mean[q][0, r] for r, q in model.data.obs])
    synthetic = Model(model.emulator, model.priors, dataclasses.replace(model.data, log_y=log_y),
                      model.fixed, model.groups)
    rows = explained_shares(synthetic, phi, defaults)
    tracking = [r for r in rows if r["quantity"].startswith("e_rmse_")]
    assert len(tracking) >= 3
    for r in tracking:                    # drag moves every e_RMSE by a clear factor
        assert r["total_log"] > 0.1
        assert r["shares"]["drag_ratio"] == pytest.approx(1.0, abs=1e-9)
        for part in ("interaction", "discrepancy", "residual", *set(names) - {"drag_ratio"}):
            assert abs(r["shares"][part]) < 1e-6, part


def test_posterior_of_a_known_profile_contains_the_truth(bundled):
    """Data simulated from a known parameter vector with the stated noise: every mechanism's
    90 % credible interval and the yaw scales' contain the truth (mechanisms the data do not
    constrain keep their prior width, which also contains it)."""
    truth_model = _truth_model(bundled)
    rng = np.random.default_rng(3)
    truth = truth_model.draw_prior(rng, 1)[0]
    rows = simulate_rows(truth_model, truth, rng)
    model = Model(truth_model.emulator, truth_model.priors,
                  Data.from_rows(rows, list(truth_model.emulator.gps)), truth_model.fixed)
    post = sample(model, seed=1, n_steps=1000)
    lo, hi = np.percentile(post.samples, [5, 95], axis=0)
    n_mech = len(model.priors)
    k = n_mech + len(ALPHAS)                          # mechanisms and ln s (same layout)
    inside = (lo[:k] <= truth[:k]) & (truth[:k] <= hi[:k])
    assert inside.sum() >= k - 1, list(zip(model.names, lo, truth, hi, strict=False))
    assert 0.15 < post.acceptance < 0.7


def test_selection_probabilities_sum_to_one_and_move_to_the_truth_when_noiseless(bundled):
    """Noiseless data from a known truth at the three prototypes (the emulator's mean as the
    simulator, no discrepancy, no measurement noise): the posterior's probability of the
    truth's own selection grows over the prior's and is the largest."""
    truth_model = _truth_model(bundled)
    rng = np.random.default_rng(11)
    truth = truth_model.draw_prior(rng, 1)[0]
    truth[-len(GROUPS):] = 1e-3                       # no discrepancy: the emulator is truth
    rule = SelectionRule()
    shell = _truth_model(bundled, GRID)
    true_phi = np.concatenate([truth[:len(truth_model.priors)],
                               np.interp(GRID, ALPHAS, truth[len(truth_model.priors):
                                                             len(truth_model.priors) + 3]),
                               truth[-len(GROUPS):]])
    grid_rows = simulate_rows(shell, true_phi, rng, noise=False, emulator_error=False)
    import pandas as pd

    table = pd.DataFrame({"alpha": GRID, "T_s_s": [2 * np.pi / r.values["omega_z_mean_radps"]
                                                   for r in grid_rows],
                          "e_rmse_5_m": [r.values["e_rmse_5_m"] for r in grid_rows],
                          "u95_5": [r.values["u95_5"] for r in grid_rows]})
    target = select_alpha(table, rule, "5").alpha
    flown = [grid_rows[list(GRID).index(a)] for a in ALPHAS]
    model = Model(truth_model.emulator, truth_model.priors,
                  Data.from_rows(flown, list(truth_model.emulator.gps)), truth_model.fixed)
    post = sample(model, seed=2, n_steps=1000)
    s = study(model, post.thinned(400), GRID, rule, "5", seed=0)
    p = s.probabilities()
    assert sum(p.values()) == pytest.approx(1.0, abs=1e-12)
    prior = study(model, model.draw_prior(np.random.default_rng(0), 400), GRID, rule, "5")
    assert p[target] > prior.probabilities()[target]
    assert p[target] == max(p.values()), (target, p)
    assert probability_line(p).startswith(f"alpha = {target:g} with probability")


def test_next_alpha_prefers_an_unflown_alpha_and_states_its_gain(bundled):
    model, samples = bundled
    s = study(model, samples, GRID, SelectionRule(), "5", seed=0, n_draws=400)
    advice = next_alpha(s, SelectionRule(), "5", n_outer=100)
    gains = advice["expected_information_gain_nats"]
    assert advice["next_alpha"] in GRID
    assert all(v >= 0 for v in gains.values()) and max(gains.values()) > 0
    assert gains[advice["next_alpha"]] == max(gains.values())
    assert max(gains.values()) <= advice["entropy_nats"] + 1e-9


def test_predictive_draws_are_reproducible_and_inside_the_emulator_range(bundled):
    model, samples = bundled
    a = predict(model, samples[:50], [0.5, 0.8], np.random.default_rng(4))
    b = predict(model, samples[:50], [0.5, 0.8], np.random.default_rng(4))
    for q in a:
        np.testing.assert_array_equal(a[q], b[q])
    lo = next(i.lower for i in model.emulator.inputs if i.name == ALPHA)
    with pytest.raises(Exception, match="design range"):
        predict(model, samples[:5], [lo - 0.1], np.random.default_rng(0))


@pytest.mark.slow
def test_leave_one_out_interval_coverage_on_the_emulator(bundled):
    """Issue 22's coverage study (>= 20 seeded truths from the priors, three prototypes
    each, one left out in turn): the 90 % interval of the left-out e_RMSE_5 covers its
    simulated measurement in 80-97 % of cases (on the emulator, not the simulator)."""
    model, _ = bundled
    res = coverage_study(model.emulator, model.priors, ALPHAS, n_truths=24, seed=0,
                         fixed=model.fixed)
    print(f"coverage {res['coverage']:.3f} over {res['n']}, median width x"
          f"{res['median_width_ratio']:.2f}")
    assert 0.80 <= res["coverage"] <= 0.97
    assert res["median_width_ratio"] < 3.0
