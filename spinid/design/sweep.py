"""The alpha sweep end to end: survey runs, table, selection, gate task, paper comparison.

1. Survey (parallel): a steady hover per (alpha, seed index) -- the spin rate measured by the
   spin-rate estimator on a 12 s window -- and a closed-loop lemniscate per (alpha, speed,
   seed index).
2. Table (Table II layout) plus the perception figures at each alpha's measured spin rate and
   the spin-rate model's prediction.
3. Selection by the explicit rule (:mod:`spinid.design.selection`) on the lemniscate rows.
4. The gate task at the selected alpha (parallel), added as a ``gates`` row.
5. Comparison with the paper's measured Table II, each cell labelled with how the simulator
   came to it (:meth:`SweepResult.calibration_statement`).

One yaw-damping truth (issue 11): the truth law is fitted to EVERY measured hover rate of the
paper's table, with whatever mechanisms the run has present. Without an uncertainty profile
(``--uncertainty default``, ``spinid simulate``, the bundled datasets) that is
:func:`spinid.model.yaw_damping.calibrated_yaw_law`; a calibrated profile carries the same
rates' law calibrated with its mechanisms present (``[yaw_law]``, per prototype and
interpolated in alpha: :class:`spinid.model.yaw_damping.PrototypeYawLaw`,
:mod:`spinid.design.calibration`), which replaces it. The default profile ``calibrated``
(:func:`calibrated_profile_path`) is the one fitted to all flown prototypes of the bundled
table (I, II, III), so every measured row is in-sample and its leave-one-out predictions are
shown beside as the out-of-sample figures. ``--spin-calibration`` fits the bare law to a
subset of the rates instead (then the other rates are out-of-sample).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import partial

import numpy as np
import pandas as pd

from spinid.design.compare import compare_with_paper, format_comparison, load_paper_table
from spinid.design.decision import SelectionStudy, next_alpha, probability_line, profile_study
from spinid.design.executor import Execution, ExecutorConfig, TaskRunner
from spinid.design.plan import GATES, LEMNISCATE, RunKey, RunOutcome, SweepPlan
from spinid.design.runs import run_task
from spinid.design.selection import RULES, Selection, SelectionRule, select_alpha
from spinid.design.spin_model import (
    SpinRateModel,
    check_spin_law,
    fit_spin_rate_model,
    held_out_check,
    paper_prototypes,
    spin_model_from_paper,
)
from spinid.design.table import criterion_label, spin_statistics, sweep_table, table_json
from spinid.errors import DesignError
from spinid.model.airframe import Airframe
from spinid.model.yaw_damping import load_calibration_table
from spinid.perception.metrics import perception_metrics
from spinid.sim.budget import check_flight
from spinid.sim.flown import CARRY_OVER
from spinid.sim.metrics import spin_model_disagreement
from spinid.sim.uncertainty import (  # noqa: F401 - re-exported (the sweep's profile names)
    CALIBRATED_PROFILE,
    UncertaintyProfile,
    calibrated_profile_path,
    resolve_uncertainty,
)
from spinid.sim.uncertainty import DEFAULT as DEFAULT_UNCERTAINTY

#: perception columns added per alpha (from :func:`spinid.perception.metrics.perception_metrics`)
PERCEPTION_COLUMNS = ("swept_vfov_deg", "envelope_lower_deg", "envelope_upper_deg", "s_fov",
                      "refresh_period_s", "coverage_rate_sr_per_s", "t90_s")

@dataclass(frozen=True)
class SweepResult:
    """Everything a sweep produced (tables, choice, models, timing)."""

    plan: SweepPlan = field(repr=False)
    table: pd.DataFrame
    selection: Selection
    alternatives: dict[str, float]
    comparison: pd.DataFrame
    calibration: tuple[str, ...]
    truth_spin_model: SpinRateModel
    paper_spin_model: SpinRateModel
    sim_spin_model: SpinRateModel
    outcomes: dict[RunKey, RunOutcome] = field(repr=False)
    executions: tuple[Execution, ...] = field(repr=False)
    uncertainty: UncertaintyProfile = DEFAULT_UNCERTAINTY
    #: the profile posterior's selection study (None: no posterior, reason in study_note)
    study: SelectionStudy | None = field(default=None, repr=False)
    study_note: str = ""
    #: the ``--next`` advice (:func:`spinid.design.decision.next_alpha`)
    next_flight: dict | None = None

    def selection_probability(self) -> dict[float, float]:
        """``{alpha: P(the rule selects it)}`` under the profile's posterior (empty without)."""
        return self.study.probabilities() if self.study is not None else {}

    @property
    def elapsed_s(self) -> float:
        """Wall time of all simulation batches [s]."""
        return sum(e.elapsed_s for e in self.executions)

    @property
    def efficiency(self) -> float:
        """Parallel efficiency over all batches: busy time / (workers x wall time)."""
        busy = sum(e.busy_s for e in self.executions)
        avail = sum(e.workers * e.elapsed_s for e in self.executions)
        return busy / avail if avail > 0 else 1.0

    def to_json(self) -> dict:
        """The CLI's ``--json`` document."""
        lem = self.table[self.table["task"] == LEMNISCATE]
        gates = self.table[self.table["task"] == GATES]
        rows = table_json(lem, self.plan)
        prob = self.selection_probability()
        if self.study is not None:
            iv = self.study.intervals()
            for r in rows:
                r["interval_90"] = {q: [lo, hi] for q, (_, lo, hi) in iv[r["alpha"]].items()}
        return {
            "rows": rows,
            "selection_probability": {f"{a:g}": p for a, p in prob.items()} or None,
            "selected_probability": prob.get(self.selection.alpha),
            "selection_uncertainty": self.uncertainty_line() or self.study_note or None,
            "next_alpha": self.next_flight["next_alpha"] if self.next_flight else None,
            "next": ({k: ({f"{a:g}": v for a, v in d.items()} if isinstance(d, dict) else d)
                      for k, d in self.next_flight.items()} if self.next_flight else None),
            "gates": table_json(gates, self.plan),
            "selected_alpha": self.selection.alpha,
            "reason": self.selection.reason,
            "alternatives": self.alternatives,
            "rule": {"kind": self.selection.rule.kind,
                     "e_rmse_margin": self.selection.rule.e_rmse_margin,
                     "u95_margin": self.selection.rule.u95_margin,
                     "speed_mps": max(self.plan.speeds_mps)},
            "spin_model": {name: {"law": m.law.describe(), "source": m.source,
                                  "loo_rmse_radps": _finite_or_none(m.loo_rmse_radps)}
                           for name, m in (("truth", self.truth_spin_model),
                                           ("paper", self.paper_spin_model),
                                           ("simulated", self.sim_spin_model))},
            "spin_calibration": list(self.calibration),
            "calibration_statement": self.calibration_statement(),
            "params": None if self.plan.flown is None else self.plan.flown.provenance(),
            "uncertainty": {"name": self.uncertainty.name, **self.uncertainty.values,
                            "yaw_law": (self.uncertainty.yaw_law.describe()
                                        if self.uncertainty.yaw_law else None),
                            "provenance": self.uncertainty.provenance},
            "selection_intervals": [list(iv) for iv in self.selection.intervals],
            "leave_one_out": self.uncertainty.provenance.get("leave_one_out"),
            "unsteady_hover_alphas": sorted({k.alpha for k, o in self.outcomes.items()
                                             if o.spin is not None
                                             and not o.spin.get("steady", True)}),
            "comparison": self.comparison.to_dict(orient="records"),
            "seeds": {k.label(): o.seed for k, o in self.outcomes.items()},
            "timing": {"elapsed_s": self.elapsed_s, "parallel_efficiency": self.efficiency,
                       "runs": len(self.outcomes)},
        }

    def spin_warnings(self) -> list[str]:
        """Alphas whose simulated hover spin and the spin-rate model disagree by a large
        factor (:func:`spinid.sim.metrics.spin_model_disagreement`)."""
        rows = self.table[self.table["task"] == LEMNISCATE]     # one per alpha, hover spin
        out = [spin_model_disagreement(r["omega_z_mean_radps"], r["omega_z_model_radps"],
                                       f"alpha {r['alpha']:g} hover") for _, r in rows.iterrows()]
        return [w for w in out if w]

    def text(self) -> str:
        """The plain-text summary printed by ``spinid sweep-alpha``."""
        def fmt(df: pd.DataFrame) -> str:
            return df.to_string(index=False, float_format=lambda v: f"{v:.3f}")

        perception = ["alpha", *(c for c in PERCEPTION_COLUMNS if not c.startswith("envelope"))]
        lines = ["Simulated prototype-selection table (paper Table II layout; hover spin rate "
                 f"by the spin-rate estimator on a {self.plan.spin_window_s:g} s window; "
                 "omega_z_model = the simulator truth law's eq.-3 steady rate):",
                 fmt(self.table.drop(columns=list(PERCEPTION_COLUMNS))), "",
                 "Swept FoV at each alpha's simulated spin rate (spinid.perception):",
                 fmt(self.table[self.table["task"] == LEMNISCATE][perception]), "",
                 "Truth aerodynamics: " + self.aero_statement(),
                 "Uncertainty profile: " + self.uncertainty.describe(), *self._unsteady(),
                 "",
                 "Selection: " + self.selection.reason,
                 self.sensitivity(), *self._uncertain(), *self._leave_one_out(), "",
                 "Spin-rate model Omega_z(alpha) (eq. 3 against the yaw-damping law):",
                 "  simulator truth: " + self.truth_spin_model.describe(),
                 _indent(held_out_check(self.truth_spin_model).to_string(
                     index=False, float_format=lambda v: f"{v:.3f}")),
                 "  all measured rates: " + self.paper_spin_model.describe(),
                 "  simulated hovers: " + self.sim_spin_model.describe(), "",
                 "Beside the paper's MEASURED Table II (comparison only, never an input):",
                 format_comparison(self.comparison), "",
                 self.calibration_statement(),
                 f"{len(self.outcomes)} runs in {self.elapsed_s:.1f} s, parallel efficiency "
                 f"{self.efficiency:.0%}"]
        return "\n".join(lines)


    def aero_statement(self) -> str:
        """Which aerodynamic coefficients the truth plant flew at every alpha."""
        flown = self.plan.flown
        if flown is None:
            return (f"the coefficients of {self.plan.base.name} (or prototype II's identified "
                    "ones when its file has none) at every alpha")
        return f"the identified model of {flown.describe()}: {CARRY_OVER}"

    def uncertainty_line(self) -> str:
        """One line: the selection probabilities under the profile's posterior."""
        if self.study is None:
            return ""
        prob = self.selection_probability()
        return (f"Selection under uncertainty ({len(self.study.selected)} posterior draws of "
                f"the profile, same rule): {probability_line(prob)}; the simulated table's "
                f"choice {self.selection.alpha:g} has probability "
                f"{prob.get(self.selection.alpha, 0.0):.2f}.")

    def _uncertain(self) -> list[str]:
        """The probability line, the 90 % intervals per alpha and the ``--next`` advice."""
        if self.study is None:
            return [f"Selection under uncertainty: not available ({self.study_note})."
                    ] if self.study_note else []
        top = criterion_label(self.plan)
        cols = (f"e_rmse_{top}_m", f"u95_{top}", f"df_rms_{top}_n", "T_s_s")
        iv = self.study.intervals()
        table = pd.DataFrame({f"{a:g}": {c: f"{iv[a][c][0]:.3g} [{iv[a][c][1]:.3g}, "
                                            f"{iv[a][c][2]:.3g}]" for c in cols if c in iv[a]}
                              for a in self.study.alphas}).T.rename_axis("alpha")
        lines = [self.uncertainty_line(),
                 "Posterior-predictive median [90 % interval] of the true quantities:",
                 table.to_string()]
        if self.next_flight:
            n = self.next_flight
            a = n["next_alpha"]
            lines.append(f"Fly next: alpha = {a:g} (expected information gain about the "
                         f"selection {n['expected_information_gain_nats'][a]:.3f} nats of "
                         f"{n['entropy_nats']:.3f}; expected change of the top selection "
                         "probability "
                         f"{n['expected_selected_probability_change'][a]:+.3f}).")
        return ["", *lines]

    def _unsteady(self) -> list[str]:
        """A line naming the alphas whose hover never settled (spin figures from the gyro)."""
        bad = sorted({k.alpha for k, o in self.outcomes.items()
                      if o.spin is not None and not o.spin.get("steady", True)})
        if not bad:
            return []
        return [f"No steady {self.plan.spin_window_s:g} s hover window at alpha = "
                + ", ".join(f"{a:g}" for a in bad) + ": the hover never settles, so its "
                "omega_z and sigma are the gyro statistics of the last 12 s."]

    def _leave_one_out(self) -> list[str]:
        """The profile's leave-one-out rows (simulated / measured), when it has them."""
        loo = self.uncertainty.provenance.get("leave_one_out")
        if not loo:
            return []
        table = pd.DataFrame({r["held_out"]: {q: r["predicted"][q] / r["measured"][q]
                                              for q in r["predicted"] if r["measured"].get(q)}
                              for r in loo}).T
        inside = [v for r in loo for v in r.get("inside", {}).values()]
        count = (f"; measured inside the 90 % predictive interval: {sum(inside)} of "
                 f"{len(inside)}" if inside else "")
        return ["", "Out-of-sample check of the profile, beside the in-sample rows above: each "
                "prototype predicted by the posterior of the others (predicted median / "
                f"measured{count}):", table.to_string(float_format=lambda v: f"{v:.2f}")]

    def sensitivity(self) -> str:
        """What the other selection rules would pick from the same table."""
        return "Sensitivity to the rule: " + ", ".join(
            f"rule '{k}' would select alpha = {a:g}" for k, a in self.alternatives.items()) + "."

    def calibration_statement(self) -> str:
        """How the simulator's parameters relate to the paper's measurements, in words."""
        used = ", ".join(self.calibration)
        others = [p for p in paper_prototypes() if p not in self.calibration]
        law = self.truth_spin_model.law
        split = (f"Omega_z and T_s of {used} are in-sample (marked *), those of "
                 f"{', '.join(others)} out-of-sample predictions" if others else
                 "Omega_z and T_s are in-sample for every prototype (marked *); the "
                 "leave-one-out error above is their out-of-sample figure")
        spin = (f"Simulator calibration against the paper: the truth yaw-damping law "
                f"({law.describe()}), fitted to the measured hover rate of prototype(s) {used}; "
                f"{split}. The law's form ({law.kind}) is the one spinid.model.yaw_damping finds "
                "best by leave-one-out over all three measured rates, so the form is not "
                "independent of them.")
        fixed = ("the nominal/truth mismatch of spinid.sim.models (roll/pitch residual "
                 "unknown to the controller, inertia 10 % low), sensor noise levels "
                 "(spinid.sim.sensors, stated typical values) and "
                 + ("prototype II's identified aerodynamic coefficients" if self.plan.flown
                    is None else f"the aerodynamics identified in {self.plan.flown.path}")
                 + " at every alpha are not set from Table II.")
        u = self.uncertainty
        if u.is_default():
            return (spin + " Uncertainty profile 'default': estimator latency, turbulence "
                    "(none) and drag (truth = nominal) are the simulator's stated defaults; "
                    + fixed + " So sigma, df_RMS, U95 and e_RMSE are out-of-sample for every "
                    "prototype.")
        targets = sorted(u.provenance.get("targets", {}))
        if not targets:
            return (spin + f" Uncertainty profile '{u.name}' ({u.describe()}) was given by "
                    "the user, with no calibration record; " + fixed)
        rest = [p for p in paper_prototypes() if p not in targets]
        loo = ("; each row's leave-one-out prediction (profile calibrated on the others) is "
               "shown beside as its out-of-sample figure"
               if u.provenance.get("leave_one_out") else "")
        out = (f"those of {', '.join(rest)} are out-of-sample predictions" if rest
               else "no measured row is out-of-sample")
        return (spin + f" Uncertainty profile ({u.describe()}): "
                f"{u.provenance.get('method', 'calibrated')}, against "
                f"{u.provenance.get('calibrated_against', ', '.join(targets))}; so sigma, "
                f"df_RMS, U95 and e_RMSE of prototype(s) {', '.join(targets)} are in-sample "
                f"(marked *) and {out}{loo}. Also " + fixed)


def _indent(text: str) -> str:
    return "\n".join("    " + line for line in text.splitlines())


def _finite_or_none(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _per_alpha_columns(plan: SweepPlan, outcomes: dict[RunKey, RunOutcome],
                       model: SpinRateModel) -> dict[float, dict[str, float]]:
    extra = {}
    for a in plan.alphas:
        omega = spin_statistics(outcomes, a)["omega_z_mean_radps"]
        perc = perception_metrics(plan.airframe(a), omega)
        extra[a] = {"omega_z_model_radps": float(model.predict(a)),
                    **{c: float(perc[c]) for c in PERCEPTION_COLUMNS}}
    return extra


def run_sweep(plan: SweepPlan, rule: SelectionRule | None = None,
              executor: ExecutorConfig | None = None, gates: bool = True,
              spin_law: str = "auto",
              calibration: tuple[str, ...] | None = None,
              uncertainty: UncertaintyProfile | None = None,
              next_flight: bool = False) -> SweepResult:
    """Run a sweep plan and select alpha.

    Parameters
    ----------
    plan : SweepPlan
        Its ``yaw_law`` is replaced by the law calibrated on ``calibration``.
    rule : SelectionRule, optional
        Default: the ``margin`` rule with its default margins.
    executor : ExecutorConfig, optional
        Default: local processes, one per CPU.
    gates : bool
        Also fly the gate task at the selected alpha.
    spin_law : str
        Yaw-damping law kind of the spin-rate models (``auto`` = smallest leave-one-out).
    calibration : tuple of str, optional
        Prototypes of the paper's measured hover table the truth yaw damping is fitted to
        (default: all of them; a profile with its own law names its own).
    uncertainty : UncertaintyProfile, optional
        Simulator imperfections of every run (:mod:`spinid.sim.uncertainty`); ``None`` =
        :data:`~spinid.sim.uncertainty.DEFAULT`, the simulator's own settings. A calibrated
        profile's posterior adds each alpha's 90 % intervals and the selection
        probabilities (:mod:`spinid.design.decision`).
    next_flight : bool
        Also name the alpha whose flight would most reduce the selection's uncertainty
        (needs a profile with a posterior).
    """
    rule = rule or SelectionRule()
    executor = executor or ExecutorConfig()
    uncertainty = uncertainty or DEFAULT_UNCERTAINTY
    task_fn = run_task if uncertainty.is_default() else partial(run_task,
                                                                uncertainty=uncertainty)
    check_spin_law(spin_law)
    calibration = tuple(calibration or paper_prototypes())
    if uncertainty.yaw_law is not None:
        calibration = tuple(uncertainty.provenance.get("prototypes", calibration))
    truth_model = truth_yaw_model(plan.base, uncertainty, spin_law, calibration)
    paper_model = spin_model_from_paper(plan.base, spin_law)
    plan = dataclasses.replace(plan, yaw_law=truth_model.law)
    survey_tasks = plan.survey_tasks()
    workers = max(1, min(executor.workers, len(survey_tasks)))
    check_flight(plan.longest_run_s, f"sweep runs of up to {plan.longest_run_s:.4g} s on "
                 f"{workers} worker(s)", "a shorter --duration/--hover-duration, higher "
                 "--speeds or fewer --jobs", workers=workers)
    with TaskRunner(executor, max_tasks=len(survey_tasks)) as runner:
        survey = runner.run(task_fn, survey_tasks, key=lambda t: t.key, desc="survey")
        outcomes: dict[RunKey, RunOutcome] = dict(survey.results)
        sim_model = fit_spin_rate_model(
            plan.base, plan.alphas,
            [spin_statistics(outcomes, a)["omega_z_mean_radps"] for a in plan.alphas],
            f"simulated hovers at {len(plan.alphas)} alpha(s) (spin-rate estimator)", spin_law)
        extra = _per_alpha_columns(plan, outcomes, truth_model)
        table = sweep_table(outcomes, plan, extra)
        lem = table[table["task"] == LEMNISCATE]
        selection = select_alpha(lem, rule, criterion_label(plan))
        alternatives = {kind: select_alpha(lem, dataclasses.replace(rule, kind=kind),
                                           criterion_label(plan)).alpha
                        for kind in RULES if kind != rule.kind}
        executions = (survey,)
        if gates:
            gate = runner.run(task_fn, plan.gate_tasks(selection.alpha), key=lambda t: t.key,
                              desc="gates")
            outcomes = dict(sorted({**outcomes, **gate.results}.items()))
            table = sweep_table(outcomes, plan, extra)
            executions += (gate,)
    study, note = profile_study(uncertainty, plan.alphas, rule, criterion_label(plan))
    if next_flight and study is None:
        raise DesignError(f"--next: needs a profile whose posterior covers the sweep ({note})")
    advice = next_alpha(study, rule, criterion_label(plan)) if next_flight else None
    calibrated = {"omega_z_mean_radps": calibration, "T_s_s": calibration}
    for proto, quantities in uncertainty.provenance.get("targets", {}).items():
        for q in quantities:
            calibrated[q] = (*calibrated.get(q, ()), proto)
    comparison = compare_with_paper(table, load_paper_table(), calibrated)
    return SweepResult(plan, table, selection, alternatives, comparison, tuple(calibration),
                       truth_model, paper_model, sim_model, outcomes, executions, uncertainty,
                       study, note, advice)


def truth_yaw_model(base: Airframe, uncertainty: UncertaintyProfile, spin_law: str,
                    calibration: tuple[str, ...]) -> SpinRateModel:
    """The sweep's truth yaw damping (module docstring, one truth): the profile's re-fitted
    law when it has one (``calibration``: its calibration rows), else the law of the measured
    hover rates of ``calibration`` (all rows: :func:`spinid.model.yaw_damping.
    calibrated_yaw_law`, the law ``spinid simulate`` and the datasets use)."""
    if uncertainty.yaw_law is not None:
        return profile_spin_model(base, uncertainty, calibration)
    return spin_model_from_paper(base, spin_law, calibration)


def profile_spin_model(base: Airframe, profile: UncertaintyProfile,
                       prototypes: tuple[str, ...]) -> SpinRateModel:
    """The spin-rate model of a profile's re-fitted yaw law, checked against the measured
    hover rates of ``prototypes`` (leave-one-out rates from the profile's record)."""
    table = load_calibration_table()
    rows = table[table["prototype"].isin(list(prototypes))]
    loo = {r["held_out"]: r["predicted"].get("omega_z_mean_radps")
           for r in profile.provenance.get("leave_one_out", ())}
    return SpinRateModel(base, profile.yaw_law,
                         f"the yaw damping re-fitted in the uncertainty profile "
                         f"({profile.name}) to the measured rates of {', '.join(prototypes)}",
                         rows["alpha"].to_numpy(dtype=float),
                         rows["omega_z_mean_radps"].to_numpy(dtype=float),
                         np.array([loo.get(p, np.nan) or np.nan for p in rows["prototype"]],
                                  dtype=float))
