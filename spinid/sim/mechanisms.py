"""The mechanism registry: every imperfection of the truth world as one small object.

A *mechanism* is one physical imperfection that separates the real vehicle from the
simulator's benign defaults (an estimator latency, an unmodelled drag, a product of inertia,
...). Each is one subclass of :class:`Mechanism` registered in :data:`REGISTRY` by
:func:`register`; it states

* ``name`` (the profile key), ``unit`` and a one-line ``label``;
* ``default``: the value that leaves the simulator untouched;
* ``bounds``: the physical range, enforced when a profile is built, loaded or ``--fix``-ed
  and spanned by the screen (:mod:`spinid.design.screen`); ``prior`` (mean, standard
  deviation) and ``source``: where bounds and prior come from (a datasheet, a measurement
  a user can make, the paper), never from the measured table the calibration fits;
* ``quantum``: the grid values are rounded to (calibration, emulator design, screen);
* ``side``: ``truth`` (the plant), ``controller`` (the flight controller's settings) or
  ``estimator`` (what the controller is told; the physics stays the truth's);
* ``stream``: the name of its own random stream (:func:`spinid.sim.noise.named_stream`),
  ``None`` when it draws nothing;
* ``omega_scaling``: how its effect scales with the spin rate ``Omega_z`` (the docstring
  says why; a test checks it).

and three methods: :meth:`Mechanism.validate` (a value in bounds, else a one-line error),
:meth:`Mechanism.describe` (value with unit) and :meth:`Mechanism.apply` (a
:class:`~spinid.sim.runner.ScenarioSpec` with the imperfection). Estimator-side mechanisms
act through the loop's one hook: :meth:`Mechanism.apply` appends ``(mechanism, value)`` to
``ScenarioSpec.estimator_errors`` and the runner calls :meth:`Mechanism.odometry_hook` once
per run, then the returned function once per NMPC tick on the controller's state.

Adding a mechanism = one subclass, decorated with :func:`register`, and its test. The
profile (:class:`spinid.sim.uncertainty.UncertaintyProfile`) is a mapping over the registry;
its TOML, ``describe``, the calibration's search space and the screen are built from it.

API for the calibration and the screen
--------------------------------------
``REGISTRY[name]`` / :func:`mechanisms` (registration order) give the objects; each has
``bounds`` (physical; the profile refuses values outside), ``prior`` ``(mean, sd)``,
``quantum`` (grid), ``source``, ``default``, ``side``, ``stream``,
``omega_scaling``, ``flag``; ``searched`` (in the default calibration search) and
``calibration_fixed`` (the value the calibration holds when not searched, or
:data:`NOT_FIXED`), collected by :func:`searched` and :func:`calibration_fixed`
(``spinid.design.calibration.SEARCH = tuple(Parameter.of(m) for m in searched())``,
``FIXED = calibration_fixed()``). ``m.validate(value, where)`` returns the checked value or
raises a one-line error. A profile is ``UncertaintyProfile(**{name: value}, yaw_law=...,
name=..., provenance=...)``; ``profile[name]`` reads a value (its default when unset),
``profile.settings`` the ``(name, value)`` pairs set, ``profile.values`` what its TOML
holds; ``UncertaintyProfile(settings=p.settings, **changes)`` is ``p`` with changes.
:func:`spinid.sim.uncertainty.apply_uncertainty` turns a profile into a
:class:`~spinid.sim.runner.ScenarioSpec`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from spinid.errors import SpinidError
from spinid.model import state as S
from spinid.model.rotations import quat_multiply

if TYPE_CHECKING:
    from spinid.sim.runner import ScenarioSpec

#: the sides a mechanism can act on
SIDES = ("truth", "controller", "estimator")
#: marker of a mechanism the calibration does not hold fixed
NOT_FIXED = object()
#: mechanisms by name, in registration order
REGISTRY: dict[str, Mechanism] = {}


class Mechanism:
    """One imperfection (module docstring). Subclasses set the class attributes and
    override :meth:`apply` (and, estimator-side, :meth:`odometry_hook`)."""

    name: ClassVar[str]
    unit: ClassVar[str] = ""
    label: ClassVar[str]
    default: ClassVar[object] = 0.0
    bounds: ClassVar[tuple[float, float]]
    prior: ClassVar[tuple[float, float]]
    quantum: ClassVar[float]
    source: ClassVar[str]
    side: ClassVar[str] = "truth"
    stream: ClassVar[str | None] = None
    omega_scaling: ClassVar[str] = "none"
    #: always written to a profile file (the original three-number profile)
    required: ClassVar[bool] = False
    #: ``None`` is a valid value (meaning stated in the docstring)
    optional: ClassVar[bool] = False
    #: the value is a flag (true/false), not a number
    flag: ClassVar[bool] = False
    #: shown as ``value * display_scale`` ``display_unit`` by :meth:`describe`
    display_scale: ClassVar[float] = 1.0
    display_unit: ClassVar[str | None] = None
    searched: ClassVar[bool] = False
    calibration_fixed: ClassVar[object] = NOT_FIXED

    def __eq__(self, other) -> bool:
        return type(self) is type(other)

    def __hash__(self) -> int:
        return hash((type(self).__module__, type(self).__qualname__))

    def __repr__(self) -> str:
        return f"<mechanism {self.name}>"

    def validate(self, value, where: str = "uncertainty profile"):
        """``value`` checked (a finite number within :attr:`bounds`, a flag, or ``None`` when
        :attr:`optional`); a one-line :class:`~spinid.errors.SpinidError` otherwise."""
        if self.flag:
            if not isinstance(value, bool):
                raise SpinidError(f"{where}: {self.name} must be true or false (got {value!r})")
            return value
        if value is None and self.optional:
            return None
        if isinstance(value, bool) or not (isinstance(value, int | float)
                                           and math.isfinite(value)):
            raise SpinidError(f"{where}: {self.name} must be a finite number (got {value!r})")
        lo, hi = self.bounds
        if not lo <= value <= hi:
            raise SpinidError(f"{where}: {self.name} = {value:g} {self.unit} is outside its "
                              f"physical bounds [{lo:g}, {hi:g}] {self.unit} ({self.source})")
        return float(value)

    def describe(self, value) -> str:
        """``label value unit`` (display units)."""
        if self.flag:
            return f"{self.label} {'yes' if value else 'no'}"
        if value is None:
            return f"{self.label} as the position"
        unit = self.unit if self.display_unit is None else self.display_unit
        return f"{self.label} {value * self.display_scale:.4g}{' ' + unit if unit else ''}"

    def apply(self, spec: ScenarioSpec, value) -> ScenarioSpec:
        """``spec`` with this imperfection at ``value`` (never called with :attr:`default`
        unless :attr:`required`)."""
        raise NotImplementedError

    def odometry_hook(self, value, spec: ScenarioSpec, n_k: int, dt_s: float,
                      rng: np.random.Generator | None
                      ) -> Callable[[int, np.ndarray, np.ndarray], None]:
        """Estimator side: a function ``hook(k, x_c, truth)`` the runner calls at NMPC tick
        ``k`` to corrupt the controller's state ``x_c`` (``[p, q, v, omega, f]``, in place)
        given the delayed truth ``truth``; ``rng`` is the mechanism's own stream."""
        raise NotImplementedError


def snap_to_grid(value: float, quantum: float, lower: float, upper: float) -> float:
    """``value`` rounded to a multiple of ``quantum`` (to 12 decimals, so grid values print
    and hash alike), then clipped to ``[lower, upper]``: always inside the bounds, even where
    a bound is not itself on the grid (the extrinsic tilt's +-0.0087 rad, grid 0.0005)."""
    return min(max(round(round(float(value) / quantum) * quantum, 12), lower), upper)


def register(cls: type[Mechanism]) -> type[Mechanism]:
    """Class decorator: add one instance of ``cls`` to :data:`REGISTRY` (checked)."""
    m = cls()
    if m.side not in SIDES:
        raise ValueError(f"mechanism {m.name}: side must be one of {SIDES}")
    if not m.flag:
        lo, hi = m.bounds
        mean, sd = m.prior
        if not (lo < hi and lo <= mean <= hi and sd > 0 and m.quantum > 0):
            raise ValueError(f"mechanism {m.name}: needs lower < upper, prior mean within the "
                             "bounds and positive prior sd and quantum")
        if m.default is not None:
            m.validate(m.default, f"mechanism {m.name} default")
    REGISTRY[m.name] = m
    return cls


def unregister(name: str) -> None:
    """Remove a mechanism (tests that register their own)."""
    REGISTRY.pop(name, None)


def mechanisms() -> Iterator[Mechanism]:
    """The registered mechanisms, in registration order."""
    return iter(tuple(REGISTRY.values()))


def searched() -> tuple[Mechanism, ...]:
    """The mechanisms of the default calibration search."""
    return tuple(m for m in mechanisms() if m.searched)


def calibration_fixed() -> dict[str, object]:
    """The values the calibration holds fixed by default."""
    return {m.name: m.calibration_fixed for m in mechanisms()
            if m.calibration_fixed is not NOT_FIXED}


def lookup(name: str, where: str) -> Mechanism:
    """``REGISTRY[name]``, or a one-line error listing the known names."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise SpinidError(f"{where}: unknown mechanism {name!r} (known: "
                          f"{', '.join(REGISTRY)})") from None


# --------------------------------------------------------------------------- the mechanisms
# The runner never imports this module: it calls the hooks it is handed.


@register
class EstimatorLatency(Mechanism):
    """LiDAR-inertial estimator latency: the odometry the NMPC sees is the truth delayed by
    this much (FAST-LIO / FAST-LIVO2 publish one scan-processing step, 10-50 ms, behind).
    While the body spins the estimated yaw lags by ``Omega_z * latency``, so the NMPC's
    body-frame plan is rotated by that angle: the effect grows with ``Omega_z``. A multiple
    of the inner-loop period (2 ms; the runner checks the grid)."""

    name, unit, label = "estimator_latency_s", "s", "estimator latency"
    default = 0.004
    bounds, prior, quantum = (0.0, 0.050), (0.015, 0.010), 0.002
    source = ("LiDAR-inertial scan processing: 10-50 ms behind (FAST-LIVO2 on an onboard "
              "computer), position and velocity only")
    side, omega_scaling, required, searched = "estimator", "Omega", True, True
    display_scale, display_unit = 1e3, "ms"

    def apply(self, spec, value):
        return dataclasses.replace(spec, sensors=dataclasses.replace(spec.sensors,
                                                                     odom_latency_s=value))


@register
class Turbulence(Mechanism):
    """Wind turbulence intensity: first-order Gauss-Markov wind per world axis (standard
    deviation ``value``, correlation time :data:`TURBULENCE_TIME_S`, a Dryden-like 2.5 m
    scale passed at 5 m/s), acting through the drag on the air-relative velocity (eq. 5).
    Same at every spin rate; a weakly damped (slow) spinner turns its yaw-torque noise into
    a larger ``sigma(Omega_z)``."""

    name, unit, label = "turbulence_mps", "m/s", "turbulence"
    bounds, prior, quantum = (0.0, 1.5), (0.1, 0.2), 0.05
    source = ("indoor arena with rotor-downwash recirculation: 0.1-0.5 m/s RMS, outdoor "
              "low-altitude light air up to 1.5 m/s")
    required, calibration_fixed = True, 0.0

    def apply(self, spec, value):
        from spinid.sim.disturbances import Gust

        return dataclasses.replace(spec, disturbances=spec.disturbances + (
            Gust(start_s=0.0, duration_s=1.0, peak_mps=(0.0, 0.0, 0.0), turbulence_mps=value,
                 turbulence_time_s=TURBULENCE_TIME_S),))

    def describe(self, value) -> str:
        return f"turbulence {value:g} m/s (tau {TURBULENCE_TIME_S:g} s)"


#: correlation time of the turbulence [s] (fixed, not calibrated)
TURBULENCE_TIME_S = 0.5


@register
class DragRatio(Mechanism):
    """Unmodelled translational aerodynamics: the truth's ``D/m`` (eq. 5) is ``value`` times
    the identified one the NMPC uses (rotor-wake interaction, blade flapping, quadratic
    parasitic drag the linear fit lacks). INDI corrects moments only, so the extra force goes
    into the position error roughly in proportion to the speed; the same at every alpha and
    spin rate."""

    name, unit, label = "drag_ratio", "", "truth drag"
    default = 1.0
    bounds, prior, quantum = (0.5, 4.0), (2.0, 1.0), 0.05
    source = ("unmodelled translational aerodynamics: the identified drag leaves 2.71 m/s^2 "
              "RMS of acceleration unexplained (paper Table III)")
    required, searched = True, True

    def apply(self, spec, value):
        truth = spec.airframe
        drag = value * truth.aero.drag_or_zero()
        return dataclasses.replace(spec, airframe=truth.with_aero(
            dataclasses.replace(truth.aero, drag_over_mass=drag)))

    def describe(self, value) -> str:
        return f"truth drag {value:g} x the controller's"


@register
class AttitudeLatency(Mechanism):
    """IMU-propagated attitude: a LiDAR-inertial EKF propagates attitude and body rate with
    the gyro at IMU rate, so only position and velocity carry the scan-processing delay.
    ``None`` delays the attitude as much as the position. The yaw lag ``Omega_z * latency``
    grows with the spin."""

    name, unit, label = "attitude_latency_s", "s", "attitude latency"
    default, optional = None, True
    bounds, prior, quantum = (0.0, 0.020), (0.004, 0.004), 0.002
    source = ("EKF attitude propagated with the gyro at IMU rate: one IMU sample, 2-5 ms; "
              "20 ms for an attitude published at 50 Hz")
    side, omega_scaling, calibration_fixed = "estimator", "Omega", 0.004
    display_scale, display_unit = 1e3, "ms"

    def apply(self, spec, value):
        return dataclasses.replace(spec, attitude_latency_s=value)


@register
class RotorThrustNoise(Mechanism):
    """Unsteady rotor thrust: relative standard deviation of each rotor's delivered thrust
    and drag torque at a given speed (wake recirculation, blade flapping, inflow
    turbulence), Gauss-Markov with correlation time 0.2 s. INDI corrects its roll/pitch
    moments (``Delta f``); its ``kappa_tau`` torques jitter the uncontrolled spin. Same at
    every spin rate."""

    name, unit, label = "rotor_thrust_noise", "", "rotor thrust fluctuation"
    bounds, prior, quantum = (0.0, 0.20), (0.05, 0.05), 0.01
    source = "unsteady rotor thrust in recirculating indoor air, a few to 10 % of thrust"
    stream, searched = "rotor_thrust", True
    display_scale, display_unit = 100.0, "%"

    def apply(self, spec, value):
        return dataclasses.replace(spec, rotor_thrust_noise=value)


class _ProductOfInertia(Mechanism):
    """Truth product of inertia ``J_ab`` (tensor element), unknown to the controller whose
    model stays diagonal: at spin ``Omega_z`` the gyroscopic term ``omega x J omega`` of
    eq. (7) carries a roll/pitch moment ``~ J_xz Omega_z^2`` rotating with the body, which
    INDI must cancel: the effect grows with the square of the spin. The tensor must stay
    positive definite."""

    unit = "kg m^2"
    bounds, prior, quantum = (-1.0e-3, 1.0e-3), (0.0, 3.0e-4), 5.0e-5
    source = "a payload (265 g LiDAR) centimetres off the body axes: J_ab = -sum m a b"
    omega_scaling = "Omega^2"
    index: ClassVar[tuple[int, int]]

    def apply(self, spec, value):
        J = np.array(spec.airframe.inertia_kg_m2, dtype=float)
        i, j = self.index
        J[i, j] = J[j, i] = value
        if np.min(np.linalg.eigvalsh(J)) <= 0:
            raise SpinidError(f"uncertainty profile: {self.name} = {value:g} kg m^2 makes the "
                              "inertia tensor indefinite")
        return dataclasses.replace(spec, airframe=dataclasses.replace(spec.airframe,
                                                                      inertia_kg_m2=J))


@register
class InertiaXY(_ProductOfInertia):
    __doc__ = _ProductOfInertia.__doc__
    name, label, index = "inertia_xy_kg_m2", "truth J_xy", (0, 1)


@register
class InertiaXZ(_ProductOfInertia):
    __doc__ = _ProductOfInertia.__doc__
    name, label, index = "inertia_xz_kg_m2", "truth J_xz", (0, 2)
    prior, searched = (-5.0e-4, 3.0e-4), True
    source = "LiDAR (265 g, 3 cm forward, 6 cm up) off the body axes: J_xz = -m x z"


@register
class InertiaYZ(_ProductOfInertia):
    __doc__ = _ProductOfInertia.__doc__
    name, label, index = "inertia_yz_kg_m2", "truth J_yz", (1, 2)


class _LeverArm(Mechanism):
    """Where the estimator's IMU sits relative to the centre of mass [m, body FLU]; unless
    ``lever_arm_compensated`` the odometry reports that point, which circles the centre at
    the spin rate with its velocity off by ``Omega_z |r_xy|``: the effect grows with
    ``Omega_z``."""

    unit = "m"
    bounds, prior, quantum = (-0.08, 0.08), (0.0, 0.03), 0.005
    source = ("the estimator's IMU inside the forward-mounted LiDAR, centimetres from the "
              "centre of mass; measurable with a ruler")
    side, omega_scaling = "estimator", "Omega"
    display_scale, display_unit = 100.0, "cm"
    axis: ClassVar[int]

    def apply(self, spec, value):
        arm = list(spec.imu_lever_arm_m)
        arm[self.axis] = value
        return dataclasses.replace(spec, imu_lever_arm_m=tuple(arm))


@register
class LeverArmX(_LeverArm):
    __doc__ = _LeverArm.__doc__
    name, label, axis = "imu_lever_arm_x_m", "IMU lever arm x", 0
    prior, searched = (0.03, 0.03), True


@register
class LeverArmY(_LeverArm):
    __doc__ = _LeverArm.__doc__
    name, label, axis = "imu_lever_arm_y_m", "IMU lever arm y", 1


@register
class LeverArmZ(_LeverArm):
    __doc__ = _LeverArm.__doc__
    name, label, axis = "imu_lever_arm_z_m", "IMU lever arm z", 2


@register
class LeverArmCompensated(Mechanism):
    """Whether the estimator transforms its estimate to the centre of mass (``True``: the
    lever arm has no effect)."""

    name, label, flag, default = "lever_arm_compensated", "lever arm compensated", True, True
    source = "estimator configuration (FAST-LIO's extrinsic_T with the IMU-to-body transform)"
    side, calibration_fixed = "estimator", False

    def apply(self, spec, value):
        return dataclasses.replace(spec, lever_arm_compensated=value)


@register
class CommandDelay(Mechanism):
    """NMPC -> flight-controller link: transport delay of the thrust command and the state
    it was computed from (serial / DDS bridge), on the inner-loop grid (2 ms): a delay off
    the NMPC period (10 ms) reaches the flight controller within an NMPC period. The yaw
    turns by ``Omega_z x delay`` before the command acts: the effect grows with
    ``Omega_z``."""

    name, unit, label = "command_delay_s", "s", "command delay"
    bounds, prior, quantum = (0.0, 0.020), (0.0, 0.010), 0.002
    source = "companion computer -> flight controller link (serial/DDS): 0-20 ms"
    side, omega_scaling, searched = "controller", "Omega", True
    display_scale, display_unit = 1e3, "ms"

    def apply(self, spec, value):
        return dataclasses.replace(spec, command_delay_s=value)


# ------------------------------------------------------------- candidates of issue 21 item 2
# Registered with physical bounds so the screen (spinid.design.screen) can decide which of
# them matter; none is in the default calibration search.


@register
class IndiCutoff(Mechanism):
    """INDI acceleration filtering at the spin frequency: the flight controller's matched
    Butterworth low-pass of gyro and rotor-speed thrust (:mod:`spinid.sim.indi`) at
    ``value`` Hz instead of the simulator's 40 Hz. Its phase lag at the spin frequency
    ``Omega_z / 2 pi`` (1-2 Hz) grows about linearly with ``Omega_z`` well below the cutoff,
    so the INDI's cancellation of the spin-rotating moments degrades with the spin."""

    name, unit, label = "indi_cutoff_hz", "Hz", "INDI filter cutoff"
    default = 40.0
    bounds, prior, quantum = (10.0, 80.0), (40.0, 15.0), 1.0
    source = ("flight-controller gyro / D-term low-pass settings: PX4 IMU_GYRO_CUTOFF 40 Hz "
              "default, 10-30 Hz on vibrating airframes, up to 80 Hz with notch filters")
    side, omega_scaling = "controller", "Omega"

    def apply(self, spec, value):
        return dataclasses.replace(spec, indi=dataclasses.replace(spec.indi, cutoff_hz=value))


class _EstimatorHook(Mechanism):
    """Base of the mechanisms that act through the runner's estimator hook."""

    side = "estimator"

    def apply(self, spec, value):
        return dataclasses.replace(spec, estimator_errors=(*spec.estimator_errors,
                                                           (self, value)))


@register
class SpinRateScaleError(_EstimatorHook):
    """The NMPC predicts with a mis-estimated spin rate: the odometry's body yaw rate is
    ``(1 + value)`` times the truth's (gyro scale-factor error, or an EKF bias in the rate it
    publishes). The rate error ``value * Omega_z`` grows linearly with ``Omega_z``; roll,
    pitch, position and velocity are untouched."""

    name, unit, label = "spin_rate_scale_error", "", "spin-rate scale error"
    bounds, prior, quantum = (-0.03, 0.03), (0.0, 0.01), 0.001
    source = ("MEMS gyro sensitivity tolerance +-1-2 % (e.g. Bosch BMI088 datasheet, "
              "+-1 % typical) plus temperature drift")
    omega_scaling = "Omega"
    display_scale, display_unit = 100.0, "%"

    def odometry_hook(self, value, spec, n_k, dt_s, rng):
        def hook(k, x_c, truth):
            x_c[S.YAW_RATE] += value * truth[S.YAW_RATE]
        return hook


def _body_rotation_hook(angle, axis: int):
    """A hook rotating the estimated attitude by ``angle(truth)`` [rad] about body ``axis``
    (``q <- q (x) rot(axis, angle)``)."""
    def hook(k, x_c, truth):
        half = 0.5 * angle(truth)
        dq = np.zeros(4)
        dq[0], dq[1 + axis] = math.cos(half), math.sin(half)
        x_c[S.Q] = quat_multiply(x_c[S.Q], dq)
    return hook


@register
class LidarImuTimeOffset(_EstimatorHook):
    """Once-per-revolution estimator error from a LiDAR-IMU time offset ``dt``: each scan is
    registered against the IMU attitude ``dt`` away, so the published attitude is off by the
    yaw the body turns meanwhile, ``Omega_z dt`` about body z: the error grows linearly with
    ``Omega_z`` (and the NMPC's roll/pitch plan is rotated by it)."""

    name, unit, label = "lidar_imu_time_offset_s", "s", "LiDAR-IMU time offset"
    bounds, prior, quantum = (-0.005, 0.005), (0.0, 0.002), 0.0005
    source = ("LiDAR-IMU clock synchronisation: < 0.1 ms with PTP / GPS-PPS, 1-5 ms with "
              "software timestamps over USB or Ethernet")
    omega_scaling = "Omega"
    display_scale, display_unit = 1e3, "ms"

    def odometry_hook(self, value, spec, n_k, dt_s, rng):
        return _body_rotation_hook(lambda truth: value * truth[S.YAW_RATE], axis=2)


@register
class LidarExtrinsicTilt(_EstimatorHook):
    """Once-per-revolution estimator error from a LiDAR-IMU extrinsic rotation error: the
    published attitude is tilted by ``value`` about body x. Fixed in the body, the error
    sweeps the world once per revolution, so the NMPC's tilt correction makes a rotating
    acceleration ``g value`` whose position response, ``~ g value / Omega_z^2``, falls with
    the square of the spin (a slow spinner suffers most)."""

    name, unit, label = "lidar_extrinsic_tilt_rad", "rad", "LiDAR-IMU extrinsic tilt"
    bounds, prior, quantum = (-0.0087, 0.0087), (0.0, 0.003), 0.0005
    source = ("LiDAR-IMU extrinsic calibration (hand-eye or FAST-LIO online refinement): "
              "0.1-0.5 deg rotation error")
    omega_scaling = "1/Omega^2"
    display_scale, display_unit = 180.0 / math.pi, "deg"

    def odometry_hook(self, value, spec, n_k, dt_s, rng):
        return _body_rotation_hook(lambda truth: value, axis=0)


class _SpinScaledPositionNoise(_EstimatorHook):
    """Base: a Gauss-Markov position error of the odometry (per world axis, unit process
    ``e_k = phi_k e_{k-1} + sqrt(1 - phi_k^2) w_k``) whose standard deviation
    :meth:`sigma_m` and correlation time :meth:`tau_s` follow the spin rate."""

    unit = "m"

    def sigma_m(self, value: float, omega: float) -> float:
        raise NotImplementedError

    def tau_s(self, omega: float) -> float:
        raise NotImplementedError

    def odometry_hook(self, value, spec, n_k, dt_s, rng):
        drive = rng.normal(size=(n_k, 3))
        e = rng.normal(size=3)

        def hook(k, x_c, truth):
            nonlocal e
            omega = abs(float(truth[S.YAW_RATE]))
            phi = math.exp(-dt_s / self.tau_s(omega))
            e = phi * e + math.sqrt(1.0 - phi * phi) * drive[k]
            x_c[S.P] += self.sigma_m(value, omega) * e
        return hook


#: the spin rate below which a LiDAR sweep is treated as stalled [rad/s] (bounds the
#: stale-coverage error of a vehicle that stops spinning)
MIN_SWEEP_RATE_RADPS = 1.0
#: the LiDAR's scan period [s] (10 Hz, a Livox Mid-360's default)
SCAN_PERIOD_S = 0.1


@register
class StaleCoverage(_SpinScaledPositionNoise):
    """Perception-coupled odometry error at slow spin: the swept LiDAR revisits a direction
    once per revolution ``T_s = 2 pi / Omega_z``; between revisits the registration is
    constrained by stale geometry and drifts. Position error of standard deviation
    ``value * T_s`` per axis, correlated over ``T_s``: it falls as ``1 / Omega_z``."""

    name, label = "stale_coverage_m_per_s", "stale-coverage odometry error"
    unit = "m/s"
    bounds, prior, quantum = (0.0, 0.02), (0.005, 0.005), 0.001
    source = ("LiDAR-inertial odometry drift in weakly constrained views: 0.5-2 cm per second "
              "without a fresh view (FAST-LIO degenerate-corridor drift, ~1 % of distance)")
    stream, omega_scaling = "stale_coverage", "1/Omega"
    display_scale, display_unit = 100.0, "cm per s of refresh"

    def sigma_m(self, value, omega):
        return value * self.tau_s(omega)

    def tau_s(self, omega):
        return 2.0 * math.pi / max(omega, MIN_SWEEP_RATE_RADPS)


@register
class MotionDistortion(_SpinScaledPositionNoise):
    """Perception-coupled odometry error at fast spin: during one scan
    (:data:`SCAN_PERIOD_S`) the body turns ``Omega_z T_scan`` (1.1 rad at 11 rad/s); the
    residual of the IMU de-skewing leaves a registration error proportional to it. Position
    error of standard deviation ``value * Omega_z`` per axis, correlated over one scan: it
    grows linearly with ``Omega_z``."""

    name, label = "motion_distortion_m_per_radps", "motion-distortion odometry error"
    unit = "m s/rad"
    bounds, prior, quantum = (0.0, 0.003), (0.0005, 0.0005), 0.0001
    source = ("a 1 % de-skew residual of the scan's rotation Omega T_scan at 3 m indoor "
              "feature range: 3 mm per rad/s")
    stream, omega_scaling = "motion_distortion", "Omega"
    display_scale, display_unit = 1e3, "mm per rad/s"

    def sigma_m(self, value, omega):
        return value * omega

    def tau_s(self, omega):
        return SCAN_PERIOD_S


class _RotorTerm(Mechanism):
    """Base: a rotor-level aerodynamic term (:mod:`spinid.model.rotor_aero`) the truth flies
    with each rotor's own air velocity ``v_B + omega x r_i``, unknown to the controller: the
    per-rotor force (``term``) and its moment about the centre of mass (``term_m``, the same
    coefficient: one force acting at the hub), added to any the truth already flies."""

    term: ClassVar[str]

    def apply(self, spec, value):
        terms = dict(spec.truth_rotor_aero)
        for key in (self.term, f"{self.term}_m"):
            terms[key] = terms.get(key, 0.0) + value
        return dataclasses.replace(spec, truth_rotor_aero=tuple(terms.items()))


@register
class RotorDrag(_RotorTerm):
    """Rotor drag (induced drag, blade flapping) ``-k_d varpi_i v_i,perp`` per rotor on its
    own in-plane air velocity ``v_B + omega x r_i`` (Faessler et al. 2018), on top of the
    lumped drag: the spin adds a tangential ``Omega_z |r_i|`` (1.4-2.2 m/s at 11 rad/s) at
    every hub, so with unequal rotor speeds a net force rotating with the body and a yaw
    damping moment, both growing linearly with ``Omega_z``."""

    name, label, term = "rotor_drag_k_d", "truth rotor drag k_d", "k_d"
    unit = "N s^2/(m rad)"
    bounds, prior, quantum = (0.0, 8.0e-5), (2.0e-5, 2.0e-5), 5.0e-6
    source = ("all of prototype II's identified lumped drag (D = 0.35 N s/m) as rotor drag "
              "at the hover rotor speed 1566 rad/s: k_d = D / (3 varpi_h) = 7.4e-5")
    omega_scaling = "Omega"


@register
class TranslationalLift(_RotorTerm):
    """Advancing / retreating rotors while translating: each rotor's thrust rises by
    ``k_h |v_i,perp|^2`` on its own in-plane air velocity ``v_B + omega x r_i``; the cross
    term ``2 k_h v_B . (omega x r_i)`` gives the advancing rotor more thrust than the
    retreating one, a roll/pitch moment rotating with the body and growing linearly with
    ``Omega_z`` (and the speed) that INDI must cancel."""

    name, label, term = "rotor_translational_lift_k_h", "truth translational lift k_h", "k_h"
    unit = "N s^2/m^2"
    bounds, prior, quantum = (0.0, 1.0e-3), (3.0e-4, 3.0e-4), 5.0e-5
    source = ("blade-element thrust C_T (1 + 3/2 mu^2): k_h = 1.5 T_h / (varpi_h R)^2 = "
              "5.5e-4 N s^2/m^2 for 3.7 N at 1566 rad/s and a 6.4 cm blade (Leishman, "
              "Principles of Helicopter Aerodynamics, ch. 3)")
    omega_scaling = "Omega"


@register
class MotorSpinDownRatio(Mechanism):
    """Motor spin-up != spin-down: the truth rotors' time constant of eq. (11) for a falling
    command is ``value`` times the identified one (an ESC without active braking lets the
    rotor coast down; the controller assumes a symmetric lag). A passively spinning
    tricopter's INDI modulates every rotor once per revolution; the asymmetric lag
    rectifies that modulation into a thrust deficit and a phase error that grow with the
    modulation frequency ``Omega_z``."""

    name, unit, label = "motor_spin_down_ratio", "", "motor spin-down / spin-up time"
    default = 1.0
    bounds, prior, quantum = (1.0, 3.0), (1.5, 0.5), 0.1
    source = ("ESC braking: 1 with active braking (complementary PWM, BLHeli_32 / AM32), "
              "2-3 when the rotor coasts down (no braking, light props)")
    omega_scaling = "Omega"

    def apply(self, spec, value):
        return dataclasses.replace(spec, motor_spin_down_ratio=value)
