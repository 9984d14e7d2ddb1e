"""Calibrate the simulator's uncertainty profile against SEVERAL measured prototype rows.

A designer flies the prototypes they have, measures them (``spinid metrics``, or the paper's
bundled Table II) and fits ONE posterior over the mechanisms of the search space to all rows
at once (Bayesian calibration, :mod:`spinid.design.posterior`):

1. a design of experiments of closed-loop runs over alpha, the yaw damping and the
   mechanisms within their bounds, flown on the sweep's runner and cached by recipe, and a
   Gaussian-process emulator of it with its error measured on held-out points
   (:mod:`spinid.design.emulator`);
2. the posterior of the mechanisms (priors of :data:`SEARCH`), each prototype's yaw-damping
   scale (issue 21.4) and the model discrepancy, sampled with emcee on the emulator; the
   likelihood scores every row jointly, so ratios between prototypes count (a discrepancy
   common to all rows is one term, not one per row);
3. the point estimate (the posterior sample of highest density, snapped to the mechanisms'
   grids) confirmed with real closed-loop runs of every row on its own airframe;
4. leave-one-out (:func:`calibrate` with ``leave_one_out``, :func:`held_out_entry`): the
   posterior of all rows but one predicts the held-out row's quantities as a median and a
   90 % interval of its measured value.

The profile TOML keeps the point estimate (``[uncertainty]``, ``[yaw_law]``), the posterior
samples (``[posterior]``) and the emulator (``[emulator]``) it was sampled on.
"""

from __future__ import annotations

import dataclasses
import json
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
from spinid.design.plan import LEMNISCATE, SweepPlan
from spinid.design.runs import run_task
from spinid.design.table import sweep_table
from spinid.errors import DesignError, SpinidError
from spinid.model.airframe import PROTOTYPES, Airframe, load_airframe
from spinid.model.yaw_damping import PrototypeYawLaw, YawDampingLaw
from spinid.sim import mechanisms
from spinid.sim.flown import FlownModel
from spinid.sim.mechanisms import Mechanism
from spinid.sim.uncertainty import UncertaintyProfile

#: quantities whose explained shares the text summary lists (the report lists all)
EXPLAINED_IN_TEXT = ("e_rmse_5_m", "df_rms_5_n", "u95_5")
#: quantities of a leave-one-out prediction (the sweep table's columns)
PREDICTED = ("e_rmse_2_m", "e_rmse_3_m", "e_rmse_4_m", "e_rmse_5_m", "df_rms_5_n", "u95_5",
             "omega_z_mean_radps", "omega_z_std_radps", "T_s_s")


@dataclass(frozen=True)
class Parameter:
    """One calibrated profile parameter: physical bounds, prior and grid."""

    name: str
    lower: float
    upper: float
    prior_mean: float
    prior_sd: float
    quantum: float
    basis: str

    def snap(self, value: float) -> float:
        """``value`` on the grid and inside the bounds (:func:`spinid.sim.mechanisms.
        snap_to_grid`)."""
        return mechanisms.snap_to_grid(value, self.quantum, self.lower, self.upper)

    @classmethod
    def of(cls, m: Mechanism) -> Parameter:
        """The searched parameter of a registered mechanism (:mod:`spinid.sim.mechanisms`):
        its physical bounds, prior, grid and source."""
        return cls(m.name, *m.bounds, *m.prior, m.quantum, m.source)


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
            if not (p.lower <= p.prior_mean <= p.upper and p.prior_sd > 0
                    and p.quantum > 0):
                raise DesignError(f"calibration: parameter {p.name} needs lower <= prior mean "
                                  "<= upper and positive prior sd and quantum")
        UncertaintyProfile(**self.fixed, **self.start())        # validates names and values

    def start(self) -> dict[str, float]:
        """The prior means (snapped to the search grid)."""
        return {p.name: p.snap(p.prior_mean) for p in self.parameters}

    def profile(self, point: Mapping[str, float],
                law: YawDampingLaw | PrototypeYawLaw | None = None,
                name: str = "candidate") -> UncertaintyProfile:
        """The profile of a point of the search."""
        return UncertaintyProfile(**self.fixed, **point, yaw_law=law, name=name)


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
class RunFailure:
    """A run that cannot be measured, and why."""

    task: str
    cause: str


def run_measurable(item):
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


@dataclass(frozen=True)
class BayesSettings:
    """Sizes of the design of experiments and of the sampler.

    ``design_points`` Sobol points to fit the emulator on and ``design_test`` held-out ones
    (five runs each); ``walkers`` (None: ``max(32, 2 dim + 2)``) and ``steps`` of emcee, the
    first half discarded; ``seed`` of the sampler and of the predictive draws;
    ``samples`` kept in the profile TOML.
    """

    design_points: int = 96
    design_test: int = 24
    walkers: int | None = None
    steps: int = 1000
    seed: int = 0
    samples: int = 400

    def __post_init__(self) -> None:
        from spinid.limits import check_count

        check_count(self.design_points, "--design-points", 8, 2048)
        check_count(self.design_test, "--design-test", 0, 512)
        check_count(self.steps, "--mcmc-steps", 50, 100_000)
        if self.walkers is not None:
            check_count(self.walkers, "--walkers", 8, 1024)
        check_count(self.samples, "posterior samples kept", 10, 5000)


def design_spec(space: SearchSpace, settings: RunSettings, bayes: BayesSettings,
                base: str = DEFAULT_AIRFRAME, speeds_mps: Sequence[float] | None = None):
    """The design of experiments of a search space (:class:`~spinid.design.emulator.
    DesignSpec`): its continuous mechanisms emulated, the rest held; the rows' speeds
    (default: the paper's 2-5 m/s)."""
    from spinid.design.emulator import DesignSpec, mechanism_inputs, reference_damping

    if settings.flight_duration_s is not None or settings.n_seeds != 1:
        raise DesignError("calibration: the emulator's design flies one seed of the "
                          "simulator's default flights (no --duration, --seeds 1)")
    mech, held = mechanism_inputs(space.parameters)
    return DesignSpec(mech, {**space.fixed, **held}, n_train=bayes.design_points,
                      n_test=bayes.design_test, seed=bayes.seed,
                      b_ref_n_m_s=reference_damping(), airframe=base,
                      **({"speeds_mps": tuple(speeds_mps)} if speeds_mps else {}),
                      hover_duration_s=settings.hover_duration_s,
                      base_seed=settings.base_seed, flown=settings.flown)


def emulator_for(spec, runner: TaskRunner):
    """The design's runs (cached; flown on ``runner``) and the emulator fitted on them
    (cached beside them as JSON: the fit is deterministic, seeded restarts)."""
    from spinid.atomic import atomic_write_bytes
    from spinid.design.emulator import Emulator, design_runs, fit_emulator
    from spinid.sim.compile_cache import cache_dir

    runs = design_runs(spec, runner=runner)
    path = cache_dir() / "emulator" / f"{spec.key()}-gp.json"
    if path.is_file():
        try:
            return runs, Emulator.from_dict(json.loads(path.read_text()))
        except (DesignError, ValueError):
            pass                                        # a broken entry is refitted
    emu = fit_emulator(runs, spec.inputs, seed=spec.seed, outputs=spec.outputs)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, json.dumps(emu.to_dict()).encode())
    return runs, emu


def _row_plan(row: MeasuredRow, settings: RunSettings, law) -> SweepPlan:
    return SweepPlan(row.airframe, (row.alpha,), row.speeds_mps, n_seeds=settings.n_seeds,
                     base_seed=settings.base_seed, hover_duration_s=settings.hover_duration_s,
                     flight_duration_s=settings.flight_duration_s,
                     yaw_law=law.at(row.alpha) if law is not None else None,
                     flown=settings.flown)


def fly_rows(profile: UncertaintyProfile, rows: Sequence[MeasuredRow], settings: RunSettings,
             runner: TaskRunner) -> dict[str, dict[str, float]]:
    """Real closed-loop runs of every row under ``profile`` (its law at each row's alpha):
    ``{prototype: sweep-table row}``; a run that cannot be measured is a one-line error."""
    items, plans = [], {}
    for j, row in enumerate(rows):
        plans[j] = _row_plan(row, settings, profile.yaw_law)
        items += [(j, profile, t) for t in plans[j].survey_tasks()]
    done = runner.run(run_measurable, items, key=lambda it: (it[0], it[2].key),
                      desc="confirmation runs").results
    _refuse_failures(done)
    out = {}
    for j, row in enumerate(rows):
        got = {k: o for (tag, k), o in done.items() if tag == j}
        out[row.prototype] = {q: float(v) for q, v in sweep_table(got, plans[j]).iloc[0]
                              .to_dict().items() if isinstance(v, int | float)}
    return out


def preflight(rows: Sequence[MeasuredRow], profile: UncertaintyProfile, settings: RunSettings,
              runner: TaskRunner) -> None:
    """One hover of every row under ``profile`` before the design is flown: a row whose
    airframe cannot fly at all is refused at once, naming the failed run and its cause."""
    from spinid.design.plan import HOVER

    items = [(j, profile, t) for j, row in enumerate(rows)
             for t in _row_plan(row, settings, profile.yaw_law).survey_tasks()
             if t.key.task == HOVER]
    _refuse_failures(runner.run(run_measurable, items, key=lambda it: (it[0], it[2].key),
                                desc="pre-flight hovers").results)


def _refuse_failures(done: Mapping) -> None:
    """A one-line error naming the first run that could not be measured, if any."""
    failed = [o for o in done.values() if isinstance(o, RunFailure)]
    if failed:
        raise DesignError(f"calibration: no candidate profile gave measurable runs: "
                          f"{len(failed)} of {len(done)} runs failed, e.g. {failed[0].task}: "
                          f"{failed[0].cause}")


def point_profile(space: SearchSpace, model, phi: np.ndarray, b_ref: float,
                  name: str) -> UncertaintyProfile:
    """The profile of one posterior sample: its mechanisms snapped to their grids, the held
    ones at their values, and the per-prototype yaw law of its ``ln s``."""
    theta, log_s, _ = model.split(np.atleast_2d(phi))
    by_name = {p.name: p for p in space.parameters}
    point = {p.name: by_name[p.name].snap(float(v)) for p, v in zip(model.priors, theta[0],
                                                                     strict=True)}
    point.update({n: by_name[n].snap(v) if n in by_name else v for n, v in model.fixed.items()})
    point.update({n: p.snap(p.prior_mean) for n, p in by_name.items()
                  if n not in point and n not in model.emulator.names})
    law = PrototypeYawLaw(b_ref, tuple(float(a) for a in model.data.alpha),
                          tuple(float(v) for v in log_s[0]))
    return space.profile(point, law, name=name)


@dataclass(frozen=True)
class CalibrationResult:
    """The point-estimate profile, the posterior it came from and its confirmation."""

    profile: UncertaintyProfile
    rows: tuple[MeasuredRow, ...]
    posterior: object = field(repr=False)
    emulator: object = field(repr=False)
    fit: pd.DataFrame = field(repr=False)
    elapsed_s: float = 0.0
    n_runs: int = 0
    design_runs: int = 0
    loo: list | None = field(default=None, repr=False)

    @property
    def prototypes(self) -> tuple[str, ...]:
        """The calibration rows' prototypes."""
        return tuple(r.prototype for r in self.rows)

    def fit_table(self) -> pd.DataFrame:
        """Per (prototype, quantity): measured, posterior-predictive median and 90 %
        interval of the measured value (in-sample), and at the point estimate the emulated
        and the really simulated value (the confirmation)."""
        return self.fit

    def explained(self) -> pd.DataFrame:
        """What share of each measured quantity each mechanism explains at the point estimate
        (:func:`spinid.design.posterior.explained_shares`): per (prototype, quantity) the log
        ratio of the measured value to the simulator without mechanisms, and the share of it
        each mechanism, their interaction, the model discrepancy and the residual carry."""
        from spinid.design.posterior import explained_shares

        model = self.posterior.model
        defaults = {p.name: float(mechanisms.REGISTRY[p.name].default) for p in model.priors}
        return pd.DataFrame([{"prototype": r["prototype"], "quantity": r["quantity"],
                              "ln_measured_over_bare": r["total_log"], **r["shares"]}
                             for r in explained_shares(model, self.posterior.map, defaults)])

    def text(self) -> str:
        """Plain-text summary: posterior, point estimate, in-sample fit and confirmation,
        and the share of the criterion quantities each mechanism explains."""
        post = self.posterior
        lines = [f"Bayesian calibration of the simulator against the MEASURED rows of "
                 f"prototype(s) {', '.join(self.prototypes)} at once (emcee, "
                 f"{post.n_walkers} walkers x {post.n_steps} steps, acceptance "
                 f"{post.acceptance:.2f}; emulator on {self.design_runs} design runs):",
                 "  posterior (mean, 90 % credible interval):"]
        for k, v in post.summary().items():
            lines.append(f"    {k:28s} {v['mean']:+.4g}  [{v['ci90'][0]:+.4g}, "
                         f"{v['ci90'][1]:+.4g}]")
        lines += [f"  point estimate (highest posterior density): {self.profile.describe()}",
                  f"  {self.n_runs} confirmation runs; {self.elapsed_s:.0f} s in all",
                  self.fit.to_string(index=False, float_format=lambda v: f"{v:.3f}"),
                  "  share of ln(measured / simulator without mechanisms) explained at the "
                  "point estimate (one-at-a-time; criterion quantities):"]
        shares = self.explained()
        shares = shares[shares["quantity"].isin(EXPLAINED_IN_TEXT)]
        lines.append(shares.to_string(index=False, float_format=lambda v: f"{v:+.2f}"))
        return "\n".join(lines)


def _fit_frame(rows, pred, emulated, simulated) -> pd.DataFrame:
    from spinid.design.posterior import interval

    lines = []
    for j, row in enumerate(rows):
        for q in PREDICTED:
            m = row.values.get(q)
            if m is None and q != "T_s_s":
                continue
            med, lo, hi = interval(pred[q][:, j])
            meas = m if m is not None else math.nan
            lines.append({"prototype": row.prototype, "quantity": q, "measured": meas,
                          "median": med, "lo90": lo, "hi90": hi,
                          "inside": bool(lo <= meas <= hi) if m is not None else None,
                          "emulated_at_point": emulated.get(q, [math.nan] * len(rows))[j],
                          "simulated_at_point": simulated.get(row.prototype, {}).get(
                              q, math.nan)})
    return pd.DataFrame(lines)


def calibrate(rows: Sequence[MeasuredRow], space: SearchSpace | None = None,
              settings: RunSettings | None = None, executor: ExecutorConfig | None = None, *,
              bayes: BayesSettings | None = None, base: str = DEFAULT_AIRFRAME,
              source: str = str(PAPER_TABLE), leave_one_out: bool = False
              ) -> CalibrationResult:
    """The posterior of all ``rows`` and its confirmed point estimate (module docstring);
    ``leave_one_out``: also each row predicted from the posterior of the others
    (:func:`held_out_entry`; every chain sampled in one batch on the runner)."""
    space, settings, bayes = space or SearchSpace(), settings or RunSettings(), \
        bayes or BayesSettings()
    if not rows:
        raise DesignError("calibration: no measured rows")
    t0 = time.perf_counter()
    speeds = sorted({v for r in rows for v in r.speeds_mps})
    spec = design_spec(space, settings, bayes, base, speeds if speeds != [2.0, 3.0, 4.0, 5.0]
                       else None)
    start = space.profile(space.start(), PrototypeYawLaw(
        spec.b_ref_n_m_s, tuple(r.alpha for r in rows), tuple(0.0 for _ in rows)))
    with TaskRunner(executor or ExecutorConfig()) as runner:       # one pool for all
        return _calibrate(rows, space, settings, bayes, source, leave_one_out, spec, start,
                          runner, t0)


def _calibrate(rows, space, settings, bayes, source, leave_one_out, spec, start, runner,
               t0) -> CalibrationResult:
    """:func:`calibrate` on an open runner."""
    from spinid.design.emulator import is_cached
    from spinid.design.posterior import Data, Model, Prior, predict

    if not is_cached(spec):           # before minutes of design runs (confirmation checks too)
        preflight(rows, start, settings, runner)
    runs, emu = emulator_for(spec, runner)
    model = Model(emu, [Prior.of(p) for p in space.parameters],
                  Data.from_rows(rows, list(emu.gps)),
                  fixed={n: v for n, v in spec.fixed.items() if isinstance(v, int | float)
                         and not isinstance(v, bool)})
    if leave_one_out and len(rows) < 2:
        raise DesignError("--leave-one-out: needs at least two prototypes")
    held = [Model(emu, model.priors, model.data.subset([j for j in range(len(rows)) if j != h]),
                  model.fixed) for h in range(len(rows))] if leave_one_out else []
    post, *held_posts = sample_chains([model, *held], bayes, runner)
    loo = [held_out_entry(rows, h, p, bayes) for h, p in enumerate(held_posts)] or None
    names = ", ".join(r.prototype for r in rows)
    profile = point_profile(space, model, post.map, spec.b_ref_n_m_s,
                            f"calibrated on prototypes {names}")
    simulated = fly_rows(profile, rows, settings, runner)
    n_runs = sum(len(_row_plan(r, settings, None).survey_tasks()) for r in rows)
    theta, log_s, _ = model.split(post.map[None, :])
    emulated = {q: np.exp(v[0]).tolist() for q, v in model.emulate_rows(post.map[None, :])[0]
                .items()}
    emulated["T_s_s"] = [2 * math.pi / v for v in emulated["omega_z_mean_radps"]]
    pred = predict(model, post.thinned(bayes.samples), model.data.alpha,
                   np.random.default_rng(bayes.seed), measured=True)
    fit = _fit_frame(rows, pred, emulated, simulated)
    elapsed = time.perf_counter() - t0
    provenance = {
        "prototypes": [r.prototype for r in rows],
        "method": "Bayesian calibration (emcee) on a Gaussian-process emulator of "
                  f"{len(runs)} design points (scrambled Sobol); likelihood with a stated "
                  "measurement noise per quantity, a spin-dependent multiplicative model "
                  "discrepancy (GP in ln Omega) and per-prototype yaw damping (GP in alpha); "
                  "point estimate = the sample of highest posterior density, confirmed with "
                  "real closed-loop runs (spinid.design.posterior)",
        "calibrated_against": f"measured lemniscate rows of prototype(s) {names} "
                              f"({source}); all are in-sample",
        "reference_file": str(source),
        "targets": {r.prototype: r.targets() for r in rows},
        "simulated_at_best": simulated,
        "search": {p.name: {"bounds": [p.lower, p.upper], "prior_mean": p.prior_mean,
                            "prior_sd": p.prior_sd, "basis": p.basis}
                   for p in space.parameters},
        "fixed": {k: v for k, v in spec.fixed.items()},
        "n_seeds": settings.n_seeds, "base_seed": settings.base_seed,
        "hover_duration_s": settings.hover_duration_s,
        "flight_duration_s": "simulator default (ramp + one lap)",
        "yaw_law": profile.yaw_law.describe(), "elapsed_s": elapsed, "runs": n_runs,
        "design": {"recipe": spec.key(), "points": len(runs),
                   "diverged": int(runs["diverged"].sum())},
        "emulator_held_out": {q: dict(v) for q, v in emu.held_out.items()},
        "posterior_summary": post.summary(),
        "fit": fit.to_dict(orient="records"),
    }
    if loo is not None:
        provenance["leave_one_out"] = loo
    profile = dataclasses.replace(profile, provenance=provenance,
                                  posterior={"samples": post.to_dict(bayes.samples),
                                             "emulator": emu.to_dict()})
    return CalibrationResult(profile, tuple(rows), post, emu, fit, elapsed, n_runs, len(runs),
                             loo)


def _sample_chain(item):
    """Worker: ``(index, (model, seed, walkers, steps)) -> Posterior``."""
    from spinid.design.posterior import sample

    model, seed, walkers, steps = item[1]
    return sample(model, seed, walkers, steps)


def sample_chains(models: Sequence, bayes: BayesSettings, runner: TaskRunner) -> list:
    """The posterior of every model, each chain seeded alike, one chain per worker."""
    items = [(k, (m, bayes.seed, bayes.walkers, bayes.steps)) for k, m in enumerate(models)]
    done = runner.run(_sample_chain, items, key=lambda it: it[0],
                      desc="posterior sampling").results
    return [done[k] for k in range(len(models))]


def held_out_entry(rows: Sequence[MeasuredRow], h: int, post, bayes: BayesSettings) -> dict:
    """Row ``h`` predicted by ``post``, the posterior of the other rows (no new runs, the
    same emulator): ``held_out``, ``calibrated_on``, ``predicted`` (medians), ``measured``,
    ``log_ratio``, ``interval_90`` {q: [lo, hi]}, ``inside`` {q: bool} and ``posterior``
    (its summary)."""
    from spinid.design.posterior import interval, predict

    held = rows[h]
    pred = predict(post.model, post.thinned(bayes.samples), [held.alpha],
                   np.random.default_rng(bayes.seed), measured=True)
    meas = {q: held.values[q] for q in PREDICTED if q in held.values}
    if "omega_z_mean_radps" in meas:
        meas.setdefault("T_s_s", 2 * math.pi / abs(meas["omega_z_mean_radps"]))
    stats = {q: interval(pred[q][:, 0]) for q in meas if q in pred}
    return {"held_out": held.prototype,
            "calibrated_on": [r.prototype for j, r in enumerate(rows) if j != h],
            "predicted": {q: st[0] for q, st in stats.items()},
            "measured": meas,
            "log_ratio": {q: math.log(st[0] / meas[q]) for q, st in stats.items()
                          if st[0] > 0 and meas[q] > 0},
            "interval_90": {q: [st[1], st[2]] for q, st in stats.items()},
            "inside": {q: bool(st[1] <= meas[q] <= st[2]) for q, st in stats.items()},
            "posterior": {k: {"mean": v["mean"], "ci90": v["ci90"]}
                          for k, v in post.summary().items()}}
