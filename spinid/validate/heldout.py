"""Held-out prediction validation: the paper's Table III (Sec. VI-C).

For logs *not* used in the fit, three nested models predict the body-frame translational
acceleration ``a_B`` and the angular acceleration ``omega_dot``:

* ``rigid_body``: eqs. (5), (7) with ``D = 0`` and ``tau_aero = 0``;
* ``drag``: + the translational drag ``D/m`` (changes ``a_B`` only);
* ``drag_residual``: + the rotational residual ``c + A_v v_B + B_omega omega`` (eq. 8);
* ``regressors`` (only when the params carry a fitted regressor library, ``[aero_model]``):
  the library's aerodynamic wrench (:mod:`spinid.identify.features`) in place of ``D/m``
  and ``tau_aero``: ``a_B = (F e3 + f_aero)/m - g_B``, ``J omega_dot = tau + tau_ip -
  omega x J omega + tau_lib``.

Labels, as in the paper: ``a_B = R^T p_ddot`` from the logged state derivative (``acc_w_*``),
and ``omega_dot`` the controller-filtered angular acceleration recorded by the source
(``omega_dot_log_b_*``) when the log has it, else the ingest differentiator's
(``omega_dot_b_*``). Model input: the rotor-thrust command after INDI (``thrust_cmd_*``)
when logged, else thrusts from the measured rotor speeds, ``f = k_t varpi^2``; ``tau_ip``
uses the measured rotor speeds/accelerations. The result says which input/label was used.

RMSE per axis, and the pooled vector RMSE ``sqrt(mean |e|^2)`` over all samples.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from spinid.atomic import atomic_write_text
from spinid.errors import LogError
from spinid.identify.aero_model import FittedAeroModel
from spinid.identify.allocation import AllocationModel
from spinid.identify.data import FlightData, table_source
from spinid.identify.excitation import refuse_empty_logs, usable_mask
from spinid.identify.timing import align_tables
from spinid.model import dynamics as dyn
from spinid.model.airframe import Airframe
from spinid.model.allocation import GRAVITY_MPS2
from spinid.model.rotations import E3, rotate_world_to_body

TIERS = ("rigid_body", "drag", "drag_residual")
#: the extra tier of a fitted regressor library (present only when one is given)
LIBRARY_TIER = "regressors"
TIER_LABELS = {"rigid_body": "Rigid body", "drag": "+ translational drag",
               "drag_residual": "+ drag + rotational residual",
               "regressors": "regressor library"}
QUANTITIES = ("translational", "angular")


def rmse_table(err: np.ndarray) -> dict[str, float]:
    """Per-axis RMSE and the pooled vector RMSE of ``(n, 3)`` errors."""
    per_axis = np.sqrt(np.mean(err**2, axis=0))
    return {"x": float(per_axis[0]), "y": float(per_axis[1]), "z": float(per_axis[2]),
            "vector": float(np.sqrt(np.mean(np.sum(err**2, axis=1))))}


@dataclass
class HeldOutResult:
    """RMSE tables plus the series behind them (for plots)."""

    translational: dict[str, dict[str, float]]
    angular: dict[str, dict[str, float]]
    input_source: str
    label_source: str
    n_samples: int
    logs: list[str]
    notes: list[str] = field(default_factory=list)
    t: np.ndarray | None = None
    measured: dict[str, np.ndarray] = field(default_factory=dict)
    predicted: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    #: the library of the ``regressors`` tier (``None``: the tier is absent)
    regressors: str | None = None

    @property
    def tiers(self) -> tuple[str, ...]:
        """The tiers of this table, in order."""
        return tuple(t for t in (*TIERS, LIBRARY_TIER) if t in self.translational)

    def to_json(self) -> dict:
        """``{translational|angular: {tier: {x, y, z, vector}}, input, ...}``."""
        return {"translational": self.translational, "angular": self.angular,
                "input": self.input_source, "omega_dot_label": self.label_source,
                "n_samples": self.n_samples, "logs": self.logs, "notes": self.notes,
                "regressors": self.regressors,
                "units": {"translational": "m/s^2", "angular": "rad/s^2"}}

    def to_frame(self) -> pd.DataFrame:
        """One row per (quantity, model): columns quantity, model, x, y, z, vector."""
        rows = [{"quantity": q, "model": tier, **getattr(self, q)[tier]}
                for q in QUANTITIES for tier in self.tiers]
        return pd.DataFrame(rows, columns=["quantity", "model", "x", "y", "z", "vector"])

    def to_text(self) -> str:
        """The table in the paper's layout."""
        lines = []
        for q, title, unit in (("translational", "Translational acceleration RMSE a_B", "m/s^2"),
                               ("angular", "Angular-acceleration RMSE omega_dot", "rad/s^2")):
            lines.append(f"{title} [{unit}]")
            lines.append(f"  {'Model':<30}{'x':>8}{'y':>8}{'z':>8}{'Vec.':>8}")
            for tier in self.tiers:
                r = getattr(self, q)[tier]
                label = (f"{self.regressors} regressors" if tier == LIBRARY_TIER
                         else TIER_LABELS[tier])
                lines.append(f"  {label[:29]:<30}" + "".join(
                    f"{r[k]:>8.3f}" for k in ("x", "y", "z", "vector")))
        lines.append(f"model input: {self.input_source}; omega_dot label: {self.label_source};"
                     f" {self.n_samples} samples from {len(self.logs)} log(s)")
        return "\n".join(lines + [f"note: {n}" for n in self.notes])

    def non_finite(self) -> list[str]:
        """``quantity/model`` of every RMSE that is NaN or infinite (the model overflowed)."""
        return [f"{q}/{tier}" for q in QUANTITIES for tier in self.tiers
                if not all(np.isfinite(v) for v in getattr(self, q)[tier].values())]

    def write_csv(self, path: str | Path) -> None:
        """The table as CSV (written atomically)."""
        atomic_write_text(path, self.to_frame().to_csv(index=False, float_format="%.6g"))


def held_out(tables: pd.DataFrame | Sequence[pd.DataFrame], airframe: Airframe,
             allocation: AllocationModel | None = None,
             time_offset: str | float = "auto",
             aero_model: FittedAeroModel | None = None) -> HeldOutResult:
    """The held-out table for ``airframe`` (its ``aero`` coefficients) on ``tables``.

    ``allocation`` overrides the airframe's (e.g. the identified one of a params file).
    ``time_offset`` aligns the attitude/velocity stream to the gyro exactly as ``spinid fit
    logs`` does (:func:`spinid.identify.timing.align_tables`: ``"auto"``, ``"off"`` or
    seconds), so that a model fitted on aligned data is validated on aligned data.
    ``aero_model`` (a fitted regressor library, e.g. :func:`spinid.identify.read_aero_model`)
    adds the ``regressors`` tier.
    """
    tables = [tables] if isinstance(tables, pd.DataFrame) else list(tables)
    tables, offset = align_tables(tables, time_offset)
    data = FlightData.from_tables(tables, airframe.n_rotors, need_rotors=False)
    if data.acc_world is None and data.specific_force is None:
        data.require("acc_world", "the a_B labels")
    notes = [offset.note()]
    if data.omega_dot_logged is not None:
        wd_meas, label = data.omega_dot_logged, "logged (source's filtered omega_dot)"
    else:
        wd_meas = data.require("omega_dot", "the omega_dot labels")
        label = "differentiated on ingest (omega_dot_b)"
    alloc = allocation or AllocationModel.from_airframe(airframe)
    if data.thrust_cmd is not None:
        thrusts, source = data.thrust_cmd, "thrust_command (rotor-thrust command after INDI)"
    elif data.rotor_speed is not None and alloc.thrust_coefficient is not None:
        thrusts = alloc.thrusts(data.rotor_speed)
        source = "rotor_speed (f = k_t varpi^2 of the measured rotor speeds)"
    elif alloc.command is not None and data.has_commands:
        thrusts = alloc.command.thrusts(data)
        source = (f"motor commands ({alloc.command.signal} through the identified thrust "
                  "curve and motor lag)")
    elif data.has_commands:
        raise LogError(f"{data.source}: has motor commands but no rotor speeds, and the "
                       "params have no command model (fit them with `spinid fit logs` on a "
                       "commands-only log)")
    else:
        raise LogError(f"{data.source}: has no model input: no thrust_cmd_<i>_n, "
                       "rotor_speed_<i>_radps or motor_cmd_<i>_norm/motor_pwm_<i>_us columns")
    if alloc.rotor_inertia is None or data.rotor_accel is None:
        notes.append("tau_ip omitted (rotor inertia or rotor accelerations unknown)")

    aero = airframe.aero
    if aero.drag_over_mass is None:
        notes.append("params have no D/m: the drag tier equals the rigid body")
    if aero.residual_bias is None and aero.residual_velocity is None \
            and aero.residual_rate is None:
        notes.append("params have no rotational residual: that tier equals the drag tier")
    g_body = rotate_world_to_body(data.q, np.broadcast_to(GRAVITY_MPS2 * E3, data.omega.shape))
    if data.acc_world is not None:
        a_meas = rotate_world_to_body(data.q, data.acc_world)
    else:   # no velocity or position: the IMU's specific force gives a_B = s - R^T g e3
        a_meas = data.specific_force - g_body
        notes.append("a_B labels from the IMU specific force (the log has no velocity or "
                     "position to differentiate)")
    v_world = data.v_world if data.has_velocity else np.zeros_like(data.omega)
    if not data.has_velocity:
        notes.append("no velocity: the drag and A_v terms are left out of the predictions")

    def predict(resisting=None, **aero_terms):
        """``(a_B, omega_dot)`` of the model (eqs. 5-8) with the given aerodynamic terms."""
        _, wd, sf = dyn.rates(alloc.terms(airframe, **aero_terms), data.q, v_world, data.omega,
                           thrusts, data.rotor_speed, data.rotor_accel, resisting)
        return sf - g_body, wd

    (a_rigid, wd_rigid), (a_drag, _) = predict(), predict(drag_over_mass=aero.drag_or_zero())
    _, wd_resid = predict(drag_over_mass=aero.drag_or_zero(), residual=aero.residual_or_zero())
    a_pred = {"rigid_body": a_rigid, "drag": a_drag, "drag_residual": a_drag}
    wd_pred = {"rigid_body": wd_rigid, "drag": wd_rigid, "drag_residual": wd_resid}
    if aero_model is not None:      # the library's wrench resists with -f_lib, -tau_lib
        f_lib, tau_lib = aero_model.wrench(data, airframe)
        a_pred[LIBRARY_TIER], wd_pred[LIBRARY_TIER] = predict((-f_lib / airframe.mass_kg,
                                                               -tau_lib))

    ok = usable_mask(data)
    refuse_empty_logs(data, ok, tables)
    for arr in (a_meas, wd_meas, *a_pred.values(), *wd_pred.values()):
        ok &= np.all(np.isfinite(arr), axis=1)
    if ok.sum() < 10:
        raise LogError(f"{data.source}: only {int(ok.sum())} usable airborne samples to "
                       "validate on")
    tiers = [t for t in (*TIERS, LIBRARY_TIER) if t in a_pred]
    trans = {tier: rmse_table((a_pred[tier] - a_meas)[ok]) for tier in tiers}
    ang = {tier: rmse_table((wd_pred[tier] - wd_meas)[ok]) for tier in tiers}
    return HeldOutResult(
        translational=trans, angular=ang, input_source=source, label_source=label,
        n_samples=int(ok.sum()), logs=[table_source(t, k) for k, t in enumerate(tables)],
        notes=notes, t=data.t[ok],
        measured={"a_B": a_meas[ok], "omega_dot": wd_meas[ok]},
        predicted={"a_B": {k: v[ok] for k, v in a_pred.items()},
                   "omega_dot": {k: v[ok] for k, v in wd_pred.items()}},
        regressors=None if aero_model is None else aero_model.library.name)
