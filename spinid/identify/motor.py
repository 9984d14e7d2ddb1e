"""Motor time constant ``tau_m`` of eq. (11) from commanded vs measured rotor thrust.

Eq. (11), ``f_dot = (u - f) / tau_m``, maps the thrust command after INDI ``u`` (logged
``thrust_cmd_<i>_n``) to the rotor thrust ``f = k_t varpi^2`` (logged rotor speeds). The fit
is *output error*: for a candidate ``tau_m`` the command is filtered through the exact
discretisation of eq. (11) for a command held between samples
(:func:`spinid.model.rhs.motor_lag_filter`), started at the measured thrust of each segment,
and a thrust scale ``s`` (absorbing an error in ``k_t``) is solved in closed form; ``tau_m``
minimises the squared error between ``s * lag(u)`` and the measured ``f``, pooled over
rotors. Unlike regressing a differentiated ``f_dot`` on ``u - f``, output error is not
biased by rotor-speed noise. The standard error is HAC on the linearised model. Log the
command at the rate it is sent: a command logged more sparsely than it changes shows up as
extra lag.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from spinid.errors import IdentificationError
from spinid.identify.base import Estimator
from spinid.identify.regression import fit_linear, segment_slices
from spinid.model.airframe import Airframe
from spinid.model.rhs import motor_lag_filter, rotor_thrusts_from_speeds


@dataclass(frozen=True)
class MotorLagResult:
    """``tau_m`` [s] with standard error, the thrust scale and the fit RMS [N]."""

    motor_time_constant_s: float
    stderr_s: float
    thrust_scale: float
    rms_n: float
    uncertainty: str

    def as_dict(self) -> dict:
        """For JSON/TOML output."""
        return dict(self.__dict__)


def lag_per_segment(commands: np.ndarray, data, tau_s: float,
                    start: np.ndarray | None = None) -> np.ndarray:
    """Eq. (11) applied to ``commands`` (n, N) within each segment of ``data`` (NaN commands
    as zero), started at the segment's first row of ``start`` (default: the commands);
    segments shorter than two samples keep ``start``."""
    first = commands if start is None else start
    out = np.array(first, dtype=float, copy=True)
    for sl in segment_slices(data.segment, data.n):
        if sl.stop - sl.start < 2:
            continue
        dt = float(np.median(np.diff(data.t[sl])))
        x = np.nan_to_num(np.asarray(commands[sl], dtype=float))
        out[sl] = motor_lag_filter(x, x[0] if start is None else start[sl][0], tau_s, dt)
    return out


def minimise_time_constant(cost, bounds_s: tuple[float, float], xatol: float) -> float:
    """The time constant [s] minimising ``cost(log tau)``: a 25-point grid in ``log tau``
    over ``bounds_s``, refined by a bounded scalar search around the best grid point."""
    lo, hi = np.log(bounds_s)
    grid = np.linspace(lo, hi, 25)
    k = int(np.argmin([cost(g) for g in grid]))
    res = minimize_scalar(cost, bounds=(grid[max(k - 1, 0)], grid[min(k + 1, 24)]),
                          method="bounded", options={"xatol": xatol})
    return float(np.exp(res.x))


class MotorLagEstimator(Estimator):
    """Fit ``tau_m`` of eq. (11); ``k_t`` from the airframe unless given.

    Attributes (after fit): ``result_`` (:class:`MotorLagResult`), ``fit_``.
    """

    def __init__(self, airframe: Airframe, thrust_coefficient: float | None = None,
                 bounds_s: tuple[float, float] = (1e-3, 0.5), uncertainty: str = "hac"):
        super().__init__(airframe)
        kt = thrust_coefficient or airframe.thrust_coefficient_n_s2
        self.k_t = None if kt is None else float(kt)
        self.bounds_s, self.uncertainty = bounds_s, uncertainty

    def target(self, data) -> np.ndarray:
        """Measured rotor thrusts ``k_t varpi^2`` [N] (n, N)."""
        data = self._data(data)
        if self.k_t is None:
            raise IdentificationError(f"{self.airframe.source}: rotors.thrust_coefficient_n_s2 "
                                      "is unknown; tau_m needs f = k_t varpi^2")
        return rotor_thrusts_from_speeds(data.require("rotor_speed", "tau_m"), self.k_t)

    def _simulate(self, data, tau: float) -> np.ndarray:
        u = data.require("thrust_cmd", "tau_m from commanded vs measured rotor response")
        return lag_per_segment(u, data, tau, start=self.target(data))

    def predict(self, data) -> np.ndarray:
        """``s * lag(u)`` [N] with the fitted ``tau_m`` and scale."""
        self._check_fitted()
        data = self._data(data)
        return self.result_.thrust_scale * self._simulate(data, self.result_.motor_time_constant_s)

    def fit(self, data, mask: np.ndarray | None = None) -> MotorLagEstimator:
        """Fit on ``data``; ``mask`` selects the samples entering the error (the filter runs
        over every sample so that its state stays continuous)."""
        data = self._data(data)
        if data.rotor_speed is None and data.has_commands:
            raise IdentificationError(
                f"{data.source}: has motor commands but no rotor speeds, so the thrust "
                "response cannot be measured here; `spinid fit logs` identifies tau_m from "
                "the commands against the measured acceleration")
        f = self.target(data)
        ok = np.ones(data.n, bool) if mask is None else mask.copy()
        ok &= np.all(np.isfinite(f), 1)
        if ok.sum() < 20:
            raise IdentificationError(f"{data.source}: too few samples ({ok.sum()}) for tau_m")

        def cost(log_tau):
            y = self._simulate(data, float(np.exp(log_tau)))[ok]
            s = float(np.sum(y * f[ok]) / np.sum(y * y))
            return float(np.sum((f[ok] - s * y) ** 2))

        tau = minimise_time_constant(cost, self.bounds_s, 1e-5)
        y = self._simulate(data, tau)
        s = float(np.sum(y[ok] * f[ok]) / np.sum(y[ok] ** 2))
        h = 1e-4 * tau
        sens = s * (self._simulate(data, tau + h) - self._simulate(data, tau - h)) / (2 * h)
        resid = (f - s * y)[ok]
        # pool rotors: one column per (sample, rotor)
        X = np.column_stack([sens[ok].ravel(), y[ok].ravel()])
        seg = np.repeat(data.segment[ok], f.shape[1]) * 1000 + np.tile(np.arange(f.shape[1]),
                                                                      int(ok.sum()))
        order = np.argsort(seg, kind="stable")
        lin = fit_linear(X[order], resid.ravel()[order], segments=seg[order],
                         uncertainty=self.uncertainty)
        self.fit_ = lin
        self.result_ = MotorLagResult(tau, float(lin.stderr[0, 0]), s,
                                      float(np.sqrt(np.mean(resid**2))), lin.uncertainty)
        return self
