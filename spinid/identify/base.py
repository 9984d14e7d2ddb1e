"""A small scikit-learn-like face shared by the flight estimators, and their result type.

``est.fit(data)`` returns ``est`` with fitted attributes ending in ``_``;
``est.predict(data)`` gives the modelled quantity, ``est.target(data)`` the measured one
(e.g. ``eta_D`` of eq. 9) and ``est.score(data)`` the coefficient of determination R^2 of
the prediction, pooled over axes. ``data`` is a canonical table, a list of them, or a
:class:`~spinid.identify.data.FlightData`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from spinid.identify.data import FlightData, as_flight_data
from spinid.identify.identifiability import GroupDiagnostics
from spinid.model.airframe import Airframe


def r_squared(y: np.ndarray, yhat: np.ndarray) -> float:
    """Coefficient of determination of ``yhat`` for ``y`` (columns pooled about their own
    means); NaN when ``y`` does not vary."""
    y, yhat = np.asarray(y, float), np.asarray(yhat, float)
    ss_tot = float(np.sum((y - y.mean(0)) ** 2))
    return 1.0 - float(np.sum((y - yhat) ** 2)) / ss_tot if ss_tot > 0 else float("nan")


@dataclass(frozen=True)
class GroupEstimate:
    """One parameter group (``D_over_m``, ``c``, ``A_v``, ``B_omega``) with its uncertainty.

    ``value`` is ``None`` when the data cannot determine the group; ``reason`` says why.
    ``note`` qualifies an estimated value (e.g. fitted without a non-excited group).
    """

    name: str
    value: np.ndarray | None
    stderr: np.ndarray | None
    ci95_low: np.ndarray | None
    ci95_high: np.ndarray | None
    diagnostics: tuple[GroupDiagnostics, ...]
    reason: str | None
    uncertainty: str
    note: str | None = None

    @property
    def identified(self) -> bool:
        """True when a value was estimated."""
        return self.value is not None

    @classmethod
    def missing(cls, name: str, reason: str, diagnostics=(), uncertainty: str = "") \
            -> GroupEstimate:
        """A group the data cannot determine."""
        return cls(name, None, None, None, None, tuple(diagnostics), reason, uncertainty)


class Estimator(ABC):
    """Base class: subclasses implement :meth:`fit`, :meth:`predict` and :meth:`target`."""

    def __init__(self, airframe: Airframe):
        self.airframe = airframe

    def _data(self, data, *, need_rotors: bool = True) -> FlightData:
        return as_flight_data(data, self.airframe.n_rotors, need_rotors=need_rotors)

    @abstractmethod
    def fit(self, data, mask: np.ndarray | None = None) -> Estimator:
        """Estimate the parameters from ``data`` (rows selected by ``mask``)."""

    @abstractmethod
    def predict(self, data) -> np.ndarray:
        """Modelled quantity per sample."""

    @abstractmethod
    def target(self, data) -> np.ndarray:
        """Measured quantity per sample (what :meth:`predict` models)."""

    def _pairs(self, data, mask) -> tuple[np.ndarray, np.ndarray]:
        """Finite rows of (target, prediction) selected by ``mask``, both (n, k)."""
        data = self._data(data)
        y = np.asarray(self.target(data), float).reshape(data.n, -1)
        yhat = np.asarray(self.predict(data), float).reshape(data.n, -1)
        ok = np.all(np.isfinite(y), 1) & np.all(np.isfinite(yhat), 1)
        if mask is not None:
            ok &= mask
        return y[ok], yhat[ok]

    def score(self, data, mask: np.ndarray | None = None) -> float:
        """R^2 of :meth:`predict` against :meth:`target`, pooled over axes (finite rows,
        selected by ``mask``: the whole ``data`` is evaluated, e.g. differentiated, first)."""
        return r_squared(*self._pairs(data, mask))

    def score_rows(self, data, labels, mask: np.ndarray | None = None) -> dict[str, float]:
        """R^2 of :meth:`predict` against :meth:`target` per output row (``labels`` name the
        columns, e.g. ``"xyz"``), on the rows ``mask`` selects."""
        y, yhat = self._pairs(data, mask)
        return {name: r_squared(y[:, j], yhat[:, j]) for j, name in enumerate(labels)}

    def _check_fitted(self) -> None:
        if not hasattr(self, "fit_"):
            raise RuntimeError(f"{type(self).__name__} is not fitted yet; call fit() first")
