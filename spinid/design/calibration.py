"""Calibrate the simulator's uncertainty profile against SEVERAL measured prototype rows.

A designer flies the prototypes they have, measures them (``spinid metrics``, or the paper's
bundled Table II) and fits ONE :class:`~spinid.sim.uncertainty.UncertaintyProfile` to all
rows at once. Each row is simulated with the sweep's own runs at that prototype's alpha (a
steady hover and the lemniscate at every measured speed, seeded as :mod:`spinid.design.plan`
seeds the sweep), on that prototype's own airframe file when it has one.

Loss (a negative log posterior up to a constant)::

    L = sum_rows sum_q ( ln(sim_q / meas_q) / LOG_SD )^2  +  sum_k ( (theta_k - mu_k) / s_k )^2

over the quantities ``q`` a row has among e_RMSE at each speed, Delta f_RMS and U95 at the
highest speed and the hover mean and sigma of Omega_z; :data:`LOG_SD` is the stated
model-error scale of one quantity. The second sum is the prior of each searched parameter
(:class:`Parameter`: physical bounds, prior mean and spread a user can measure or look up).

Yaw damping is re-fitted with the mechanisms present, to a fixed point: the mechanisms add a
yaw torque ``tau_x(Omega)`` that changes where a hover settles, and it grows with the spin
(the uncompensated lever arm's does), so a law re-fitted at one hover's rate misses the
measured rate. For every candidate the hovers are flown under the current law ``D_k`` (the
law fitted to the measured rates, :mod:`spinid.model.yaw_damping`, kind chosen by
leave-one-out, or the incumbent's law for a neighbour); each settled rate ``Omega_k`` gives a
sample ``tau_x(Omega_k) = D_k(Omega_k) - tau_res`` per row; ``tau_x`` at the measured rate is
the secant through the two samples nearest to it (the one sample at first), and ``D_{k+1}``
is fitted to ``tau_res + tau_x(Omega_meas)`` at the measured rates. Iterations stop when
``D`` moves by less than :data:`LAW_TOLERANCE` at every measured rate (the last flown law is
kept) or after :data:`LAW_ITERATIONS` hovers (the flown law whose hovers are nearest to the
measured rates is kept); the residual miss is in the loss through Omega_z. The re-fitted law
travels in the profile (``[yaw_law]``).

Search: coordinate descent on the parameters of :data:`SEARCH` (each step: all neighbours
``theta_k +- step_k`` of the incumbent, every run of every neighbour in one parallel batch,
each neighbour's law iteration starting from the incumbent's law; steps halve after each
pass), at most ``max_evaluations`` profiles. A run already flown (same profile, law and task)
is reused, so the hovers of a law's last iteration are the candidate's hovers. Runs whose
flight diverges make a candidate's loss infinite.

:func:`leave_one_out` calibrates on all rows but one and predicts the held-out row.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from spinid.config import DEFAULT_AIRFRAME, HOVER_DURATION_S
from spinid.design.compare import PAPER_TABLE, load_measured_table
from spinid.design.executor import ExecutorConfig, TaskRunner
from spinid.design.plan import HOVER, LEMNISCATE, SweepPlan
from spinid.design.runs import run_task
from spinid.design.table import sweep_table
from spinid.errors import DesignError, SpinidError
from spinid.model.airframe import PROTOTYPES, Airframe, load_airframe
from spinid.model.allocation import residual_yaw_torque
from spinid.model.yaw_damping import YawDampingLaw, compare_laws, fit_yaw_damping
from spinid.sim import mechanisms
from spinid.sim.flown import FlownModel
from spinid.sim.mechanisms import Mechanism
from spinid.sim.uncertainty import UncertaintyProfile

#: model-error scale of one quantity in log space (a 25 % miss costs one unit)
LOG_SD = 0.25
#: most hovers per candidate in the yaw-law fixed-point iteration (module docstring)
LAW_ITERATIONS = 5
#: the iteration has converged when the law's torque at every measured rate moves by less
#: than this (relative; about the same relative change of the hover rate)
LAW_TOLERANCE = 0.02
#: quantities of a leave-one-out prediction (the sweep table's columns)
PREDICTED = ("e_rmse_2_m", "e_rmse_3_m", "e_rmse_4_m", "e_rmse_5_m", "df_rms_5_n", "u95_5",
             "omega_z_mean_radps", "omega_z_std_radps", "T_s_s")


@dataclass(frozen=True)
class Parameter:
    """One searched profile parameter: physical bounds, prior and coordinate step."""

    name: str
    lower: float
    upper: float
    prior_mean: float
    prior_sd: float
    step: float
    quantum: float
    basis: str

    def snap(self, value: float) -> float:
        """``value`` clipped to the bounds and rounded to a multiple of ``quantum``."""
        v = min(max(value, self.lower), self.upper)
        return round(round(v / self.quantum) * self.quantum, 12)

    @classmethod
    def of(cls, m: Mechanism) -> Parameter:
        """The searched parameter of a registered mechanism (:mod:`spinid.sim.mechanisms`):
        its physical bounds, prior, step, grid and source."""
        return cls(m.name, *m.bounds, *m.prior, m.step, m.quantum, m.source)


#: the default search, built from the mechanism registry (each mechanism bounded and with a
#: prior from physics or a datasheet, never from Table II)
SEARCH = tuple(Parameter.of(m) for m in mechanisms.searched())
#: settings held fixed unless the user sets them (not calibrated), from the registry
FIXED = mechanisms.calibration_fixed()


@dataclass(frozen=True)
class SearchSpace:
    """Searched parameters and the fixed settings of every candidate profile."""

    parameters: tuple[Parameter, ...] = SEARCH
    fixed: Mapping[str, object] = field(default_factory=lambda: dict(FIXED))

    def __post_init__(self) -> None:
        names = [p.name for p in self.parameters]
        if len(set(names)) != len(names):
            raise DesignError("calibration: a parameter is searched twice")
        both = sorted(set(names) & set(self.fixed))
        if both:
            raise DesignError(f"calibration: {', '.join(both)} both fixed and searched")
        for p in self.parameters:
            if not (p.lower <= p.prior_mean <= p.upper and p.prior_sd > 0 and p.step > 0
                    and p.quantum > 0):
                raise DesignError(f"calibration: parameter {p.name} needs lower <= prior mean "
                                  "<= upper and positive prior sd, step and quantum")
        UncertaintyProfile(**self.fixed, **self.start())        # validates names and values

    def start(self) -> dict[str, float]:
        """The prior means (snapped to the search grid)."""
        return {p.name: p.snap(p.prior_mean) for p in self.parameters}

    def profile(self, point: Mapping[str, float], law: YawDampingLaw | None = None,
                name: str = "candidate") -> UncertaintyProfile:
        """The profile of a point of the search."""
        return UncertaintyProfile(**self.fixed, **point, yaw_law=law, name=name)

    def prior_penalty(self, point: Mapping[str, float]) -> float:
        """``sum_k ((theta_k - mu_k) / s_k)^2``."""
        return float(sum(((point[p.name] - p.prior_mean) / p.prior_sd) ** 2
                         for p in self.parameters))

    def neighbours(self, point: Mapping[str, float], p: Parameter,
                   step: float) -> list[dict[str, float]]:
        """``point`` with ``p`` moved by ``-step`` and ``+step`` (snapped; new points only)."""
        out = []
        for v in (point[p.name] - step, point[p.name] + step):
            v = p.snap(v)
            if v != point[p.name] and all(v != q[p.name] for q in out):
                out.append({**point, p.name: v})
        return out


@dataclass(frozen=True)
class MeasuredRow:
    """One prototype's measured lemniscate row and the airframe it was flown with."""

    prototype: str
    airframe: Airframe = field(repr=False)
    values: dict[str, float]

    @property
    def alpha(self) -> float:
        """The prototype's rear-arm parameter."""
        return float(self.airframe.alpha)

    @property
    def speeds_mps(self) -> tuple[float, ...]:
        """Reference speeds with a measured e_RMSE."""
        return tuple(sorted(float(k[len("e_rmse_"):-2]) for k in self.values
                            if k.startswith("e_rmse_")))

    def targets(self) -> dict[str, float]:
        """The loss's quantities: e_RMSE per speed, Delta f_RMS and U95 at the top speed,
        the hover mean and sigma of Omega_z."""
        top = f"{max(self.speeds_mps):g}"
        keys = [f"e_rmse_{v:g}_m" for v in self.speeds_mps] + [
            f"df_rms_{top}_n", f"u95_{top}", "omega_z_mean_radps", "omega_z_std_radps"]
        return {k: self.values[k] for k in keys if k in self.values}


def measured_rows(prototypes: Sequence[str], table: str | Path = PAPER_TABLE,
                  airframes: Mapping[str, str] | None = None,
                  base: str = DEFAULT_AIRFRAME) -> list[MeasuredRow]:
    """The lemniscate rows of ``prototypes`` from a measured table (paper Table II layout).

    Each row is flown on ``airframes[prototype]`` (a TOML path) when given, else the bundled
    prototype file of that name (I, II, III), else ``base`` at the row's alpha. Cells are
    numbers (integers too) or numeric text; an empty quantity cell is a quantity not
    measured. A prototype with several lemniscate rows, an alpha that is missing, NaN or
    outside (0, 1), and a cell that is text or infinite are refused naming the table.
    """
    from spinid.validate.flight_metrics import check_columns

    df = load_measured_table(table)
    check_columns(df, str(table))
    airframes = dict(airframes or {})
    unknown = sorted(set(airframes) - set(prototypes))
    if unknown:
        raise DesignError(f"--airframe-file: {', '.join(unknown)} is not among --prototype")
    if len(set(prototypes)) != len(prototypes) or not prototypes:
        raise DesignError("--prototype: give distinct prototype names (e.g. I,II,III)")
    rows = []
    for name in prototypes:
        sel = df[(df["task"] == LEMNISCATE) & (df["prototype"].astype(str) == name)]
        if sel.empty:
            raise DesignError(f"--prototype: {name!r} has no lemniscate row in {table} "
                              f"(it has {', '.join(map(str, df['prototype'].unique()))})")
        if len(sel) > 1:
            raise DesignError(f"{table}: prototype {name!r} has {len(sel)} lemniscate rows; "
                              "keep one")
        r = sel.iloc[0]
        cells = {k: _measured_cell(r[k], f"{table}: row {name!r}, column {k!r}")
                 for k in r.index if k not in ("task", "prototype")}
        alpha = cells.pop("alpha")
        if alpha is None or not 0.0 < alpha < 1.0:
            raise DesignError(f"{table}: row {name!r}, column 'alpha': must be a number in "
                              f"(0, 1) (got {str(r['alpha']).strip() or 'an empty cell'})")
        cells.pop("tau_n", None)
        values = {k: v for k, v in cells.items() if v is not None}
        if "omega_z_mean_radps" not in values or not any(k.startswith("e_rmse_")
                                                         for k in values):
            raise DesignError(f"{table}: row {name!r} needs omega_z_mean_radps and at least "
                              "one e_rmse_<v>_m")
        src = airframes.get(name) or (name if name in PROTOTYPES else None)
        af = (load_airframe(src) if src is not None else load_airframe(base))
        af = af.with_alpha(alpha) if abs(af.alpha - alpha) > 1e-9 else af
        rows.append(MeasuredRow(name, af, values))
    return rows


def _measured_cell(cell, where: str) -> float | None:
    """A measured-table cell as a finite float; None when empty (NaN)."""
    if isinstance(cell, str):
        try:
            cell = float(cell.strip()) if cell.strip() else math.nan
        except ValueError:
            raise DesignError(f"{where}: {cell!r} is not a number") from None
    if isinstance(cell, bool | np.bool_) or not isinstance(cell, int | float | np.number):
        raise DesignError(f"{where}: {str(cell)!r} is not a number")
    value = float(cell)
    if math.isnan(value):
        return None
    if not math.isfinite(value):
        raise DesignError(f"{where}: {value} is not finite")
    return value


@dataclass(frozen=True)
class RunSettings:
    """How each row is simulated (the sweep's settings)."""

    n_seeds: int = 1
    base_seed: int = 0
    hover_duration_s: float = HOVER_DURATION_S
    flight_duration_s: float | None = None
    #: the identified model every row's truth flies (``--params``, :mod:`spinid.sim.flown`)
    flown: FlownModel | None = None


@dataclass(frozen=True)
class Evaluation:
    """One candidate profile: its point, re-fitted law, simulated rows and loss."""

    point: dict[str, float]
    law: YawDampingLaw | None
    simulated: dict[str, dict[str, float]]
    data_loss: float
    prior_loss: float

    @property
    def loss(self) -> float:
        """Data plus prior term."""
        return self.data_loss + self.prior_loss


def measured_law(rows: Sequence[MeasuredRow]) -> YawDampingLaw:
    """The yaw-damping law of the rows' measured hover rates (eq. 3 per row's airframe; kind
    by leave-one-out with >= 3 rows, else linear)."""
    tau, omega = _pairs(rows)
    if len(rows) >= 3:
        return compare_laws(tau, omega).law
    return fit_yaw_damping(tau, omega, "linear")


def _pairs(rows: Sequence[MeasuredRow]) -> tuple[np.ndarray, np.ndarray]:
    return (np.array([residual_yaw_torque(r.airframe) for r in rows]),
            np.array([r.values["omega_z_mean_radps"] for r in rows]))


def mechanism_torque(samples: Sequence[tuple[float, float]], omega_target: float) -> float:
    """The mechanisms' extra yaw torque [N m] at ``omega_target`` from ``(Omega_sim, tau_x)``
    samples of one row: the secant through the two samples nearest to the target (the nearest
    one alone when they are closer than 2 % of it in rate, or there is one)."""
    near = sorted(samples, key=lambda s: abs(s[0] - omega_target))
    (w1, t1) = near[0]
    if len(near) < 2 or abs(near[1][0] - w1) < 0.02 * abs(omega_target):
        return float(t1)
    (w2, t2) = near[1]
    return float(t1 + (t2 - t1) / (w2 - w1) * (omega_target - w1))


def refit_law(kind: str, rows: Sequence[MeasuredRow],
              samples: Sequence[Sequence[tuple[float, float]]]) -> YawDampingLaw:
    """One fixed-point step: the law of ``kind`` balancing each row's eq.-(3) torque plus the
    mechanisms' torque at its measured rate, ``tau_res + tau_x(Omega_meas) = D(Omega_meas)``;
    ``samples[j]`` are row ``j``'s ``(Omega_sim, D_k(Omega_sim) - tau_res)`` (module
    docstring)."""
    tau, omega = _pairs(rows)
    extra = np.array([mechanism_torque(s, w) for s, w in zip(samples, omega, strict=True)])
    return fit_yaw_damping(tau + extra, omega, kind)


def _moved(new: YawDampingLaw, old: YawDampingLaw, omega: np.ndarray) -> float:
    """Largest relative change of the law's torque at the measured rates."""
    d_old = np.asarray(old.torque(omega), dtype=float)
    return float(np.max(np.abs(np.asarray(new.torque(omega)) / d_old - 1.0)))


@dataclass(frozen=True)
class RunFailure:
    """A run that cannot be measured, and why (named when no candidate gives a loss)."""

    task: str
    cause: str


def _run(item):
    """Worker: ``(tag, profile, task) -> RunOutcome``, or a :class:`RunFailure` if it cannot
    be measured (a diverged flight, an error of the run). A hover that never settles keeps
    the sweep's flagged gyro statistics of its last 12 s (:func:`spinid.design.runs.run_task`),
    as the sweep reports it."""
    _, profile, task = item
    try:
        out = run_task(task, profile)
    except SpinidError as exc:
        return RunFailure(task.key.label(), str(exc))
    if out.metrics.get("diverged"):
        return RunFailure(task.key.label(), "the flight diverged")
    return out


class Evaluator:
    """Simulates candidate profiles on the measured rows, every batch on one runner; a run
    already flown (same profile, law, row and task) is taken from the cache."""

    def __init__(self, rows: Sequence[MeasuredRow], space: SearchSpace, settings: RunSettings,
                 runner: TaskRunner) -> None:
        self.rows, self.space, self.settings, self.runner = list(rows), space, settings, runner
        self.law0 = measured_law(self.rows)
        self.n_runs = 0
        self.law_iterations: list[int] = []
        self._cache: dict = {}

    def _plan(self, row: MeasuredRow, law: YawDampingLaw) -> SweepPlan:
        s = self.settings
        return SweepPlan(row.airframe, (row.alpha,), row.speeds_mps, n_seeds=s.n_seeds,
                         base_seed=s.base_seed, hover_duration_s=s.hover_duration_s,
                         flight_duration_s=s.flight_duration_s, yaw_law=law, flown=s.flown)

    def _batch(self, items: list, desc: str) -> dict:
        """``{(tag, run key): outcome}`` of ``items = [((i, j), profile, task)]``."""
        def cache_key(it):
            return (it[1], it[0][1], it[2].key)

        todo = [it for it in items if cache_key(it) not in self._cache]
        if todo:
            self.n_runs += len(todo)
            done = self.runner.run(_run, todo, key=lambda it: (it[0], it[2].key),
                                   desc=desc).results
            self._cache.update({cache_key(it): done[it[0], it[2].key] for it in todo})
        return {(it[0], it[2].key): self._cache[cache_key(it)] for it in items}

    def failures(self) -> list[RunFailure]:
        """Every run flown so far that could not be measured."""
        return [o for o in self._cache.values() if isinstance(o, RunFailure)]

    def simulate(self, profiles: Sequence[UncertaintyProfile]) -> list[dict | None]:
        """Each profile (with its law) on every row: ``{prototype: sweep-table row}`` or
        ``None`` when a run is unusable."""
        items, plans = [], {}
        for i, prof in enumerate(profiles):
            for j, row in enumerate(self.rows):
                plans[i, j] = self._plan(row, prof.yaw_law)
                items += [((i, j), prof, t) for t in plans[i, j].survey_tasks()]
        done = self._batch(items, "calibration runs")
        out = []
        for i in range(len(profiles)):
            sims = {}
            for j, row in enumerate(self.rows):
                got = {k: o for (tag, k), o in done.items() if tag == (i, j)}
                if any(isinstance(o, RunFailure) for o in got.values()):
                    break
                sims[row.prototype] = sweep_table(got, plans[i, j]).iloc[0].to_dict()
            out.append(sims if len(sims) == len(self.rows) else None)
        return out

    def _hover_rates(self, points: Sequence[Mapping[str, float]], laws: Mapping[int, YawDampingLaw]
                     ) -> dict[int, np.ndarray | None]:
        """Mean hover rate per row of each point ``i`` flown under ``laws[i]``."""
        items = []
        for i, law in laws.items():
            prof = self.space.profile(points[i], law)
            for j, row in enumerate(self.rows):
                items += [((i, j), prof, t) for t in self._plan(row, law).survey_tasks()
                          if t.key.task == HOVER]
        done = self._batch(items, "yaw-law hovers")
        out = {}
        for i in laws:
            spins = [[o for (tag, _), o in done.items() if tag == (i, j)]
                     for j in range(len(self.rows))]
            out[i] = (None if any(isinstance(o, RunFailure) for s in spins for o in s) else
                      np.array([np.mean([o.spin["omega_z_mean_radps"] for o in s])
                                for s in spins]))
        return out

    def refit(self, points: Sequence[Mapping[str, float]],
              starts: Sequence[YawDampingLaw] | None = None) -> list[YawDampingLaw | None]:
        """Each point's yaw law iterated to its fixed point (module docstring), all points'
        hovers of one iteration in one batch; ``starts``: first laws (default: the
        measured-rate law)."""
        tau, measured = _pairs(self.rows)
        laws = dict(enumerate(starts or [self.law0] * len(points)))
        samples = {i: [[] for _ in self.rows] for i in laws}
        flown: dict[int, list[tuple[float, YawDampingLaw]]] = {i: [] for i in laws}
        final: dict[int, YawDampingLaw | None] = {}
        for _ in range(LAW_ITERATIONS):
            for i, omega in self._hover_rates(points, laws).items():
                law = laws.pop(i)
                if omega is None:
                    final[i] = None
                    continue
                flown[i].append((float(np.sqrt(np.mean(np.log(omega / measured) ** 2))), law))
                for j, w in enumerate(omega):
                    samples[i][j].append((float(w), float(law.torque(w)) - float(tau[j])))
                try:
                    new = refit_law(law.kind, self.rows, samples[i])
                except SpinidError:
                    new = None
                if new is None or _moved(new, law, measured) < LAW_TOLERANCE:
                    final[i] = law
                else:
                    laws[i] = new
            if not laws:
                break
        for i in laws:                       # not converged: the flown law nearest the rates
            final[i] = min(flown[i], key=lambda f: f[0])[1]
        self.law_iterations += [len(flown[i]) for i in sorted(flown)]
        return [final[i] for i in range(len(points))]

    def evaluate(self, points: Sequence[Mapping[str, float]],
                 starts: Sequence[YawDampingLaw] | None = None) -> list[Evaluation]:
        """Loss of every point (module docstring)."""
        laws = self.refit(points, starts)
        profiles = [self.space.profile(pt, law) for pt, law in zip(points, laws, strict=True)]
        ok = [k for k, law in enumerate(laws) if law is not None]
        sims = dict(zip(ok, self.simulate([profiles[k] for k in ok]), strict=True))
        out = []
        for k, pt in enumerate(points):
            sim = sims.get(k)
            data = math.inf if sim is None else data_loss(sim, self.rows)
            out.append(Evaluation(dict(pt), laws[k], sim or {}, data,
                                  self.space.prior_penalty(pt)))
        return out


def data_loss(simulated: Mapping[str, Mapping[str, float]],
              rows: Sequence[MeasuredRow]) -> float:
    """``sum_rows sum_q (ln(sim/meas) / LOG_SD)^2`` (``inf`` if any value is unusable)."""
    total = 0.0
    for row in rows:
        sim = simulated.get(row.prototype, {})
        for q, m in row.targets().items():
            s = sim.get(q, math.nan)
            if not (np.isfinite(s) and s > 0 and m > 0):
                return math.inf
            total += (math.log(s / m) / LOG_SD) ** 2
    return total


@dataclass(frozen=True)
class CalibrationResult:
    """The best profile, the rows, every evaluation and the wall time."""

    profile: UncertaintyProfile
    rows: tuple[MeasuredRow, ...]
    best: Evaluation
    history: tuple[Evaluation, ...] = field(repr=False)
    elapsed_s: float = 0.0
    n_runs: int = 0

    @property
    def prototypes(self) -> tuple[str, ...]:
        """The calibration rows' prototypes."""
        return tuple(r.prototype for r in self.rows)

    def fit_table(self) -> pd.DataFrame:
        """Measured vs simulated at the optimum, one line per (prototype, quantity)."""
        lines = []
        for row in self.rows:
            sim = self.best.simulated.get(row.prototype, {})
            for q in dict.fromkeys((*row.targets(), "omega_z_mean_radps")):
                m, s = row.values.get(q, math.nan), sim.get(q, math.nan)
                lines.append({"prototype": row.prototype, "quantity": q, "measured": m,
                              "simulated": s, "ratio": s / m if m else math.nan})
        return pd.DataFrame(lines)

    def history_table(self) -> pd.DataFrame:
        """Every evaluated point with its losses."""
        return pd.DataFrame([{**e.point, "data_loss": e.data_loss, "prior_loss": e.prior_loss,
                              "loss": e.loss} for e in self.history])

    def text(self) -> str:
        """Plain-text summary: rows, optimum, fit."""
        b = self.best
        return "\n".join([
            f"Calibration of one uncertainty profile against the MEASURED rows of prototype(s) "
            f"{', '.join(self.prototypes)} at once:",
            f"  best: {self.profile.describe()}",
            f"  loss {b.loss:.3f} = data {b.data_loss:.3f} + prior {b.prior_loss:.3f} "
            f"({len(self.history)} profiles, {self.n_runs} runs in {self.elapsed_s:.0f} s)",
            self.fit_table().to_string(index=False, float_format=lambda v: f"{v:.3f}")])


def coordinate_search(evaluator: Evaluator, max_evaluations: int = 30,
                      max_passes: int = 2) -> tuple[Evaluation, list[Evaluation]]:
    """Coordinate descent from the prior means (module docstring)."""
    space = evaluator.space
    best = evaluator.evaluate([space.start()])[0]
    history = [best]
    steps = {p.name: p.step for p in space.parameters}
    for _ in range(max_passes):
        for p in space.parameters:
            cands = space.neighbours(best.point, p, steps[p.name])
            cands = cands[:max(0, max_evaluations - len(history))]
            if not cands:
                continue
            evals = evaluator.evaluate(cands, [best.law or evaluator.law0] * len(cands))
            history += evals
            top = min(evals, key=lambda e: e.loss)
            if top.loss < best.loss:
                best = top
        steps = {k: max(v / 2, next(p.quantum for p in space.parameters if p.name == k))
                 for k, v in steps.items()}
    return best, history


def calibrate(rows: Sequence[MeasuredRow], space: SearchSpace | None = None,
              settings: RunSettings | None = None, executor: ExecutorConfig | None = None, *,
              max_evaluations: int = 30, max_passes: int = 2,
              source: str = str(PAPER_TABLE)) -> CalibrationResult:
    """Fit one profile to all ``rows`` (module docstring)."""
    space, settings = space or SearchSpace(), settings or RunSettings()
    if not rows:
        raise DesignError("calibration: no measured rows")
    t0 = time.perf_counter()
    with TaskRunner(executor or ExecutorConfig()) as runner:
        ev = Evaluator(rows, space, settings, runner)
        best, history = coordinate_search(ev, max_evaluations, max_passes)
    if not math.isfinite(best.loss):
        failed = ev.failures()
        why = (f": {len(failed)} of {ev.n_runs} runs failed, e.g. {failed[0].task}: "
               f"{failed[0].cause}" if failed else "")
        raise DesignError(f"calibration: no candidate profile gave measurable runs{why}")
    names = ", ".join(r.prototype for r in rows)
    elapsed = time.perf_counter() - t0
    provenance = {
        "prototypes": [r.prototype for r in rows],
        "method": f"coordinate search ({len(history)} profiles, {max_passes} passes), loss = "
                  f"sum over rows and quantities of (ln(sim/measured)/{LOG_SD:g})^2 + "
                  "sum of squared prior z-scores; yaw damping re-fitted with the mechanisms "
                  "present, iterated to a fixed point of the hover rates",
        "calibrated_against": f"measured lemniscate rows of prototype(s) {names} "
                              f"({source}); all are in-sample",
        "reference_file": str(source),
        "targets": {r.prototype: r.targets() for r in rows},
        "simulated_at_best": {p: {q: float(v) for q, v in s.items()
                                  if isinstance(v, int | float) and q != "alpha"}
                              for p, s in best.simulated.items()},
        "loss": best.loss, "data_loss": best.data_loss, "prior_loss": best.prior_loss,
        "search": {p.name: {"bounds": [p.lower, p.upper], "prior_mean": p.prior_mean,
                            "prior_sd": p.prior_sd, "basis": p.basis}
                   for p in space.parameters},
        "fixed": dict(space.fixed), "n_seeds": settings.n_seeds,
        "base_seed": settings.base_seed, "hover_duration_s": settings.hover_duration_s,
        "flight_duration_s": settings.flight_duration_s if settings.flight_duration_s
        is not None else "simulator default (ramp + one lap)",
        "yaw_law": best.law.describe(), "elapsed_s": elapsed, "runs": ev.n_runs,
        "law_hovers_per_candidate": float(np.mean(ev.law_iterations)),
    }
    profile = dataclasses.replace(space.profile(best.point, best.law,
                                                name=f"calibrated on prototypes {names}"),
                                  provenance=provenance)
    return CalibrationResult(profile, tuple(rows), best, tuple(history), elapsed, ev.n_runs)


def predict_row(profile: UncertaintyProfile, row: MeasuredRow,
                settings: RunSettings | None = None,
                executor: ExecutorConfig | None = None) -> dict[str, float]:
    """The simulated row of ``row``'s prototype under ``profile`` (its law included)."""
    with TaskRunner(executor or ExecutorConfig()) as runner:
        ev = Evaluator([row], SearchSpace((), {}), settings or RunSettings(), runner)
        sim = ev.simulate([profile])[0]
    if sim is None:
        raise DesignError(f"prototype {row.prototype}: a flight under the profile diverged")
    return {q: float(v) for q, v in sim[row.prototype].items()
            if isinstance(v, int | float) and q in PREDICTED}


def leave_one_out(rows: Sequence[MeasuredRow], space: SearchSpace | None = None,
                  settings: RunSettings | None = None, executor: ExecutorConfig | None = None,
                  **search) -> list[dict]:
    """For each row: calibrate on the others, predict it; ``{held_out, predicted, measured,
    log_ratio}`` keyed by the sweep table's columns."""
    if len(rows) < 2:
        raise DesignError("--leave-one-out: needs at least two prototypes")
    out = []
    for held in rows:
        others = [r for r in rows if r is not held]
        fit = calibrate(others, space, settings, executor, **search)
        pred = predict_row(fit.profile, held, settings, executor)
        meas = {q: held.values[q] for q in PREDICTED if q in held.values}
        if "omega_z_mean_radps" in meas:
            meas.setdefault("T_s_s", 2 * math.pi / abs(meas["omega_z_mean_radps"]))
        pred = {q: v for q, v in pred.items() if q in meas}
        out.append({"held_out": held.prototype, "calibrated_on": fit.prototypes,
                    "predicted": pred, "measured": meas,
                    "log_ratio": {q: math.log(pred[q] / meas[q]) for q in pred
                                  if pred[q] > 0 and meas[q] > 0},
                    "profile": fit.profile.describe(), "elapsed_s": fit.elapsed_s})
    return out
