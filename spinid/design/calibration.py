"""Calibrate the simulator's uncertainty profile against ONE prototype's measured row.

The three parameters of :class:`~spinid.sim.uncertainty.UncertaintyProfile` (estimator latency,
turbulence intensity, truth/nominal drag ratio) are chosen by an exhaustive grid search: at
every grid point the sweep's own runs for that prototype's alpha (a steady hover and the
lemniscate at each reference speed, seeded exactly as :mod:`spinid.design.plan` seeds the
sweep) are simulated and measured with the sweep's table code, and the point minimising

    L = mean_q ( ln(simulated_q / measured_q) )^2

over the quantities :data:`TARGETS` of the paper's measured Table II row (e_RMSE at 2-5 m/s,
Delta f_RMS and U95 at 5 m/s, hover sigma(Omega_z)) wins. Equal weights in log space make a
factor-of-two miss cost the same on every quantity. Only that one row is read; the other
prototypes' rows stay out-of-sample for the sweep that uses the profile. Grid points whose
runs cannot be measured (no steady-hover window, non-finite metric) get ``L = inf``.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from spinid.design.compare import load_paper_table
from spinid.design.executor import ExecutorConfig, TaskRunner
from spinid.design.plan import LEMNISCATE, SweepPlan
from spinid.design.runs import run_task
from spinid.design.spin_model import spin_model_from_paper
from spinid.design.table import sweep_table
from spinid.errors import DesignError, SpinidError
from spinid.model.airframe import Airframe, load_airframe
from spinid.sim.inner import LoopRates
from spinid.sim.sensors import latency_ticks
from spinid.sim.uncertainty import OPTIONAL, PARAMETERS, UncertaintyProfile

#: measured quantities the loss compares (columns of the paper's reference table)
TARGETS = ("e_rmse_2_m", "e_rmse_3_m", "e_rmse_4_m", "e_rmse_5_m", "df_rms_5_n", "u95_5",
           "omega_z_std_radps")
SPEEDS_MPS = (2.0, 3.0, 4.0, 5.0)


@dataclass(frozen=True)
class CalibrationGrid:
    """Candidate values of each profile parameter (the grid is their Cartesian product).

    Latencies are multiples of the 2 ms inner-loop period, from the simulator's 4 ms default
    to 34 ms (LiDAR-inertial estimators publish 10-50 ms behind); turbulence up to 1 m/s
    (indoor arena with rotor recirculation); drag ratio 1-4.
    """

    estimator_latency_s: tuple[float, ...] = (0.004, 0.012, 0.020, 0.026, 0.030, 0.034)
    turbulence_mps: tuple[float, ...] = (0.0, 0.5, 1.0)
    drag_ratio: tuple[float, ...] = (1.0, 2.0, 3.0, 4.0)
    attitude_latency_s: tuple[float | None, ...] = (None,)
    rotor_thrust_noise: tuple[float, ...] = (0.0,)

    def __post_init__(self) -> None:
        for name in self.axes:
            if not getattr(self, name):
                raise DesignError(f"calibration grid: no value for {name}")
        tick_hz = LoopRates().indi_hz
        for lat in (*self.estimator_latency_s,
                    *(v for v in self.attitude_latency_s if v is not None)):
            latency_ticks(float(lat), tick_hz)

    @property
    def axes(self) -> tuple[str, ...]:
        """Every profile parameter the grid spans: required, then optional."""
        return (*PARAMETERS, *OPTIONAL)

    def profiles(self) -> list[UncertaintyProfile]:
        """Every grid point as a profile (validated), in lexicographic order."""
        axes = [getattr(self, name) for name in self.axes]
        return [UncertaintyProfile(**{k: None if v is None else float(v)
                                      for k, v in zip(self.axes, point, strict=True)},
                                   name=f"grid#{i}")
                for i, point in enumerate(itertools.product(*axes))]

    def as_dict(self) -> dict[str, list[float]]:
        """The grid's axes by parameter name (optional axes only when they vary from the
        default; ``None`` entries are left out)."""
        out = {}
        for name in self.axes:
            vals = getattr(self, name)
            if name in PARAMETERS or tuple(vals) != (OPTIONAL[name],):
                out[name] = [float(v) for v in vals if v is not None]
        return out


@dataclass(frozen=True)
class CalibrationResult:
    """The best profile, the target row and every grid point's simulated metrics and loss."""

    profile: UncertaintyProfile
    prototype: str
    target: dict[str, float]
    grid: pd.DataFrame = field(repr=False)
    elapsed_s: float = 0.0

    def text(self) -> str:
        """Plain-text summary: target, best point, the ten best grid points."""
        best = self.grid.nsmallest(10, "loss")
        cols = [c for c in (*PARAMETERS, *OPTIONAL) if c in self.grid] + [*TARGETS, "loss"]
        loss = self.profile.provenance["loss"]
        lines = [f"Calibration of the uncertainty profile against prototype {self.prototype}'s "
                 "MEASURED Table II row only:",
                 "  target: " + ", ".join(f"{k} {v:.3f}" for k, v in self.target.items()),
                 f"  best:   {self.profile.describe()} (loss {loss:.4f})",
                 f"  {len(self.grid)} grid points in {self.elapsed_s:.1f} s; ten best:",
                 best[cols].to_string(index=False, float_format=lambda v: f"{v:.3f}")]
        return "\n".join(lines)


def calibration_loss(simulated: dict[str, float], target: dict[str, float]) -> float:
    """Mean squared log ratio over :data:`TARGETS` (``inf`` if any value is unusable)."""
    terms = []
    for q in TARGETS:
        s, m = simulated.get(q, math.nan), target[q]
        if not (np.isfinite(s) and s > 0 and m > 0):
            return math.inf
        terms.append(math.log(s / m) ** 2)
    return float(np.mean(terms))


def target_row(prototype: str) -> dict[str, float]:
    """The paper's measured lemniscate row of ``prototype`` restricted to :data:`TARGETS`."""
    paper = load_paper_table()
    row = paper[(paper["task"] == LEMNISCATE) & (paper["prototype"] == prototype)]
    if row.empty:
        raise DesignError(f"--prototype: {prototype!r} has no lemniscate row in the paper's "
                          f"table (choose {', '.join(paper['prototype'].unique())})")
    r = row.iloc[0]
    return {"alpha": float(r["alpha"]), **{q: float(r[q]) for q in TARGETS}}


def _run_point(item):
    """Worker: one (grid index, profile, task); ``None`` when the run cannot be measured."""
    _, profile, task = item
    try:
        return run_task(task, profile)
    except SpinidError:
        return None


def calibrate_uncertainty(prototype: str = "II", grid: CalibrationGrid | None = None, *,
                          base: Airframe | None = None, n_seeds: int = 1, base_seed: int = 0,
                          flight_duration_s: float | None = None,
                          hover_duration_s: float = 20.0,
                          executor: ExecutorConfig | None = None) -> CalibrationResult:
    """Grid-search the profile that best reproduces ``prototype``'s measured row.

    Parameters
    ----------
    prototype : str
        Paper prototype whose row is the calibration target (the only row read).
    grid : CalibrationGrid, optional
    base : Airframe, optional
        Tricopter whose alpha is set to the prototype's (default: the sweep's default base,
        prototype II), so the runs are those of ``spinid sweep-alpha`` at that alpha.
    n_seeds, base_seed, flight_duration_s, hover_duration_s :
        As in :class:`~spinid.design.plan.SweepPlan` (same seeds as the sweep).
    executor : ExecutorConfig, optional
    """
    grid = grid or CalibrationGrid()
    base = base if base is not None else load_airframe("II")
    target = target_row(prototype)
    alpha = target.pop("alpha")
    law = spin_model_from_paper(base, "auto", (prototype,)).law
    plan = SweepPlan(base, (alpha,), SPEEDS_MPS, n_seeds=n_seeds, base_seed=base_seed,
                     hover_duration_s=hover_duration_s, flight_duration_s=flight_duration_s,
                     yaw_law=law)
    profiles = grid.profiles()
    tasks = plan.survey_tasks()
    items = [(i, p, t) for i, p in enumerate(profiles) for t in tasks]
    t0 = time.perf_counter()
    with TaskRunner(executor or ExecutorConfig(), max_tasks=len(items)) as runner:
        done = runner.run(_run_point, items,
                          key=lambda it: (it[0], it[2].key), desc="calibration").results
    rows = []
    for i, p in enumerate(profiles):
        outcomes = {key: out for (j, key), out in done.items() if j == i}
        sim = _simulated(outcomes, plan)
        rows.append({**p.values, **{q: sim.get(q, math.nan) for q in TARGETS},
                     "loss": calibration_loss(sim, target)})
    table = pd.DataFrame(rows)
    if not np.isfinite(table["loss"]).any():
        raise DesignError("calibration: no grid point gave measurable runs")
    best = int(table["loss"].to_numpy().argmin())
    provenance = {
        "prototype": prototype,
        "method": "exhaustive grid search, loss = mean over targets of ln(sim/measured)^2",
        "calibrated_against": f"paper Table II, prototype {prototype} (alpha = {alpha:g}) "
                              "lemniscate row ONLY; other prototypes are out-of-sample",
        "reference_file": "spinid/data/reference/prototype_selection_paper.csv",
        "targets": target, "grid": grid.as_dict(), "n_grid_points": len(profiles),
        "n_seeds": n_seeds, "base_seed": base_seed, "speeds_mps": list(SPEEDS_MPS),
        "flight_duration_s": flight_duration_s if flight_duration_s is not None
        else "simulator default (ramp + one lap)",
        "hover_duration_s": hover_duration_s, "loss": float(table["loss"].iloc[best]),
        "simulated_at_best": {q: float(table[q].iloc[best]) for q in TARGETS},
        "yaw_law": law.describe(),
    }
    profile = dataclasses.replace(profiles[best], name=f"calibrated on prototype {prototype}",
                                  provenance=provenance)
    return CalibrationResult(profile, prototype, target, table, time.perf_counter() - t0)


def _simulated(outcomes: dict, plan: SweepPlan) -> dict[str, float]:
    """The sweep table's row of the calibration alpha, or ``{}`` if a run failed."""
    if not outcomes or any(o is None for o in outcomes.values()):
        return {}
    row = sweep_table(outcomes, plan).iloc[0]
    return {q: float(row[q]) for q in TARGETS if q in row}
