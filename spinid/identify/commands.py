"""Rotor thrusts from motor commands when the log has no rotor speeds (most PX4 logs).

The command of rotor ``i`` is the normalised ``actuator_motors`` control or the
``actuator_outputs`` pulse width normalised by the log's ``PWM_MAIN_MIN/MAX``
(:func:`spinid.model.thrust_curve.normalise_pwm`). Its static thrust follows PX4's thrust
curve ``f_max ((1 - a) u + a u^2)`` (:func:`spinid.model.thrust_curve.command_thrusts`) and
the rotor follows it with the first-order lag of eq. (11), ``tau_m``
(:func:`spinid.model.rhs.motor_lag_filter`):

* the curve factor ``a`` is PX4's ``THR_MDL_FAC`` when the log has it. PX4 applies it
  *after* ``actuator_motors`` (the control allocator publishes thrust set-points that the
  output driver linearises), so on ``actuator_motors`` thrust is linear in the logged
  command, and on pulse widths the curve is ``a = THR_MDL_FAC``. Without the parameter ``a``
  is identified (one more linear regressor);
* the scale ``f_max`` comes from the vertical force balance, eqs. (5)/(9) along ``z_B``:
  ``s_z = f_max / m sum_i lag(curve(u_i)) - (D/m)_zz v_Bz`` with ``s_z`` the IMU specific
  force (or ``e3 . R^T (p_ddot + g e3)`` without an IMU), the vertical drag a nuisance
  regressor when a velocity is logged;
* ``tau_m`` minimises the output error of that balance with a free offset (command vs
  measured acceleration variations; for each candidate the gains are solved in closed
  form), so the lag comes from the dynamics and the scale from the hover level. The ratio
  of the two gains checks the thrust curve (1 when it fits). A command logged at a low rate is
  held between its samples, so ``tau_m`` then includes about half the logging period.

Both sides of the balance pass through one zero-phase low-pass (cut-off 0.4 x the command's
logging rate, at most 10 Hz): the relation is linear, so it survives the common filter,
while the IMU's vibration noise, far above what the commands can explain, is removed.

The mass comes from the airframe (PX4 logs do not record it): ``f_max`` scales with it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spinid.errors import IdentificationError
from spinid.identify.base import Estimator, r_squared
from spinid.identify.data import FlightData
from spinid.identify.motor import lag_per_segment, minimise_time_constant
from spinid.identify.regression import fit_linear, lowpass
from spinid.model.airframe import Airframe
from spinid.model.dynamics import measured_specific_force
from spinid.model.thrust_curve import command_thrusts, normalise_pwm, thrust_curve

#: pre-filter cut-off of the force balance: this fraction of the command's logging rate ...
PREFILTER_FRACTION = 0.4
#: ... at most this [Hz]
PREFILTER_MAX_HZ = 10.0
#: PX4 output function number of motor 1 (PWM_MAIN_FUNCn = 101 .. 112 -> motor 1 .. 12)
PX4_MOTOR1_FUNCTION = 101


@dataclass(frozen=True)
class CommandThrustModel:
    """Motor command -> lagged rotor thrust of one vehicle (module docstring).

    Attributes
    ----------
    signal : ``"motor_cmd"`` (normalised) or ``"motor_pwm"`` (pulse widths).
    max_thrust_n, max_thrust_stderr_n : ``f_max`` per rotor [N] and its standard error.
    curve_factor : ``a`` of the thrust curve applied to the logged command.
    curve_factor_stderr : its standard error (``None`` when taken from the log).
    curve_source : where ``a`` comes from, in words.
    motor_time_constant_s, motor_time_constant_stderr_s : ``tau_m`` of eq. (11) [s].
    channels : output channel (1-based) of each rotor (PWM only).
    pwm_min_us, pwm_max_us : pulse-width range of each rotor's channel (PWM only).
    r2 : R^2 of the vertical force balance.
    command_rate_hz : native rate of the logged command (``None`` if unknown).
    dynamic_gain_ratio : see the attribute comment.
    """

    signal: str
    max_thrust_n: float
    max_thrust_stderr_n: float
    curve_factor: float
    curve_factor_stderr: float | None
    curve_source: str
    motor_time_constant_s: float
    motor_time_constant_stderr_s: float
    channels: tuple[int, ...] | None = None
    pwm_min_us: tuple[float, ...] | None = None
    pwm_max_us: tuple[float, ...] | None = None
    r2: float = float("nan")
    command_rate_hz: float | None = None
    #: gain of the commands on the acceleration's variations over the hover gain ``f_max``
    #: (1 when the curve fits; the lag fit's offset-free gain divided by the balance's)
    dynamic_gain_ratio: float = float("nan")

    def commands(self, data: FlightData) -> np.ndarray:
        """Normalised commands ``u`` (n, N) of the rotors."""
        return _commands(data, self.signal, self.channels, self.pwm_min_us, self.pwm_max_us)

    def static_thrusts(self, data: FlightData) -> np.ndarray:
        """Thrusts [N] the commands ask for, before the motor lag."""
        return command_thrusts(self.commands(data), self.curve_factor, self.max_thrust_n)

    def thrusts(self, data: FlightData) -> np.ndarray:
        """Rotor thrusts [N]: the static thrusts through the lag of eq. (11)."""
        return lag_per_segment(self.static_thrusts(data), data, self.motor_time_constant_s)

    def note(self) -> str:
        """One sentence for the fit notes."""
        what = ("normalised motor commands (motor_cmd_<i>_norm)" if self.signal == "motor_cmd"
                else f"PWM outputs (channels {list(self.channels)}, "
                     f"[{self.pwm_min_us[0]:g}, {self.pwm_max_us[0]:g}] us)")
        rate = (f" logged at {self.command_rate_hz:.3g} Hz" if self.command_rate_hz else "")
        return (f"input: no rotor speeds; thrust from {what}{rate}: f = f_max ((1 - a) u + "
                f"a u^2) through the lag of eq. (11); f_max = {self.max_thrust_n:.4g} ± "
                f"{self.max_thrust_stderr_n:.2g} N per rotor from the vertical force balance "
                f"(R^2 {self.r2:.3f} after the pre-filter, mass from the airframe); "
                f"a = {self.curve_factor:.3g} "
                f"({self.curve_source}); tau_m = {self.motor_time_constant_s * 1e3:.1f} ± "
                f"{self.motor_time_constant_stderr_s * 1e3:.2g} ms from command vs measured "
                "acceleration (includes the hold of the logged command); gain on the "
                f"variations / hover gain = {self.dynamic_gain_ratio:.3g}")

    def as_dict(self) -> dict:
        """For the params TOML ``[allocation.command]`` table (read by :meth:`from_dict`)."""
        out = {k: v for k, v in self.__dict__.items() if v is not None}
        for k in ("channels", "pwm_min_us", "pwm_max_us"):
            if k in out:
                out[k] = list(out[k])
        return out

    @classmethod
    def from_dict(cls, doc: dict) -> CommandThrustModel:
        """Inverse of :meth:`as_dict`."""
        doc = dict(doc)
        doc.setdefault("curve_factor_stderr", None)     # as_dict leaves out None values
        for k in ("channels", "pwm_min_us", "pwm_max_us"):
            if doc.get(k) is not None:
                doc[k] = tuple(doc[k])
        return cls(**doc)


def _commands(data: FlightData, signal: str, channels, pwm_min, pwm_max) -> np.ndarray:
    if signal == "motor_cmd":
        return data.require("motor_cmd", "the thrust from motor commands")
    pwm = data.motor_pwm
    if pwm is None:
        raise IdentificationError(f"{data.source}: lacks motor_pwm_<i>_us columns (needed for "
                                  "the thrust from PWM outputs)")
    if max(channels) > pwm.shape[1]:
        raise IdentificationError(f"{data.source}: motor channel {max(channels)} is not among "
                                  f"its {pwm.shape[1]} motor_pwm columns")
    return normalise_pwm(pwm[:, [c - 1 for c in channels]], pwm_min, pwm_max)


def pwm_mapping(parameters: dict, n_rotors: int, source: str
                ) -> tuple[tuple[int, ...], tuple[float, ...], tuple[float, ...], str]:
    """Output channel and pulse-width range of each rotor from PX4 parameters:
    ``PWM_MAIN_FUNCn = 100 + i`` puts motor ``i`` on channel ``n`` (else channel ``i``),
    range ``PWM_MAIN_MINn/MAXn`` (else ``PWM_MIN/MAX``). Raises when the range is unknown."""
    channels = []
    for i in range(1, n_rotors + 1):
        hits = [int(k[len("PWM_MAIN_FUNC"):]) for k, v in parameters.items()
                if k.startswith("PWM_MAIN_FUNC") and int(v) == PX4_MOTOR1_FUNCTION - 1 + i]
        channels.append(min(hits) if hits else i)
    how = ("channels from PWM_MAIN_FUNCn" if any(k.startswith("PWM_MAIN_FUNC")
                                                 for k in parameters) else
           "channel i = motor i (no PWM_MAIN_FUNCn parameters)")
    lo, hi = [], []
    for c in channels:
        a = parameters.get(f"PWM_MAIN_MIN{c}", parameters.get("PWM_MIN"))
        b = parameters.get(f"PWM_MAIN_MAX{c}", parameters.get("PWM_MAX"))
        if a is None or b is None or not b > a:
            raise IdentificationError(
                f"{source}: PWM outputs need each motor channel's range: the log has no "
                f"PWM_MAIN_MIN{c}/PWM_MAIN_MAX{c} (or PWM_MIN/PWM_MAX) parameters")
        lo.append(float(a))
        hi.append(float(b))
    return tuple(channels), tuple(lo), tuple(hi), how


def vertical_specific_force(data: FlightData) -> tuple[np.ndarray, str]:
    """``s_z`` [m/s^2] along ``z_B``: the IMU's, else ``e3 . R^T (p_ddot + g e3)``."""
    if data.specific_force is not None:
        return data.specific_force[:, 2], "IMU specific force"
    acc = data.require("acc_world", "the vertical force balance (or an IMU specific force)")
    return measured_specific_force(data.q, acc)[:, 2], \
        "specific force from the differentiated velocity"


class CommandThrustEstimator(Estimator):
    """Identify a :class:`CommandThrustModel` (module docstring).

    Parameters
    ----------
    airframe : Airframe
        Mass [kg] and rotor count.
    parameters : the log's parameters (``attrs["spinid"]["parameters"]`` of the table).
    uncertainty, seed : as :func:`~spinid.identify.regression.fit_linear`.
    bounds_s : search range of ``tau_m`` [s].
    command_rate_hz : native rate of the logged command (sets the pre-filter; ``None``:
        10 Hz assumed).

    Attributes (after fit): ``result_`` (:class:`CommandThrustModel`), ``fit_`` (the
    force-balance :class:`~spinid.identify.regression.LinearFit`).
    """

    def __init__(self, airframe: Airframe, parameters: dict | None = None,
                 uncertainty: str = "hac", seed: int = 0,
                 bounds_s: tuple[float, float] = (2e-3, 0.4),
                 command_rate_hz: float | None = None):
        super().__init__(airframe)
        self.mass_kg, self.parameters = float(airframe.mass_kg), dict(parameters or {})
        self.uncertainty, self.seed, self.bounds_s = uncertainty, seed, bounds_s
        self.command_rate_hz = command_rate_hz

    def _setup(self, data: FlightData, n_rotors: int):
        p = self.parameters
        fac = p.get("THR_MDL_FAC")
        if data.motor_cmd is not None:
            signal, channels, lo, hi = "motor_cmd", None, None, None
            if fac is not None:
                return signal, channels, lo, hi, 0.0, (
                    f"THR_MDL_FAC = {fac:g} from the log; PX4 applies it after "
                    "actuator_motors, so thrust is linear in the logged command")
        else:
            signal = "motor_pwm"
            channels, lo, hi, how = pwm_mapping(p, n_rotors, data.source)
            if fac is not None:
                return signal, channels, lo, hi, float(fac), f"THR_MDL_FAC from the log; {how}"
        return signal, channels, lo, hi, None, "identified (no THR_MDL_FAC in the log)"

    def commands(self, data) -> np.ndarray:
        """The normalised commands ``u`` (n, N) this estimator fits (before any curve)."""
        data = self._data(data)
        signal, channels, lo, hi, *_ = self._setup(data, self.airframe.n_rotors)
        return _commands(data, signal, channels, lo, hi)

    def _columns(self, data: FlightData, fac: float | None) -> tuple[np.ndarray, np.ndarray]:
        """The thrust-curve parts (summed over rotors) and the drag nuisance ``-v_B,z``."""
        u = self.commands(data)
        if fac is None:       # both curve terms as regressors: a identified
            parts = np.column_stack([np.clip(u, 0, None).sum(1), (np.clip(u, 0, None)**2).sum(1)])
        else:
            parts = thrust_curve(u, fac).sum(1)[:, None]
        return parts, -data.v_body[:, [2]] if data.has_velocity else np.zeros((data.n, 0))

    def target(self, data) -> np.ndarray:
        """Vertical specific force ``s_z`` [m/s^2] (n,) (:func:`vertical_specific_force`)."""
        return vertical_specific_force(self._data(data))[0]

    def predict(self, data) -> np.ndarray:
        """``s_z`` [m/s^2] (n,) of the fitted model: the lagged curve thrusts over the mass
        and the drag nuisance (the force balance, unfiltered)."""
        self._check_fitted()
        data = self._data(data)
        parts, nuisance = self._columns(data, self._setup(data, self.airframe.n_rotors)[4])
        X = np.column_stack([lag_per_segment(parts, data, self.result_.motor_time_constant_s)
                             / self.mass_kg, nuisance])
        return X @ self.fit_.coef[:, 0]

    def fit(self, data, mask: np.ndarray | None = None) -> CommandThrustEstimator:
        """Fit on the samples of ``data`` selected by ``mask`` (airborne ones)."""
        data = self._data(data)
        mask = np.ones(data.n, bool) if mask is None else mask
        signal, channels, lo, hi, fac, fac_source = self._setup(data, self.airframe.n_rotors)
        command_rate_hz = self.command_rate_hz
        s_z = self.target(data)
        parts, nuisance = self._columns(data, fac)
        ok = mask & np.isfinite(s_z) & np.all(np.isfinite(parts), 1) \
            & np.all(np.isfinite(nuisance), 1)
        if ok.sum() < 50:
            raise IdentificationError(f"{data.source}: too few usable airborne samples "
                                      f"({int(ok.sum())}) for the thrust from motor commands")
        sub = data.subset(ok)
        seg = sub.segment
        # both sides through one zero-phase low-pass (IMU vibration off, relation kept)
        cutoff = min(PREFILTER_FRACTION * (command_rate_hz or 10.0), PREFILTER_MAX_HZ)
        y = lowpass(s_z[ok], sub, cutoff)

        def design(tau: float) -> np.ndarray:
            return lowpass(np.column_stack([lag_per_segment(parts, data, tau) / self.mass_kg,
                                            nuisance])[ok], sub, cutoff)

        ones = np.ones((y.size, 1))

        def cost(log_tau: float) -> float:
            # the lag from the dynamics alone: a free offset takes the hover level out
            X = np.column_stack([design(float(np.exp(log_tau))), ones])
            coef = np.linalg.lstsq(X, y, rcond=None)[0]
            return float(np.sum((y - X @ coef) ** 2))

        tau = minimise_time_constant(cost, self.bounds_s, 1e-4)
        X = design(tau)
        fit = fit_linear(X, y, segments=seg, uncertainty=self.uncertainty,
                         seed=self.seed)
        coef, cov = fit.coef[:, 0], fit.cov[0]
        n_curve = parts.shape[1]
        if n_curve == 2:
            fmax = float(coef[0] + coef[1])
            fmax_se = float(np.sqrt(max(cov[0, 0] + cov[1, 1] + 2 * cov[0, 1], 0.0)))
            a = float(coef[1] / fmax) if fmax != 0 else float("nan")
            grad = np.array([-coef[1], coef[0]]) / fmax**2      # d a / d (c0, c1)
            a_se = float(np.sqrt(max(grad @ cov[:2, :2] @ grad, 0.0)))
        else:
            fmax, fmax_se, a, a_se = float(coef[0]), float(np.sqrt(cov[0, 0])), fac, None
        if not fmax > 0:
            raise IdentificationError(f"{data.source}: the motor commands do not explain the "
                                      f"vertical force (f_max = {fmax:.3g} N is not positive)")
        # the dynamic fit (free offset): its gain checks the curve, its Gauss-Newton column
        # d prediction / d tau gives the standard error of tau_m
        dyn = fit_linear(np.column_stack([X, ones]), y, segments=seg,
                         uncertainty=self.uncertainty, seed=self.seed)
        dcoef = dyn.coef[:n_curve, 0]
        h = 1e-3 * tau
        sens = (design(tau + h) - design(tau - h))[:, :n_curve] @ dcoef / (2 * h)
        lin = fit_linear(np.column_stack([X, ones, sens]), y, segments=seg,
                         uncertainty=self.uncertainty, seed=self.seed)
        gain = float(dcoef.sum() / coef[:n_curve].sum())
        r2 = r_squared(y, y - fit.residual[:, 0])
        self.fit_ = fit
        self.result_ = CommandThrustModel(
            signal=signal, max_thrust_n=fmax, max_thrust_stderr_n=fmax_se,
            curve_factor=float(a), curve_factor_stderr=a_se, curve_source=fac_source,
            motor_time_constant_s=tau, motor_time_constant_stderr_s=float(lin.stderr[-1, 0]),
            channels=channels, pwm_min_us=lo, pwm_max_us=hi, r2=r2,
            command_rate_hz=command_rate_hz, dynamic_gain_ratio=gain)
        return self
