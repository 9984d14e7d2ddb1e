"""Uncertainty profile: the few physical imperfections that separate the real vehicle from the
simulator's benign defaults, as three numbers (plus two optional ones) applied to a
:class:`ScenarioSpec`.

The simulator's defaults (:mod:`spinid.sim.sensors`, :mod:`spinid.sim.models`) give a nearly
ideal vehicle: a 4 ms estimator delay, millimetre odometry noise, still air and a truth drag
equal to the controller's. Real flights of a passively spinning tricopter are harsher; three
mechanisms are modelled here, each with a clear physical cause (the first two act differently
at different spin rates, the third equally at every alpha):

``estimator_latency_s`` (LiDAR-inertial estimator latency)
    The odometry the NMPC sees is the truth delayed by this much (a LiDAR-inertial estimator
    such as FAST-LIO publishes one scan-processing step, 10-50 ms, behind). While the body
    spins at ``Omega_z`` the estimated yaw lags by ``Omega_z * latency``, so the NMPC's
    body-frame roll/pitch plan is rotated by that angle in the world: the error grows with the
    spin rate (low alpha) and with the tilt the path demands (high speed).
``turbulence_mps`` (wind turbulence intensity)
    First-order Gauss-Markov wind (per world axis, standard deviation ``turbulence_mps``,
    correlation time :data:`TURBULENCE_TIME_S`, a Dryden-like low-altitude scale of about
    2.5 m passed at 5 m/s), acting through the drag on the air-relative velocity (eq. 5) and
    rotor downwash interaction of an indoor flight arena. It adds position error and, through
    the INDI's thrust corrections, yaw-torque noise that a weakly damped (slow-spinning, high
    alpha) vehicle turns into larger ``sigma(Omega_z)``.
``drag_ratio`` (unmodelled translational aerodynamics)
    The truth's drag ``D/m`` (eq. 5) is ``drag_ratio`` times the identified one the NMPC
    uses. The identified linear drag is a fit over the paper's flights; at 3-5 m/s a spinning
    tricopter also meets forces the model lacks (rotor-wake interaction, speed-dependent
    blade flapping and induced drag, quadratic parasitic drag). INDI corrects moments only,
    so an unmodelled *force* goes straight into the position error, roughly in proportion to
    the speed. The paper's own held-out check (Table III) shows how large the real residual
    is: with the identified drag the NMPC's translational-acceleration prediction still misses
    by 2.71 m/s^2 RMS on lemniscate logs at 2-5 m/s (drag reduced it from 2.89 only). Here the
    extra force is modelled as linear drag, ``(ratio - 1) D/m v``, unknown to the controller.
    It is the same at every alpha: it cannot by itself favour any prototype.

Optional (their defaults leave the three-number profile's simulation untouched):

``attitude_latency_s`` (IMU-propagated attitude)
    A LiDAR-inertial EKF (FAST-LIVO2 + EKF) propagates attitude and body rate with the gyro at
    IMU rate, so only position and velocity carry the scan-processing delay; the attitude is
    one processing step old. ``None`` delays the attitude as much as the position (the
    three-number profile), which at 30 ms turns the yaw lag ``Omega_z * latency`` of a fast
    spinner into an abrupt loss of the hover.
``rotor_thrust_noise`` (unsteady rotor thrust)
    Relative standard deviation of each rotor's delivered thrust and drag torque at a given
    speed (wake recirculation, blade flapping, inflow turbulence), Gauss-Markov with
    correlation time ``ScenarioSpec.rotor_thrust_noise_time_s`` (0.2 s). The controller's
    thrust estimate from the measured rotor speeds cannot see it: INDI corrects the resulting
    roll/pitch moments (``Delta f``), and the unbalanced ``kappa_tau`` torques jitter the
    uncontrolled spin (``sigma(Omega_z)``).

Spin-dependent mechanisms a user can measure on the vehicle (issue 14; all optional):

``inertia_xy_kg_m2``, ``inertia_xz_kg_m2``, ``inertia_yz_kg_m2`` (truth products of inertia)
    Off-diagonal elements of the truth inertia tensor (``J_xz = -sum m x z``: a 265 g LiDAR
    3 cm forward and 6 cm above the centre gives about -5e-4 kg m^2), unknown to the
    controller, whose model stays diagonal. At spin ``Omega_z`` the gyroscopic term
    ``omega x J omega`` of eq. (7) then carries a roll/pitch moment ``~ J_xz Omega_z^2``
    rotating with the body, which INDI must cancel: it grows with the square of the spin.
``imu_lever_arm_{x,y,z}_m`` and ``lever_arm_compensated`` (estimator reference point)
    Where the estimator's IMU sits relative to the centre of mass [m, body FLU], and whether
    the estimator reports the centre (``True``) or the IMU point (``False``: the odometry
    circles the centre at the spin rate, its velocity off by ``Omega_z |r_xy|``).
``command_delay_s`` (NMPC -> flight-controller link)
    Transport delay of the thrust command and the state it was computed from (serial /
    DDS bridge), a multiple of the NMPC period (10 ms): the yaw turns by ``Omega_z x delay``
    before the command acts.

``yaw_law`` (re-fitted truth yaw damping)
    With the mechanisms present the simulated hover no longer settles where the bare law
    predicts; a calibrated profile carries the law re-fitted so its hovers match the measured
    rates (:mod:`spinid.design.calibration`). ``None``: the sweep's own law.

:data:`DEFAULT` reproduces the simulator's defaults exactly (4 ms latency, no turbulence,
truth drag = nominal drag), and :func:`apply_uncertainty` with it returns the spec unchanged.
Calibrated profiles are stored as TOML (:func:`save_profile`, :func:`load_profile`) with a
``[provenance]`` table saying what they were fitted to.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tomli_w

from spinid.atomic import atomic_write_bytes
from spinid.errors import SpinidError
from spinid.model.yaw_damping import KINDS, YawDampingLaw
from spinid.sim.disturbances import Gust
from spinid.sim.runner import ScenarioSpec
from spinid.sim.sensors import SensorConfig

#: correlation time of the turbulence [s] (fixed, not calibrated)
TURBULENCE_TIME_S = 0.5
#: the profile's required calibratable parameters, in order
PARAMETERS = ("estimator_latency_s", "turbulence_mps", "drag_ratio")
#: optional parameters and the values that leave the simulator as :data:`PARAMETERS` alone do
#: (``None``: attitude as late as position)
OPTIONAL = {"attitude_latency_s": None, "rotor_thrust_noise": 0.0, "inertia_xy_kg_m2": 0.0,
            "inertia_xz_kg_m2": 0.0, "inertia_yz_kg_m2": 0.0, "imu_lever_arm_x_m": 0.0,
            "imu_lever_arm_y_m": 0.0, "imu_lever_arm_z_m": 0.0, "lever_arm_compensated": True,
            "command_delay_s": 0.0}
#: the flags among :data:`OPTIONAL` (booleans, not numbers)
FLAGS = ("lever_arm_compensated",)
LEVER_ARM = ("imu_lever_arm_x_m", "imu_lever_arm_y_m", "imu_lever_arm_z_m")
PRODUCTS = ("inertia_xy_kg_m2", "inertia_xz_kg_m2", "inertia_yz_kg_m2")


@dataclass(frozen=True)
class UncertaintyProfile:
    """Physical uncertainty parameters (module docstring) plus where they came from.

    Attributes
    ----------
    estimator_latency_s : float
        Odometry latency [s], a non-negative multiple of the inner-loop period (2 ms).
    turbulence_mps : float
        Turbulence standard deviation per world axis [m/s], >= 0.
    drag_ratio : float
        Truth drag ``D/m`` over the controller's (identified) one, >= 0.
    attitude_latency_s : float or None
        Latency of the odometry's attitude and body rate [s] (``None``: the same as
        ``estimator_latency_s``), a non-negative multiple of 2 ms.
    rotor_thrust_noise : float
        Relative standard deviation of each rotor's thrust fluctuation at a given speed
        (correlation time :data:`~spinid.sim.runner.ScenarioSpec` default 0.2 s), >= 0.
    inertia_xy_kg_m2, inertia_xz_kg_m2, inertia_yz_kg_m2 : float
        Truth products of inertia [kg m^2] (tensor elements), unknown to the controller.
    imu_lever_arm_x_m, imu_lever_arm_y_m, imu_lever_arm_z_m : float
        Estimator IMU position relative to the centre of mass [m, body FLU].
    lever_arm_compensated : bool
        The estimator reports the centre of mass (the lever arm then has no effect).
    command_delay_s : float
        NMPC -> flight-controller command delay [s], a multiple of the 10 ms NMPC period.
    yaw_law : YawDampingLaw or None
        Truth yaw damping re-fitted with the mechanisms present (``None``: the sweep's).
    name : str
        Short label printed by the sweep (``default``, ``calibrated``, ...).
    provenance : dict
        Free-form description of how the numbers were set (calibration target, grid, loss).
    source : str or None
        The TOML file the profile was loaded from (``None`` when built in code); reports list
        it among their inputs.
    """

    estimator_latency_s: float = SensorConfig().odom_latency_s
    turbulence_mps: float = 0.0
    drag_ratio: float = 1.0
    attitude_latency_s: float | None = None
    rotor_thrust_noise: float = 0.0
    inertia_xy_kg_m2: float = 0.0
    inertia_xz_kg_m2: float = 0.0
    inertia_yz_kg_m2: float = 0.0
    imu_lever_arm_x_m: float = 0.0
    imu_lever_arm_y_m: float = 0.0
    imu_lever_arm_z_m: float = 0.0
    lever_arm_compensated: bool = True
    command_delay_s: float = 0.0
    yaw_law: YawDampingLaw | None = None
    name: str = "default"
    provenance: dict = field(default_factory=dict, compare=False, hash=False)
    source: str | None = field(default=None, compare=False, hash=False)

    def __post_init__(self) -> None:
        for flag in FLAGS:
            if not isinstance(getattr(self, flag), bool):
                raise SpinidError(f"uncertainty profile {self.name!r}: {flag} must be true or "
                                  f"false (got {getattr(self, flag)!r})")
        for key in self.values:
            v = getattr(self, key)
            if key in FLAGS:
                continue
            if isinstance(v, bool) or not (isinstance(v, int | float) and math.isfinite(v)):
                raise SpinidError(f"uncertainty profile {self.name!r}: {key} must be a finite "
                                  f"number (got {v!r})")
        if self.estimator_latency_s < 0 or self.turbulence_mps < 0:
            raise SpinidError(f"uncertainty profile {self.name!r}: estimator_latency_s and "
                              "turbulence_mps must be >= 0")
        if self.drag_ratio < 0:
            raise SpinidError(f"uncertainty profile {self.name!r}: drag_ratio must be >= 0 "
                              f"(got {self.drag_ratio})")
        if self.attitude_latency_s is not None and self.attitude_latency_s < 0:
            raise SpinidError(f"uncertainty profile {self.name!r}: attitude_latency_s must be "
                              f">= 0 (got {self.attitude_latency_s})")
        if self.rotor_thrust_noise < 0:
            raise SpinidError(f"uncertainty profile {self.name!r}: rotor_thrust_noise must be "
                              f">= 0 (got {self.rotor_thrust_noise})")
        if self.command_delay_s < 0:
            raise SpinidError(f"uncertainty profile {self.name!r}: command_delay_s must be "
                              f">= 0 (got {self.command_delay_s})")

    @property
    def values(self) -> dict[str, float]:
        """The required parameters and the optional ones set away from their defaults."""
        keys = [*PARAMETERS, *(k for k, d in OPTIONAL.items() if getattr(self, k) != d)]
        return {k: getattr(self, k) if k in FLAGS else float(getattr(self, k)) for k in keys}

    def is_default(self) -> bool:
        """True when the profile leaves the simulator's defaults untouched."""
        return self.values == DEFAULT.values and self.yaw_law is None

    @property
    def lever_arm_m(self) -> tuple[float, float, float]:
        """The IMU lever arm ``(x, y, z)`` [m, body FLU]."""
        return tuple(float(getattr(self, k)) for k in LEVER_ARM)

    def describe(self) -> str:
        """One line: name and values with units (optional ones only when set)."""
        att = ("" if self.attitude_latency_s is None
               else f" (attitude {1e3 * self.attitude_latency_s:g} ms)")
        rotor = ("" if self.rotor_thrust_noise == 0.0
                 else f", rotor thrust fluctuation {100 * self.rotor_thrust_noise:g} %")
        extra = ""
        if any(getattr(self, k) for k in PRODUCTS):
            extra += ", truth products of inertia (xy, xz, yz) " + ", ".join(
                f"{getattr(self, k):.3g}" for k in PRODUCTS) + " kg m^2"
        if any(self.lever_arm_m):
            extra += (", IMU lever arm (" + ", ".join(f"{100 * v:g}" for v in self.lever_arm_m)
                      + ") cm " + ("compensated" if self.lever_arm_compensated
                                   else "NOT compensated by the estimator"))
        if self.command_delay_s:
            extra += f", command delay {1e3 * self.command_delay_s:g} ms"
        if self.yaw_law is not None:
            extra += f", truth yaw damping {self.yaw_law.describe()}"
        return (f"{self.name}: estimator latency {1e3 * self.estimator_latency_s:g} ms{att}, "
                f"turbulence {self.turbulence_mps:g} m/s (tau {TURBULENCE_TIME_S:g} s), "
                f"truth drag {self.drag_ratio:g} x the controller's{rotor}{extra}")


DEFAULT = UncertaintyProfile()


def apply_uncertainty(spec: ScenarioSpec, profile: UncertaintyProfile | None) -> ScenarioSpec:
    """``spec`` with ``profile``'s imperfections (``None`` or :data:`DEFAULT`: ``spec`` itself).

    The controller's nominal airframe is resolved from the *unmodified* truth first, so the
    drag ratio is a truth/nominal mismatch and not a change of both.
    """
    if profile is None or profile.is_default():
        return spec
    if profile.yaw_law is not None:
        spec = dataclasses.replace(spec, yaw_law=profile.yaw_law)
    nominal = spec.resolved_nominal()
    truth = spec.airframe
    if profile.drag_ratio != 1.0:
        drag = profile.drag_ratio * truth.aero.drag_or_zero()
        truth = truth.with_aero(dataclasses.replace(truth.aero, drag_over_mass=drag))
    if any(getattr(profile, k) for k in PRODUCTS):
        truth = dataclasses.replace(truth, inertia_kg_m2=with_products(
            truth.inertia_kg_m2, *(getattr(profile, k) for k in PRODUCTS)))
    sensors = dataclasses.replace(spec.sensors, odom_latency_s=profile.estimator_latency_s)
    disturbances = spec.disturbances
    if profile.turbulence_mps > 0:
        disturbances += (Gust(start_s=0.0, duration_s=1.0, peak_mps=(0.0, 0.0, 0.0),
                              turbulence_mps=profile.turbulence_mps,
                              turbulence_time_s=TURBULENCE_TIME_S),)
    return dataclasses.replace(spec, airframe=truth, nominal=nominal, sensors=sensors,
                               disturbances=disturbances,
                               attitude_latency_s=profile.attitude_latency_s,
                               rotor_thrust_noise=profile.rotor_thrust_noise,
                               imu_lever_arm_m=profile.lever_arm_m,
                               lever_arm_compensated=profile.lever_arm_compensated,
                               command_delay_s=profile.command_delay_s)


def with_products(inertia_kg_m2: np.ndarray, xy: float, xz: float, yz: float) -> np.ndarray:
    """The inertia tensor with its products of inertia set (symmetric; must stay positive
    definite)."""
    J = np.array(inertia_kg_m2, dtype=float)
    J[0, 1] = J[1, 0] = xy
    J[0, 2] = J[2, 0] = xz
    J[1, 2] = J[2, 1] = yz
    if np.min(np.linalg.eigvalsh(J)) <= 0:
        raise SpinidError(f"uncertainty profile: products of inertia ({xy:g}, {xz:g}, {yz:g}) "
                          "kg m^2 make the inertia tensor indefinite")
    return J


def save_profile(profile: UncertaintyProfile, path: str | Path) -> Path:
    """Write ``profile`` as TOML (atomically: temp file + ``os.replace``)."""
    p = Path(path)
    doc = {"uncertainty": {"name": profile.name, **profile.values},
           "provenance": _plain(profile.provenance)}
    if profile.yaw_law is not None:
        law = profile.yaw_law
        doc["yaw_law"] = {"kind": law.kind, "a_n_m": law.a_n_m, "b_n_m_s": law.b_n_m_s,
                          "k": law.k, "n": law.n}
    p.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(p, tomli_w.dumps(doc).encode("utf-8"))
    return p


def load_profile(path: str | Path) -> UncertaintyProfile:
    """Read a profile written by :func:`save_profile`."""
    p = Path(path)
    try:
        doc = tomllib.loads(p.read_text())
    except OSError as exc:
        raise SpinidError(f"{p}: cannot read uncertainty profile ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise SpinidError(f"{p}: not valid TOML ({exc})") from None
    table = doc.get("uncertainty")
    if not isinstance(table, dict):
        raise SpinidError(f"{p}: missing [uncertainty] table")
    unknown = sorted(set(table) - {"name", *PARAMETERS, *OPTIONAL})
    if unknown:
        raise SpinidError(f"{p}: [uncertainty] has unknown key(s) {', '.join(unknown)}")
    missing = [k for k in PARAMETERS if k not in table]
    if missing:
        raise SpinidError(f"{p}: [uncertainty] lacks {', '.join(missing)}")
    return UncertaintyProfile(**{k: table[k] for k in (*PARAMETERS, *OPTIONAL) if k in table},
                              yaw_law=_read_law(doc.get("yaw_law"), p),
                              name=str(table.get("name", p.stem)),
                              provenance=doc.get("provenance", {}), source=str(p))


def _read_law(table, path: Path) -> YawDampingLaw | None:
    if table is None:
        return None
    if not isinstance(table, dict) or table.get("kind") not in KINDS:
        raise SpinidError(f"{path}: [yaw_law] needs kind = one of {', '.join(KINDS)}")
    unknown = sorted(set(table) - {"kind", "a_n_m", "b_n_m_s", "k", "n"})
    if unknown:
        raise SpinidError(f"{path}: [yaw_law] has unknown key(s) {', '.join(unknown)}")
    vals = {k: table.get(k, d) for k, d in (("a_n_m", 0.0), ("b_n_m_s", 0.0), ("k", 0.0),
                                            ("n", 1.0))}
    if not all(isinstance(v, int | float) and math.isfinite(v) for v in vals.values()):
        raise SpinidError(f"{path}: [yaw_law] coefficients must be finite numbers")
    return YawDampingLaw(table["kind"], **{k: float(v) for k, v in vals.items()})


def _plain(obj):
    """TOML-serialisable copy (tuples -> lists, None dropped)."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    return obj
