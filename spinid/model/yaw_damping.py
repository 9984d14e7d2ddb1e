"""Passive-spin yaw damping: the law that holds the self-rotation rate (paper Sec. III-B).

In steady hover the residual yaw counter-torque of the thrust split (eq. 3) is balanced by an
aerodynamic yaw damping moment, ``tau_z_res(alpha) = D(Omega_z)``; the paper measures the
resulting rates (Table II) but does not publish ``D``. This module fits ``D`` to measured
``(tau_z_res, Omega_z)`` pairs and states its leave-one-out error.

Sign convention (the one the truth plant uses)
---------------------------------------------
``D(Omega)`` is the yaw component of ``tau_aero`` in eq. (7) *as printed*: the model subtracts
it, ``J_z omega_dot_z = tau_z + tau_ip,z - (omega x J omega)_z - D(omega_z)``. ``D`` is odd and
increasing (``sign(D(Omega)) = sign(Omega)``), so it always opposes the spin and the hover
equilibrium ``D(Omega) = tau_z_res`` is stable. The paper's identified yaw row of eq. (8)
(``c_z = 35.94e-3 N m``, ``B_omega[z, z] = -1.31e-3 N m s``) has the opposite slope under this
convention (a destabilising ``+1.31e-3 omega_z`` on the body) and its bias alone exceeds the
residual torque of prototype III, so it cannot hold any of the measured rates; the simulator's
truth therefore *replaces the whole yaw row of tau_aero* (``c_z``, ``A_v[z, :]``,
``B_omega[z, :]``) by ``D(omega_z)`` and keeps the roll and pitch rows as identified.

Candidate laws (``Omega`` in rad/s, torque in N m; all odd in ``Omega``):

=============  ==========================================  ==========
kind           ``D(Omega)``                                parameters
=============  ==========================================  ==========
``linear``     ``b Omega``                                 ``b``
``affine``     ``sign(Omega) (a + b |Omega|)``             ``a, b``
``quadratic``  ``c Omega |Omega|``                         ``c``
``power``      ``sign(Omega) k |Omega|^n``                 ``k, n``
=============  ==========================================  ==========

Fitted by least squares on the torque residual ``D(Omega_i) - tau_i``. With the paper's three
prototypes the linear (viscous) law has the smallest leave-one-out error of the predicted
rates and is the calibrated default (:func:`calibrated_yaw_law`); ``spinid`` reports the table
from :func:`compare_laws`.
"""

from __future__ import annotations

import csv
import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from spinid.config import DEFAULT_AIRFRAME
from spinid.errors import SpinidError
from spinid.model.airframe import Airframe, load_airframe
from spinid.model.allocation import residual_yaw_torque
from spinid.resources import data_path

if TYPE_CHECKING:
    import pandas as pd

KINDS = ("linear", "affine", "quadratic", "power")
CALIBRATION_TABLE = data_path("reference", "hover_spin_rates_paper.csv")


def damping_moment(omega_z_radps, law, xp=np):
    """``D(Omega) = sign(Omega) (a + b |Omega| + k |Omega|^n)`` [N m] for ``law = (a, b, k, n)``;
    ``xp`` is ``numpy`` or ``casadi`` (the truth plant evaluates the same formula)."""
    mag = xp.fabs(omega_z_radps)
    return xp.sign(omega_z_radps) * (law[0] + law[1] * mag + law[2] * mag ** law[3])


@dataclass(frozen=True)
class YawDampingLaw:
    """Odd yaw damping moment ``D(Omega) = sign(Omega) (a + b |Omega| + k |Omega|^n)`` [N m].

    Every kind of the module table is a special case of this canonical form (e.g. ``linear``
    has only ``b``), which is what the compiled simulator plant evaluates.
    """

    kind: str
    a_n_m: float = 0.0
    b_n_m_s: float = 0.0
    k: float = 0.0
    n: float = 1.0

    def torque(self, omega_z_radps):
        """Damping moment ``D(Omega)`` [N m], same sign as ``Omega`` (subtracted in eq. 7)."""
        out = damping_moment(np.asarray(omega_z_radps, dtype=float),
                             (self.a_n_m, self.b_n_m_s, self.k, self.n))
        return out if out.ndim else float(out)

    def at(self, alpha: float) -> YawDampingLaw:
        """The law of the airframe at ``alpha``: this one (it holds at every alpha)."""
        return self

    def coefficients(self) -> tuple[float, float, float, float]:
        """``(a, b, k, n)`` of the canonical form, the argument of :func:`damping_moment`."""
        return (self.a_n_m, self.b_n_m_s, self.k, self.n)

    def slope(self, omega_z_radps: float) -> float:
        """``dD/dOmega`` [N m s] at ``Omega != 0`` (the linearised damping there)."""
        mag = abs(float(omega_z_radps))
        return float(self.b_n_m_s + self.k * self.n * mag ** (self.n - 1.0))

    def steady_rate(self, tau_res_n_m):
        """Spin rate [rad/s] where ``D(Omega) = tau_res`` (vectorised; NaN when none exists)."""
        tau = np.asarray(tau_res_n_m, dtype=float)
        out = np.array([self._solve(float(t)) for t in tau.ravel()]).reshape(tau.shape)
        return out if out.ndim else float(out)

    def _solve(self, tau: float) -> float:
        """``|Omega|`` with ``D(|Omega|) = |tau|``, signed like ``tau``: in closed form for the
        module's kinds (one growing term besides the Coulomb part ``a``), by root bracketing
        for a law with both ``b`` and ``k``."""
        if tau == 0.0:
            return 0.0
        target, sgn = abs(tau), float(np.sign(tau))
        if target <= self.a_n_m:        # Coulomb part holds the spin at rest
            return 0.0
        excess = target - self.a_n_m
        if self.k == 0.0:
            return sgn * excess / self.b_n_m_s if self.b_n_m_s > 0.0 else float("nan")
        if self.b_n_m_s == 0.0:
            return sgn * (excess / self.k) ** (1.0 / self.n)
        from scipy.optimize import brentq

        def g(m: float) -> float:
            return float(self.torque(m)) - target

        hi = 1.0
        while g(hi) < 0.0:
            hi *= 2.0
            if hi > 1e6:
                return float("nan")     # the law saturates below the torque
        return float(sgn * brentq(g, 0.0, hi, xtol=1e-12, rtol=1e-12))

    def describe(self) -> str:
        """One-line statement of the law with its coefficients."""
        if self.kind == "linear":
            return f"D(Omega) = {self.b_n_m_s:.4e} N m s * Omega"
        if self.kind == "affine":
            return (f"D(Omega) = sign(Omega) ({self.a_n_m:.4e} N m "
                    f"+ {self.b_n_m_s:.4e} N m s * |Omega|)")
        if self.kind == "quadratic":
            return f"D(Omega) = {self.k:.4e} N m s^2 * Omega |Omega|"
        return f"D(Omega) = sign(Omega) {self.k:.4e} * |Omega|^{self.n:.3f}"


#: per-prototype yaw damping (issue 21.4): prior sd of ``ln s`` (the coefficient over the
#: reference law) and its correlation length in alpha. 0.2: the bare law fitted to each
#: prototype alone lies within 10 % of the all-prototype law, the mechanisms' own yaw torques
#: another 10 %; 0.15 in alpha: the rear arm's geometry (rotor positions, hence the rotor
#: drag moments' lever arms) changes by a third over that span
YAW_PRIOR_SD = 0.2
YAW_LENGTH_ALPHA = 0.15


def interpolate_log_scale(alphas, anchor_alphas, anchor_log_scales):
    """The stated interpolation in alpha of per-prototype yaw-damping scales (issue 21.4).

    ``ln s(alpha)`` is a Gaussian process (mean 0, i.e. the reference law; sd
    :data:`YAW_PRIOR_SD`; squared-exponential kernel of length :data:`YAW_LENGTH_ALPHA`);
    given the flown prototypes' ``ln s_k`` at ``alpha_k`` the value at any alpha is its
    conditional: mean ``k_*^T K^-1 ln s`` (through every anchor, reverting to the reference
    law far from them), covariance ``K_** - k_*^T K^-1 k_*``.

    Parameters
    ----------
    alphas : array (a,)
        Where to interpolate.
    anchor_alphas : array (n,)
        The flown prototypes' alphas.
    anchor_log_scales : array (..., n)
        Their ``ln s`` (any leading batch shape).

    Returns
    -------
    mean : array (..., a)
    cov : array (a, a)
    """
    x = np.asarray(alphas, dtype=float)
    xa = np.asarray(anchor_alphas, dtype=float)

    def k(u, v):
        d = (u[:, None] - v[None, :]) / YAW_LENGTH_ALPHA
        return YAW_PRIOR_SD ** 2 * np.exp(-0.5 * d ** 2)

    kaa = k(xa, xa) + 1e-8 * np.eye(len(xa))
    w = np.linalg.solve(kaa, k(xa, x))                       # (n, a)
    mean = np.asarray(anchor_log_scales, dtype=float) @ w
    return mean, k(x, x) - k(x, xa) @ w


@dataclass(frozen=True)
class PrototypeYawLaw:
    """Linear yaw damping whose coefficient depends on the airframe (issue 21.4):
    ``D_alpha(Omega) = s(alpha) b_ref Omega`` with ``ln s(alpha)`` the conditional mean of
    :func:`interpolate_log_scale` through the flown prototypes' ``(alpha_k, ln s_k)``."""

    b_ref_n_m_s: float
    alphas: tuple[float, ...]
    log_scales: tuple[float, ...]
    kind: str = "by_alpha"

    def __post_init__(self) -> None:
        if not (self.b_ref_n_m_s > 0 and len(self.alphas) == len(self.log_scales) >= 1
                and np.all(np.isfinite(self.log_scales))):
            raise SpinidError("per-prototype yaw law: needs b_ref > 0 and one finite log "
                              "scale per prototype alpha")

    def scale(self, alpha: float) -> float:
        """``s(alpha)``."""
        mean, _ = interpolate_log_scale([alpha], self.alphas, self.log_scales)
        return float(np.exp(mean[0]))

    def at(self, alpha: float) -> YawDampingLaw:
        """The linear law of the airframe at ``alpha``."""
        return YawDampingLaw("linear", b_n_m_s=self.scale(alpha) * self.b_ref_n_m_s)

    def describe(self) -> str:
        """One line: reference law and each prototype's coefficient."""
        return (f"D_alpha(Omega) = s(alpha) {self.b_ref_n_m_s:.4e} N m s * Omega, s = "
                + ", ".join(f"{math.exp(v):.3f} at alpha {a:g}"
                            for a, v in zip(self.alphas, self.log_scales, strict=True))
                + f" (GP interpolation in alpha, length {YAW_LENGTH_ALPHA:g})")


def _law(kind: str, theta: np.ndarray) -> YawDampingLaw:
    if kind == "linear":
        return YawDampingLaw(kind, b_n_m_s=float(theta[0]))
    if kind == "affine":
        return YawDampingLaw(kind, a_n_m=float(theta[0]), b_n_m_s=float(theta[1]))
    if kind == "quadratic":
        return YawDampingLaw(kind, k=float(theta[0]), n=2.0)
    return YawDampingLaw(kind, k=float(theta[0]), n=float(theta[1]))


def _check(tau: np.ndarray, omega: np.ndarray, kind: str, need: int) -> None:
    if kind not in KINDS:
        raise SpinidError(f"yaw damping kind must be one of {', '.join(KINDS)} (got {kind!r})")
    if tau.shape != omega.shape or tau.ndim != 1:
        raise SpinidError("yaw damping fit: tau_res and omega_z must be 1-D of equal length")
    if tau.size < need:
        raise SpinidError(f"yaw damping fit: kind {kind!r} needs at least {need} samples "
                          f"(got {tau.size})")
    if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(omega))):
        raise SpinidError("yaw damping fit: tau_res or omega_z contains NaN or Inf")
    if np.any(omega == 0.0) or np.any(np.sign(tau) != np.sign(omega)):
        raise SpinidError("yaw damping fit: every spin rate must be non-zero and turn the "
                          "way its residual torque drives it")


def fit_yaw_damping(tau_res_n_m, omega_z_radps, kind: str = "linear") -> YawDampingLaw:
    """Least-squares fit of a damping law to steady-spin pairs ``D(Omega_i) = tau_i``.

    Parameters
    ----------
    tau_res_n_m : (n,) array
        Residual yaw torque driving each steady spin [N m] (eq. 3).
    omega_z_radps : (n,) array
        Measured steady spin rates [rad/s], same sign as the torques.
    kind : {"linear", "affine", "quadratic", "power"}

    Returns
    -------
    YawDampingLaw
        Minimising ``sum_i (D(Omega_i) - tau_i)^2``; ``linear`` and ``quadratic`` in closed
        form, ``affine`` by linear least squares, ``power`` by Gauss-Newton from the
        log-log line.
    """
    tau = np.asarray(tau_res_n_m, dtype=float)
    omega = np.asarray(omega_z_radps, dtype=float)
    need = 2 if kind in ("affine", "power") else 1
    _check(tau, omega, kind, need)
    mag, t = np.abs(omega), np.abs(tau)
    if kind == "linear":
        return _law(kind, np.array([mag @ t / (mag @ mag)]))
    if kind == "quadratic":
        return _law(kind, np.array([(mag**2) @ t / ((mag**2) @ (mag**2))]))
    if kind == "affine":
        A = np.column_stack([np.ones_like(mag), mag])
        return _law(kind, np.linalg.lstsq(A, t, rcond=None)[0])
    return _law(kind, _fit_power(mag, t))


def _fit_power(mag: np.ndarray, t: np.ndarray, max_iter: int = 100) -> np.ndarray:
    """``(k, n)`` minimising ``sum_i (k m_i^n - t_i)^2``: Gauss-Newton from the log-log line.

    Each step solves the linearised problem ``J delta = -r`` with ``J = [m^n, k m^n ln m]``
    and is halved until the squared residual does not grow; iteration stops when the step
    is below 1e-15 relative. Two points are interpolated exactly by the log-log line.
    """
    slope, icpt = np.polyfit(np.log(mag), np.log(t), 1)
    theta = np.array([np.exp(icpt), slope])

    def resid(th: np.ndarray) -> np.ndarray:
        return th[0] * mag ** th[1] - t

    r = resid(theta)
    for _ in range(max_iter):
        mn = mag ** theta[1]
        jac = np.column_stack([mn, theta[0] * mn * np.log(mag)])
        step = np.linalg.lstsq(jac, -r, rcond=None)[0]
        while True:
            trial = theta + step
            r_trial = resid(trial)
            if r_trial @ r_trial <= r @ r or np.all(np.abs(step) <= 1e-15 * np.abs(theta)):
                break
            step = step / 2.0
        converged = np.all(np.abs(step) <= 1e-15 * np.abs(theta))
        theta, r = trial, r_trial
        if converged:
            break
    return theta


def leave_one_out(tau_res_n_m, omega_z_radps, kind: str = "linear") -> np.ndarray:
    """Held-out spin-rate predictions [rad/s]: entry ``i`` from the law fitted without ``i``."""
    tau = np.asarray(tau_res_n_m, dtype=float)
    omega = np.asarray(omega_z_radps, dtype=float)
    pred = np.empty_like(omega)
    for i in range(omega.size):
        keep = np.arange(omega.size) != i
        pred[i] = fit_yaw_damping(tau[keep], omega[keep], kind).steady_rate(tau[i])
    return pred


def read_calibration_columns(path: str | Path = CALIBRATION_TABLE) -> dict[str, np.ndarray]:
    """The measured hover spin rates as columns (``prototype`` as strings, the others as
    floats: ``alpha, omega_z_mean_radps, omega_z_std_radps``); ``#`` lines are the file's
    citation. Read without pandas: the simulator's default yaw law needs it at start-up."""
    p = Path(path)
    if not p.is_file():
        raise SpinidError(f"{p}: no such file (yaw-damping calibration table)")
    with p.open(newline="") as fh:
        rows = list(csv.DictReader(line for line in fh if not line.lstrip().startswith("#")))
    names = list(rows[0]) if rows else []
    for col in ("alpha", "omega_z_mean_radps"):
        if col not in names:
            raise SpinidError(f"{p}: column {col!r} is missing")
    try:
        return {name: (np.array([r[name] for r in rows]) if name == "prototype"
                       else np.array([float(r[name]) for r in rows]))
                for name in names}
    except (TypeError, ValueError) as exc:
        raise SpinidError(f"{p}: a value is not a number ({exc})") from None


def load_calibration_table(path: str | Path = CALIBRATION_TABLE) -> pd.DataFrame:
    """:func:`read_calibration_columns` as a DataFrame (one row per prototype)."""
    import pandas as pd

    return pd.DataFrame(read_calibration_columns(path))


def calibration_pairs(airframe: Airframe, table) -> tuple[np.ndarray, np.ndarray]:
    """``(tau_res, Omega)`` for each table row (a DataFrame or the columns of
    :func:`read_calibration_columns`): eq. (3) of ``airframe.with_alpha(alpha)``."""
    tau = np.array([residual_yaw_torque(airframe.with_alpha(float(a))) for a in table["alpha"]])
    return tau, np.asarray(table["omega_z_mean_radps"], dtype=float)


@dataclass(frozen=True)
class LawComparison:
    """Leave-one-out comparison of the candidate laws on one calibration set."""

    tau_res_n_m: np.ndarray
    omega_z_radps: np.ndarray
    loo_pred_radps: dict[str, np.ndarray]
    loo_rmse_radps: dict[str, float]
    best_kind: str
    law: YawDampingLaw


def compare_laws(tau_res_n_m, omega_z_radps, kinds=KINDS) -> LawComparison:
    """Fit every kind, rank by leave-one-out RMSE of the predicted rates, keep the best."""
    tau = np.asarray(tau_res_n_m, dtype=float)
    omega = np.asarray(omega_z_radps, dtype=float)
    pred, rmse = {}, {}
    for kind in kinds:
        pred[kind] = leave_one_out(tau, omega, kind)
        err = pred[kind] - omega
        rmse[kind] = float(np.sqrt(np.mean(err**2))) if np.all(np.isfinite(err)) else np.inf
    best = min(kinds, key=lambda k: rmse[k])
    return LawComparison(tau, omega, pred, rmse, best, fit_yaw_damping(tau, omega, best))


@functools.lru_cache(maxsize=8)
def _calibrated(base: str, path: str) -> LawComparison:
    return compare_laws(*calibration_pairs(load_airframe(base), read_calibration_columns(path)))


def calibrated_yaw_law(base_airframe: str = DEFAULT_AIRFRAME,
                       path: str | Path = CALIBRATION_TABLE) -> LawComparison:
    """The law chosen by leave-one-out error on the measured prototype rates (cached).

    ``base_airframe`` (a prototype name or TOML path) supplies ``kappa_tau``, ``m`` and the
    geometry whose ``with_alpha`` gives each row's residual torque.
    """
    return _calibrated(str(base_airframe), str(path))
