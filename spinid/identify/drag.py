"""Translational drag ``D/m`` from the acceleration residual of eq. (9).

    eta_D = R^T (F/m R e3 - g e3 - p_ddot) = (D/m) v_B,       F = sum_i k_t varpi_i^2,

fitted by linear least squares between ``eta_D`` and ``v_B = R^T v`` (paper Sec. IV-B):
diagonal ``D/m`` by default (each body axis its own regression, as in the paper), or the
full 3 x 3 matrix; optionally with non-negative diagonal entries (drag opposes motion),
solved with cvxpy. Standard errors and 95 % intervals are HAC (Newey-West) or block
bootstrap (:mod:`spinid.identify.regression`).
"""

from __future__ import annotations

from functools import partial

import numpy as np

from spinid.identify.allocation import AllocationModel
from spinid.identify.base import Estimator, GroupEstimate
from spinid.identify.identifiability import GroupSpec, assess_groups
from spinid.identify.options import DRAG_STRUCTURES, check_choice
from spinid.identify.regression import fit_linear
from spinid.logs import schema as S
from spinid.model import dynamics as dyn
from spinid.model.airframe import Airframe
from spinid.model.rowblocks import map_rows

AXES = "xyz"


class DragEstimator(Estimator):
    """``D/m`` of eq. (5) from eq. (9).

    Parameters
    ----------
    airframe : Airframe
        Mass; geometry and ``k_t`` unless ``allocation`` is given.
    allocation : AllocationModel, optional
        Identified allocation (e.g. :class:`~spinid.identify.allocation.AllocationEstimator`).
    structure : {"diagonal", "full"}
    nonnegative : bool
        Constrain the diagonal of ``D/m`` to be >= 0 (cvxpy).
    loss : {"ols", "huber"}
    uncertainty : {"hac", "bootstrap"}
    min_velocity_mps : float
        Identifiability threshold on the RMS body-velocity excitation per direction.

    Attributes (after fit)
    ----------------------
    drag_ : GroupEstimate
        ``D/m`` (3 x 3) [1/s] or ``None`` with a reason.
    fit_ : LinearFit or None
    """

    def __init__(self, airframe: Airframe, allocation: AllocationModel | None = None, *,
                 structure: str = "diagonal", nonnegative: bool = False, loss: str = "ols",
                 uncertainty: str = "hac", min_velocity_mps: float = 0.2, seed: int = 0):
        super().__init__(airframe)
        check_choice("structure", structure, DRAG_STRUCTURES)
        self.allocation = allocation
        self.structure, self.nonnegative = structure, nonnegative
        self.loss, self.uncertainty, self.seed = loss, uncertainty, seed
        self.min_velocity_mps = min_velocity_mps

    def _alloc(self) -> AllocationModel:
        return self.allocation or AllocationModel.from_airframe(self.airframe)

    def target(self, data) -> np.ndarray:
        """``eta_D`` of eq. (9) [m/s^2], body frame."""
        data = self._data(data)
        acc = data.require("acc_world", "eta_D of eq. (9)")
        alloc = self._alloc()
        F, _ = alloc.wrench(alloc.rotor_thrusts(data))
        return map_rows(partial(dyn.drag_residual, alloc.terms(self.airframe)), data.q, acc, F)

    def predict(self, data) -> np.ndarray:
        """``(D/m) v_B`` [m/s^2] (zeros for an unidentified ``D/m``)."""
        self._check_fitted()
        data = self._data(data)
        D = np.nan_to_num(self.drag_.value) if self.drag_.identified else np.zeros((3, 3))
        return data.v_body @ D.T

    def fit(self, data, mask: np.ndarray | None = None) -> DragEstimator:
        """Fit ``D/m`` on the rows of ``data`` selected by ``mask``."""
        data = self._data(data)
        self.fit_ = None
        if not data.has_velocity or data.acc_world is None:
            self.drag_ = GroupEstimate.missing(
                "D_over_m", f"the log has no velocity ({', '.join(S.VELOCITY)}) and no "
                "position to differentiate: eta_D = (D/m) v_B needs v_B")
            return self
        eta = self.target(data)
        ok = np.ones(data.n, bool) if mask is None else mask.copy()
        ok &= np.all(np.isfinite(eta), 1) & np.all(np.isfinite(data.v_body), 1)
        X, Y, seg = data.v_body[ok], eta[ok], data.segment[ok]
        self.fit_ = None
        if X.shape[0] < 10:
            self.drag_ = GroupEstimate.missing("D_over_m", f"only {X.shape[0]} usable samples")
            return self
        if self.structure == "diagonal":
            specs = [GroupSpec(f"D_over_m[{a}]", (i,), self.min_velocity_mps, "m/s",
                               (f"v_B{a}",)) for i, a in enumerate(AXES)]
            diags = [assess_groups(X[:, [i]], [GroupSpec(s.name, (0,), s.threshold, s.unit,
                                                         s.labels)])[0][s.name]
                     for i, s in enumerate(specs)]
        else:
            spec = GroupSpec("D_over_m", (0, 1, 2), self.min_velocity_mps, "m/s",
                             ("v_Bx", "v_By", "v_Bz"))
            diags = [assess_groups(X, [spec])[0][spec.name]]
        failed = [d.reason for d in diags if not d.identifiable]
        if len(failed) == len(diags):
            self.drag_ = GroupEstimate.missing("D_over_m", "; ".join(failed), diags)
            return self
        note = None
        if self.structure == "diagonal":
            # each axis its own regression: axes the data determine are fitted, the others
            # are NaN with their reason in the note
            value, stderr = np.zeros((3, 3)), np.zeros((3, 3))
            for i in range(3):
                if not diags[i].identifiable:
                    value[i, i] = stderr[i, i] = np.nan
                    continue
                lo = np.array([[0.0]]) if self.nonnegative else None
                f = fit_linear(X[:, [i]], Y[:, i], segments=seg, loss=self.loss,
                               uncertainty=self.uncertainty, lower=lo, seed=self.seed)
                value[i, i], stderr[i, i] = f.coef[0, 0], f.stderr[0, 0]
            self.fit_ = f
            how, crit = f.uncertainty, f.critical_value
            if failed:
                note = "only some axes determined: " + "; ".join(failed)
        elif failed:
            self.drag_ = GroupEstimate.missing("D_over_m", "; ".join(failed), diags)
            return self
        else:
            lower = np.where(np.eye(3, dtype=bool), 0.0, -np.inf) if self.nonnegative else None
            f = fit_linear(X, Y, segments=seg, loss=self.loss, uncertainty=self.uncertainty,
                           lower=lower, seed=self.seed)
            value, stderr, how, crit = f.coef.T, f.stderr.T, f.uncertainty, f.critical_value
            self.fit_ = f
        self.drag_ = GroupEstimate("D_over_m", value, stderr, value - crit * stderr,
                                   value + crit * stderr, tuple(diags), None, how, note)
        return self
