"""Consistent filtering of the equation-error regressions (eqs. 7, 10): derivatives from a
differentiator (:mod:`spinid.logs.derivatives`), every other term through its matched
smoother, so both sides of a regression have the same bandwidth (the linear model survives a
common linear filter). Every run of gap-free samples of a segment is filtered on its own
(:meth:`~spinid.logs.derivatives.Differentiator.per_segment`), so a table is differentiated
whole before rows are cut.
"""

from __future__ import annotations

import numpy as np

from spinid.logs.derivatives import Differentiator


def omega_dot(data, differentiator: Differentiator | None, what: str) -> np.ndarray:
    """``omega_dot`` [rad/s^2]: ``differentiator`` applied to ``omega`` per segment, or the
    table's (``None``)."""
    if differentiator is None:
        return data.require("omega_dot", what)
    return differentiator.per_segment(data.omega, data.t, data.segment)


def rotor_accel(data, differentiator: Differentiator) -> np.ndarray | None:
    """Rotor accelerations ``varpi_dot`` [rad/s^2] by ``differentiator`` per segment
    (``None`` without logged rotor speeds)."""
    if data.rotor_speed is None:
        return None
    return differentiator.per_segment(data.rotor_speed, data.t, data.segment)


def smooth_except(x: np.ndarray, derivative_part: np.ndarray, data,
                  differentiator: Differentiator, *, overwrite: bool = False) -> np.ndarray:
    """``x`` with every term but ``derivative_part`` (the terms already filtered by
    ``differentiator``) passed through its matched smoother. ``overwrite``: ``x`` is the
    caller's to give up (a writeable float array) and is filtered in place."""
    smooth = differentiator.per_segment(
        np.subtract(x, derivative_part, out=x if overwrite else None), data.t, data.segment,
        deriv=0, overwrite=True)
    smooth += derivative_part
    return smooth


def matched_smoothing(eta_omega: np.ndarray, regressors: np.ndarray, data,
                      differentiator: Differentiator, inertia: np.ndarray, *,
                      overwrite: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """``eta_omega`` of eq. (10) with every term but ``J omega_dot`` (already filtered by the
    differentiator), and the regressors, passed through ``differentiator``'s matched
    smoother. ``overwrite``: both arrays are the caller's to give up (writeable floats) and
    are filtered in place, so a long log's are not held twice."""
    J_wd = omega_dot(data, differentiator, "") @ np.asarray(inertia).T
    return (smooth_except(eta_omega, -J_wd, data, differentiator, overwrite=overwrite),
            differentiator.per_segment(regressors, data.t, data.segment, deriv=0,
                                       overwrite=overwrite))
