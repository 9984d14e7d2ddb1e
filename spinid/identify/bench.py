"""Rotor coefficients ``k_t`` and ``kappa_tau`` from a static thrust-stand CSV (Sec. IV-B).

CSV format (header row required, ``#`` starts a comment line, one row per steady operating
point of one rotor on a load cell)::

    rotor_speed_radps,thrust_n,torque_n_m
    800,0.42,0.0052
    ...

* ``rotor_speed_radps``: rotor angular speed [rad/s] (convert RPM with ``* 2 pi / 60``);
* ``thrust_n``: load-cell thrust along the rotor axis [N];
* ``torque_n_m`` (optional): load-cell reaction torque about the rotor axis [N m]. Its sign
  depends on the spin direction and the cell's orientation, so ``kappa_tau = |slope|``.

Fits, by least squares through the origin: ``thrust = k_t varpi^2`` and
``torque = +-kappa_tau thrust`` (so ``tau_z,i = -d_i kappa_tau f_i`` of eq. 1), with HAC
standard errors (a bench sweep is ordered, so residuals may be correlated).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from spinid.errors import IdentificationError, LogError
from spinid.identify.regression import fit_linear

BENCH_COLUMNS = ("rotor_speed_radps", "thrust_n", "torque_n_m")


@dataclass(frozen=True)
class BenchResult:
    """``k_t`` [N s^2] and ``kappa_tau`` [m] with standard errors and fit RMS."""

    thrust_coefficient_n_s2: float
    thrust_coefficient_stderr: float
    thrust_rms_n: float
    torque_coefficient_m: float | None
    torque_coefficient_stderr: float | None
    torque_rms_n_m: float | None
    n_points: int
    uncertainty: str

    def as_dict(self) -> dict:
        """For JSON/TOML output (``None`` entries dropped)."""
        return {k: v for k, v in self.__dict__.items() if v is not None}


def read_bench_csv(path: str | Path) -> pd.DataFrame:
    """Read and check a bench CSV (columns of :data:`BENCH_COLUMNS`)."""
    p = Path(path)
    if not p.exists():
        raise LogError(f"{p}: no such file")
    if not p.is_file():
        raise LogError(f"{p}: not a regular file (a directory or device); give a bench CSV")
    if p.stat().st_size == 0:
        raise LogError(f"{p}: empty file; expected a bench CSV with columns "
                       f"{', '.join(BENCH_COLUMNS)}")
    try:
        df = pd.read_csv(p, comment="#", skipinitialspace=True)
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as exc:
        raise LogError(f"{p}: not a readable CSV ({str(exc).splitlines()[0]})") from None
    for col in BENCH_COLUMNS[:2]:
        if col not in df.columns:
            raise LogError(f"{p}: missing column {col} (expected {', '.join(BENCH_COLUMNS)})")
    for col in [c for c in BENCH_COLUMNS if c in df.columns]:
        vals = pd.to_numeric(df[col], errors="coerce")
        bad = np.flatnonzero(~np.isfinite(vals.to_numpy(dtype=float)))
        if bad.size:
            raise LogError(f"{p}: column {col} row {bad[0] + 1} is not a finite number")
    df.attrs["spinid"] = {"sources": [{"path": str(p)}]}
    return df


def fit_bench(table: pd.DataFrame, uncertainty: str = "hac") -> BenchResult:
    """Fit ``k_t`` and (if the torque column is present) ``kappa_tau``."""
    src = table.attrs.get("spinid", {}).get("sources", [{"path": "<bench table>"}])[0]["path"]
    w = table["rotor_speed_radps"].to_numpy(dtype=float)
    f = table["thrust_n"].to_numpy(dtype=float)
    if w.size < 3 or np.ptp(w) <= 0:
        raise IdentificationError(f"{src}: need at least 3 bench points at different rotor "
                                  f"speeds (got {w.size})")
    kfit = fit_linear((w**2)[:, None], f, uncertainty=uncertainty)
    kt = float(kfit.coef[0, 0])
    if kt <= 0:
        raise IdentificationError(f"{src}: fitted k_t = {kt:.3g} is not positive "
                                  "(check the thrust_n sign and units)")
    kappa = kappa_se = torque_rms = None
    if "torque_n_m" in table.columns:
        tq = table["torque_n_m"].to_numpy(dtype=float)
        tfit = fit_linear(f[:, None], tq, uncertainty=uncertainty)
        kappa, kappa_se = abs(float(tfit.coef[0, 0])), float(tfit.stderr[0, 0])
        torque_rms = float(np.sqrt(np.mean(tfit.residual**2)))
    return BenchResult(kt, float(kfit.stderr[0, 0]), float(np.sqrt(np.mean(kfit.residual**2))),
                       kappa, kappa_se, torque_rms, int(w.size), kfit.uncertainty)
