"""A global screen of the registered mechanisms: which of them can make tracking depend on spin?

Two designs over every numeric mechanism of the registry (:mod:`spinid.sim.mechanisms`):
Morris's elementary-effects method (SALib) over the plausible box (each mechanism's prior
mean +- one prior standard deviation, clipped to its physical bounds; ``--full-range``: the
whole physical range), and each mechanism alone at each of its physical bounds (the largest
effect it can have by itself, and whether it alone destabilises the loop). Each design
point is one
uncertainty profile; it is flown at the flown prototypes' alphas (the paper table's I, II,
III rows: 0.5, 0.65, 0.75) with the sweep's own runs and seeds (:mod:`spinid.design.plan`,
:func:`spinid.design.runs.run_task`, one process pool or Dask cluster): a steady hover
(spin rate by the spin-rate estimator) and the lemniscate at every speed. Per point:

* **level** ``ln q`` averaged over the alphas, for ``q`` = e_RMSE at each speed, Delta f_RMS
  and U95 at the top speed, and the hover mean rate ``Omega_z``;
* **spin slope** ``d ln e_RMSE_v / d ln Omega_z``: the least-squares slope of ``ln e_RMSE_v``
  against ``ln Omega_z`` over the alphas (the measured table's slope at 5 m/s over I, II,
  III is 0.53, driven by I; between I and II it is 1.58);
* **stability**: the point is unstable when a flight diverges (leaves the reference by 20 m
  or goes non-finite) or the profile is invalid for the airframe (an indefinite inertia); a
  hover the spin-rate estimator finds no steady window in is counted (``unsettled_hovers``)
  and measured by its gyro statistics, as the sweep reports it.

Why Morris: it needs ``r (k + 1)`` profiles for ``k`` factors (Sobol needs ``N (2k + 2)``
with ``N`` in the hundreds), ranks factors by ``mu*`` (mean absolute effect: does it
matter?) and ``sigma`` (spread: interactions / non-linearity), and with ``k`` about 20 and
15 closed-loop runs per profile it fits a two-core budget (``r = 4``: 84 profiles, 1 260
runs). Effects are per unit normalised range, i.e. the change of ``ln q`` (or of the slope)
when the mechanism moves across its whole physical range. Levels are snapped to each
mechanism's grid (``quantum``; latencies on the 2 ms inner-loop grid); the analysis uses the
unsnapped design (a bias below one quantum over the range, at most 4 %).

Unstable points have no level or slope: the level and slope statistics (``mu``, ``mu*``,
``sigma`` as SALib's ``morris.analyze`` computes them) use every step of the SALib design
whose two ends are stable, and each step of a factor that crosses from stable to unstable is
recorded with the factor value on the unstable side ("where the loop loses stability").
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from spinid.config import HOVER_DURATION_S
from spinid.design.compare import load_paper_table
from spinid.design.executor import ExecutorConfig, TaskRunner
from spinid.design.plan import HOVER, LEMNISCATE, SweepPlan
from spinid.design.runs import run_task
from spinid.design.table import sweep_table
from spinid.errors import DesignError, SpinidError
from spinid.model.airframe import Airframe
from spinid.sim import mechanisms as mech
from spinid.sim.uncertainty import UncertaintyProfile

#: settings of every screened profile besides the factors (the calibration's fixed flag:
#: the estimator reports its IMU point, so the lever arm acts)
BASE_SETTINGS = {"lever_arm_compensated": False}
#: the measured table's prototypes the screen flies by default
PROTOTYPES = ("I", "II", "III")


@dataclass(frozen=True)
class ScreenDesign:
    """What is screened and how.

    Parameters
    ----------
    base : Airframe
        Tricopter flown at each of ``alphas`` (``with_alpha``), as the sweep does.
    alphas : tuple of float
        The spin axis of the slope (default: the measured prototypes' alphas).
    speeds_mps : tuple of float
        Lemniscate speeds; the top one is the criterion speed of Delta f_RMS and U95.
    mechanisms : tuple of str
        Registered mechanisms screened (default: every numeric one).
    trajectories, levels : int
        Morris ``r`` and ``p``.
    seed : int
        Seeds the Morris design and the confidence bootstrap; the runs are seeded as the
        sweep seeds them (base seed 0).
    settings : dict
        Values every screened profile carries besides the factors.
    hover_duration_s, flight_duration_s, spin_window_s : run lengths, as in the sweep.
    prior_width : float or None
        The Morris box: each factor over its prior mean +- ``prior_width`` prior standard
        deviations, clipped to its physical bounds (``None``: the whole physical range).
    extremes : bool
        Also fly each mechanism alone at each of its physical bounds (the others at their
        defaults): the largest effect each can have, and where it alone loses stability.
    """

    base: Airframe = field(repr=False)
    alphas: tuple[float, ...]
    speeds_mps: tuple[float, ...] = (2.0, 3.0, 4.0, 5.0)
    mechanisms: tuple[str, ...] = ()
    trajectories: int = 4
    levels: int = 4
    seed: int = 0
    settings: Mapping[str, object] = field(default_factory=lambda: dict(BASE_SETTINGS))
    hover_duration_s: float = HOVER_DURATION_S
    flight_duration_s: float | None = None
    spin_window_s: float = 12.0
    prior_width: float | None = 1.0
    extremes: bool = True

    def __post_init__(self) -> None:
        names = self.mechanisms or tuple(m.name for m in mech.mechanisms() if not m.flag)
        object.__setattr__(self, "mechanisms", names)
        for n in names:
            if mech.lookup(n, "--mechanisms").flag:
                raise DesignError(f"--mechanisms: {n} is a flag, not a range to screen")
        clash = sorted(set(names) & set(self.settings))
        if clash:
            raise DesignError(f"screen: {', '.join(clash)} both screened and held fixed")
        if len(self.alphas) < 2 or len(set(self.alphas)) != len(self.alphas):
            raise DesignError("--alphas: the spin slope needs at least two distinct alphas")
        if not 1 <= self.trajectories <= 100 or not 2 <= self.levels <= 20:
            raise DesignError(f"--trajectories must be in [1, 100] and --levels in [2, 20] "
                              f"(got {self.trajectories}, {self.levels})")
        UncertaintyProfile(**self.settings)                  # names and bounds checked
        self.plan()                                          # alphas hoverable, run count

    @property
    def top(self) -> str:
        """Label of the criterion (top) speed."""
        return f"{max(self.speeds_mps):g}"

    def plan(self) -> SweepPlan:
        """The sweep plan each profile is flown with."""
        return SweepPlan(self.base, self.alphas, self.speeds_mps,
                         hover_duration_s=self.hover_duration_s,
                         flight_duration_s=self.flight_duration_s,
                         spin_window_s=self.spin_window_s)

    def factor_range(self, name: str) -> tuple[float, float]:
        """The Morris range of one mechanism (``prior_width``)."""
        m = mech.REGISTRY[name]
        lo, hi = m.bounds
        if self.prior_width is None:
            return lo, hi
        mean, sd = m.prior
        return max(lo, mean - self.prior_width * sd), min(hi, mean + self.prior_width * sd)

    def problem(self) -> dict:
        """The SALib problem: one factor per mechanism, over :meth:`factor_range`."""
        return {"num_vars": len(self.mechanisms), "names": list(self.mechanisms),
                "bounds": [list(self.factor_range(n)) for n in self.mechanisms]}

    def extreme_profiles(self) -> list[tuple[str, float, UncertaintyProfile]]:
        """``(mechanism, bound, profile)``: each mechanism alone at each physical bound that
        is not its default."""
        out = []
        for n in self.mechanisms:
            m = mech.REGISTRY[n]
            for b in m.bounds:
                if b != m.default:
                    out.append((n, float(b), UncertaintyProfile(**self.settings, **{n: b},
                                                                name=f"{n} = {b:g}")))
        return out

    def sample(self) -> np.ndarray:
        """The Morris design ``(r (k + 1), k)`` (unsnapped)."""
        from SALib.sample import morris as morris_sample

        return morris_sample.sample(self.problem(), self.trajectories,
                                    num_levels=self.levels, seed=self.seed)

    def profile(self, row: Sequence[float], name: str = "screen point") -> UncertaintyProfile:
        """The profile of a design row, each value snapped to its mechanism's grid."""
        values = {}
        for n, v in zip(self.mechanisms, row, strict=True):
            m = mech.REGISTRY[n]
            values[n] = mech.snap_to_grid(v, m.quantum, *m.bounds)
        return UncertaintyProfile(**self.settings, **values, name=name)


def _fly(item):
    """Worker: ``(point, profile, task) -> RunOutcome`` (``None``: the profile cannot be
    flown on this airframe, e.g. an indefinite inertia tensor)."""
    _, profile, task = item
    try:
        return run_task(task, profile)
    except SpinidError:
        return None


def point_outputs(outcomes: Mapping, plan: SweepPlan) -> dict[str, float]:
    """Level, spin slope and stability of one profile from its runs (module docstring)."""
    runs = list(outcomes.values())
    stable = all(o is not None and not o.metrics.get("diverged") for o in runs)
    out: dict[str, float] = {"stable": float(stable), "unsettled_hovers": float(sum(
        o is not None and o.key.task == HOVER and not o.spin.get("steady", True)
        for o in runs))}
    if not stable:
        return out
    table = sweep_table(dict(outcomes), plan)
    table = table[table["task"] == LEMNISCATE]
    ln_w = np.log(np.abs(table["omega_z_mean_radps"].to_numpy(dtype=float)))
    top = f"{max(plan.speeds_mps):g}"
    quantities = [f"e_rmse_{v:g}_m" for v in plan.speeds_mps] + [
        f"df_rms_{top}_n", f"u95_{top}", "omega_z_mean_radps"]
    for q in quantities:
        y = np.log(np.abs(table[q].to_numpy(dtype=float)))
        out[f"level_{q}"] = float(np.mean(y))
        if q.startswith("e_rmse_"):
            out[f"slope_{q}"] = float(np.polyfit(ln_w, y, 1)[0])
    for a, w, e in zip(table["alpha"], table["omega_z_mean_radps"], table[f"e_rmse_{top}_m"],
                       strict=True):
        out[f"omega_z_at_{a:g}"], out[f"e_rmse_{top}_at_{a:g}"] = float(w), float(e)
    return out


@dataclass(frozen=True)
class ScreenResult:
    """The design, every point's outputs, the per-mechanism table and the measured
    reference."""

    design: ScreenDesign
    X: np.ndarray
    points: pd.DataFrame
    base_point: dict[str, float]
    table: pd.DataFrame
    measured: dict[str, float]
    elapsed_s: float
    n_runs: int
    extremes: pd.DataFrame = field(default_factory=pd.DataFrame)

    def verdict(self) -> str:
        """Whether any physically bounded mechanism makes tracking depend on spin as
        measured (the e_RMSE ratio of the fastest to the next prototype and the slope)."""
        top = self.design.top
        a = sorted(self.design.alphas)
        key = f"slope_e_rmse_{top}_m"
        pts = pd.concat([self.points, self.extremes], ignore_index=True)
        pts = pts[pts["stable"] == 1.0]
        if pts.empty:
            return "no stable design point"
        ratio = pts[f"e_rmse_{top}_at_{a[0]:g}"] / pts[f"e_rmse_{top}_at_{a[1]:g}"]
        m = self.measured
        best = int(np.argmax(ratio.to_numpy())) if len(pts) else None
        # as measured: the slower prototype's e_RMSE and every hover rate within x1.3 of
        # the measured ones, and the ratio of the two fastest within x1.3
        def within(x, ref):
            return (x / ref > 1 / 1.3) & (x / ref < 1.3)

        level = within(pts[f"e_rmse_{top}_at_{a[1]:g}"], m["e_second"])
        spin = np.logical_and.reduce([within(pts[f"omega_z_at_{x:g}"], w)
                                      for x, w in zip(a, m["omega"], strict=True)])
        near = ratio[level & spin]
        reach = bool(len(near)) and near.max() >= m["ratio_first_second"] / 1.3
        lines = [f"measured at {top} m/s: e_RMSE ratio alpha {a[0]:g} / {a[1]:g} = "
                 f"{m['ratio_first_second']:.2f}, slope d ln e / d ln Omega = "
                 f"{m['slope']:.2f} over {', '.join(f'{x:g}' for x in a)}"]
        if best is None:
            return lines[0] + "; no stable design point"
        lines.append(f"simulated over {len(pts)} stable profiles (Morris box and each "
                     f"mechanism alone at its bounds): ratio "
                     f"{ratio.min():.2f}-{ratio.max():.2f}, slope {pts[key].min():.2f} to "
                     f"{pts[key].max():.2f} (all mechanisms at their defaults: ratio "
                     f"{self.base_point.get('ratio', float('nan')):.2f}, slope "
                     f"{self.base_point.get(key, float('nan')):.2f})")
        lines.append(f"{int(level.sum())} have alpha {a[1]:g}'s e_RMSE within x1.3 of the "
                     f"measured {m['e_second']:.3f} m (largest ratio among them "
                     + (f"{ratio[level].max():.2f}" if level.any() else "-")
                     + f"), {int((level & spin).sum())} also every hover rate within x1.3 of "
                     f"the measured {', '.join(f'{w:g}' for w in m['omega'])} rad/s (largest "
                     "ratio " + (f"{near.max():.2f}" if len(near) else "-") + ")")
        lines.append("a physically bounded combination reaches the measured ratio within x1.3"
                     if reach else "no physically bounded mechanism (nor combination in the "
                     "design) makes tracking depend on spin as measured")
        return "; ".join(lines)


def measured_reference(design: ScreenDesign) -> dict[str, float]:
    """The measured table's slope ``d ln e_RMSE_top / d ln Omega_z`` over the rows at the
    design's alphas, the e_RMSE ratio of the two lowest alphas (fastest spinners), the second
    one's e_RMSE and the hover rates (alpha order)."""
    df = load_paper_table()
    rows = df[(df["task"] == LEMNISCATE) & df["alpha"].isin(design.alphas)]
    rows = rows.sort_values("alpha")
    top = design.top
    if len(rows) < 2 or f"e_rmse_{top}_m" not in rows:
        return {"slope": float("nan"), "ratio_first_second": float("nan"),
                "e_second": float("nan"), "omega": [float("nan")] * len(design.alphas)}
    e = rows[f"e_rmse_{top}_m"].to_numpy(dtype=float)
    w = rows["omega_z_mean_radps"].to_numpy(dtype=float)
    return {"slope": float(np.polyfit(np.log(w), np.log(e), 1)[0]),
            "ratio_first_second": float(e[0] / e[1]), "e_second": float(e[1]),
            "omega": [float(x) for x in w]}


def elementary_effects(design: ScreenDesign, X: np.ndarray,
                       y: np.ndarray) -> list[np.ndarray]:
    """Morris elementary effects ``(y(x + D e_i) - y(x)) / D`` per factor ``i``, ``D`` the
    step in the unit hypercube (the factor's share of its physical range), over every step of
    the design whose two ends have a finite output (an unstable end has none)."""
    k = len(design.mechanisms)
    lo, hi = np.array(design.problem()["bounds"]).T
    unit = (X - lo) / (hi - lo)
    out: list[list[float]] = [[] for _ in range(k)]
    for t in range(len(X) // (k + 1)):
        u, yt = unit[t * (k + 1):(t + 1) * (k + 1)], y[t * (k + 1):(t + 1) * (k + 1)]
        for j in range(k):
            step = u[j + 1] - u[j]
            i = int(np.argmax(np.abs(step)))
            if np.isfinite(yt[j]) and np.isfinite(yt[j + 1]):
                out[i].append((yt[j + 1] - yt[j]) / step[i])
    return [np.asarray(e, dtype=float) for e in out]


def morris_statistics(effects: Sequence[np.ndarray], seed: int = 0,
                      resamples: int = 1000) -> dict[str, np.ndarray]:
    """``mu``, ``mu*`` (mean absolute effect), ``sigma`` (sample standard deviation), the
    95 % bootstrap half-width of ``mu*`` and the number of effects, per factor (the
    statistics of SALib's ``morris.analyze``, on the steps that have both ends)."""
    rng = np.random.default_rng(seed)
    stats = {k: np.full(len(effects), np.nan) for k in ("mu", "mu_star", "sigma",
                                                         "mu_star_conf")}
    stats["n"] = np.array([len(e) for e in effects], dtype=float)
    for i, e in enumerate(effects):
        if len(e) == 0:
            continue
        stats["mu"][i], stats["mu_star"][i] = np.mean(e), np.mean(np.abs(e))
        stats["sigma"][i] = np.std(e, ddof=1) if len(e) > 1 else np.nan
        boot = np.abs(e)[rng.integers(0, len(e), (resamples, len(e)))].mean(axis=1)
        stats["mu_star_conf"][i] = 1.96 * np.std(boot, ddof=1) if len(e) > 1 else np.nan
    return stats


def stability_steps(design: ScreenDesign, X: np.ndarray,
                    stable: np.ndarray) -> dict[str, list[tuple[float, bool]]]:
    """Per factor, every Morris step as ``(value on the unstable side, lost)``: ``lost`` when
    the step crossed the stability boundary (one side stable, the other not); steps with
    both sides stable or both unstable are not listed."""
    k = len(design.mechanisms)
    out: dict[str, list[tuple[float, bool]]] = {n: [] for n in design.mechanisms}
    for t in range(len(X) // (k + 1)):
        block, st = X[t * (k + 1):(t + 1) * (k + 1)], stable[t * (k + 1):(t + 1) * (k + 1)]
        for j in range(k):
            i = int(np.flatnonzero(block[j + 1] != block[j])[0])
            if st[j] != st[j + 1]:
                bad = block[j + 1, i] if st[j] else block[j, i]
                out[design.mechanisms[i]].append((float(bad), True))
    return out


def mechanism_table(design: ScreenDesign, X: np.ndarray, points: pd.DataFrame) -> pd.DataFrame:
    """Per mechanism: its level effects (``mu*``, signed ``mu`` of ``ln q``), its spin-slope
    effect and where it lost stability (module docstring)."""
    top = design.top
    outputs = {f"level_e_rmse_{v:g}_m": f"ln e{v:g}" for v in design.speeds_mps}
    outputs.update({f"level_df_rms_{top}_n": f"ln df{top}", f"level_u95_{top}": f"ln U95_{top}",
                    "level_omega_z_mean_radps": "ln Omega"})
    slope = f"slope_e_rmse_{top}_m"
    effects = {o: morris_statistics(elementary_effects(design, X, points[o].to_numpy(float)
                                                       if o in points else
                                                       np.full(len(X), np.nan)),
                                    design.seed)
               for o in (*outputs, slope)}
    steps = stability_steps(design, X, points["stable"].to_numpy() == 1.0)
    rows = []
    for i, n in enumerate(design.mechanisms):
        m = mech.REGISTRY[n]
        row = {"mechanism": n, "unit": m.unit, "side": m.side,
               "lower": m.bounds[0], "upper": m.bounds[1], "omega_scaling": m.omega_scaling}
        for o, label in outputs.items():
            row[f"mu* {label}"] = effects[o]["mu_star"][i]
        e5 = effects[f"level_e_rmse_{top}_m"]
        row[f"mu ln e{top}"], row[f"sigma ln e{top}"] = e5["mu"][i], e5["sigma"][i]
        row["mu ln Omega"] = effects["level_omega_z_mean_radps"]["mu"][i]
        es = effects[slope]
        row[f"mu slope{top}"], row[f"mu* slope{top}"] = es["mu"][i], es["mu_star"][i]
        row[f"conf mu* slope{top}"] = es["mu_star_conf"][i]
        row["stable steps"] = int(e5["n"][i])
        lost = [v for v, crossed in steps[n] if crossed]
        row["stability losses"] = len(lost)
        row["unstable at"] = ", ".join(f"{v:.3g}" for v in sorted(lost))
        rows.append(row)
    return pd.DataFrame(rows).set_index("mechanism")


def run_screen(design: ScreenDesign, executor: ExecutorConfig | None = None) -> ScreenResult:
    """Fly the Morris design (and the all-defaults point) and analyse it."""
    t0 = time.perf_counter()
    X = design.sample()
    plan = design.plan()
    tasks = plan.survey_tasks()
    profiles = [design.profile(x, name=f"screen point {i}") for i, x in enumerate(X)]
    base = UncertaintyProfile(**design.settings, name="screen base")
    extremes = design.extreme_profiles() if design.extremes else []
    flown = [*profiles, base, *(p for _, _, p in extremes)]
    items = [(i, p, t) for i, p in enumerate(flown) for t in tasks]
    with TaskRunner(executor or ExecutorConfig(), max_tasks=len(items)) as runner:
        done = runner.run(_fly, items, key=lambda it: (it[0], it[2].key),
                          desc="screen").results
    outs = [point_outputs({t.key: done[i, t.key] for t in tasks}, plan)
            for i in range(len(flown))]
    points = pd.DataFrame(outs[:len(profiles)], dtype=float)
    points = pd.concat([pd.DataFrame(X, columns=list(design.mechanisms)), points], axis=1)
    base_point = outs[len(profiles)]
    extreme_rows = pd.DataFrame([{"mechanism": n, "value": b, **o} for (n, b, _), o
                                 in zip(extremes, outs[len(profiles) + 1:], strict=True)])
    a = sorted(design.alphas)
    if base_point["stable"]:
        base_point["ratio"] = (base_point[f"e_rmse_{design.top}_at_{a[0]:g}"]
                               / base_point[f"e_rmse_{design.top}_at_{a[1]:g}"])
    table = mechanism_table(design, X, points)
    if len(extreme_rows):
        table = table.join(extreme_table(design, extreme_rows, base_point))
    return ScreenResult(design, X, points, base_point, table, measured_reference(design),
                        time.perf_counter() - t0, len(items), extreme_rows)


def extreme_table(design: ScreenDesign, rows: pd.DataFrame,
                  base: Mapping[str, float]) -> pd.DataFrame:
    """Per mechanism alone at its physical bounds: the change of ``ln e_RMSE_top`` and of
    the spin slope against the all-defaults point, the e_RMSE ratio of the two fastest
    spinners, and the bounds at which it alone is unstable."""
    top = design.top
    a = sorted(design.alphas)
    out = {}
    for n, grp in rows.groupby("mechanism", sort=False):
        rec = {}
        for side, b in zip(("lower", "upper"), mech.REGISTRY[n].bounds, strict=True):
            r = grp[grp["value"] == b]
            if r.empty:
                continue
            r = r.iloc[0]
            ok = bool(r["stable"]) and bool(base.get("stable"))
            rec[f"d ln e{top} at {side}"] = (r[f"level_e_rmse_{top}_m"]
                                             - base[f"level_e_rmse_{top}_m"]) if ok else np.nan
            rec[f"slope{top} at {side}"] = r[f"slope_e_rmse_{top}_m"] if ok else np.nan
            rec[f"ratio{top} at {side}"] = (r[f"e_rmse_{top}_at_{a[0]:g}"]
                                            / r[f"e_rmse_{top}_at_{a[1]:g}"]) if ok else np.nan
        rec["unstable alone at"] = ", ".join(f"{v:g}" for v, st in zip(grp["value"],
                                                                       grp["stable"],
                                                                       strict=True) if not st)
        out[n] = rec
    return pd.DataFrame.from_dict(out, orient="index")


def default_alphas(prototypes: Sequence[str] = PROTOTYPES) -> tuple[float, ...]:
    """The measured table's alphas of ``prototypes`` (lemniscate rows)."""
    df = load_paper_table()
    rows = df[(df["task"] == LEMNISCATE) & df["prototype"].astype(str).isin(prototypes)]
    alphas = tuple(float(a) for a in rows["alpha"])
    if len(alphas) < 2 or not all(math.isfinite(a) for a in alphas):
        raise DesignError("screen: the paper table lacks the prototypes' alphas")
    return alphas
