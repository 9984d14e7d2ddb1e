"""The simulated prototype-selection table beside the paper's measured one (Table II).

The paper's table ships in the package as
``spinid/data/reference/prototype_selection_paper.csv``: real-flight
MEASUREMENTS, read here for comparison only and never passed to the simulation. Each compared
quantity carries a ``basis`` saying how the simulator came to it: ``analytic`` (eq. 3),
``calibrated`` (the simulator was tuned against this very measurement, so agreement is
in-sample) or ``out-of-sample`` (a prediction).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from spinid.errors import DesignError
from spinid.resources import data_path

PAPER_TABLE = data_path("reference", "prototype_selection_paper.csv")

#: quantities compared, in the paper's column order (tau_n is analytic, eq. 3)
QUANTITIES = ("tau_n", "omega_z_mean_radps", "omega_z_std_radps", "T_s_s", "df_rms_5_n",
              "u95_5", "e_rmse_2_m", "e_rmse_3_m", "e_rmse_4_m", "e_rmse_5_m")
ALPHA_TOL = 1e-6


def load_measured_table(path: str | Path = PAPER_TABLE,
                        required: tuple[str, ...] = ()) -> pd.DataFrame:
    """Read a measured prototype table in the paper's Table II layout (``#`` lines are a
    citation header): the bundled paper table or one written by ``spinid metrics -o``.
    Columns ``task, prototype, alpha`` and ``required`` must be present."""
    p = Path(path)
    if not p.is_file():
        raise DesignError(f"{p}: measured prototype table not found (the paper's ships in "
                          "the package's spinid/data/reference/)")
    try:
        table = pd.read_csv(p, comment="#")
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as exc:
        raise DesignError(f"{p}: not a readable CSV table ({' '.join(str(exc).split())})"
                          ) from None
    missing = sorted({"task", "prototype", "alpha", *required} - set(table.columns))
    if missing:
        raise DesignError(f"{p}: missing column(s) {', '.join(missing)}")
    return table


def load_paper_table(path: str | Path = PAPER_TABLE) -> pd.DataFrame:
    """Read the paper's measured Table II (every quantity of :data:`QUANTITIES`)."""
    return load_measured_table(path, QUANTITIES)


def compare_with_paper(simulated: pd.DataFrame, paper: pd.DataFrame,
                       calibrated: Mapping[str, tuple[str, ...]]) -> pd.DataFrame:
    """Long comparison table: one row per (task, prototype, quantity) present in both.

    Parameters
    ----------
    simulated : DataFrame
        Sweep table with ``task`` and ``alpha`` columns and the :data:`QUANTITIES` it has.
    paper : DataFrame
        :func:`load_paper_table`.
    calibrated : mapping
        Quantity -> prototypes (``"I"``, ``"II"``, ...) whose measured value was used to set
        a simulator parameter; those cells are labelled ``calibrated``, the rest
        ``out-of-sample`` (``tau_n`` is always ``analytic``).

    Returns
    -------
    DataFrame with ``task, prototype, alpha, quantity, paper, simulated, ratio, basis``;
    ``ratio = simulated / paper``. Paper rows whose alpha the sweep did not run are omitted.
    """
    rows = []
    for _, ref in paper.iterrows():
        match = simulated[(simulated["task"] == ref["task"])
                          & (np.abs(simulated["alpha"] - ref["alpha"]) < ALPHA_TOL)]
        if match.empty:
            continue
        sim = match.iloc[0]
        for q in QUANTITIES:
            if q not in simulated.columns or not np.isfinite(sim[q]):
                continue
            if q == "tau_n":
                basis = "analytic"
            elif ref["prototype"] in calibrated.get(q, ()):
                basis = "calibrated"
            else:
                basis = "out-of-sample"
            rows.append({"task": ref["task"], "prototype": ref["prototype"],
                         "alpha": float(ref["alpha"]), "quantity": q,
                         "paper": float(ref[q]), "simulated": float(sim[q]),
                         "ratio": float(sim[q]) / float(ref[q]) if ref[q] else np.nan,
                         "basis": basis})
    return pd.DataFrame(rows, columns=["task", "prototype", "alpha", "quantity", "paper",
                                       "simulated", "ratio", "basis"])


def format_comparison(comparison: pd.DataFrame) -> str:
    """Plain-text table: one line per quantity, ``sim / paper = ratio`` per prototype row."""
    if comparison.empty:
        return "(no paper row matches the swept alphas)"
    heads = list(dict.fromkeys(zip(comparison["task"], comparison["prototype"],
                                   comparison["alpha"], strict=True)))
    width = 27
    lines = [f"{'quantity':<20}" + "".join(f"{f'{t} {p} (a={a:g})':>{width}}"
                                            for t, p, a in heads)]
    for q in dict.fromkeys(comparison["quantity"]):
        cells = []
        for t, p, _ in heads:
            sel = comparison[(comparison["quantity"] == q) & (comparison["task"] == t)
                             & (comparison["prototype"] == p)]
            if sel.empty:
                cells.append(f"{'-':>{width}}")
                continue
            r = sel.iloc[0]
            mark = {"calibrated": "*", "analytic": "="}.get(r["basis"], "")
            cells.append(f"{f'{r.simulated:.3g} / {r.paper:.3g} = {r.ratio:.2f}{mark}':>{width}}")
        lines.append(f"{q:<20}" + "".join(cells))
    lines.append("cells: simulated / paper = ratio;  * calibrated against this measurement "
                 "(in-sample),  = analytic (eq. 3); others out-of-sample")
    return "\n".join(lines)
