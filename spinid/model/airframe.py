"""Airframe description: loaded from TOML, validated, immutable.

An airframe file has four tables (units are in the key names)::

    name = "prototype-II"

    [body]
    mass_kg = 1.1245
    inertia_kg_m2 = [5.90e-3, 5.43e-3, 4.65e-3]   # diagonal, or a full 3x3 list

    [rotors]
    layout = "tricopter"            # generated from front_arm_m and alpha (paper Fig. 2 C1)
    front_arm_m = 0.125             # L
    alpha = 0.65                    # rear-arm parameter (rear pitch arm = alpha L)
    # layout = "custom": positions_m = [[x, y, z], ...], spin_directions = [+1, -1, ...]
    thrust_coefficient_n_s2 = 1.1e-6   # k_t in f = k_t w^2 (optional)
    torque_coefficient_m = 0.0125      # kappa_tau in tau_z,i = -d_i kappa_tau f_i
    motor_time_constant_s = 0.02       # tau_m, eq. (11)
    rotor_inertia_kg_m2 = 2.0e-5       # rotor + bell inertia about its axis (optional)
    thrust_min_n = 0.001
    thrust_max_n = 7.0

    [lidar]
    tilt_deg = 25.0
    vertical_fov_deg = [-7.0, 52.0]    # native bounds (theta_l, theta_u)
    range_m = [0.1, 9.0]               # (r_min, R_l)

    [aero]                             # optional; identified by ``spinid fit logs``
    drag_over_mass_per_s = [0.307, 0.325, 0.145]   # diag of D/m, or 3x3
    residual_bias_n_m = [...]          # c
    residual_velocity_n_s = [[...]]    # A_v (3x3)
    residual_rate_n_m_s = [[...]]      # B_omega (3x3)

Spin directions: ``d_i = +1`` when rotor *i* turns counter-clockwise seen from above
(angular velocity along +z_B); its drag reaction on the body is ``-d_i kappa_tau f_i``.
With rotor 1 (front) CCW and rotors 2, 3 (rear) CW this reproduces the yaw row of eq. (1).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from spinid import tomlfile
from spinid.errors import AirframeError
from spinid.model.allocation import allocation_matrix
from spinid.model.lidar import LidarModel
from spinid.resources import data_path

PROTOTYPE_DIR = data_path("airframes")
PROTOTYPES = {"I": "prototype_I.toml", "II": "prototype_II.toml", "III": "prototype_III.toml"}


@dataclass(frozen=True)
class AeroCoefficients:
    """Optional aerodynamic coefficients of eqs. (5) and (8); ``None`` means not known yet.

    Attributes
    ----------
    drag_over_mass : (3, 3) array [1/s] or None
        ``D/m`` of eq. (5): ``p_ddot`` contains ``-R (D/m) R^T v``.
    residual_bias : (3,) array [N m] or None
        ``c`` of eq. (8).
    residual_velocity : (3, 3) array [N s] or None
        ``A_v`` of eq. (8), multiplying the body velocity ``R^T v``.
    residual_rate : (3, 3) array [N m s] or None
        ``B_omega`` of eq. (8), multiplying the body rate ``omega``.
    """

    drag_over_mass: np.ndarray | None = None
    residual_bias: np.ndarray | None = None
    residual_velocity: np.ndarray | None = None
    residual_rate: np.ndarray | None = None

    def drag_or_zero(self) -> np.ndarray:
        """``D/m`` or zeros (the rigid-body model)."""
        return np.zeros((3, 3)) if self.drag_over_mass is None else self.drag_over_mass

    def residual_or_zero(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(c, A_v, B_omega)`` with missing parts replaced by zeros."""
        return (
            np.zeros(3) if self.residual_bias is None else self.residual_bias,
            np.zeros((3, 3)) if self.residual_velocity is None else self.residual_velocity,
            np.zeros((3, 3)) if self.residual_rate is None else self.residual_rate,
        )


@dataclass(frozen=True)
class Airframe:
    """A multirotor airframe: rigid body, rotors, LiDAR mount and optional aero coefficients.

    Rotor geometry is general (N rotors); the tricopter family of the paper is generated
    by :func:`tricopter_geometry` from ``front_arm_m`` (L) and ``alpha``.
    """

    name: str
    mass_kg: float
    inertia_kg_m2: np.ndarray
    rotor_positions_m: np.ndarray
    rotor_spin_directions: np.ndarray
    torque_coefficient_m: float
    motor_time_constant_s: float
    thrust_min_n: float
    thrust_max_n: float
    thrust_coefficient_n_s2: float | None = None
    rotor_inertia_kg_m2: float | None = None
    alpha: float | None = None
    front_arm_m: float | None = None
    lidar: LidarModel = field(default_factory=LidarModel)
    aero: AeroCoefficients = field(default_factory=AeroCoefficients)
    source: str = "<memory>"

    @property
    def n_rotors(self) -> int:
        """Number of rotors N."""
        return int(self.rotor_positions_m.shape[0])

    def with_alpha(self, alpha: float) -> Airframe:
        """The same tricopter with another rear-arm parameter (geometry regenerated)."""
        if self.front_arm_m is None:
            raise AirframeError(f"{self.source}: rotors.layout is not 'tricopter'; alpha is fixed")
        if not 0.0 < alpha < 1.0 or not math.isfinite(alpha):
            raise AirframeError(f"alpha must lie in (0, 1) (got {alpha})")
        pos, dirs = tricopter_geometry(self.front_arm_m, alpha)
        af = dataclasses.replace(self, alpha=float(alpha), rotor_positions_m=pos,
                                 rotor_spin_directions=dirs, name=f"{self.name}@alpha={alpha:g}")
        validate_airframe(af)
        return af

    def with_aero(self, aero: AeroCoefficients) -> Airframe:
        """A copy carrying other aerodynamic coefficients (e.g. freshly fitted ones)."""
        return dataclasses.replace(self, aero=aero)


def tricopter_geometry(front_arm_m: float, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """Rotor positions and spin directions of the paper's tricopter (eq. 1, Fig. 2 C1).

    Rotor 1 is the front rotor at ``(L, 0, 0)``; rotors 2 and 3 are the rear rotors at
    ``(-alpha L, +-sqrt(3)/2 L, 0)``. Rotor 1 turns CCW (``d=+1``), rotors 2 and 3 CW, so
    that the yaw row of ``M(alpha)`` is ``[-kappa, kappa, kappa]``.
    """
    L = float(front_arm_m)
    half = math.sqrt(3.0) / 2.0 * L
    positions = np.array([[L, 0.0, 0.0], [-alpha * L, half, 0.0], [-alpha * L, -half, 0.0]])
    return positions, np.array([1.0, -1.0, -1.0])


# --------------------------------------------------------------------------- loading


def _fail(source: str, key: str, what: str) -> AirframeError:
    return AirframeError(f"{source}: {key} {what}")


def _number(tbl: dict, key: str, source: str, prefix: str, *, required: bool = True,
            positive: bool = False, nonneg: bool = False) -> float | None:
    full = f"{prefix}.{key}"
    if key not in tbl:
        if required:
            raise _fail(source, full, "is missing")
        return None
    val = tbl[key]
    if isinstance(val, bool) or not isinstance(val, int | float) or not math.isfinite(val):
        raise _fail(source, full, f"must be a finite number (got {val!r})")
    if positive and val <= 0:
        raise _fail(source, full, f"must be > 0 (got {val})")
    if nonneg and val < 0:
        raise _fail(source, full, f"must be >= 0 (got {val})")
    return float(val)


def _array(val: Any, key: str, source: str, shapes: tuple[tuple[int, ...], ...],
           bound: float | None = None) -> np.ndarray:
    try:
        arr = np.array(val, dtype=float)
    except (TypeError, ValueError):
        raise _fail(source, key, f"must be numbers of shape {' or '.join(map(str, shapes))}") \
            from None
    if arr.shape not in shapes:
        want = " or ".join(str(s) for s in shapes)
        raise _fail(source, key, f"has shape {arr.shape}, expected {want}")
    if not np.all(np.isfinite(arr)):
        raise _fail(source, key, "contains NaN or Inf")
    if bound is not None and np.any(np.abs(arr) > bound):
        bad = float(arr.flat[np.argmax(np.abs(arr))])
        raise _fail(source, key, f"has {bad:g}, outside the physical bound |value| <= "
                    f"{bound:g} {_AERO_UNITS[key]}")
    return arr


#: physical bounds of the [aero] coefficients: about 30x the largest identified value
#: (prototype II: |D/m| <= 0.33 1/s, |c|, |A_v|, |B_omega| <= 0.04) and beyond what the
#: rotors could balance (u_max 7 N at 0.125 m: < 1 N m); a D/m diagonal below -1 1/s
#: would pump energy into every motion and the simulated flight diverges
AERO_BOUNDS = {"aero.drag_over_mass_per_s": 10.0, "aero.residual_bias_n_m": 10.0,
               "aero.residual_velocity_n_s": 10.0, "aero.residual_rate_n_m_s": 10.0}
_AERO_UNITS = {"aero.drag_over_mass_per_s": "1/s", "aero.residual_bias_n_m": "N m",
               "aero.residual_velocity_n_s": "N s", "aero.residual_rate_n_m_s": "N m s"}
MIN_DRAG_DIAGONAL_PER_S = -1.0


def _matrix3(val: Any, key: str, source: str, bound: float | None = None) -> np.ndarray:
    """A 3x3 matrix given as its diagonal (3 values) or in full."""
    arr = _array(val, key, source, ((3,), (3, 3)), bound)
    return np.diag(arr) if arr.shape == (3,) else arr


def _drag(val: Any, key: str, source: str) -> np.ndarray:
    """``D/m``: a 3x3 matrix given as its diagonal (3 values) or in full, within bounds."""
    mat = _matrix3(val, key, source, AERO_BOUNDS[key])
    if np.any(np.diag(mat) < MIN_DRAG_DIAGONAL_PER_S):
        raise _fail(source, key, f"has a diagonal {float(np.diag(mat).min()):g} 1/s below "
                    f"{MIN_DRAG_DIAGONAL_PER_S:g} 1/s (negative drag: the model diverges)")
    return mat


def _parse_aero(tbl: dict, source: str) -> AeroCoefficients:
    known = {"drag_over_mass_per_s", "residual_bias_n_m", "residual_velocity_n_s",
             "residual_rate_n_m_s"}
    for key in tbl:
        if key not in known:
            raise _fail(source, f"aero.{key}", f"is not a known key ({', '.join(sorted(known))})")

    def get(key: str, parse):
        return parse(tbl[key], f"aero.{key}", source) if key in tbl else None

    return AeroCoefficients(
        drag_over_mass=get("drag_over_mass_per_s", _drag),
        residual_bias=get("residual_bias_n_m",
                          lambda v, k, s: _array(v, k, s, ((3,),), AERO_BOUNDS[k])),
        residual_velocity=get("residual_velocity_n_s",
                              lambda v, k, s: _array(v, k, s, ((3, 3),), AERO_BOUNDS[k])),
        residual_rate=get("residual_rate_n_m_s",
                          lambda v, k, s: _array(v, k, s, ((3, 3),), AERO_BOUNDS[k])),
    )


def _table(doc: dict, key: str, source: str, *, required: bool = True) -> dict:
    if key not in doc:
        if required:
            raise _fail(source, f"[{key}]", "table is missing")
        return {}
    if not isinstance(doc[key], dict):
        raise _fail(source, key, "must be a table")
    return doc[key]


def airframe_from_dict(doc: dict, source: str = "<memory>") -> Airframe:
    """Build and validate an :class:`Airframe` from a parsed TOML document."""
    body = _table(doc, "body", source)
    rotors = _table(doc, "rotors", source)
    mass = _number(body, "mass_kg", source, "body", positive=True)
    if "inertia_kg_m2" not in body:
        raise _fail(source, "body.inertia_kg_m2", "is missing")
    inertia = _matrix3(body["inertia_kg_m2"], "body.inertia_kg_m2", source)

    layout = rotors.get("layout", "tricopter")
    alpha = front = None
    if layout == "tricopter":
        front = _number(rotors, "front_arm_m", source, "rotors", positive=True)
        alpha = _number(rotors, "alpha", source, "rotors")
        if not 0.0 < alpha < 1.0:
            raise _fail(source, "rotors.alpha", f"must lie in (0, 1) (got {alpha})")
        positions, dirs = tricopter_geometry(front, alpha)
    elif layout == "custom":
        if "positions_m" not in rotors or "spin_directions" not in rotors:
            raise _fail(source, "rotors.positions_m/spin_directions",
                        "are required when rotors.layout = 'custom'")
        try:
            positions = np.array(rotors["positions_m"], dtype=float)
            dirs = np.array(rotors["spin_directions"], dtype=float)
        except (TypeError, ValueError):
            raise _fail(source, "rotors.positions_m",
                        "must be a list of [x, y, z] numbers") from None
        if positions.ndim != 2 or positions.shape[1] != 3 or positions.shape[0] < 3:
            raise _fail(source, "rotors.positions_m",
                        f"has shape {positions.shape}, expected (N, 3) with N >= 3")
        if dirs.shape != (positions.shape[0],) or not np.all(np.isin(dirs, (-1.0, 1.0))):
            raise _fail(source, "rotors.spin_directions",
                        f"must be N={positions.shape[0]} values, each +1 or -1")
    else:
        raise _fail(source, "rotors.layout", f"must be 'tricopter' or 'custom' (got {layout!r})")

    lidar_tbl = _table(doc, "lidar", source, required=False)
    lidar = LidarModel()
    if lidar_tbl:
        vfov = _array(lidar_tbl.get("vertical_fov_deg", [lidar.lower_deg, lidar.upper_deg]),
                      "lidar.vertical_fov_deg", source, ((2,),))
        rng = _array(lidar_tbl.get("range_m", [lidar.range_min_m, lidar.range_max_m]),
                     "lidar.range_m", source, ((2,),))
        if vfov[0] >= vfov[1]:
            raise _fail(source, "lidar.vertical_fov_deg",
                        "must be [lower, upper] with lower < upper")
        if not 0.0 <= rng[0] < rng[1]:
            raise _fail(source, "lidar.range_m", "must be [min, max] with 0 <= min < max")
        tilt = _number(lidar_tbl, "tilt_deg", source, "lidar", required=False)
        try:
            lidar = LidarModel(tilt_deg=lidar.tilt_deg if tilt is None else tilt,
                               lower_deg=float(vfov[0]), upper_deg=float(vfov[1]),
                               range_min_m=float(rng[0]), range_max_m=float(rng[1]))
        except AirframeError as exc:
            raise _fail(source, "lidar", str(exc)) from None

    af = Airframe(
        name=str(doc.get("name", Path(source).stem)),
        mass_kg=mass,
        inertia_kg_m2=inertia,
        rotor_positions_m=positions,
        rotor_spin_directions=dirs,
        torque_coefficient_m=_number(rotors, "torque_coefficient_m", source, "rotors",
                                     positive=True),
        motor_time_constant_s=_number(rotors, "motor_time_constant_s", source, "rotors",
                                      positive=True),
        thrust_min_n=_number(rotors, "thrust_min_n", source, "rotors", nonneg=True),
        thrust_max_n=_number(rotors, "thrust_max_n", source, "rotors", positive=True),
        thrust_coefficient_n_s2=_number(rotors, "thrust_coefficient_n_s2", source, "rotors",
                                        required=False, positive=True),
        rotor_inertia_kg_m2=_number(rotors, "rotor_inertia_kg_m2", source, "rotors",
                                    required=False, nonneg=True),
        alpha=alpha,
        front_arm_m=front,
        lidar=lidar,
        aero=_parse_aero(_table(doc, "aero", source, required=False), source),
        source=source,
    )
    validate_airframe(af)
    return af


def validate_airframe(af: Airframe) -> None:
    """Physical checks: J symmetric positive definite, bounds ordered, allocation regular."""
    J = af.inertia_kg_m2
    if not np.allclose(J, J.T, atol=1e-12):
        raise _fail(af.source, "body.inertia_kg_m2", "must be symmetric")
    if np.min(np.linalg.eigvalsh(J)) <= 0:
        raise _fail(af.source, "body.inertia_kg_m2", "must be positive definite")
    if af.thrust_min_n >= af.thrust_max_n:
        raise _fail(af.source, "rotors.thrust_min_n",
                    f"must be below rotors.thrust_max_n ({af.thrust_min_n} >= {af.thrust_max_n})")
    M = allocation_matrix(af)
    if np.linalg.matrix_rank(M[:3], tol=1e-9) < 3:
        raise _fail(af.source, "rotors", "give a singular allocation: thrust, roll and pitch "
                    "cannot be commanded independently (check positions)")


def load_airframe(path: str | Path, params: str | Path | None = None) -> Airframe:
    """Load an airframe TOML (or a prototype name ``I``/``II``/``III``), optionally merging a
    parameter file written by ``spinid fit logs`` (its ``[aero]`` table overrides)."""
    path_s = str(path)
    if path_s in PROTOTYPES:
        path = PROTOTYPE_DIR / PROTOTYPES[path_s]
    doc = read_toml(path)
    if params is not None:
        read_params_aero(params)                                       # errors name the file
        doc.setdefault("aero", {}).update(read_toml(params)["aero"])
    return airframe_from_dict(doc, source=str(path))


def read_params_aero(params: str | Path) -> AeroCoefficients:
    """The ``[aero]`` table of a parameter file written by ``spinid fit logs``, checked
    against the physical bounds (groups it does not give are ``None``)."""
    extra = read_toml(params)
    if "aero" not in extra:
        raise AirframeError(f"{params}: has no [aero] table to merge")
    return _parse_aero(_table(extra, "aero", str(params)), str(params))


def read_toml(path: str | Path) -> dict:
    """Parse a TOML file (:func:`spinid.tomlfile.read_toml`), raising :class:`AirframeError`."""
    return tomlfile.read_toml(path, AirframeError)
