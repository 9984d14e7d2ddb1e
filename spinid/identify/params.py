"""The fitted-parameter TOML written by ``spinid fit logs`` and read by ``--params``.

Layout (``load_airframe(af, params=path)`` merges ``[aero]`` only; the other tables are
ignored by it and read by :func:`read_allocation` / humans)::

    [aero]                       # identified groups only; unidentifiable ones are absent
    drag_over_mass_per_s = [..]  # D/m: 3 values (diagonal) or 3 x 3   [1/s]
    residual_bias_n_m = [..]     # c                                     [N m]
    residual_velocity_n_s = [[..]]   # A_v                               [N s]
    residual_rate_n_m_s = [[..]]     # B_omega                           [N m s]

    [stderr]                     # same keys: standard errors
    [ci95_low] / [ci95_high]     # same keys: 95 % interval bounds
    [spin]                       # omega_z_mean_radps, omega_z_std_radps, T_s_s, window_s,
                                 # omega_z_mean_stderr_radps, T_s_stderr_s, log
    [allocation]                 # only when identified: k_t, M (4 x N), spin directions, I_r
    [diagnostics]                # uncertainty method, selection, notes, not_identified
                                 # (group -> reason), identifiability (group -> numbers)
    [aero_model]                 # only with --regressors rotor-aero|FILE.toml:
                                 # library (to rebuild it), terms.<name> (value, stderr, ci95,
                                 # unit, selected, separability, reason), cross_validation
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import tomli_w

from spinid.atomic import atomic_write_text
from spinid.errors import IdentificationError
from spinid.identify.aero_model import FittedAeroModel
from spinid.identify.allocation import AllocationModel
from spinid.identify.features import library_from_dict
from spinid.identify.pipeline import FitReport, aero_model_dict
from spinid.model.airframe import AERO_BOUNDS, MIN_DRAG_DIAGONAL_PER_S, read_toml

#: group name -> [aero] key
AERO_KEYS = {"D_over_m": "drag_over_mass_per_s", "c": "residual_bias_n_m",
             "A_v": "residual_velocity_n_s", "B_omega": "residual_rate_n_m_s"}
#: the [aero] key whose physical bound a paper term of [aero_model] shares, by term group
PAPER_TERM_BOUNDS = {group: f"aero.{key}" for group, key in AERO_KEYS.items()}


def _tolist(a, diagonal: bool) -> list:
    a = np.asarray(a, dtype=float)
    return np.diag(a).tolist() if diagonal else a.tolist()


def _zero_nan(g):
    """``g`` with NaN entries (undetermined axes) set to 0."""
    z = {k: np.nan_to_num(getattr(g, k)) for k in ("value", "stderr", "ci95_low", "ci95_high")}
    return replace(g, **z)


def params_document(report: FitReport) -> dict:
    """The params TOML of a fit as a dictionary."""
    doc: dict = {"aero": {}, "stderr": {}, "ci95_low": {}, "ci95_high": {}}
    not_identified = {}
    for name, g in report.groups.items():
        key = AERO_KEYS[name]
        if not g.identified:
            not_identified[name] = g.reason or "not identifiable"
            continue
        diag = name == "D_over_m" and report.options.drag_structure == "diagonal"
        if np.isnan(np.diag(g.value) if diag else g.value).any():
            # axes the data do not determine: no drag modelled on them (0), said below
            not_identified[f"{name} (axes written as 0)"] = g.note or "not identifiable"
            g = _zero_nan(g)
        doc["aero"][key] = _tolist(g.value, diag)
        doc["stderr"][key] = _tolist(g.stderr, diag)
        doc["ci95_low"][key] = _tolist(g.ci95_low, diag)
        doc["ci95_high"][key] = _tolist(g.ci95_high, diag)
    if report.spin is not None:
        s = report.spin
        doc["spin"] = {"omega_z_mean_radps": s.omega_z_mean_radps,
                       "omega_z_std_radps": s.omega_z_std_radps, "T_s_s": s.T_s_s,
                       "window_s": list(s.window), "log": report.spin_log}
        doc["spin"]["omega_z_mean_stderr_radps"] = report.spin_stderr["omega_z_mean"]
        if report.spin_stderr["T_s"] is not None:
            doc["spin"]["T_s_stderr_s"] = report.spin_stderr["T_s"]
    if report.allocation.source != "airframe":
        doc["allocation"] = report.allocation.as_dict()
        if report.allocation_fit is not None:
            doc["allocation"]["fit"] = report.allocation_fit.as_dict()
    diag = {"uncertainty": report.uncertainty(), "selection": report.selection.note,
            "notes": report.notes, "logs": report.logs, "airframe": report.airframe.source,
            "input": report.input, "warnings": report.warnings}
    if report.spin_reason:
        diag["spin_reason"] = report.spin_reason
    if not_identified:
        diag["not_identified"] = not_identified
    diag["identifiability"] = {d.name: d.as_dict() for g in report.groups.values()
                               for d in g.diagnostics}
    doc["diagnostics"] = diag
    if report.aero_model is not None:
        doc["aero_model"] = _drop_none(aero_model_dict(report.aero_model))
    # keep [aero] even when empty so the file stays mergeable with --params
    return {k: v for k, v in doc.items() if v != {} or k == "aero"}


def _drop_none(obj):
    """TOML has no null: drop ``None`` values (recursively)."""
    if isinstance(obj, dict):
        return {k: _drop_none(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, list):
        return [_drop_none(v) for v in obj]
    return obj


def write_params(report: FitReport, path: str | Path) -> None:
    """Write the params TOML of ``report`` to ``path`` (atomically)."""
    header = ("# Fitted by `spinid fit logs` (paper Sec. IV-B). [aero] is merged by "
              "--params;\n# the other tables are diagnostics and are ignored when merging.\n")
    atomic_write_text(path, header + tomli_w.dumps(params_document(report)))


def read_allocation(path: str | Path) -> AllocationModel | None:
    """The identified allocation stored in a params file, or ``None`` when it has none."""
    doc = read_toml(path)
    if "allocation" not in doc:
        return None
    return AllocationModel.from_dict(doc["allocation"], where=f"{path}: [allocation]")


def read_aero_model(path: str | Path) -> FittedAeroModel | None:
    """The fitted regressor library of a params file (``[aero_model]``), or ``None``."""
    doc = read_toml(path)
    if "aero_model" not in doc:
        return None
    where = f"{path}: [aero_model]"
    tbl = doc["aero_model"]
    try:
        library = library_from_dict(tbl["library"], where)
        coefs = {name: float(t["value"]) for name, t in tbl["terms"].items()
                 if t.get("selected")}
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise IdentificationError(f"{where}: malformed table ({exc})") from None
    unknown = set(coefs) - set(library.names)
    if unknown:
        raise IdentificationError(f"{where}: terms {', '.join(sorted(unknown))} are not in "
                                  "its library")
    _check_values(coefs, {t.name: t.unit for t in library.terms()}, where)
    return FittedAeroModel(library, coefs)


def _check_values(coefs: dict[str, float], units: dict[str, str], where: str) -> None:
    """Every value finite; the paper's terms within the bounds ``[aero]`` enforces
    (:data:`spinid.model.airframe.AERO_BOUNDS`, the D/m diagonal above
    :data:`~spinid.model.airframe.MIN_DRAG_DIAGONAL_PER_S`)."""
    for name, value in coefs.items():
        if not math.isfinite(value):
            raise IdentificationError(f"{where}: terms.{name}.value is NaN or Inf")
        group, _, axes = name.rpartition("_")
        key = PAPER_TERM_BOUNDS.get(group)
        if key is None:
            continue
        if abs(value) > AERO_BOUNDS[key]:
            raise IdentificationError(f"{where}: terms.{name}.value = {value:g} is outside the "
                                      f"physical bound |value| <= {AERO_BOUNDS[key]:g} "
                                      f"{units[name]} of {key}")
        if group == "D_over_m" and axes[:1] == axes[1:] and value < MIN_DRAG_DIAGONAL_PER_S:
            raise IdentificationError(f"{where}: terms.{name}.value = {value:g} 1/s is below "
                                      f"{MIN_DRAG_DIAGONAL_PER_S:g} 1/s (negative drag: the "
                                      "model diverges)")
