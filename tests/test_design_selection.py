"""Selection rule and paper comparison (inputs: small hand-made tables)."""

import numpy as np
import pandas as pd
import pytest

from spinid.design.compare import (
    QUANTITIES,
    compare_with_paper,
    format_comparison,
    load_paper_table,
)
from spinid.design.selection import SelectionRule, pareto_front, select_alpha
from spinid.errors import DesignError


def table(ts, e5, u5, alphas=(0.5, 0.65, 0.75)):
    return pd.DataFrame({"alpha": alphas, "T_s_s": ts, "e_rmse_5_m": e5, "u95_5": u5})


# a trade-off shaped like Table II: fast spin tracks worse, slow spin loads the front rotor
TRADE = table(ts=[0.57, 0.77, 1.34], e5=[0.241, 0.151, 0.159], u5=[0.814, 0.834, 0.903])


def test_margin_rule_picks_the_compromise_and_says_why():
    sel = select_alpha(TRADE, SelectionRule(), "5")
    assert sel.alpha == 0.65 and sel.qualified == (0.65,)
    assert "e_RMSE <= 0.166 m" in sel.reason and "U95 <= 0.864" in sel.reason
    assert "0.5 (e_RMSE 0.241 m)" in sel.reason and "0.75 (U95 0.903)" in sel.reason
    assert "Selected alpha = 0.65: shortest T_s = 0.77 s" in sel.reason


def test_margins_change_the_choice():
    loose = select_alpha(TRADE, SelectionRule(e_rmse_margin=0.7, u95_margin=1.0), "5")
    assert loose.alpha == 0.5 and loose.qualified == (0.5, 0.65, 0.75)
    # only alpha=0.75 tracks best -> the rule follows the numbers, not the prototype names
    shifted = table(ts=[0.57, 0.77, 1.34], e5=[0.241, 0.200, 0.151], u5=[0.814, 0.834, 0.850])
    assert select_alpha(shifted, SelectionRule(), "5").alpha == 0.75


def test_fallback_when_no_alpha_meets_both_margins():
    t = table(ts=[0.6, 0.8], e5=[0.30, 0.10], u5=[0.80, 0.95], alphas=(0.5, 0.7))
    sel = select_alpha(t, SelectionRule(u95_margin=0.05), "5")
    assert sel.alpha == 0.7 and sel.qualified == () and "No alpha meets both" in sel.reason


def test_pareto_rule():
    assert pareto_front(np.array([0.57, 0.77, 1.34]),
                        np.array([0.241, 0.151, 0.159])).tolist() == [True, True, False]
    sel = select_alpha(TRADE, SelectionRule(kind="pareto"), "5")
    assert sel.alpha == 0.65 and sel.qualified == (0.5, 0.65)
    assert "dominated: 0.75" in sel.reason


def test_selection_input_errors():
    with pytest.raises(DesignError, match="--rule: must be one of margin, pareto"):
        SelectionRule(kind="best")
    with pytest.raises(DesignError, match="--e-rmse-margin: must be >= 0"):
        SelectionRule(e_rmse_margin=-0.1)
    with pytest.raises(DesignError, match=r"lacks column\(s\) e_rmse_4_m, u95_4"):
        select_alpha(TRADE, SelectionRule(), "4")
    with pytest.raises(DesignError, match="non-finite T_s/e_RMSE/U95 at alpha 0.65"):
        select_alpha(table([0.5, np.nan, 1.0], [0.2, 0.1, 0.1], [0.8, 0.8, 0.8]),
                     SelectionRule(), "5")


def test_paper_table_loads_as_measurements():
    paper = load_paper_table()
    assert list(paper["prototype"]) == ["I", "II", "III", "II"]
    assert list(paper["task"]) == ["lemniscate"] * 3 + ["gates"]
    assert all(q in paper.columns for q in QUANTITIES)


def test_comparison_ratios_and_basis(tmp_path):
    paper = load_paper_table()
    sim = paper[paper["prototype"] != "III"].copy()
    sim.loc[:, "e_rmse_5_m"] = sim["e_rmse_5_m"] * 2.0
    sim = sim.drop(columns="prototype")
    comp = compare_with_paper(sim, paper, calibrated={"omega_z_mean_radps": ("II",)})
    assert set(comp["prototype"]) == {"I", "II"} and len(comp) == 3 * len(QUANTITIES)
    e5 = comp[comp["quantity"] == "e_rmse_5_m"]
    np.testing.assert_allclose(e5["ratio"], 2.0)
    basis = comp.set_index(["task", "prototype", "quantity"])["basis"]
    assert basis[("lemniscate", "II", "omega_z_mean_radps")] == "calibrated"
    assert basis[("lemniscate", "I", "omega_z_mean_radps")] == "out-of-sample"
    assert basis[("gates", "II", "tau_n")] == "analytic"
    text = format_comparison(comp)
    assert "lemniscate I (a=0.5)" in text and "0.482 / 0.241 = 2.00" in text
    with pytest.raises(DesignError, match="measured prototype table not found"):
        load_paper_table(tmp_path / "none.csv")


def test_the_margins_hold_on_stated_grid_intervals():
    from spinid.design.selection import grid_intervals

    alphas = np.array([0.4, 0.45, 0.5, 0.55, 0.6, 0.65])
    ok = np.array([False, True, True, False, True, True])
    assert grid_intervals(alphas, ok) == ((0.45, 0.5), (0.6, 0.65))
    assert grid_intervals(alphas[::-1], ok[::-1]) == ((0.45, 0.5), (0.6, 0.65))
    assert grid_intervals(alphas, np.zeros(6, bool)) == ()
    table = pd.DataFrame({"alpha": alphas, "T_s_s": [0.4, 0.5, 0.6, 0.7, 0.8, 0.9],
                          "e_rmse_5_m": [0.3, 0.15, 0.15, 0.3, 0.15, 0.15],
                          "u95_5": [0.8] * 6})
    sel = select_alpha(table, SelectionRule(), "5")
    assert sel.alpha == 0.45 and sel.intervals == ((0.45, 0.5), (0.6, 0.65))
    assert "the margins hold for alpha in [0.45, 0.5] and [0.6, 0.65]" in sel.reason
