"""Fit, select and qualify the terms of a regressor library on the residuals of eqs. (9)-(10).

:class:`AeroModelEstimator` regresses the measured aerodynamic wrench
``w_aero = [-m eta_D, -eta_omega]`` (:mod:`spinid.identify.features`) on a library's features:

1. **Rows.** Every sample gives six equations, force [N] and moment [N m]; the moment rows are
   divided by the airframe's RMS arm length ``L`` (a moment of ``L`` N m weighs like 1 N), and
   the six rows are stacked output by output, each a separate segment for the HAC covariance
   (as in :mod:`spinid.identify.allocation`). With a ``differentiator`` the moment rows and
   their features are filtered by its matched smoother, as in :mod:`spinid.identify.residual`.
2. **Identifiability per term.** Columns are scaled to unit RMS; a term's *separability* is
   ``1 / sqrt(VIF)``, the RMS fraction of its feature the other terms cannot explain. Terms
   whose feature vanishes on the samples, or whose separability is below
   ``min_separability``, are left out (the least separable first, then re-checked) and
   reported with the term they are confounded with.
3. **Selection by held-out error.** Sequentially thresholded least squares (STLSQ, Brunton
   et al. 2016, pysindy's default optimiser) on the unit-RMS columns: terms whose contribution
   RMS falls below ``lambda`` are removed and the rest refitted, until nothing changes.
   ``lambda`` (0 keeps every identifiable term) is chosen on a grid by leave-one-log-out
   cross-validation: the pooled held-out RMSE of the weighted rows. With a single log the
   folds are three contiguous time blocks, and the result says so.
4. **Uncertainty as everywhere else.** The selected terms are refitted on all samples with
   :func:`spinid.identify.regression.fit_linear` (HAC or block bootstrap, 95 % intervals).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from spinid.identify.allocation import AllocationModel
from spinid.identify.base import Estimator
from spinid.identify.data import SEGMENT_STRIDE, FlightData
from spinid.identify.features import FeatureLibrary, check_feature_memory
from spinid.identify.regression import fit_linear
from spinid.identify.smoothing import matched_smoothing, omega_dot
from spinid.logs.derivatives import Differentiator
from spinid.model import dynamics as dyn
from spinid.model.airframe import Airframe

#: STLSQ thresholds, as fractions of the RMS of the weighted target
THRESHOLD_FRACTIONS = (0.0, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1)
#: rows of one sample: force x, y, z [N], moment x, y, z [N m]
ROWS = 6


@dataclass(frozen=True)
class TermEstimate:
    """One library term after the fit: value with uncertainty, or why it has none."""

    name: str
    unit: str
    description: str
    value: float | None
    stderr: float | None
    ci95_low: float | None
    ci95_high: float | None
    selected: bool
    separability: float
    reason: str | None

    def as_dict(self) -> dict:
        """TOML/JSON-friendly (``None`` entries dropped)."""
        out = {"unit": self.unit, "description": self.description, "selected": self.selected,
               "separability": self.separability}
        if self.value is not None:
            out.update(value=self.value, stderr=self.stderr,
                       ci95=[self.ci95_low, self.ci95_high])
        if self.reason:
            out["reason"] = self.reason
        return out


@dataclass(frozen=True)
class CrossValidation:
    """The threshold grid, its held-out errors and what each fold selected."""

    method: str
    thresholds: tuple[float, ...]
    rmse: tuple[float, ...]
    threshold: float
    folds: tuple[tuple[str, tuple[str, ...]], ...] = field(default_factory=tuple)

    def as_dict(self) -> dict:
        """TOML/JSON-friendly."""
        return {"method": self.method, "thresholds": list(self.thresholds),
                "heldout_rmse": list(self.rmse), "threshold": self.threshold,
                "folds": [{"held_out": k, "selected": list(s)} for k, s in self.folds]}


@dataclass(frozen=True)
class FittedAeroModel:
    """A library with coefficients: what the params TOML ``[aero_model]`` carries and the
    validator and simulator evaluate."""

    library: FeatureLibrary
    coefficients: dict[str, float]

    def vector(self) -> np.ndarray:
        """Coefficients in the library's column order (zeros for absent terms)."""
        return np.array([self.coefficients.get(n, 0.0) for n in self.library.names])

    def wrench(self, data: FlightData, airframe: Airframe) -> tuple[np.ndarray, np.ndarray]:
        """Modelled aerodynamic body force [N] and moment [N m], each ``(n, 3)``."""
        check_feature_memory(self.library, data.n)
        w = self.library.features(data, airframe) @ self.vector()
        return w[:, :3], w[:, 3:]


def stlsq(gram: np.ndarray, rhs: np.ndarray, active: np.ndarray, threshold: float,
          max_iter: int = 20) -> np.ndarray:
    """Sequentially thresholded least squares on normal equations ``gram theta = rhs`` of
    unit-RMS columns; columns outside ``active`` stay zero. Returns ``theta`` (p,)."""
    keep = active.copy()
    theta = np.zeros(rhs.size)
    for _ in range(max_iter):
        theta = np.zeros(rhs.size)
        idx = np.flatnonzero(keep)
        if idx.size == 0:
            return theta
        theta[idx] = np.linalg.lstsq(gram[np.ix_(idx, idx)], rhs[idx], rcond=None)[0]
        small = keep & (np.abs(theta) < threshold)
        if not small.any():
            return theta
        keep &= ~small
    return theta


def separability(gram: np.ndarray, active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``1/sqrt(VIF)`` of every active unit-RMS column and, for each, the index of the other
    active column that explains most of it (``-1`` when alone)."""
    idx = np.flatnonzero(active)
    sep = np.full(gram.shape[0], np.nan)
    partner = np.full(gram.shape[0], -1)
    for k in idx:
        others = idx[idx != k]
        if others.size == 0:
            sep[k] = 1.0
            continue
        beta = np.linalg.lstsq(gram[np.ix_(others, others)], gram[others, k], rcond=None)[0]
        explained = float(gram[k, others] @ beta)
        sep[k] = float(np.sqrt(max(gram[k, k] - explained, 0.0) / gram[k, k]))
        partner[k] = int(others[np.argmax(np.abs(beta) * np.sqrt(np.diag(gram)[others]))])
    return sep, partner


class AeroModelEstimator(Estimator):
    """Coefficients of a :class:`~spinid.identify.features.FeatureLibrary`, selected by
    leave-one-log-out error (module docstring).

    Parameters
    ----------
    airframe : Airframe
        Mass, inertia, rotor positions (used by the rotor-level features).
    library : FeatureLibrary
    allocation : AllocationModel, optional
        Thrusts and ``M`` for the residuals (default: the airframe's).
    uncertainty, seed
        As :func:`~spinid.identify.regression.fit_linear`.
    differentiator : Differentiator, optional
        Differentiates ``omega``; its matched smoother filters the moment rows alike
        (:func:`~spinid.identify.smoothing.matched_smoothing`). ``None``: the table's
        ``omega_dot``, unfiltered.
    min_separability : float
        Identifiability threshold on ``1/sqrt(VIF)``.

    Attributes (after fit)
    ----------------------
    terms_ : list of TermEstimate
    coef_ : (p,) array, zeros for terms without a value
    cv_ : CrossValidation or None
    fit_ : LinearFit or None
    """

    def __init__(self, airframe: Airframe, library: FeatureLibrary,
                 allocation: AllocationModel | None = None, *, uncertainty: str = "hac",
                 seed: int = 0, differentiator: Differentiator | None = None,
                 min_separability: float = 0.05):
        super().__init__(airframe)
        self.library, self.allocation = library, allocation
        self.uncertainty, self.seed = uncertainty, seed
        self.differentiator = differentiator
        self.min_separability = min_separability

    def _alloc(self) -> AllocationModel:
        return self.allocation or AllocationModel.from_airframe(self.airframe)

    def arm_length(self) -> float:
        """RMS in-plane rotor arm ``L`` [m] dividing the moment rows."""
        xy = self.airframe.rotor_positions_m[:, :2]
        return float(np.sqrt(np.mean(np.sum(xy**2, axis=1))))

    def target(self, data) -> np.ndarray:
        """Measured aerodynamic wrench ``[-m eta_D, -eta_omega]`` ``(n, 6)`` [N, N m]."""
        data = self._data(data)
        acc = data.require("acc_world", "eta_D of eq. (9)")
        wd = omega_dot(data, self.differentiator, "eta_omega of eq. (10)")
        alloc = self._alloc()
        f = alloc.thrusts(data.rotor_speed)
        terms = alloc.terms(self.airframe)
        eta_d = dyn.drag_residual(terms, data.q, acc, alloc.wrench(f)[0])
        eta_w = dyn.rotational_residual(terms, data.omega, wd, f, data.rotor_speed,
                                        data.rotor_accel)
        return np.column_stack([-self.airframe.mass_kg * eta_d, -eta_w])

    def predict(self, data) -> np.ndarray:
        """Modelled aerodynamic wrench ``Phi theta`` ``(n, 6)`` [N, N m]."""
        self._check_fitted()
        return np.concatenate(self.model().wrench(self._data(data), self.airframe), axis=1)

    # ------------------------------------------------------------------ fitting

    def _rows(self, data: FlightData, mask):
        """Weighted target and features of the usable samples, and their segments."""
        check_feature_memory(self.library, data.n)
        Y = self.target(data)
        Phi = self.library.features(data, self.airframe)
        if self.differentiator is not None:
            eta_w, Phi[:, 3:] = matched_smoothing(-Y[:, 3:], Phi[:, 3:], data,
                                                  self.differentiator,
                                                  self.airframe.inertia_kg_m2)
            Y[:, 3:] = -eta_w
        ok = np.ones(data.n, bool) if mask is None else mask.copy()
        ok &= np.all(np.isfinite(Y), 1) & np.all(np.isfinite(Phi.reshape(data.n, -1)), 1)
        Y, Phi = Y[ok], Phi[ok]
        rms = [float(np.sqrt(np.mean(np.sum(Y[:, s] ** 2, axis=1)))) or 1.0
               for s in (slice(0, 3), slice(3, 6))]
        self.row_scale_ = (rms[0], rms[1])
        w = np.array([1.0 / rms[0]] * 3 + [1.0 / rms[1]] * 3)
        return Y * w, Phi * w[None, :, None], data.segment[ok]

    @staticmethod
    def _stack(Y, Phi, seg):
        """Output-major stacking: rows of output 0 for every sample, then output 1, ..."""
        A = np.concatenate([Phi[:, r, :] for r in range(ROWS)])
        b = np.concatenate([Y[:, r] for r in range(ROWS)])
        segs = np.concatenate([seg * ROWS + r for r in range(ROWS)])
        return A, b, segs

    @staticmethod
    def _folds(seg: np.ndarray, source: str) -> tuple[list[np.ndarray], list[str], str]:
        logs = seg // SEGMENT_STRIDE
        ids = np.unique(logs)
        if ids.size >= 2:
            names = [s.strip() for s in source.split(",")]
            labels = [names[int(i)] if int(i) < len(names) else f"log {int(i)}" for i in ids]
            return ([logs == i for i in ids], labels,
                    f"leave-one-log-out over {ids.size} logs")
        n = seg.size
        edges = np.linspace(0, n, 4).astype(int)
        blocks = [np.zeros(n, bool) for _ in range(3)]
        for k in range(3):
            blocks[k][edges[k]:edges[k + 1]] = True
        return (blocks, [f"block {k + 1}/3" for k in range(3)],
                "one log: 3 contiguous time blocks (no second log to hold out)")

    def fit(self, data, mask: np.ndarray | None = None) -> AeroModelEstimator:
        """Select and fit the library's terms on the rows of ``data`` selected by ``mask``."""
        data = self._data(data)
        Y, Phi, seg = self._rows(data, mask)
        terms = self.library.terms()
        p = len(terms)
        self.coef_, self.cv_, self.fit_ = np.zeros(p), None, None
        if Y.shape[0] < 50:
            why = f"only {Y.shape[0]} usable samples"
            self.terms_ = [TermEstimate(t.name, t.unit, t.description, None, None, None, None,
                                        False, float("nan"), why) for t in terms]
            return self
        A, b, segs = self._stack(Y, Phi, seg)
        scale = np.sqrt(np.mean(A * A, axis=0))
        reasons: dict[int, str] = {}
        zero = scale <= 1e-12 * max(float(scale.max()), 1e-300)
        for k in np.flatnonzero(zero):
            reasons[int(k)] = "not identifiable: its feature is zero on these samples"
        scale[zero] = 1.0
        As = A / scale
        gram = As.T @ As / As.shape[0]
        active = np.array([k not in reasons for k in range(p)])
        sep = np.full(p, np.nan)
        while active.any():
            s, partner = separability(gram, active)
            sep[active] = s[active]
            worst = int(np.nanargmin(np.where(active, s, np.nan)))
            if s[worst] >= self.min_separability:
                break
            other = terms[partner[worst]].name if partner[worst] >= 0 else "the others"
            reasons[worst] = (f"not identifiable: cannot be separated from {other} "
                              f"(separability {s[worst]:.3f} < {self.min_separability:g})")
            active[worst] = False
        self.cv_ = self._cross_validate(As, b, segs, seg, active, terms, data.source)
        keep = stlsq(gram, As.T @ b / As.shape[0], active, self.cv_.threshold) != 0
        se = np.zeros(p)
        if keep.any():
            f = fit_linear(A[:, keep], b, segments=segs, uncertainty=self.uncertainty,
                           seed=self.seed)
            self.fit_ = f
            self.coef_[keep] = f.coef[:, 0]
            se[keep] = f.stderr[:, 0]
        self.terms_ = []
        for k, t in enumerate(terms):
            if keep[k]:
                v, e = float(self.coef_[k]), float(se[k])
                c = self.fit_.critical_value
                self.terms_.append(TermEstimate(t.name, t.unit, t.description, v, e, v - c * e,
                                                v + c * e, True, float(sep[k]), None))
            else:
                why = reasons.get(k, f"not selected: contribution below the cross-validated "
                                     f"threshold {self.cv_.threshold:.3g}")
                self.terms_.append(TermEstimate(t.name, t.unit, t.description, None, None, None,
                                                None, False, float(sep[k]), why))
        return self

    def _cross_validate(self, As, b, segs, seg, active, terms, source: str
                        ) -> CrossValidation:
        """Held-out RMSE of every threshold over the folds (module docstring, step 3)."""
        folds, labels, method = self._folds(seg, source)
        row_fold = [np.tile(f, ROWS) for f in folds]
        target_rms = float(np.sqrt(np.mean(b * b)))
        grid = tuple(frac * target_rms for frac in THRESHOLD_FRACTIONS)
        sse = np.zeros(len(grid))
        picks = []
        for held in row_fold:
            At, bt = As[~held], b[~held]
            gram, rhs = At.T @ At / At.shape[0], At.T @ bt / At.shape[0]
            picks.append([stlsq(gram, rhs, active, lam) for lam in grid])
            for j, theta in enumerate(picks[-1]):
                sse[j] += float(np.sum((b[held] - As[held] @ theta) ** 2))
        rmse = np.sqrt(sse / b.size)
        best = int(np.flatnonzero(rmse <= rmse.min() * (1 + 1e-3))[-1])   # sparsest near-best
        chosen = tuple((lab, tuple(terms[k].name for k in np.flatnonzero(pk[best] != 0)))
                       for lab, pk in zip(labels, picks, strict=True))
        return CrossValidation(method, grid, tuple(float(r) for r in rmse), grid[best], chosen)

    def model(self) -> FittedAeroModel:
        """The selected terms and their values."""
        return FittedAeroModel(self.library, {t.name: t.value for t in self.selected()})

    def selected(self) -> list[TermEstimate]:
        """The terms with a value."""
        self._check_fitted()
        return [t for t in self.terms_ if t.selected]

