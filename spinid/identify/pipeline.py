"""``spinid fit logs``: every identification of Sec. IV-B from canonical flight tables.

:func:`fit_logs` runs, in order: sample selection (airborne, excited; :mod:`.excitation`),
the allocation (airframe, or identified ``k_t`` / moment map; :mod:`.allocation`), the
translational drag ``D/m`` (eq. 9; :mod:`.drag`), the rotational residual ``c, A_v,
B_omega`` (eqs. 8, 10; :mod:`.residual`) and the steady spin rate (:mod:`.spin`), after
aligning the attitude/velocity stream with the gyro (:mod:`.timing`). Groups the
logs cannot determine come back as ``None`` with a reason. :class:`FitReport` renders the
``--json`` object and the params TOML (:mod:`.params`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import pandas as pd

from spinid.errors import IdentificationError
from spinid.identify.aero_model import AeroModelEstimator
from spinid.identify.allocation import (
    AllocationEstimator,
    AllocationFit,
    AllocationModel,
    TorqueCoefficientEstimator,
    check_identified_map,
    geometry_warnings,
)
from spinid.identify.base import GroupEstimate
from spinid.identify.commands import CommandThrustEstimator
from spinid.identify.data import FlightData, table_source
from spinid.identify.drag import DragEstimator
from spinid.identify.excitation import (
    Selection,
    refuse_empty_logs,
    select_excited,
    usable_mask,
)
from spinid.identify.features import resolve_library
from spinid.identify.options import ALLOCATIONS, FitOptions, check_choice
from spinid.identify.regression import fit_linear
from spinid.identify.residual import RotationalResidualEstimator
from spinid.identify.spin import SpinRateResult, estimate_spin_rate
from spinid.identify.timing import TimeOffset, align_tables
from spinid.limits import release_free_memory
from spinid.logs import schema as S
from spinid.model.airframe import AeroCoefficients, Airframe

#: shortest airborne record a fit accepts [s]
MIN_DURATION_S = 3.0


@dataclass
class FitReport:
    """Everything :func:`fit_logs` found; see :meth:`to_json` for the ``--json`` face."""

    logs: list[str]
    airframe: Airframe
    options: FitOptions
    data: FlightData
    selection: Selection
    allocation: AllocationModel
    allocation_fit: AllocationFit | None
    drag: GroupEstimate
    residual: dict[str, GroupEstimate]
    spin: SpinRateResult | None
    spin_stderr: dict | None
    spin_reason: str | None
    spin_log: str | None
    notes: list[str] = field(default_factory=list)
    scores: dict[str, float] = field(default_factory=dict)
    drag_estimator: DragEstimator | None = None
    residual_estimator: RotationalResidualEstimator | None = None
    time_alignment: TimeOffset | None = None
    #: failed checks (identified allocation, input rates); errors under ``--strict``
    warnings: list[str] = field(default_factory=list)
    #: R^2 per row: {"drag": {x, y, z}, "residual": {roll, pitch, yaw}}
    scores_rows: dict[str, dict[str, float]] = field(default_factory=dict)
    input: str = "rotor_speed"             #: "rotor_speed" or "motor commands"
    aero_model: AeroModelEstimator | None = None

    @property
    def groups(self) -> dict[str, GroupEstimate]:
        """``D_over_m``, ``c``, ``A_v``, ``B_omega`` in that order."""
        return {"D_over_m": self.drag, **self.residual}

    def aero(self) -> AeroCoefficients:
        """The identified coefficients (``None`` where not identifiable)."""
        g = self.groups
        drag = g["D_over_m"].value      # undetermined diagonal axes: no drag modelled (0)
        return AeroCoefficients(None if drag is None else np.nan_to_num(drag), g["c"].value,
                                g["A_v"].value, g["B_omega"].value)

    def allocation_text(self) -> str:
        """One line: where the allocation comes from and its identified coefficients."""
        a, f = self.allocation, self.allocation_fit
        parts = [a.source]
        if a.command is not None:
            c = a.command
            parts.append(f"f_max = {c.max_thrust_n:.4g} ± {c.max_thrust_stderr_n:.2g} N per "
                         f"rotor, a = {c.curve_factor:.3g}, tau_m = "
                         f"{c.motor_time_constant_s * 1e3:.1f} ms (from {c.signal})")
        if a.thrust_coefficient is not None:
            se = f" ± {f.thrust_coefficient_stderr:.2g}" if f is not None else ""
            parts.append(f"k_t = {a.thrust_coefficient:.4g}{se} N s^2")
        if f is not None and f.torque_coefficient is not None:
            parts.append(f.torque_coefficient.note)
        if f is not None and f.positions_m is not None:
            parts.append("arms " + ", ".join(f"{np.hypot(*p):.3g}" for p in f.positions_m)
                         + " m, spin directions "
                         + str(a.spin_directions.astype(int).tolist()))
        return "; ".join(parts)

    def uncertainty(self) -> str:
        """The covariance method actually used (same for every flight group)."""
        for g in self.groups.values():
            if g.uncertainty:
                return g.uncertainty
        return self.options.uncertainty

    def to_json(self) -> dict:
        """The ``spinid fit logs --json`` object (see the CLI help for the keys)."""
        out: dict = {}
        for name, g in self.groups.items():
            diag_only = name == "D_over_m" and self.options.drag_structure == "diagonal"

            def shape(a, diag_only=diag_only):
                if a is None:
                    return None
                return np.diag(a).tolist() if diag_only else np.asarray(a).tolist()

            out[name] = shape(g.value)
            out[f"{name}_stderr"] = shape(g.stderr)
            out[f"{name}_ci95"] = (None if g.value is None
                                   else [shape(g.ci95_low), shape(g.ci95_high)])
            out[f"{name}_reason"] = g.reason
            if g.note:
                out[f"{name}_note"] = g.note
        out["spin"] = None if self.spin is None else {**self.spin.as_dict(), "log": self.spin_log}
        out["spin_stderr"] = self.spin_stderr
        out["spin_reason"] = self.spin_reason
        out["uncertainty"] = self.uncertainty()
        out["identifiability"] = {d.name: d.as_dict() for g in self.groups.values()
                                  for d in g.diagnostics}
        out["allocation"] = {**self.allocation.as_dict(),
                             **(self.allocation_fit.as_dict() if self.allocation_fit else {})}
        out["selection"] = {"note": self.selection.note, "n_selected": self.selection.n_selected,
                            "n_usable": self.selection.n_usable}
        out["input"] = self.input
        out["scores_r2"] = self.scores
        out["scores_r2_rows"] = self.scores_rows
        out["warnings"] = self.warnings
        out["time_alignment"] = (None if self.time_alignment is None
                                 else self.time_alignment.as_dict())
        out["regressors"] = self.options.regressors
        if self.aero_model is not None:
            out["aero_model"] = aero_model_dict(self.aero_model)
        out["notes"] = self.notes
        out["logs"] = self.logs
        out["airframe"] = self.airframe.source
        return out


def _spin(tables: Sequence[pd.DataFrame], options: FitOptions):
    """Best steady-hover spin estimate over the logs (result, log index, reason if none)."""
    if options.window is not None:
        return estimate_spin_rate(tables[0], options.window, options.window_s), 0, None
    best, reasons = None, []
    for k, tab in enumerate(tables):
        try:
            res = estimate_spin_rate(tab, None, options.window_s)
        except IdentificationError as exc:
            reasons.append(str(exc))
            continue
        if best is None or res.omega_z_std_radps < best[0].omega_z_std_radps:
            best = (res, k)
    if best is None:
        more = f" (and the same for {len(reasons) - 1} more log(s))" if len(reasons) > 1 else ""
        return None, None, reasons[0] + more
    return best[0], best[1], None


def _spin_stderr(table: pd.DataFrame, res: SpinRateResult, uncertainty: str) -> dict:
    """HAC (or block-bootstrap) standard error of the window mean and of ``T_s``."""
    t = table[S.TIME].to_numpy(dtype=float)
    wz = table[S.ANGULAR_RATE[2]].to_numpy(dtype=float)
    rows = (t >= res.window[0]) & (t <= res.window[1]) & np.isfinite(wz)
    f = fit_linear(np.ones((int(rows.sum()), 1)), wz[rows], uncertainty=uncertainty)
    se = float(f.stderr[0, 0])
    om = abs(res.omega_z_mean_radps)
    return {"omega_z_mean": se, "T_s": 2.0 * math.pi * se / om**2 if om > 0 else None}


#: airborne when the summed squared motor commands exceed this fraction of their typical
#: in-flight value (logs without rotor speeds)
COMMAND_AIRBORNE_RATIO = 0.6
#: an input logged at less than this fraction of the table rate is warned about
LOW_INPUT_RATE_FRACTION = 0.2


def log_parameters(tables: Sequence[pd.DataFrame]) -> dict:
    """The log parameters (``attrs["spinid"]["parameters"]``) of the first table that has
    any (PX4: PWM range, THR_MDL_FAC, CA_ROTOR geometry)."""
    for tab in tables:
        params = tab.attrs.get("spinid", {}).get("parameters") or {}
        if params:
            return params
    return {}


def input_rate_warnings(tables: Sequence[pd.DataFrame], kind: str) -> list[str]:
    """Warnings for a model input (rotor speeds or motor commands) logged far below the
    table rate, with the effect that has on the fit."""
    out = []
    for k, tab in enumerate(tables):
        meta = tab.attrs.get("spinid", {})
        rate = meta.get("rate_hz")
        sigs = meta.get("signals", {})
        names = ("motor_cmd", "motor_pwm") if kind == "motor" else ("rotor_speed",)
        for name in names:
            native = sigs.get(name, {}).get("native_rate_hz")
            if not rate or not native or native >= LOW_INPUT_RATE_FRACTION * rate:
                continue
            out.append(f"{table_source(tab, k)}: {name} ({sigs[name].get('topic')}) is logged "
                       f"at {native:.3g} Hz against the {rate:.4g} Hz table: it is held or "
                       f"interpolated between samples, so rotor thrusts and moments above "
                       f"~{native / 2:.2g} Hz are missing; expect the allocation (k_t, moment "
                       "map, motor lag) biased toward the slow mean, low R^2 of the moment rows "
                       "and c, A_v, B_omega absorbing the unmodelled fast moments")
            break
    return out


def _allocation(data: FlightData, usable: np.ndarray, airframe: Airframe,
                options: FitOptions, tables, commands: bool):
    """The allocation of the fit (see :class:`FitOptions.allocation`) with its notes and
    warnings: ``(model, AllocationFit or None, {"notes": [...], "warnings": [...]})``."""
    mode = options.allocation
    check_choice("--allocation", mode, ALLOCATIONS)
    notes, warns = [], []
    notes.append("mass and inertia from the airframe"
                 + (" (PX4 logs do not record them)" if log_parameters(tables) else ""))
    warns += geometry_warnings(airframe, log_parameters(tables))
    alloc_fit = None
    if commands:
        if mode == "full":
            raise IdentificationError(
                f"{data.source}: --allocation full identifies the moment map from rotor "
                "speeds, and this log has motor commands only; use auto or thrust (geometry "
                "from the airframe)")
        rate = _native_rate(tables, ("motor_cmd", "motor_pwm"))
        cmd = CommandThrustEstimator(airframe, log_parameters(tables), options.uncertainty,
                                     options.seed, command_rate_hz=rate).fit(data, usable).result_
        notes.append(cmd.note())
        lo, hi = GAIN_RATIO_LIMITS
        if not lo <= cmd.dynamic_gain_ratio <= hi:
            warns.append(f"thrust from motor commands: the commands' gain on the measured "
                         f"acceleration's variations is {cmd.dynamic_gain_ratio:.3g} x their "
                         f"hover gain (outside {lo:g}-{hi:g}): either the thrust curve "
                         f"({cmd.curve_source}) does not fit this vehicle or, below 1, the "
                         "logged command is a sparse sample of a faster one (aliased "
                         "controller activity acts as regressor noise); f_max holds at hover, "
                         "thrust changes away from it are mis-scaled")
        if cmd.r2 < MIN_FORCE_R2:
            warns.append(f"thrust from motor commands: the vertical force balance has R^2 "
                         f"{cmd.r2:.3f} (< {MIN_FORCE_R2:g}); the commands explain little of "
                         "the measured vertical acceleration")
        alloc = AllocationModel.from_airframe(airframe, command=cmd)
    else:
        if mode == "auto":
            mode = "airframe" if airframe.thrust_coefficient_n_s2 is not None else "thrust"
        if mode == "airframe":
            alloc = AllocationModel.from_airframe(airframe)
        else:
            alloc_fit = AllocationEstimator(airframe, mode, options.uncertainty, options.seed,
                                            differentiator=options.differentiator
                                            ).fit(data, usable).result_
            alloc = alloc_fit.model
            if mode == "full":
                warns += check_identified_map(alloc_fit, airframe)
    if mode != "airframe" and mode != "full":
        kappa = TorqueCoefficientEstimator(airframe, alloc, options.uncertainty, options.seed,
                                           differentiator=options.differentiator
                                           ).fit(data, usable).result_
        notes.append(kappa.note)
        if kappa.determined:
            alloc = replace(alloc, matrix=_with_kappa(alloc.matrix, airframe, kappa.value),
                            source=alloc.source + ", kappa_tau")
            alloc_fit = alloc_fit and replace(alloc_fit, model=alloc)
        alloc_fit = alloc_fit and replace(alloc_fit, torque_coefficient=kappa)
    return alloc, alloc_fit, {"notes": notes, "warnings": warns}


def _with_kappa(M: np.ndarray, airframe: Airframe, kappa: float) -> np.ndarray:
    out = M.copy()
    out[3] = -airframe.rotor_spin_directions * kappa
    return out


def _native_rate(tables, names) -> float | None:
    for tab in tables:
        sigs = tab.attrs.get("spinid", {}).get("signals", {})
        for n in names:
            if sigs.get(n, {}).get("native_rate_hz"):
                return float(sigs[n]["native_rate_hz"])
    return None


#: below this R^2 the vertical force balance of the command model is warned about
MIN_FORCE_R2 = 0.3
#: dynamic / hover gain of the command model outside these limits is warned about
GAIN_RATIO_LIMITS = (0.7, 1.4)


def fit_logs(tables: pd.DataFrame | Sequence[pd.DataFrame], airframe: Airframe,
             options: FitOptions | None = None) -> FitReport:
    """Identify ``D/m``, ``c``, ``A_v``, ``B_omega`` and the spin rate from canonical tables.

    Raises
    ------
    LogError
        A log lacks rotor speeds or another required column.
    IdentificationError
        Too little airborne data, or an explicit spin window that is not in the log.
    """
    options = options or FitOptions()
    tables = [tables] if isinstance(tables, pd.DataFrame) else list(tables)
    library = (None if options.regressors == "paper"
               else resolve_library(options.regressors, options.drag_structure,
                                   airframe.n_rotors))
    FlightData.check_tables(tables, airframe.n_rotors, need_rotors=True)  # input errors first
    aligned, offset = align_tables(tables, options.time_offset)
    data = FlightData.from_tables(aligned, airframe.n_rotors, need_rotors=True)
    del aligned                # its advanced columns are copied into ``data``: freed here
    release_free_memory()
    data.require("omega_dot", "eta_omega of eq. (10)")
    commands = data.rotor_speed is None        # thrust from motor commands
    if commands and library is not None:
        raise IdentificationError(f"{data.source}: --regressors {options.regressors} needs "
                                  "logged rotor speeds (the residuals and rotor-level terms "
                                  "use them); this log has motor commands only")
    activity = None
    if commands:
        u = CommandThrustEstimator(airframe, log_parameters(tables)).commands(data)
        activity = np.sum(np.clip(u, 0, None) ** 2, axis=1)
    # commands rise before lift-off (ground contact holds the vehicle): a stricter
    # airborne threshold keeps take-off and landing out of the force balance
    usable = usable_mask(data, activity=activity,
                         airborne_ratio=COMMAND_AIRBORNE_RATIO if commands else 0.2)
    refuse_empty_logs(data, usable, tables)
    dt = float(np.median(np.diff(data.t))) if data.n > 1 else 0.0
    if usable.sum() * dt < MIN_DURATION_S:
        raise IdentificationError(
            f"{data.source}: too short: {usable.sum() * dt:.2f} s of usable airborne samples, "
            f"need at least {MIN_DURATION_S:g} s")
    if options.select == "excited":
        selection = select_excited(data, usable)
    else:
        selection = Selection(usable.copy(), int(usable.sum()), (),
                              f"all {int(usable.sum())} usable samples")

    notes = [f"selection: {selection.note}", offset.note()]
    notes += [n for tab in tables for n in tab.attrs.get("spinid", {}).get("notes", [])]
    warnings = input_rate_warnings(tables, "motor" if commands else "rotor_speed")
    alloc, alloc_fit, more = _allocation(data, usable, airframe, options, tables, commands)
    notes += more["notes"]
    warnings += more["warnings"]
    if commands:
        notes.append("tau_ip omitted: rotor speeds not logged (eq. 7 needs them)")
    elif alloc.rotor_inertia is None:
        notes.append("tau_ip omitted: rotor inertia unknown (rotors.rotor_inertia_kg_m2)")
    elif data.rotor_accel is None:
        notes.append("tau_ip without spin-up term: log has no rotor accelerations")
    if not data.has_velocity:
        notes.append("no velocity and no position in the log: D/m and A_v cannot be "
                     "determined; c and B_omega fitted without them")

    kw = dict(loss=options.loss, uncertainty=options.uncertainty, seed=options.seed,
              min_velocity_mps=options.min_velocity_mps)
    drag = DragEstimator(airframe, alloc, structure=options.drag_structure,
                         nonnegative=options.nonnegative_drag, **kw).fit(data, selection.mask)
    diff, rate = options.differentiator, 1.0 / float(np.median(np.diff(data.t)))
    notes.append("rotational residual: tau, tau_ip, omega x J omega and the regressors "
                 f"smoothed by omega_dot's {diff.summary(rate)}")
    resid = RotationalResidualEstimator(airframe, alloc, min_rate_radps=options.min_rate_radps,
                                        differentiator=diff, **kw).fit(data, selection.mask)
    sel = selection.mask
    scores = {"drag": drag.score(data, sel) if drag.drag_.identified else float("nan"),
              "residual": resid.score(data, sel)}
    rows = {"drag": drag.score_rows(data, "xyz", sel) if drag.drag_.identified else {},
            "residual": resid.score_rows(data, ("roll", "pitch", "yaw"), sel)}
    aero_model = None
    if library is not None:
        aero_model = AeroModelEstimator(airframe, library, alloc, uncertainty=options.uncertainty,
                                        seed=options.seed, differentiator=diff
                                        ).fit(data, selection.mask)
        scores["aero_model"] = aero_model.score(data, sel)

    spin, spin_idx, spin_reason = _spin(tables, options)
    spin_se = spin_log = None
    if spin is not None:
        spin_log = table_source(tables[spin_idx], spin_idx)
        spin_se = _spin_stderr(tables[spin_idx], spin, options.uncertainty)
    return FitReport(
        logs=[table_source(t, k) for k, t in enumerate(tables)], airframe=airframe,
        options=options, data=data, selection=selection, allocation=alloc,
        allocation_fit=alloc_fit, drag=drag.drag_, residual=resid.groups_, spin=spin,
        spin_stderr=spin_se, spin_reason=spin_reason, spin_log=spin_log, notes=notes,
        scores=scores, drag_estimator=drag, residual_estimator=resid, time_alignment=offset,
        warnings=warnings, scores_rows=rows, input="motor commands" if commands
        else "rotor_speed",
        aero_model=aero_model)


def aero_model_dict(est: AeroModelEstimator) -> dict:
    """The ``[aero_model]`` table of the params TOML / the ``--json`` ``aero_model`` key:
    the library description, every term (value, uncertainty, identifiability, selection)
    and the cross-validation."""
    return {"library": est.library.describe(), "arm_length_m": est.arm_length(),
            "terms": {t.name: t.as_dict() for t in est.terms_},
            "cross_validation": None if est.cv_ is None else est.cv_.as_dict(),
            "uncertainty": None if est.fit_ is None else est.fit_.uncertainty}
