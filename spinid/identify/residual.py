"""Lumped rotational residual ``c, A_v, B_omega`` of eq. (8) from eq. (10).

    eta_omega = tau + tau_ip - J omega_dot - omega x J omega  ~  c + A_v v_B + B_omega omega

with ``tau`` from the rotor speeds through ``M`` (``f_i = k_t varpi_i^2``, eq. 1) and
``tau_ip`` from the rotor inertia and rotor accelerations (eq. 7). Each row (roll, pitch, yaw)
is a linear regression on ``[1, v_B, omega]``. The bias ``c`` is always fitted; ``A_v`` and
``B_omega`` only when the selected samples excite body velocity / body rate beyond the
thresholds of :mod:`spinid.identify.identifiability` (given the other regressors). A group
the data cannot determine is left out of the fit and reported with its reason: with a
steady spin rate, ``B_omega``'s ``omega_z`` column is indistinguishable from ``c``, and a
hover log cannot determine ``A_v`` at all.

``omega_dot`` is a smoothing derivative while ``tau``, ``tau_ip``, ``omega x J omega`` and
the regressors are raw. Given a ``differentiator`` (:mod:`spinid.logs.derivatives`) the
estimator differentiates ``omega`` itself and passes every other term and the regressors
through that differentiator's matched smoother before the fit, so both sides of eq. (10)
have the same bandwidth (consistent filtering of an equation-error regression; the linear
model is unchanged because the filter is linear). Without one it takes the table's
``omega_dot`` unfiltered, and the content the differentiator attenuated biases the pitch row
(simulated prototype II, 50 ms Savitzky-Golay window: c_y, A_v[y, x], B_omega[y, z] about 3
standard errors off).
"""

from __future__ import annotations

from functools import partial

import numpy as np

from spinid.identify.allocation import AllocationModel
from spinid.identify.base import Estimator, GroupEstimate
from spinid.identify.identifiability import GroupSpec, assess_groups
from spinid.identify.regression import fit_linear
from spinid.identify.smoothing import matched_smoothing, omega_dot
from spinid.logs.derivatives import Differentiator
from spinid.model import dynamics as dyn
from spinid.model.airframe import Airframe
from spinid.model.rowblocks import map_rows

GROUPS = {"c": (0,), "A_v": (1, 2, 3), "B_omega": (4, 5, 6)}


class RotationalResidualEstimator(Estimator):
    """``c`` [N m], ``A_v`` [N s], ``B_omega`` [N m s] of eq. (8) from eq. (10).

    Parameters
    ----------
    airframe : Airframe
        Inertia ``J``; ``M``, ``k_t``, ``I_r`` unless ``allocation`` is given.
    allocation : AllocationModel, optional
    loss, uncertainty, seed
        As :func:`~spinid.identify.regression.fit_linear`.
    min_velocity_mps, min_rate_radps : float
        Identifiability thresholds for ``A_v`` and ``B_omega``.
    differentiator : Differentiator, optional
        Differentiates ``omega``; its matched smoother filters the other terms and the
        regressors alike (module docstring). ``None``: the table's ``omega_dot``, unfiltered.

    Attributes (after fit)
    ----------------------
    groups_ : dict name -> GroupEstimate for ``c``, ``A_v``, ``B_omega``
    fit_ : LinearFit or None
    """

    def __init__(self, airframe: Airframe, allocation: AllocationModel | None = None, *,
                 loss: str = "ols", uncertainty: str = "hac", min_velocity_mps: float = 0.2,
                 min_rate_radps: float = 0.1, seed: int = 0,
                 differentiator: Differentiator | None = None):
        super().__init__(airframe)
        self.differentiator = differentiator
        self.allocation = allocation
        self.loss, self.uncertainty, self.seed = loss, uncertainty, seed
        self.min_velocity_mps, self.min_rate_radps = min_velocity_mps, min_rate_radps

    def _alloc(self) -> AllocationModel:
        return self.allocation or AllocationModel.from_airframe(self.airframe)

    @staticmethod
    def regressors(data) -> np.ndarray:
        """``[1, v_B, omega]`` (n, 7)."""
        return np.column_stack([np.ones(data.n), data.v_body, data.omega])

    def target(self, data) -> np.ndarray:
        """``eta_omega`` of eq. (10) [N m], body frame."""
        data = self._data(data)
        wd = omega_dot(data, self.differentiator, "eta_omega of eq. (10)")
        alloc = self._alloc()
        return map_rows(partial(dyn.rotational_residual, alloc.terms(self.airframe)),
                        data.omega, wd, alloc.rotor_thrusts(data), data.rotor_speed,
                        data.rotor_accel)

    def coefficients(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(c, A_v, B_omega)`` with unidentified groups as zeros (for prediction)."""
        self._check_fitted()
        g = self.groups_
        return (g["c"].value if g["c"].identified else np.zeros(3),
                g["A_v"].value if g["A_v"].identified else np.zeros((3, 3)),
                g["B_omega"].value if g["B_omega"].identified else np.zeros((3, 3)))

    def predict(self, data) -> np.ndarray:
        """``tau_aero = c + A_v v_B + B_omega omega`` [N m] (eq. 8)."""
        data = self._data(data)
        v = data.v_body if data.has_velocity else np.zeros_like(data.omega)
        terms = self._alloc().terms(self.airframe, residual=self.coefficients())
        return dyn.aero_residual_moment(terms, v, data.omega)

    def fit(self, data, mask: np.ndarray | None = None) -> RotationalResidualEstimator:
        """Fit on the rows of ``data`` selected by ``mask``."""
        data = self._data(data)
        eta = self.target(data)
        X = self.regressors(data)
        moving = data.has_velocity
        if not moving:      # no v_B: A_v cannot be fitted, its columns stay out
            X[:, list(GROUPS["A_v"])] = 0.0
        if self.differentiator is not None:
            eta, X = matched_smoothing(eta, X, data, self.differentiator,
                                       self.airframe.inertia_kg_m2, overwrite=True)
        ok = np.ones(data.n, bool) if mask is None else mask.copy()
        ok &= np.all(np.isfinite(eta), 1) & np.all(np.isfinite(X), 1)
        X, Y, seg = X[ok], eta[ok], data.segment[ok]
        del eta
        self.fit_ = None
        if X.shape[0] < 20:
            why = f"only {X.shape[0]} usable samples"
            self.groups_ = {k: GroupEstimate.missing(k, why) for k in GROUPS}
            return self
        specs = [GroupSpec("A_v", GROUPS["A_v"], self.min_velocity_mps, "m/s",
                           ("v_Bx", "v_By", "v_Bz")),
                 GroupSpec("B_omega", GROUPS["B_omega"], self.min_rate_radps, "rad/s",
                           ("omega_x", "omega_y", "omega_z"))][0 if moving else 1:]
        diags, cols = assess_groups(X, specs, always=GROUPS["c"])
        f = fit_linear(X[:, cols], Y, segments=seg, loss=self.loss,
                       uncertainty=self.uncertainty, seed=self.seed)
        self.fit_ = f
        self.columns_ = cols
        coef = np.full((7, 3), np.nan)
        se = np.full((7, 3), np.nan)
        coef[cols], se[cols] = f.coef, f.stderr
        left_out = [n for n, gc in GROUPS.items() if not set(gc) <= set(cols)]
        note = (f"fitted without {' and '.join(left_out)} (not excited or not logged); its "
                "effect on them is absorbed here" if left_out else None)
        self.groups_ = {}
        for name, gcols in GROUPS.items():
            if name == "A_v" and not moving:
                self.groups_[name] = GroupEstimate.missing(
                    name, "the log has no velocity (and no position to differentiate): "
                    "A_v v_B needs v_B", (), f.uncertainty)
                continue
            d = (diags[name],) if name in diags else ()
            if name in diags and not diags[name].identifiable:
                self.groups_[name] = GroupEstimate.missing(name, diags[name].reason, d,
                                                           f.uncertainty)
                continue
            val, err = coef[list(gcols)].T, se[list(gcols)].T
            if name == "c":
                val, err = val[:, 0], err[:, 0]
            self.groups_[name] = GroupEstimate(name, val, err, val - f.critical_value * err,
                                               val + f.critical_value * err,
                                               d, None, f.uncertainty, note)
        return self
