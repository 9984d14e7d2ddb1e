"""Identifiability of parameter groups from the information matrix of a linear fit.

For a group ``G`` of regressor columns, the data determine its coefficients only through the
part of ``X_G`` that the *other* regressors ``X_O`` cannot explain. Its conditional
information per sample is the Schur complement

    S_G = X_G^T (I - P_O) X_G / n,        P_O = X_O (X_O^T X_O)^+ X_O^T,

whose smallest eigenvalue ``lambda_min`` says how strongly the least-excited direction of the
group was excited. ``sqrt(lambda_min)`` has the unit of the regressor (m/s for body velocity,
rad/s for body rate), so it is compared with a physical threshold: a hover log with a few
cm/s of velocity jitter cannot determine ``A_v`` no matter how many samples it has (paper
Sec. IV-B: "flight segments with sufficient translational and rotational excitation").
The condition number of ``S_G`` (within-group collinearity) is reported alongside.

A group that is not excited on its own is left out of the fit; a group that is excited
but confounded with another stays in the fit (so that leaving it out cannot bias its
partners) and is reported as not identifiable. Either way it never gets a number.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GroupSpec:
    """A parameter group: its regressor columns, unit and excitation threshold."""

    name: str
    columns: tuple[int, ...]
    threshold: float
    unit: str
    labels: tuple[str, ...]


@dataclass(frozen=True)
class GroupDiagnostics:
    """Identifiability of one group (see the module docstring)."""

    name: str
    excitation: float
    lambda_min: float
    condition_number: float
    threshold: float
    unit: str
    weakest_direction: tuple[float, ...]
    identifiable: bool
    reason: str | None

    def as_dict(self) -> dict:
        """JSON/TOML-friendly dictionary."""
        return {"excitation": self.excitation, "lambda_min": self.lambda_min,
                "condition_number": self.condition_number, "threshold": self.threshold,
                "unit": self.unit, "weakest_direction": list(self.weakest_direction),
                "identifiable": self.identifiable, "reason": self.reason or ""}


def conditional_information(X: np.ndarray, cols, other_cols) -> np.ndarray:
    """``S_G`` of the module docstring: information per sample of ``cols`` given ``other_cols``."""
    XG = X[:, list(cols)]
    if len(other_cols):
        XO = X[:, list(other_cols)]
        XG = XG - XO @ np.linalg.lstsq(XO, XG, rcond=None)[0]
    return XG.T @ XG / max(X.shape[0], 1)


def _diagnose(X, spec: GroupSpec, others, partners: str | None) -> GroupDiagnostics:
    """Diagnose ``spec`` given the ``others`` columns; ``partners`` names the other groups
    among them (``None`` = only the always-fitted columns: a test of its own excitation)."""
    S = conditional_information(X, spec.columns, others)
    evals, evecs = np.linalg.eigh(S)
    lam = float(max(evals[0], 0.0))
    cond = float(evals[-1] / evals[0]) if evals[0] > 0 else float("inf")
    direction = evecs[:, 0] * np.sign(evecs[np.argmax(np.abs(evecs[:, 0])), 0])
    exc = float(np.sqrt(lam))
    ok = exc >= spec.threshold
    reason = None
    if not ok:
        where = ", ".join(f"{c:+.2f} {lab}" for c, lab in zip(direction, spec.labels,
                                                                strict=True))
        what = (f"excitation {exc:.3g} {spec.unit} RMS along [{where}] is below "
                f"{spec.threshold:g} {spec.unit}")
        if partners is None:
            reason = f"{spec.name} not identifiable: {what}; fly segments with more excitation"
        else:
            reason = (f"{spec.name} not identifiable: cannot be separated from {partners} "
                      f"({what} after removing what {partners} explain); fly more varied "
                      "segments")
    return GroupDiagnostics(spec.name, exc, lam, cond, spec.threshold, spec.unit,
                            tuple(float(d) for d in direction), ok, reason)


def assess_groups(X: np.ndarray, groups: list[GroupSpec],
                  always: tuple[int, ...] = ()) -> tuple[dict[str, GroupDiagnostics], list[int]]:
    """Diagnose every group in two steps.

    1. *Own excitation*: each group given only the ``always`` columns. A group failing here
       barely varies (e.g. ``A_v`` in hover) and is left out of the fit; whatever constant
       part it has is absorbed by the always-fitted columns (the bias ``c``).
    2. *Separability*: each remaining group given ``always`` and all other remaining groups.
       A group failing here is excited but confounded with another; it is **kept in the
       fit** (so it does not bias its partners) but reported as not identifiable.

    Parameters
    ----------
    X : (n, p) regressor matrix
    groups : the assessable groups
    always : columns that stay in the fit unconditionally (e.g. the bias of eq. 8)

    Returns
    -------
    diagnostics : name -> :class:`GroupDiagnostics`
    columns : the regressor columns to fit, sorted
    """
    if X.shape[0] == 0:
        raise ValueError("no samples to assess")
    result: dict[str, GroupDiagnostics] = {}
    excited = []
    for spec in groups:
        d = _diagnose(X, spec, list(always), None)
        if d.identifiable:
            excited.append(spec)
        else:
            result[spec.name] = d
    for spec in excited:
        partners = [o for o in excited if o is not spec]
        others = list(always) + [c for o in partners for c in o.columns]
        names = " and ".join(o.name for o in partners) if partners else None
        result[spec.name] = _diagnose(X, spec, others, names)
    cols = sorted(set(always) | {c for spec in excited for c in spec.columns})
    return {g.name: result[g.name] for g in groups}, cols
