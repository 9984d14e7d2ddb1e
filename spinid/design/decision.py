"""How sure the alpha choice is, and which alpha to fly next to make it surer.

Selection probability: every joint posterior-predictive draw of the vehicle's true quantities
over the alpha grid (:func:`spinid.design.posterior.predict`, no measurement noise) is a
possible Table II; the selection rule (:mod:`spinid.design.selection`) picks one alpha from
each, and ``P(alpha)`` is the share of draws that pick it.

Which prototype to fly next (:func:`next_alpha`): the expected information gain about the
decision. Flying a prototype at ``alpha_c`` would measure ``y_c`` (every Table II quantity,
in logs, with its measurement noise). Hypothetical measurements ``y_c^(j)`` are drawn from
the posterior predictive (the joint draws at ``alpha_c`` plus noise). Each one updates the
joint draws of the decision's quantities over the grid (e_RMSE and U95 at the criterion
speed, ln Omega) by the ensemble Kalman analysis step with perturbed observations,
``x_i' = x_i + K (y_c^(j) - y_i)``, ``K = C_xy C_yy^-1`` from the draws (the linear-Gaussian
approximation of the preposterior in log space; importance re-weighting of the draws
collapses onto a handful of them for eight quantities with 3-10 % noise), and the rule
applied to every updated draw gives ``P(. | y_c^(j))``. The gain is the mutual information
between the measurement and the selected alpha, ``H(P) - E_j H(P(. | y_c^(j)))`` [nats];
the expected change of the top selection probability is ``E_j max P(. | y_c^(j)) - max P``.
The candidate of largest gain is the advice; flown alphas gain little, their rows are known.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from spinid.design.posterior import MEAN, Model, noise_sd, predict
from spinid.design.selection import SelectionRule, choose

#: joint draws of the selection study (posterior samples are reused cyclically)
N_DRAWS = 800
#: hypothetical measurements per candidate of the next-alpha study
N_OUTER = 200


@dataclass(frozen=True)
class SelectionStudy:
    """Joint draws over the grid and the alpha each one selects."""

    alphas: tuple[float, ...]
    draws: dict[str, np.ndarray]            #: {q: (N, a)} true quantities
    selected: np.ndarray                    #: (N,) selected alpha per draw

    def probabilities(self, weights: np.ndarray | None = None) -> dict[float, float]:
        """``{alpha: P(selected)}`` (optionally importance-weighted); sums to 1."""
        w = np.ones(len(self.selected)) if weights is None else weights
        w = w / w.sum()
        return {a: float(w[self.selected == a].sum()) for a in self.alphas}

    def intervals(self) -> dict[float, dict[str, tuple[float, float, float]]]:
        """``{alpha: {q: (median, lo90, hi90)}}``."""
        from spinid.design.posterior import interval

        return {a: {q: interval(v[:, k]) for q, v in self.draws.items()}
                for k, a in enumerate(self.alphas)}


def study(model: Model, phi: np.ndarray, alphas: Sequence[float], rule: SelectionRule,
          speed: str, seed: int = 0, n_draws: int = N_DRAWS) -> SelectionStudy:
    """Draw the joint predictive over ``alphas`` and apply ``rule`` to every draw."""
    rng = np.random.default_rng(seed)
    rows = phi[np.arange(n_draws) % len(phi)]
    draws = predict(model, rows, alphas, rng)
    a = np.asarray(alphas, dtype=float)
    pick = choose(a, draws["T_s_s"], draws[f"e_rmse_{speed}_m"], draws[f"u95_{speed}"], rule)
    return SelectionStudy(tuple(float(x) for x in a), draws, a[pick])


def _entropy(p: np.ndarray) -> np.ndarray:
    q = np.where(p > 0, p, 1.0)
    return -(p * np.log(q)).sum(-1)


def next_alpha(s: SelectionStudy, rule: SelectionRule, speed: str, seed: int = 0,
               n_outer: int = N_OUTER) -> dict:
    """The expected information gain of flying each candidate alpha (module docstring).

    Returns ``{"next_alpha", "expected_information_gain_nats": {alpha: eig},
    "expected_selected_probability_change": {alpha: d}, "entropy_nats": H(P)}``.
    """
    rng = np.random.default_rng(seed)
    alphas = np.asarray(s.alphas)
    n = len(s.selected)
    e_col, u_col = f"e_rmse_{speed}_m", f"u95_{speed}"
    # the decision's quantities over the grid (logs), the ensemble the update acts on
    x = np.hstack([np.log(s.draws[q]) for q in (e_col, u_col, MEAN)])          # (N, 3A)
    onehot = (s.selected[:, None] == alphas[None, :]).astype(float)
    p0 = onehot.mean(0)
    h0, top0 = float(_entropy(p0)), float(p0.max())
    outer = rng.choice(n, size=min(n_outer, n), replace=False)
    a = len(alphas)
    eig, gain = {}, {}
    for k, alpha in enumerate(s.alphas):
        logs = {q: np.log(v[:, k]) for q, v in s.draws.items() if q != "T_s_s"}
        rel = np.exp(logs["omega_z_std_radps"] - logs[MEAN])
        y = np.column_stack([logs[q] + (rel if q == MEAN else noise_sd(q))
                             * rng.standard_normal(n) for q in logs])            # (N, Q)
        dx, dy = x - x.mean(0), y - y.mean(0)
        gain_k = np.linalg.lstsq(dy.T @ dy, dy.T @ dx, rcond=None)[0]            # (Q, 3A)
        post = np.empty((len(outer), a))
        for j, target in enumerate(y[outer]):
            xu = x + (target - y) @ gain_k
            pick = choose(alphas, 2 * math.pi / np.exp(xu[:, 2 * a:]), np.exp(xu[:, :a]),
                          np.exp(xu[:, a:2 * a]), rule)
            post[j] = np.bincount(pick, minlength=a) / n
        eig[alpha] = max(0.0, h0 - float(np.mean(_entropy(post))))
        gain[alpha] = float(np.mean(post.max(1))) - top0
    best = max(s.alphas, key=lambda al: (eig[al], -al))
    return {"next_alpha": best, "expected_information_gain_nats": eig,
            "expected_selected_probability_change": gain, "entropy_nats": h0}


def probability_line(p: dict[float, float], limit: int = 4) -> str:
    """``alpha = 0.65 with probability 0.62; 0.6: 0.21; ...`` (largest first)."""
    order = sorted(p, key=lambda a: (-p[a], a))
    head, rest = order[0], [a for a in order[1:limit] if p[a] > 0]
    text = f"alpha = {head:g} with probability {p[head]:.2f}"
    if rest:
        text += "; " + "; ".join(f"{a:g}: {p[a]:.2f}" for a in rest)
    other = 1.0 - sum(p[a] for a in [head, *rest])
    if other > 5e-3:
        text += f"; others {other:.2f}"
    return text


def finite(x: float) -> float | None:
    """``x`` or ``None`` when not finite (JSON)."""
    return float(x) if math.isfinite(x) else None


def profile_study(profile, alphas: Sequence[float], rule: SelectionRule, speed: str,
                  seed: int = 0) -> tuple[SelectionStudy | None, str]:
    """The selection study of a calibrated profile's posterior over ``alphas``, or ``None``
    and the reason it cannot be made (no posterior, alphas or the criterion speed's
    e_RMSE or U95 outside the emulator)."""
    from spinid.design.emulator import ALPHA
    from spinid.design.posterior import model_from_profile

    if not profile.posterior:
        return None, "the profile carries no posterior"
    model, samples = model_from_profile(profile)
    ax = next(i for i in model.emulator.inputs if i.name == ALPHA)
    if min(alphas) < ax.lower - 1e-9 or max(alphas) > ax.upper + 1e-9:
        return None, (f"the alphas leave the emulator's design range [{ax.lower:g}, "
                      f"{ax.upper:g}]")
    for column, label in ((f"e_rmse_{speed}_m", "e_RMSE"), (f"u95_{speed}", "U95")):
        if column not in model.emulator.gps:
            return None, (f"the emulator has no {label} at {speed} m/s, the rule's "
                          "criterion speed")
    return study(model, samples, alphas, rule, speed, seed), ""
