"""Figure of the sweep's 90 % predictive intervals against alpha, with the selection
probabilities (``spinid sweep-alpha --uncertainty PROFILE --report``)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from spinid.report.plots import PALETTE, STYLE, _figure


def interval_panels(alphas: Sequence[float],
                    intervals: Mapping[float, Mapping[str, tuple[float, float, float]]],
                    quantities: Sequence[tuple[str, str]], probability: Mapping[float, float],
                    simulated: Mapping[str, Sequence[float]] | None = None,
                    selected: float | None = None) -> Figure:
    """One panel per quantity: posterior-predictive median and 90 % interval against alpha
    (``quantities`` = ``[(column, axis label)]``), the simulated table's values as dots, and
    a last panel of ``P(the rule selects alpha)`` with the simulated choice marked."""
    a = np.asarray(alphas, dtype=float)
    with matplotlib.rc_context(STYLE):
        fig = _figure(7.0, 1.9 * (len(quantities) + 1))
        axes = fig.subplots(len(quantities) + 1, 1, sharex=True)
        for ax, (q, label) in zip(axes, quantities, strict=False):
            med = np.array([intervals[x][q][0] for x in a])
            lo = np.array([intervals[x][q][1] for x in a])
            hi = np.array([intervals[x][q][2] for x in a])
            ax.fill_between(a, lo, hi, color=PALETTE[0], alpha=0.25, lw=0,
                            label="90 % interval")
            ax.plot(a, med, color=PALETTE[0], lw=1.4, marker="o", ms=3, label="median")
            if simulated is not None and q in simulated:
                ax.plot(a, simulated[q], ls="none", marker="x", color=PALETTE[1],
                        label="simulated (point estimate)")
            ax.set_ylabel(label)
        axes[0].legend(loc="best", fontsize=8)
        pa = axes[-1]
        pa.bar(a, [probability.get(x, 0.0) for x in a], width=0.8 * float(np.min(np.diff(a)))
               if len(a) > 1 else 0.04, color=PALETTE[2])
        if selected is not None:
            pa.axvline(selected, color=PALETTE[1], ls="--", lw=1.0,
                       label=f"simulated choice {selected:g}")
            pa.legend(loc="best", fontsize=8)
        pa.set_ylabel("P(selected)")
        pa.set_ylim(0, 1)
        pa.set_xlabel(r"rear-arm parameter $\alpha$")
    return fig
