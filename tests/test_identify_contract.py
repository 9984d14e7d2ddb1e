"""Every flight estimator follows the face of :mod:`spinid.identify.base`.

``fit`` returns the estimator itself and sets only attributes ending in ``_``; ``predict``
before ``fit`` raises; after it ``predict`` gives one row per sample of the modelled quantity,
``target`` the measured one, and ``score`` a finite number.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from test_identify_synth import PAPER_II, random_aero, simulate

from spinid.identify import (
    AeroModelEstimator,
    AllocationEstimator,
    DragEstimator,
    MotorLagEstimator,
    RotationalResidualEstimator,
    SpinRateEstimator,
    pipeline,
)
from spinid.identify.allocation import TorqueCoefficientEstimator
from spinid.identify.base import Estimator
from spinid.identify.commands import CommandThrustEstimator
from spinid.identify.features import resolve_library
from spinid.logs import schema as S
from spinid.logs.derivatives import SavitzkyGolay

AF = PAPER_II.with_aero(random_aero(np.random.default_rng(4), PAPER_II))

ESTIMATORS = {
    "drag": lambda: DragEstimator(AF),
    "residual": lambda: RotationalResidualEstimator(AF, differentiator=SavitzkyGolay()),
    "motor": lambda: MotorLagEstimator(AF),
    "allocation": lambda: AllocationEstimator(AF, mode="full"),
    "spin": lambda: SpinRateEstimator(AF),
    "torque_coefficient": lambda: TorqueCoefficientEstimator(AF),
    "command_thrust": lambda: CommandThrustEstimator(AF, {"THR_MDL_FAC": 0.0}),
    "aero_model": lambda: AeroModelEstimator(AF, resolve_library("rotor-aero", n_rotors=3),
                                             differentiator=SavitzkyGolay()),
}


def _subclasses(cls):
    for sub in cls.__subclasses__():
        yield sub
        yield from _subclasses(sub)


@functools.cache
def _flight(hover: bool):
    (table,) = simulate(AF, seeds=[21], duration_s=16.0 if hover else 12.0, hover=hover)
    # the thrust set-points as PX4 normalised commands (linear curve, f_max 4 N)
    table[S.motor_command(3)] = table[S.thrust_command(3)].to_numpy() / 4.0
    return table


def test_every_estimator_is_covered():
    """Every Estimator of the package (``fit logs`` imports them all) is in the contract."""
    assert pipeline.fit_logs
    assert set(_subclasses(Estimator)) == {type(make()) for make in ESTIMATORS.values()}


@pytest.mark.parametrize("name", sorted(ESTIMATORS))
def test_estimator_follows_the_base_face(name):
    est = ESTIMATORS[name]()
    assert isinstance(est, Estimator)
    table = _flight(hover=name == "spin")
    with pytest.raises(RuntimeError, match="not fitted"):
        est.predict(table)
    before = set(vars(est))
    assert est.fit(table) is est
    added = set(vars(est)) - before
    assert added and all(a.endswith("_") and not a.startswith("_") for a in added), added
    pred, meas = np.asarray(est.predict(table)), np.asarray(est.target(table))
    assert pred.shape[0] == meas.shape[0] == len(table)
    assert np.isfinite(est.score(table))
