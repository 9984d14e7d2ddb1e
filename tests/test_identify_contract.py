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
    AllocationEstimator,
    DragEstimator,
    MotorLagEstimator,
    RotationalResidualEstimator,
    SpinRateEstimator,
)
from spinid.identify.base import Estimator

AF = PAPER_II.with_aero(random_aero(np.random.default_rng(4), PAPER_II))

ESTIMATORS = {
    "drag": lambda: DragEstimator(AF),
    "residual": lambda: RotationalResidualEstimator(AF),
    "motor": lambda: MotorLagEstimator(AF),
    "allocation": lambda: AllocationEstimator(AF, mode="full"),
    "spin": lambda: SpinRateEstimator(AF),
}


@functools.cache
def _flight(hover: bool):
    (table,) = simulate(AF, seeds=[21], duration_s=16.0 if hover else 12.0, hover=hover)
    return table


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
