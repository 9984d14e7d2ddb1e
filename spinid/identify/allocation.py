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
  ``I_r`` and the log has rotor accelerations, ``I_r`` is estimated on the yaw row from the
  spin-up term ``tau_ip,z = -I_r sum_i d_i varpi_dot_i`` (kept when positive and
  significant).

The moment-map regressions are pre-filtered: the same zero-phase low-pass (2nd-order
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
from scipy.signal import butter, sosfiltfilt

from spinid.errors import IdentificationError
from spinid.identify.data import FlightData
from spinid.identify.regression import fit_linear, segment_slices
from spinid.model import dynamics as dyn
from spinid.model.airframe import Airframe
from spinid.model.allocation import GRAVITY_MPS2, allocation_matrix
from spinid.model.rotations import E3, rotate_world_to_body


def lowpass(x: np.ndarray, data: FlightData, cutoff_hz: float) -> np.ndarray:
    """Zero-phase 2nd-order Butterworth low-pass of ``x`` (n, ...) within each segment of
    ``data`` (segments too short to filter are left as they are)."""
    out = np.array(x, dtype=float, copy=True)
    for sl in segment_slices(data.segment, data.n):
        t = data.t[sl]
        if t.size < 16:
            continue
        fs = 1.0 / float(np.median(np.diff(t)))
        if cutoff_hz >= 0.5 * fs:
            continue
        sos = butter(2, cutoff_hz, fs=fs, output="sos")
        out[sl] = sosfiltfilt(sos, out[sl], axis=0)
    return out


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

    thrust_coefficient: float
    matrix: np.ndarray
    spin_directions: np.ndarray
    rotor_inertia: float | None
    source: str

    @classmethod
    def from_airframe(cls, af: Airframe, thrust_coefficient: float | None = None
                      ) -> AllocationModel:
        """The airframe's ``M(alpha)`` and ``k_t`` (or an identified ``k_t`` for it)."""
        kt = thrust_coefficient or af.thrust_coefficient_n_s2
        if kt is None:
            raise IdentificationError(
                f"{af.source}: rotors.thrust_coefficient_n_s2 (k_t) is unknown; give it, fit "
                "it from a bench CSV, or identify it from the log (--allocation thrust|full)")
        return cls(float(kt), allocation_matrix(af), np.asarray(af.rotor_spin_directions, float),
                   af.rotor_inertia_kg_m2, "airframe" if thrust_coefficient is None
                   else "airframe geometry, identified k_t")

    def thrusts(self, rotor_speed: np.ndarray) -> np.ndarray:
        """``f_i = k_t varpi_i^2`` [N]."""
        return dyn.rotor_thrusts_from_speeds(rotor_speed, self.thrust_coefficient)

    def wrench(self, thrusts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``F`` (n,) and ``tau`` (n, 3) from thrusts through ``M`` (eq. 1)."""
        return dyn.body_wrench(self.matrix, thrusts)

    def tau_ip(self, omega, rotor_speed, rotor_accel) -> np.ndarray:
        """Rotor-inertia moment of eq. (7); zeros when ``I_r`` or rotor accelerations are
        unknown."""
        if self.rotor_inertia is None or rotor_accel is None or rotor_speed is None:
            return np.zeros_like(omega)
        return dyn.rotor_inertia_moment(omega, rotor_speed, rotor_accel, self.spin_directions,
                                        self.rotor_inertia)

    def as_dict(self) -> dict:
        """For the params TOML ``[allocation]`` table (read back by :meth:`from_dict`)."""
        out = {"source": self.source, "thrust_coefficient_n_s2": self.thrust_coefficient,
               "matrix": self.matrix.tolist(),
               "spin_directions": self.spin_directions.tolist()}
        if self.rotor_inertia is not None:
            out["rotor_inertia_kg_m2"] = self.rotor_inertia
        return out

    @classmethod
    def from_dict(cls, doc: dict, where: str = "[allocation]") -> AllocationModel:
        """Inverse of :meth:`as_dict`."""
        try:
            M = np.array(doc["matrix"], dtype=float)
            d = np.array(doc["spin_directions"], dtype=float)
            kt = float(doc["thrust_coefficient_n_s2"])
        except (KeyError, TypeError, ValueError) as exc:
            raise IdentificationError(f"{where}: malformed allocation table ({exc})") from None
        if M.ndim != 2 or M.shape[0] != 4 or d.shape != (M.shape[1],) or kt <= 0:
            raise IdentificationError(f"{where}: matrix must be 4 x N with N spin directions "
                                      "and thrust_coefficient_n_s2 > 0")
        ir = doc.get("rotor_inertia_kg_m2")
        return cls(kt, M, d, None if ir is None else float(ir), str(doc.get("source", "file")))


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

    def as_dict(self) -> dict:
        """Diagnostics for the params TOML / JSON."""
        out = {"thrust_coefficient_stderr_n_s2": self.thrust_coefficient_stderr,
               "uncertainty": self.uncertainty}
        if self.moment_map is not None:
            out.update({"moment_map_n_m_s2": self.moment_map.tolist(),
                        "moment_map_stderr_n_m_s2": self.moment_map_stderr.tolist(),
                        "positions_xy_m": self.positions_m.tolist(),
                        "torque_coefficients_m": self.torque_coefficients_m.tolist()})
        if self.rotor_inertia_stderr is not None:
            out["rotor_inertia_stderr_kg_m2"] = self.rotor_inertia_stderr
        return out


class AllocationEstimator:
    """Identify ``k_t`` (mode ``"thrust"``) or ``k_t`` and the moment map (``"full"``).

    Parameters
    ----------
    airframe : Airframe
        Mass and inertia are used; geometry/``k_t`` only in mode ``"thrust"`` (geometry kept).
    mode : {"thrust", "full"}
    uncertainty : {"hac", "bootstrap"}
    """

    def __init__(self, airframe: Airframe, mode: str = "full", uncertainty: str = "hac",
                 seed: int = 0, prefilter_hz: float = 2.0):
        if mode not in ("thrust", "full"):
            raise ValueError(f"mode must be 'thrust' or 'full' (got {mode!r})")
        self.airframe, self.mode, self.uncertainty, self.seed = airframe, mode, uncertainty, seed
        self.prefilter_hz = prefilter_hz

    def fit(self, data: FlightData, mask: np.ndarray | None = None) -> AllocationFit:
        """Fit on the samples of ``data`` selected by ``mask`` (airborne ones, typically)."""
        af = self.airframe
        rs = data.require("rotor_speed", "allocation identification")
        acc = data.require("acc_world", "the thrust coefficient from the z force")
        mask = np.ones(data.n, bool) if mask is None else mask
        sq = rs**2
        sf_z = rotate_world_to_body(data.q, acc + GRAVITY_MPS2 * E3)[:, 2]
        ok = mask & np.isfinite(sf_z) & np.all(np.isfinite(sq), 1) & np.isfinite(data.v_body[:, 2])
        if ok.sum() < 50:
            raise IdentificationError(f"{data.source}: too few usable samples ({ok.sum()}) to "
                                      "identify the thrust coefficient")
        X = np.column_stack([sq.sum(1) / af.mass_kg, -data.v_body[:, 2]])[ok]
        kfit = fit_linear(X, sf_z[ok], segments=data.segment[ok], uncertainty=self.uncertainty,
                          seed=self.seed)
        kt, kt_se = float(kfit.coef[0, 0]), float(kfit.stderr[0, 0])
        if not kt > 0:
            raise IdentificationError(f"{data.source}: identified thrust coefficient {kt:.3g} "
                                      "is not positive (rotor speeds do not explain the z force)")
        if self.mode == "thrust":
            return AllocationFit(AllocationModel.from_airframe(af, kt), kt_se, None, None, None,
                                 None, None, kfit.uncertainty)
        return self._moment_map(data, ok, kt, kt_se)

    def _moment_map(self, data: FlightData, ok, kt: float, kt_se: float) -> AllocationFit:
        af = self.airframe
        J = af.inertia_kg_m2
        wd = data.require("omega_dot", "the rotor moment map")
        rs, ra = data.rotor_speed, data.rotor_accel
        N = rs.shape[1]
        tau_meas = wd @ J.T + dyn.gyroscopic_moment(data.omega, J)
        X = np.column_stack([rs**2, np.ones(data.n), data.v_body, data.omega])
        ok = ok & np.all(np.isfinite(X), 1) & np.all(np.isfinite(tau_meas), 1)
        if ra is not None:
            ok &= np.all(np.isfinite(ra), 1)
        data, X, tau_meas = data.subset(ok), X[ok], tau_meas[ok]
        rs, ra = data.rotor_speed, data.rotor_accel
        lp = partial(lowpass, data=data, cutoff_hz=self.prefilter_hz)
        X, tau_meas = lp(X), lp(tau_meas)
        ir, ir_se = af.rotor_inertia_kg_m2, None
        kw = dict(uncertainty=self.uncertainty, seed=self.seed)
        if ra is not None:
            # yaw row with per-rotor spin-up regressors h_i varpi_dot_i, h_i = -I_r d_i:
            # the drag-torque signs G_zi = -d_i kappa k_t give the spin directions
            yaw = fit_linear(np.column_stack([X, lp(ra)]), tau_meas[:, 2],
                             segments=data.segment, **kw)
            dirs = -np.sign(yaw.coef[:N, 0])
            dirs[dirs == 0] = 1.0
            if ir is None:
                ir, ir_se = self._rotor_inertia(data, X, tau_meas, dirs, lp)
        else:
            first = fit_linear(X, tau_meas[:, 2], segments=data.segment, **kw)
            dirs = -np.sign(first.coef[:N, 0])
            dirs[dirs == 0] = 1.0
        # tau_ip needs I_r and d only (not M), so remove it before fitting G
        tau_ip = AllocationModel(kt, np.zeros((4, N)), dirs, ir, "identified").tau_ip(
            data.omega, rs, ra)
        fit = fit_linear(X, tau_meas - lp(tau_ip), segments=data.segment, **kw)
        G, G_se = fit.coef[:N].T, fit.stderr[:N].T
        model = AllocationModel(kt, np.vstack([np.ones(N), G / kt]), dirs, ir, "identified")
        positions = np.column_stack([-G[1] / kt, G[0] / kt])
        return AllocationFit(model, kt_se, G, G_se, positions, np.abs(G[2]) / kt, ir_se,
                             fit.uncertainty)

    def _rotor_inertia(self, data: FlightData, X, tau_meas, dirs, lp) -> tuple[float | None,
                                                                             float | None]:
        """``I_r`` shared by the three rows of eq. (7): ``tau_ip = I_r s`` with ``s`` the
        rotor-inertia moment per unit inertia (gyroscopic ``-omega x sum d varpi e3`` on
        roll/pitch, spin-up ``-sum d varpi_dot`` on yaw), the three rows stacked, each with
        its own ``G`` and nuisance columns (partialled out). ``None`` unless positive and
        significant (> 2 standard errors)."""
        per_unit = lp(AllocationModel(1.0, np.zeros((4, dirs.size)), dirs, 1.0, "").tau_ip(
            data.omega, data.rotor_speed, data.rotor_accel))
        # Frisch-Waugh-Lovell: partial each row's own columns X out of response and s
        proj = np.linalg.lstsq(X, np.column_stack([tau_meas, per_unit]), rcond=None)[0]
        resid = np.column_stack([tau_meas, per_unit]) - X @ proj
        seg = np.concatenate([data.segment * 3 + r for r in range(3)])
        fit = fit_linear(resid[:, 3:].T.ravel()[:, None], resid[:, :3].T.ravel(), segments=seg,
                         uncertainty=self.uncertainty, seed=self.seed)
        ir, se = float(fit.coef[0, 0]), float(fit.stderr[0, 0])
        return (ir, se) if ir > 2.0 * se else (None, None)
