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

from spinid.identify.aero_model import AeroModelEstimator, FittedAeroModel
from spinid.identify.allocation import AllocationEstimator, AllocationModel
from spinid.identify.bench import fit_bench, read_bench_csv
from spinid.identify.data import FlightData
from spinid.identify.drag import DragEstimator
from spinid.identify.motor import MotorLagEstimator
from spinid.identify.params import read_aero_model, read_allocation, write_params
from spinid.identify.pipeline import FitOptions, FitReport, fit_logs
from spinid.identify.residual import RotationalResidualEstimator
from spinid.identify.spin import SpinRateEstimator, SpinRateResult, estimate_spin_rate

__all__ = [
    "AeroModelEstimator", "FittedAeroModel", "read_aero_model",
    "AllocationEstimator", "AllocationModel", "DragEstimator", "FitOptions", "FitReport",
    "FlightData", "MotorLagEstimator", "RotationalResidualEstimator", "SpinRateEstimator",
    "SpinRateResult", "estimate_spin_rate", "fit_bench", "fit_logs", "read_allocation",
    "read_bench_csv", "write_params",
]
