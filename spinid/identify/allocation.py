"""Rotor thrusts, the body wrench and ``tau_ip``; allocation identification when unknown.

:class:`AllocationModel` turns rotor speeds into thrusts ``f_i = k_t varpi_i^2`` and thrusts
into the body wrench ``[F, tau] = M f`` (eq. 1), and gives the rotor-inertia moment
``tau_ip`` of eq. (7). It comes either from the airframe (geometry, ``kappa_tau``, bench
``k_t``) or from flight data through :class:`AllocationEstimator` when the geometry or the
coefficients are unknown (e.g. the NeuroBEM quadrotor):

* thrust coefficient from the body z force, eqs. (5)/(9):
  ``e3 . R^T (p_ddot + g e3) = k_t / m sum_i varpi_i^2 - (D/m)_zz v_Bz``
  (the vertical drag is a nuisance regressor, so ``k_t`` is not biased by it);
* moment map from eq. (7) with the residual of eq. (8) as nuisance regressors,
  ``J omega_dot + omega x J omega - tau_ip = G varpi^2 - (c + A_v v_B + B_omega omega)``,
  by least squares. The nuisance terms matter: in closed loop the controller answers
  ``tau_aero`` with rotor-speed differences, so fitting ``G`` alone would fold part of
  ``tau_aero`` into it. (``c, A_v, B_omega`` are then re-fitted by
  :class:`~spinid.identify.residual.RotationalResidualEstimator` with this allocation, which
  by Frisch-Waugh-Lovell gives the same values on the same samples.) ``G = k_t M[1:4]``, so
  the identified allocation is ``M = [1 ... 1; G / k_t]``, spin directions
  ``d_i = -sign G_zi`` and ``kappa_tau,i = |G_zi| / k_t``. When the airframe does not give
  ``I_r``, it is estimated from ``tau_ip`` (gyroscopic term on roll/pitch, spin-up
  ``tau_ip,z = -I_r sum_i d_i varpi_dot_i`` on yaw; kept when positive and significant).

``omega_dot`` and the rotor accelerations ``varpi_dot`` come from the estimators'
``differentiator`` (:mod:`spinid.logs.derivatives`, the fit's), and every other term of eq.
(7) and the regressors pass through its matched smoother (:mod:`spinid.identify.smoothing`).
The moment-map regressions are then pre-filtered: the same zero-phase low-pass (2nd-order
Butterworth, forward-backward, ``prefilter_hz``) is applied to every regressor and to the
response within each segment. A linear relation survives any common linear filter, while
the differentiated-noise in ``omega_dot`` and ``varpi_dot`` (blue, mostly above a few Hz)
is removed; without it the noisy rotor accelerations, used as regressors, are attenuated
towards zero (errors in variables) and the spin directions come out wrong.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import numpy as np

from spinid.errors import IdentificationError
from spinid.identify.base import Estimator, r_squared
from spinid.identify.commands import CommandThrustModel
from spinid.identify.data import FlightData
from spinid.identify.options import ALLOCATIONS, check_choice
from spinid.identify.regression import fit_linear, lowpass
from spinid.identify.smoothing import rotor_accel, smooth_except
from spinid.logs.derivatives import DEFAULT_DIFFERENTIATOR, Differentiator
from spinid.model import dynamics as dyn
from spinid.model.airframe import Airframe
from spinid.model.allocation import allocation_matrix
from spinid.model.rhs import rotor_thrusts_from_speeds


@dataclass(frozen=True)
class AllocationModel:
    """Rotor-speed -> thrust -> wrench map of one vehicle.

    Attributes
    ----------
    thrust_coefficient : float
        ``k_t`` [N s^2] in ``f = k_t varpi^2``.
    matrix : (4, N) array
        ``M``: thrusts [N] -> ``[F, tau_x, tau_y, tau_z]`` (eq. 1).
    spin_directions : (N,) array
        ``d_i`` (+1 CCW from above), for ``tau_ip``.
    rotor_inertia : float or None
        ``I_r`` [kg m^2]; ``None`` -> ``tau_ip`` is left out (stated in the diagnostics).
    source : str
        ``"airframe"`` or ``"identified"``.
    """

    thrust_coefficient: float | None
    matrix: np.ndarray
    spin_directions: np.ndarray
    rotor_inertia: float | None
    source: str
    #: thrust from motor commands (logs without rotor speeds); ``thrust_coefficient`` unused
    command: CommandThrustModel | None = None

    @classmethod
    def from_airframe(cls, af: Airframe, thrust_coefficient: float | None = None,
                      command: CommandThrustModel | None = None,
                      torque_coefficient: float | None = None) -> AllocationModel:
        """The airframe's ``M(alpha)`` and ``k_t`` (or an identified ``k_t``, command model
        or ``kappa_tau`` for its geometry)."""
        kt = thrust_coefficient or af.thrust_coefficient_n_s2
        if kt is None and command is None:
            raise IdentificationError(
                f"{af.source}: rotors.thrust_coefficient_n_s2 (k_t) is unknown; give it, fit "
                "it from a bench CSV, or identify it from the log (--allocation thrust|full)")
        M = allocation_matrix(af)
        if torque_coefficient is not None:
            M[3] *= torque_coefficient / af.torque_coefficient_m
        ident = [w for w, v in (("k_t", thrust_coefficient), ("command thrust", command),
                                ("kappa_tau", torque_coefficient)) if v is not None]
        return cls(None if kt is None else float(kt), M,
                   np.asarray(af.rotor_spin_directions, float), af.rotor_inertia_kg_m2,
                   "airframe" if not ident else f"airframe geometry, identified "
                   f"{', '.join(ident)}", command)

    def thrusts(self, rotor_speed: np.ndarray) -> np.ndarray:
        """``f_i = k_t varpi_i^2`` [N]."""
        if self.thrust_coefficient is None:
            raise IdentificationError("the allocation has no k_t (it was identified from "
                                      "motor commands): rotor speeds cannot be converted")
        return rotor_thrusts_from_speeds(rotor_speed, self.thrust_coefficient)

    def rotor_thrusts(self, data: FlightData) -> np.ndarray:
        """Rotor thrusts [N] of ``data``: ``k_t varpi^2`` of the logged rotor speeds, or the
        command model's thrusts when the allocation was identified from commands."""
        if self.command is not None and (self.thrust_coefficient is None
                                         or data.rotor_speed is None):
            return self.command.thrusts(data)
        return self.thrusts(data.require("rotor_speed", "the rotor thrusts f = k_t varpi^2"))

    def wrench(self, thrusts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``F`` (n,) and ``tau`` (n, 3) from thrusts through ``M`` (eq. 1)."""
        return dyn.body_wrench(self.matrix, thrusts)

    def terms(self, airframe: Airframe | None = None, drag_over_mass=None, residual=None):
        """The model coefficients (:func:`spinid.model.dynamics.numeric_terms`) of this
        allocation with the mass and inertia of ``airframe`` and the given aerodynamics."""
        return dyn.numeric_terms(
            mass_kg=None if airframe is None else airframe.mass_kg,
            inertia=None if airframe is None else airframe.inertia_kg_m2,
            allocation=self.matrix, spin_directions=self.spin_directions,
            rotor_inertia=self.rotor_inertia, drag_over_mass=drag_over_mass, residual=residual)

    def tau_ip(self, omega, rotor_speed, rotor_accel) -> np.ndarray:
        """Rotor-inertia moment of eq. (7); zeros when ``I_r`` or rotor accelerations are
        unknown."""
        return dyn.rotor_inertia_moment(self.terms(), omega, rotor_speed, rotor_accel)

    def as_dict(self) -> dict:
        """For the params TOML ``[allocation]`` table (read back by :meth:`from_dict`)."""
        out = {"source": self.source, "matrix": self.matrix.tolist(),
               "spin_directions": self.spin_directions.tolist()}
        if self.thrust_coefficient is not None:
            out["thrust_coefficient_n_s2"] = self.thrust_coefficient
        if self.rotor_inertia is not None:
            out["rotor_inertia_kg_m2"] = self.rotor_inertia
        if self.command is not None:
            out["command"] = self.command.as_dict()
        return out

    @classmethod
    def from_dict(cls, doc: dict, where: str = "[allocation]") -> AllocationModel:
        """Inverse of :meth:`as_dict`."""
        try:
            M = np.array(doc["matrix"], dtype=float)
            d = np.array(doc["spin_directions"], dtype=float)
            command = (CommandThrustModel.from_dict(doc["command"]) if "command" in doc
                       else None)
            kt = (float(doc["thrust_coefficient_n_s2"]) if command is None
                  or "thrust_coefficient_n_s2" in doc else None)
        except (KeyError, TypeError, ValueError) as exc:
            raise IdentificationError(f"{where}: malformed allocation table ({exc})") from None
        if M.ndim != 2 or M.shape[0] != 4 or d.shape != (M.shape[1],) \
                or (kt is not None and kt <= 0):
            raise IdentificationError(f"{where}: matrix must be 4 x N with N spin directions "
                                      "and thrust_coefficient_n_s2 > 0")
        ir = doc.get("rotor_inertia_kg_m2")
        return cls(kt, M, d, None if ir is None else float(ir), str(doc.get("source", "file")),
                   command)


@dataclass(frozen=True)
class AllocationFit:
    """What :class:`AllocationEstimator` found, with standard errors (HAC)."""

    model: AllocationModel
    thrust_coefficient_stderr: float
    moment_map: np.ndarray | None            # G (3, N) [N m s^2]
    moment_map_stderr: np.ndarray | None
    positions_m: np.ndarray | None           # (N, 2) x_i, y_i implied by G
    torque_coefficients_m: np.ndarray | None
    rotor_inertia_stderr: float | None
    uncertainty: str
    moment_map_r2: dict[str, float] | None = None     #: R^2 per moment row (full map)
    torque_coefficient: TorqueCoefficientFit | None = None   #: kappa_tau on the yaw row

    def as_dict(self) -> dict:
        """Diagnostics for the params TOML / JSON."""
        out = {"thrust_coefficient_stderr_n_s2": self.thrust_coefficient_stderr,
               "uncertainty": self.uncertainty}
        if self.moment_map is not None:
            out.update({"moment_map_n_m_s2": self.moment_map.tolist(),
                        "moment_map_stderr_n_m_s2": self.moment_map_stderr.tolist(),
                        "positions_xy_m": self.positions_m.tolist(),
                        "torque_coefficients_m": self.torque_coefficients_m.tolist(),
                        "moment_map_r2": self.moment_map_r2})
        if self.torque_coefficient is not None:
            out["torque_coefficient"] = self.torque_coefficient.as_dict()
        if self.rotor_inertia_stderr is not None:
            out["rotor_inertia_stderr_kg_m2"] = self.rotor_inertia_stderr
        return out


class AllocationEstimator(Estimator):
    """Identify ``k_t`` (mode ``"thrust"``) or ``k_t`` and the moment map (``"full"``).

    Parameters
    ----------
    airframe : Airframe
        Mass and inertia are used; geometry/``k_t`` only in mode ``"thrust"`` (geometry kept).
    mode : {"thrust", "full"}
    uncertainty : {"hac", "bootstrap"}
    differentiator : Differentiator
        Gives ``omega_dot`` and ``varpi_dot`` of the moment map and smooths its other terms
        (module docstring).

    Attributes (after fit): ``result_`` (:class:`AllocationFit`), ``fit_`` (the thrust-
    coefficient regression of the body z specific force that :meth:`predict` evaluates).
    """

    def __init__(self, airframe: Airframe, mode: str = "full", uncertainty: str = "hac",
                 seed: int = 0, prefilter_hz: float = 2.0,
                 differentiator: Differentiator = DEFAULT_DIFFERENTIATOR):
        check_choice("mode", mode, ALLOCATIONS[2:])
        super().__init__(airframe)
        self.mode, self.uncertainty, self.seed = mode, uncertainty, seed
        self.prefilter_hz, self.differentiator = prefilter_hz, differentiator

    def _thrust_regressors(self, data: FlightData) -> np.ndarray:
        """``[sum varpi^2 / m, -v_B,z]`` per sample (the z-force model's columns)."""
        rs = data.require("rotor_speed", "allocation identification")
        return np.column_stack([(rs**2).sum(1) / self.airframe.mass_kg, -data.v_body[:, 2]])

    def target(self, data) -> np.ndarray:
        """Body z specific force ``e3 . R^T (p_ddot + g e3)`` [m/s^2] (n,)."""
        data = self._data(data)
        acc = data.require("acc_world", "the thrust coefficient from the z force")
        return dyn.measured_specific_force(data.q, acc)[:, 2]

    def predict(self, data) -> np.ndarray:
        """``k_t sum varpi^2 / m - d_z v_B,z`` [m/s^2] with the fitted coefficients (n,)."""
        self._check_fitted()
        return self._thrust_regressors(self._data(data)) @ self.fit_.coef[:, 0]

    def fit(self, data, mask: np.ndarray | None = None) -> AllocationEstimator:
        """Fit on the samples of ``data`` selected by ``mask`` (airborne ones, typically)."""
        data = self._data(data)
        af = self.airframe
        sq = data.require("rotor_speed", "allocation identification")**2
        sf_z = self.target(data)
        mask = np.ones(data.n, bool) if mask is None else mask
        ok = mask & np.isfinite(sf_z) & np.all(np.isfinite(sq), 1) & np.isfinite(data.v_body[:, 2])
        if ok.sum() < 50:
            raise IdentificationError(f"{data.source}: too few usable samples ({ok.sum()}) to "
                                      "identify the thrust coefficient")
        kfit = fit_linear(self._thrust_regressors(data)[ok], sf_z[ok],
                          segments=data.segment[ok], uncertainty=self.uncertainty,
                          seed=self.seed)
        kt, kt_se = float(kfit.coef[0, 0]), float(kfit.stderr[0, 0])
        if not kt > 0:
            raise IdentificationError(f"{data.source}: identified thrust coefficient {kt:.3g} "
                                      "is not positive (rotor speeds do not explain the z force)")
        self.fit_ = kfit
        if self.mode == "thrust":
            self.result_ = AllocationFit(AllocationModel.from_airframe(af, kt), kt_se, None,
                                         None, None, None, None, kfit.uncertainty)
        else:
            self.result_ = self._moment_map(data, ok, kt, kt_se)
        return self

    def _moment_map(self, data: FlightData, ok, kt: float, kt_se: float) -> AllocationFit:
        af = self.airframe
        J, diff = af.inertia_kg_m2, self.differentiator
        wd, ra = diff.per_segment(data.omega, data.t, data.segment), rotor_accel(data, diff)
        rs = data.rotor_speed
        N = rs.shape[1]
        smooth = partial(diff.per_segment, t=data.t, segment=data.segment, deriv=0)
        # eq. (10) without rotors: J omega_dot + omega x J omega (tau_ip is fitted below);
        # all but the derivatives through the matched smoother
        tau_meas = -dyn.rotational_residual(dyn.numeric_terms(inertia=J,
                                                              allocation=np.zeros((4, N))),
                                            data.omega, wd, np.zeros_like(rs))
        tau_meas = smooth_except(tau_meas, wd @ J.T, data, diff)
        X = smooth(np.column_stack([rs**2, np.ones(data.n), data.v_body, data.omega]))
        # tau_ip per unit I_r of each rotor turning CCW: smoothed gyroscopic + spin-up parts
        unit = [AllocationModel(1.0, np.zeros((4, N)), np.eye(N)[i], 1.0, "") for i in range(N)]
        per_rotor = np.stack([smooth(m.tau_ip(data.omega, rs, np.zeros_like(rs)))
                              + m.tau_ip(np.zeros_like(data.omega), rs, ra) for m in unit])
        ok = ok & np.all(np.isfinite(X), 1) & np.all(np.isfinite(tau_meas), 1) \
            & np.all(np.isfinite(ra), 1) & np.all(np.isfinite(per_rotor), (0, 2))
        data, X, tau_meas, ra, per_rotor = (data.subset(ok), X[ok], tau_meas[ok], ra[ok],
                                            per_rotor[:, ok])
        lp = partial(lowpass, data=data, cutoff_hz=self.prefilter_hz)
        X, tau_meas = lp(X), lp(tau_meas)
        kw = dict(uncertainty=self.uncertainty, seed=self.seed)
        # yaw row with per-rotor spin-up regressors h_i varpi_dot_i, h_i = -I_r d_i:
        # the drag-torque signs G_zi = -d_i kappa k_t give the spin directions
        yaw = fit_linear(np.column_stack([X, lp(ra)]), tau_meas[:, 2], segments=data.segment,
                         **kw)
        dirs = -np.sign(yaw.coef[:N, 0])
        dirs[dirs == 0] = 1.0
        per_unit = lp(np.tensordot(dirs, per_rotor, axes=1))
        ir, ir_se = af.rotor_inertia_kg_m2, None
        if ir is None:
            ir, ir_se = self._rotor_inertia(data, X, tau_meas, per_unit)
        # tau_ip needs I_r and d only (not M), so remove it before fitting G
        y = tau_meas - (0.0 if ir is None else ir) * per_unit
        fit = fit_linear(X, y, segments=data.segment, **kw)
        G, G_se = fit.coef[:N].T, fit.stderr[:N].T
        model = AllocationModel(kt, np.vstack([np.ones(N), G / kt]), dirs, ir, "identified")
        positions = np.column_stack([-G[1] / kt, G[0] / kt])
        r2 = {row: r_squared(y[:, j], y[:, j] - fit.residual[:, j])
              for j, row in enumerate(("roll", "pitch", "yaw"))}
        return AllocationFit(model, kt_se, G, G_se, positions, np.abs(G[2]) / kt, ir_se,
                             fit.uncertainty, r2)

    def _rotor_inertia(self, data: FlightData, X, tau_meas, per_unit) -> tuple[float | None,
                                                                              float | None]:
        """``I_r`` shared by the three rows of eq. (7): ``tau_ip = I_r s`` with ``s`` the
        rotor-inertia moment per unit inertia ``per_unit`` (gyroscopic ``-omega x sum d varpi
        e3`` on roll/pitch, spin-up ``-sum d varpi_dot`` on yaw), the three rows stacked, each
        with its own ``G`` and nuisance columns (partialled out). ``None`` unless positive and
        significant (> 2 standard errors)."""
        # Frisch-Waugh-Lovell: partial each row's own columns X out of response and s
        proj = np.linalg.lstsq(X, np.column_stack([tau_meas, per_unit]), rcond=None)[0]
        resid = np.column_stack([tau_meas, per_unit]) - X @ proj
        seg = np.concatenate([data.segment * 3 + r for r in range(3)])
        fit = fit_linear(resid[:, 3:].T.ravel()[:, None], resid[:, :3].T.ravel(), segments=seg,
                         uncertainty=self.uncertainty, seed=self.seed)
        ir, se = float(fit.coef[0, 0]), float(fit.stderr[0, 0])
        return (ir, se) if ir > 2.0 * se else (None, None)


# ------------------------------------------------------------------ kappa_tau, checks

#: kappa_tau counts as determined when positive and this many standard errors from zero
KAPPA_MIN_T = 3.0
#: plausible bounds of an identified rotor arm [m] and drag-torque coefficient [m]
ARM_LIMITS_M = (0.03, 3.0)
KAPPA_LIMITS_M = (4e-3, 0.2)
#: identified arms outside this ratio of the airframe's are warned about
ARM_RATIO_LIMITS = (0.5, 2.0)
#: moment rows explaining less than this R^2 are warned about
MIN_ROW_R2 = 0.3
#: a moment map this much worse conditioned than the airframe's is warned about
MAX_CONDITION_RATIO = 10.0


@dataclass(frozen=True)
class TorqueCoefficientFit:
    """``kappa_tau`` from the yaw row of eq. (7) with the airframe's spin directions."""

    value: float
    stderr: float
    determined: bool
    note: str

    def as_dict(self) -> dict:
        """JSON-ready form."""
        return dict(self.__dict__)


class TorqueCoefficientEstimator(Estimator):
    """``kappa_tau`` (geometry and spin directions kept) from the yaw row of eq. (7):

    ``(J omega_dot + omega x J omega - tau_ip)_z = kappa_tau sum_i -d_i f_i + c_z + A_v,z v_B
    + B_omega,z omega``

    with the rotor thrusts ``f_i`` of ``allocation`` (rotor speeds or motor commands) and
    the residual terms of eq. (8) as nuisance regressors; ``omega_dot`` and ``varpi_dot``
    from ``differentiator``, the other terms through its matched smoother, then all
    pre-filtered like the moment map (:func:`lowpass`). Kept only when positive and at least
    :data:`KAPPA_MIN_T` standard errors from zero (in closed loop the yaw controller makes
    the yaw torque small).

    Attributes (after fit): ``result_`` (:class:`TorqueCoefficientFit`), ``fit_`` (the
    regression, ``None`` with too few samples).
    """

    def __init__(self, airframe: Airframe, allocation: AllocationModel | None = None,
                 uncertainty: str = "hac", seed: int = 0, prefilter_hz: float = 2.0,
                 differentiator: Differentiator = DEFAULT_DIFFERENTIATOR):
        super().__init__(airframe)
        self.allocation = allocation
        self.uncertainty, self.seed = uncertainty, seed
        self.prefilter_hz, self.differentiator = prefilter_hz, differentiator

    def _alloc(self) -> AllocationModel:
        return self.allocation or AllocationModel.from_airframe(self.airframe)

    def _yaw_moment(self, data: FlightData) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`target` and its part the differentiator filtered, ``(J omega_dot -
        tau_ip,spin-up)_z`` [N m]."""
        diff, alloc = self.differentiator, self._alloc()
        wd, ra = diff.per_segment(data.omega, data.t, data.segment), rotor_accel(data, diff)
        y = -dyn.rotational_residual(alloc.terms(self.airframe), data.omega, wd,
                                     np.zeros((data.n, self.airframe.n_rotors)),
                                     data.rotor_speed, ra)[:, 2]
        spin_up = alloc.tau_ip(np.zeros_like(data.omega), data.rotor_speed, ra)
        return y, (wd @ self.airframe.inertia_kg_m2.T - spin_up)[:, 2]

    def target(self, data) -> np.ndarray:
        """The yaw row of eq. (10) without the rotor moment, ``(J omega_dot + omega x J omega
        - tau_ip)_z`` [N m] (n,), ``omega_dot`` and ``varpi_dot`` by the differentiator."""
        return self._yaw_moment(self._data(data))[0]

    def _regressors(self, data: FlightData) -> np.ndarray:
        """``[sum_i -d_i f_i, 1, omega, v_B]`` (``v_B`` only when logged)."""
        f = self._alloc().rotor_thrusts(data)
        cols = [-(f * self.airframe.rotor_spin_directions).sum(1), np.ones(data.n), data.omega]
        if data.has_velocity:
            cols.append(data.v_body)
        return np.column_stack(cols)

    def predict(self, data) -> np.ndarray:
        """The modelled yaw moment [N m] (n,) (NaN when too few samples were fitted)."""
        self._check_fitted()
        data = self._data(data)
        if self.fit_ is None:
            return np.full(data.n, np.nan)
        return self._regressors(data) @ self.fit_.coef[:, 0]

    def fit(self, data, mask: np.ndarray | None = None) -> TorqueCoefficientEstimator:
        """Fit on the samples of ``data`` selected by ``mask``."""
        data = self._data(data)
        af = self.airframe
        kept = f"kappa_tau = {af.torque_coefficient_m:g} m kept from the airframe"
        y = smooth_except(*self._yaw_moment(data), data, self.differentiator)
        X = self.differentiator.per_segment(self._regressors(data), data.t, data.segment,
                                            deriv=0)
        ok = (np.ones(data.n, bool) if mask is None else mask) & np.isfinite(y) \
            & np.all(np.isfinite(X), 1)
        self.fit_ = None
        if ok.sum() < 50:
            self.result_ = TorqueCoefficientFit(af.torque_coefficient_m, float("nan"), False,
                                                f"{kept}: too few samples to identify it")
            return self
        sub = data.subset(ok)
        lp = partial(lowpass, data=sub, cutoff_hz=self.prefilter_hz)
        fit = fit_linear(lp(X[ok]), lp(y[ok]), segments=sub.segment,
                         uncertainty=self.uncertainty, seed=self.seed)
        self.fit_ = fit
        k, se = float(fit.coef[0, 0]), float(fit.stderr[0, 0])
        lo, hi = KAPPA_LIMITS_M
        if k > KAPPA_MIN_T * se and lo <= k <= hi:
            self.result_ = TorqueCoefficientFit(k, se, True, f"kappa_tau = {k:.4g} ± {se:.2g} "
                                                "m identified on the yaw row (airframe: "
                                                f"{af.torque_coefficient_m:g} m; geometry kept)")
            return self
        why = ("not positive" if not k > 0 else
               "not significant" if not k > KAPPA_MIN_T * se else
               f"outside the plausible {lo:g}-{hi:g} m; closed-loop yaw control biases it")
        self.result_ = TorqueCoefficientFit(k, se, False, f"{kept}: the yaw row does not "
                                            f"determine it ({k:.3g} ± {se:.2g} m, {why})")
        return self


def check_identified_map(fit: AllocationFit, airframe: Airframe) -> list[str]:
    """Physical checks of an identified moment map; one warning per failed check.

    Arm lengths against the airframe's (and plausible limits), spin directions against the
    airframe's and able to balance yaw, R^2 per moment row, conditioning against the
    airframe's map, drag-torque coefficients within plausible limits.
    """
    out = []
    arms = np.hypot(fit.positions_m[:, 0], fit.positions_m[:, 1])
    ref = np.hypot(airframe.rotor_positions_m[:, 0], airframe.rotor_positions_m[:, 1])
    lo, hi = ARM_RATIO_LIMITS
    bad = [i for i in range(arms.size) if not lo <= arms[i] / ref[i] <= hi
           or not ARM_LIMITS_M[0] <= arms[i] <= ARM_LIMITS_M[1]]
    if bad:
        out.append("identified moment map: rotor arm(s) " + ", ".join(
            f"{i + 1}: {arms[i]:.3g} m" for i in bad) + f" against the airframe's "
            f"{', '.join(f'{ref[i]:.3g}' for i in bad)} m (outside {lo:g}-{hi:g} x or "
            f"{ARM_LIMITS_M[0]:g}-{ARM_LIMITS_M[1]:g} m): not a physical rotor layout")
    d, d_af = fit.model.spin_directions, np.asarray(airframe.rotor_spin_directions)
    if not np.array_equal(d, d_af):
        out.append(f"identified moment map: spin directions {d.astype(int).tolist()} differ "
                   f"from the airframe's {d_af.astype(int).tolist()}")
    if d.size % 2 == 0 and d.sum() != 0:
        out.append(f"identified moment map: spin directions {d.astype(int).tolist()} cannot "
                   "balance yaw (as many rotors must turn each way)")
    weak = {k: v for k, v in (fit.moment_map_r2 or {}).items() if not v >= MIN_ROW_R2}
    if weak:
        out.append("identified moment map: low R^2 of the moment rows (" + ", ".join(
            f"{k} {v:.3f}" for k, v in weak.items()) + f" < {MIN_ROW_R2:g}): the rotor "
            "inputs explain little of the measured moments")
    M_af = allocation_matrix(airframe)[1:]
    cond = float(np.linalg.cond(fit.model.matrix[1:]))
    cond_af = float(np.linalg.cond(M_af))
    if not cond <= MAX_CONDITION_RATIO * cond_af:
        out.append(f"identified moment map: condition number {cond:.3g} against the "
                   f"airframe's {cond_af:.3g}: nearly singular")
    kap = fit.torque_coefficients_m
    odd = [i for i in range(kap.size) if not KAPPA_LIMITS_M[0] <= kap[i] <= KAPPA_LIMITS_M[1]]
    if odd:
        out.append("identified moment map: drag-torque coefficient(s) " + ", ".join(
            f"{i + 1}: {kap[i]:.3g} m" for i in odd) + f" outside {KAPPA_LIMITS_M[0]:g}-"
            f"{KAPPA_LIMITS_M[1]:g} m")
    return out


def px4_rotor_geometry(parameters: dict) -> tuple[np.ndarray, np.ndarray] | None:
    """Rotor positions (N, 3) [m] in the body FLU frame and spin directions (+1 CCW from
    above) from PX4's ``CA_ROTOR_COUNT`` / ``CA_ROTORi_PX, _PY, _PZ, _KM`` (FRD; KM > 0 turns
    CCW), or ``None`` when the log does not have them."""
    n = int(parameters.get("CA_ROTOR_COUNT", 0) or 0)
    if n <= 0 or any(f"CA_ROTOR{i}_PX" not in parameters for i in range(n)):
        return None
    frd = np.array([[parameters[f"CA_ROTOR{i}_P{a}"] for a in "XYZ"] for i in range(n)],
                   dtype=float)
    dirs = np.array([1.0 if parameters.get(f"CA_ROTOR{i}_KM", 0.0) >= 0 else -1.0
                     for i in range(n)])
    return frd * np.array([1.0, -1.0, -1.0]), dirs


#: airframe rotor positions further than this from the log's CA_ROTOR geometry are warned
GEOMETRY_TOLERANCE_M = 0.01


def geometry_warnings(airframe: Airframe, parameters: dict) -> list[str]:
    """The airframe's rotor layout against the log's own (PX4 CA_ROTOR parameters)."""
    got = px4_rotor_geometry(parameters)
    if got is None:
        return []
    pos, dirs = got
    if pos.shape[0] != airframe.n_rotors:
        return [f"the log's CA_ROTOR_COUNT is {pos.shape[0]} but the airframe has "
                f"{airframe.n_rotors} rotors"]
    out = []
    dist = np.linalg.norm(pos[:, :2] - airframe.rotor_positions_m[:, :2], axis=1)
    if dist.max() > GEOMETRY_TOLERANCE_M:
        out.append(f"airframe rotor positions differ from the log's CA_ROTOR parameters by up "
                   f"to {dist.max():.3g} m (log, FLU: {np.round(pos[:, :2], 3).tolist()})")
    if not np.array_equal(dirs, airframe.rotor_spin_directions):
        out.append(f"airframe spin directions {airframe.rotor_spin_directions.astype(int).tolist()}"
                   f" differ from the log's CA_ROTORi_KM signs {dirs.astype(int).tolist()}")
    return out
