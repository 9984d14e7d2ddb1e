"""System identification from flight logs (paper Sec. IV-B, eqs. 5-10; Sec. VI-B/C).

Estimators (scikit-learn-like ``fit`` / ``predict`` / ``score``, one module each):

* :class:`DragEstimator` - ``D/m`` from eq. (9);
* :class:`RotationalResidualEstimator` - ``c, A_v, B_omega`` from eqs. (8), (10);
* :class:`SpinRateEstimator` / :func:`estimate_spin_rate` - steady spin rate and ``T_s``;
* :func:`fit_bench` - ``k_t``, ``kappa_tau`` from a thrust-stand CSV;
* :class:`MotorLagEstimator` - ``tau_m`` of eq. (11);
* :class:`AllocationEstimator` - ``k_t`` and the moment map when the geometry is unknown;
* :class:`AeroModelEstimator` - the terms of a regressor library (:mod:`.features`: the
  paper's, rotor-level, or user terms) selected by leave-one-log-out error.

:func:`fit_logs` runs them all on canonical flight tables (``spinid fit logs``) and
:func:`write_params` writes the result for ``--params``. Uncertainty (HAC or block
bootstrap) is in :mod:`.regression`, identifiability in :mod:`.identifiability`.
"""

from importlib import import_module

#: public name -> the submodule defining it, imported on first use (so that the command line
#: can read :mod:`.options` without loading the estimators)
_PUBLIC = {
    "AeroModelEstimator": "aero_model", "FittedAeroModel": "aero_model",
    "AllocationEstimator": "allocation", "AllocationModel": "allocation",
    "fit_bench": "bench", "read_bench_csv": "bench", "FlightData": "data",
    "DragEstimator": "drag", "MotorLagEstimator": "motor", "read_aero_model": "params",
    "read_allocation": "params", "write_params": "params", "FitOptions": "options",
    "FitReport": "pipeline", "fit_logs": "pipeline",
    "RotationalResidualEstimator": "residual", "SpinRateEstimator": "spin",
    "SpinRateResult": "spin", "estimate_spin_rate": "spin",
}
__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    if name not in _PUBLIC:
        raise AttributeError(f"module 'spinid.identify' has no attribute {name!r}")
    return getattr(import_module(f"spinid.identify.{_PUBLIC[name]}"), name)
