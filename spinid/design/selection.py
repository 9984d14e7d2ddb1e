"""The explicit rule that picks alpha from the sweep table, and the sentence saying why.

Two rules (paper Sec. VI-B weighs swept-FoV refresh, i.e. a short rotation period ``T_s``,
against agile-flight performance at the highest reference speed):

``margin`` (default)
    Among the alphas whose e_RMSE at the criterion speed is within ``e_rmse_margin``
    (relative) of the best and whose U95 there is within ``u95_margin`` (absolute, in
    utilisation) of the best, pick the one with the shortest ``T_s``.
``pareto``
    Pareto front of (``T_s``, e_RMSE at the criterion speed), both minimised; pick the front
    member closest (Euclidean) to the utopia point after min-max normalising both axes over
    all candidates.

Ties are broken by the smaller alpha, so the choice is unique and reproducible.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pandas as pd

from spinid.errors import DesignError

RULES = ("margin", "pareto")


@dataclass(frozen=True)
class SelectionRule:
    """A selection rule and its margins (see the module docstring)."""

    kind: str = "margin"
    e_rmse_margin: float = 0.10
    u95_margin: float = 0.05

    def __post_init__(self) -> None:
        if self.kind not in RULES:
            raise DesignError(f"--rule: must be one of {', '.join(RULES)} (got {self.kind!r})")
        if not self.e_rmse_margin >= 0:
            raise DesignError(f"--e-rmse-margin: must be >= 0 (got {self.e_rmse_margin:g})")
        if not self.u95_margin >= 0:
            raise DesignError(f"--u95-margin: must be >= 0 (got {self.u95_margin:g})")

    def describe(self, speed: str) -> str:
        """One sentence stating the rule."""
        if self.kind == "margin":
            return (f"shortest T_s among the alphas whose e_RMSE at {speed} m/s is within "
                    f"{self.e_rmse_margin:.0%} of the best and whose U95 at {speed} m/s is "
                    f"within {self.u95_margin:g} of the best")
        return (f"Pareto front of (T_s, e_RMSE at {speed} m/s); the front member nearest the "
                "utopia point in min-max normalised coordinates")


@dataclass(frozen=True)
class Selection:
    """The chosen alpha, the candidates that qualified, and the reason in words."""

    alpha: float
    reason: str
    qualified: tuple[float, ...]
    rule: SelectionRule
    intervals: tuple[tuple[float, float], ...] = ()

    def interval_text(self) -> str:
        """``[a, b]`` ranges of the grid on which the rule's margins hold, in words."""
        if not self.intervals:
            return "no alpha of the grid meets the margins"
        return "the margins hold for alpha in " + " and ".join(
            f"[{lo:g}, {hi:g}]" if hi > lo else f"{{{lo:g}}}" for lo, hi in self.intervals)


def grid_intervals(alphas: np.ndarray, ok: np.ndarray) -> tuple[tuple[float, float], ...]:
    """Maximal runs of consecutive grid alphas (sorted) for which ``ok`` holds."""
    order = np.argsort(alphas)
    runs, start = [], None
    for pos, i in enumerate(order):
        if ok[i] and start is None:
            start = pos
        if start is not None and (not ok[i] or pos == len(order) - 1):
            end = pos if ok[i] else pos - 1
            runs.append((float(alphas[order[start]]), float(alphas[order[end]])))
            start = None
    return tuple(runs)


def _columns(table: pd.DataFrame, speed: str) -> tuple[np.ndarray, ...]:
    cols = ["alpha", "T_s_s", f"e_rmse_{speed}_m", f"u95_{speed}"]
    missing = [c for c in cols if c not in table.columns]
    if missing:
        raise DesignError(f"sweep table lacks column(s) {', '.join(missing)} for the selection")
    if table.empty:
        raise DesignError("sweep table is empty: nothing to select from")
    arrays = tuple(table[c].to_numpy(dtype=float) for c in cols)
    bad = ~np.all(np.isfinite(np.vstack(arrays)), axis=0)
    if bad.any():
        raise DesignError("sweep table has non-finite T_s/e_RMSE/U95 at alpha "
                          + ", ".join(f"{a:g}" for a in arrays[0][bad]))
    return arrays


def margin_limits(e: np.ndarray, u: np.ndarray, rule: SelectionRule
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The margin rule's limits and qualified mask over the last axis (alphas): ``(e_lim,
    u_lim, ok)``, any leading batch shape (one table per row)."""
    e_lim = e.min(-1, keepdims=True) * (1.0 + rule.e_rmse_margin)
    u_lim = u.min(-1, keepdims=True) + rule.u95_margin
    return e_lim, u_lim, (e <= e_lim + 1e-12) & (u <= u_lim + 1e-12)


def choose(alpha: np.ndarray, ts: np.ndarray, e: np.ndarray, u: np.ndarray,
           rule: SelectionRule) -> np.ndarray:
    """Index of the alpha ``rule`` selects in each row of ``(n, a)`` arrays of T_s, e_RMSE
    and U95 over the grid ``alpha`` (module docstring; ties to the smaller alpha). The one
    implementation of the choice: :func:`select_alpha` calls it on its one table, the
    selection-probability study on thousands of posterior draws."""
    order = np.argsort(alpha, kind="stable")
    ts, e, u = (np.atleast_2d(x)[:, order] for x in (ts, e, u))
    if rule.kind == "margin":
        _, _, ok = margin_limits(e, u, rule)
        pick = np.where(ok.any(1), np.argmin(np.where(ok, ts, np.inf), axis=1),
                        np.argmin(e, axis=1))
    else:
        front = pareto_front(ts, e)
        dist = np.hypot(_unit(ts), _unit(e))
        pick = np.argmin(np.where(front, dist, np.inf), axis=1)
    return order[pick]


def _unit(v: np.ndarray) -> np.ndarray:
    """Min-max normalised over the last axis (zeros where it is constant)."""
    lo, span = v.min(-1, keepdims=True), np.ptp(v, axis=-1, keepdims=True)
    return np.where(span > 0, (v - lo) / np.where(span > 0, span, 1.0), 0.0)


def _margin(table: pd.DataFrame, rule: SelectionRule, speed: str) -> Selection:
    alpha, ts, e, u = _columns(table, speed)
    e_lim, u_lim, ok = margin_limits(e, u, rule)
    e_lim, u_lim = float(e_lim[0]), float(u_lim[0])
    head = (f"rule 'margin': {rule.describe(speed)} (e_RMSE <= {e_lim:.3f} m, best "
            f"{e.min():.3f} m; U95 <= {u_lim:.3f}, best {u.min():.3f}). ")
    excluded = []
    for a, ei, ui in zip(alpha, e, u, strict=True):
        why = []
        if ei > e_lim + 1e-12:
            why.append(f"e_RMSE {ei:.3f} m")
        if ui > u_lim + 1e-12:
            why.append(f"U95 {ui:.3f}")
        if why:
            excluded.append(f"{a:g} ({', '.join(why)})")
    out = "; ".join(excluded) if excluded else "none"
    intervals = grid_intervals(alpha, ok)
    i = int(choose(alpha, ts, e, u, rule)[0])
    if ok.any():
        sel = Selection(float(alpha[i]), "", tuple(float(a) for a in alpha[ok]), rule,
                        intervals)
        reason = (head + f"Qualified: {', '.join(f'{a:g}' for a in alpha[ok])}; excluded: "
                  f"{out}; {sel.interval_text()}. Selected alpha = {alpha[i]:g}: shortest "
                  f"T_s = {ts[i]:.2f} s among the qualified, with e_RMSE {e[i]:.3f} m and U95 "
                  f"{u[i]:.3f} at {speed} m/s.")
        return dataclasses.replace(sel, reason=reason)
    reason = (head + f"No alpha meets both margins (excluded: {out}). Selected alpha = "
              f"{alpha[i]:g} by the fallback, the lowest e_RMSE ({e[i]:.3f} m, T_s "
              f"{ts[i]:.2f} s).")
    return Selection(float(alpha[i]), reason, (), rule)


def pareto_front(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Boolean mask of the points not dominated in (x, y), both minimised (last axis; any
    leading batch shape)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    dominated = ((x[..., None, :] <= x[..., :, None]) & (y[..., None, :] <= y[..., :, None])
                 & ((x[..., None, :] < x[..., :, None]) | (y[..., None, :] < y[..., :, None])))
    return ~dominated.any(axis=-1)


def _pareto(table: pd.DataFrame, rule: SelectionRule, speed: str) -> Selection:
    alpha, ts, e, _ = _columns(table, speed)
    front = pareto_front(ts, e)
    dist = np.hypot(_unit(ts), _unit(e))
    i = int(choose(alpha, ts, e, e, rule)[0])
    dominated = ", ".join(f"{a:g}" for a in alpha[~front]) or "none"
    reason = (f"rule 'pareto': {rule.describe(speed)}. Front: "
              + ", ".join(f"{a:g} (T_s {t:.2f} s, e_RMSE {v:.3f} m, distance {d:.2f})"
                          for a, t, v, d in zip(alpha[front], ts[front], e[front], dist[front],
                                                strict=True))
              + f"; dominated: {dominated}. Selected alpha = {alpha[i]:g}: nearest the utopia "
              f"point (distance {dist[i]:.2f}).")
    return Selection(float(alpha[i]), reason, tuple(float(a) for a in alpha[front]), rule)


def select_alpha(table: pd.DataFrame, rule: SelectionRule, speed: str) -> Selection:
    """Apply ``rule`` to the lemniscate rows of a sweep table at criterion speed ``speed``.

    Parameters
    ----------
    table : DataFrame
        One row per alpha with ``alpha``, ``T_s_s``, ``e_rmse_<speed>_m``, ``u95_<speed>``.
    rule : SelectionRule
    speed : str
        Label of the criterion speed (e.g. ``"5"``), normally the highest reference speed.
    """
    return (_margin if rule.kind == "margin" else _pareto)(table, rule, speed)
