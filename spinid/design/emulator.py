"""A Gaussian-process emulator of the closed-loop simulator's Table II quantities.

Inputs ``x = (alpha, yaw_damping_scale, theta)``: the rear-arm parameter, the truth yaw
damping as a multiple ``s`` of a reference linear law ``D(Omega) = s b_ref Omega``
(:mod:`spinid.model.yaw_damping`; ``b_ref`` is the law of all three measured hover rates)
and the continuous mechanisms ``theta`` of the calibration's search space (each within its
physical bounds; a mechanism with fewer than four levels on its grid, e.g. the 10 ms command
delay, is held at its fixed or prior value, never interpolated). Outputs: the natural
logarithms of e_RMSE at each design speed, Delta f_RMS and U95 at the top speed and the hover
mean and sigma of Omega_z (:func:`outputs_for`); T_s is ``2 pi / Omega_z``.

Design of experiments (:class:`DesignSpec`): a scrambled Sobol sequence
(:class:`scipy.stats.qmc.Sobol`, seeded) of ``n_train`` points on the unit cube and an
independent one of ``n_test`` held-out points; alpha and the yaw scale are spread uniformly
over their ranges, each mechanism through its prior's inverse CDF (space-filling in prior
probability: the runs go where the prior puts the vehicle, the far tails of the physical
bounds -- 50 ms latency with 20 ms command delay, where flights limit-cycle -- get few), then
snapped to the mechanism's grid. The emulator's error is measured on held-out points drawn
the same way, i.e. weighted by the prior. Each point is flown exactly as the sweep flies one
alpha (a 20 s hover and a lemniscate per speed, seeds derived from the run keys,
:mod:`spinid.design.plan`) on the sweep's own runner (process pool or Dask,
:mod:`spinid.design.executor`). The runs are cached under ``<cache>/emulator/<recipe>.csv``
(:func:`spinid.sim.compile_cache.cache_dir`), the recipe being the SHA-256 of the design
(inputs, bounds, priors, sizes, seed, run settings) and of the sources that produce the
numbers (``spinid/model``, ``spinid/sim`` and the sweep's run, plan and table modules): the
same recipe never flies twice, an edit there flies anew.

Why a GP (scikit-learn's :class:`~sklearn.gaussian_process.GaussianProcessRegressor`): a few
hundred expensive, smooth, noisy runs in 7-8 dimensions is the regime GPs are made for; they
interpolate with a calibrated predictive variance (used by the posterior as emulator error,
:mod:`spinid.design.posterior`), the ARD length scales say which inputs matter, and the
white-noise term separates the simulator's seed-to-seed scatter from the smooth trend.
Kernel per output: ``C * Matern(nu=2.5, ARD) + White`` on inputs scaled to [0, 1] and outputs
standardised, hyperparameters by maximum marginal likelihood (3 seeded restarts). The fitted
hyperparameters and the training data are all an emulator is (:meth:`Emulator.to_dict`):
a profile TOML keeps them, so the sweep rebuilds the very same emulator without refitting.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib.resources import files

import numpy as np
import pandas as pd

from spinid.config import DEFAULT_AIRFRAME, HOVER_DURATION_S
from spinid.design.executor import ExecutorConfig, TaskRunner
from spinid.errors import DesignError

#: the design speeds [m/s] (the paper's Table II)
SPEEDS_MPS = (2.0, 3.0, 4.0, 5.0)
#: hover quantities every emulator has
HOVER_OUTPUTS = ("omega_z_mean_radps", "omega_z_std_radps")


def outputs_for(speeds_mps) -> tuple[str, ...]:
    """Emulated quantities (sweep-table columns, each emulated in log space): e_RMSE at
    every speed, Delta f_RMS and U95 at the top one, the hover mean and sigma of Omega_z."""
    from spinid.design.grid import speed_label

    top = speed_label(max(speeds_mps))
    return (*(f"e_rmse_{speed_label(v)}_m" for v in speeds_mps), f"df_rms_{top}_n",
            f"u95_{top}", *HOVER_OUTPUTS)


#: the quantities of the default design (the paper's speeds)
OUTPUTS = outputs_for(SPEEDS_MPS)
ALPHA, YAW_SCALE = "alpha", "yaw_damping_scale"
#: alpha range of the design (the sweep's 0.40:0.90)
ALPHA_BOUNDS = (0.40, 0.90)
#: range of the yaw-damping scale ``s`` (the bare law fitted per prototype lies in 0.9-1.1;
#: the mechanisms slow every hover, which a calibrated ``s`` of 0.8-0.9 compensates)
YAW_SCALE_BOUNDS = (0.6, 1.4)
#: a mechanism with fewer levels than this on its grid is held fixed (module docstring)
MIN_LEVELS = 4
#: sources whose edits change the simulated numbers (besides ``model`` and ``sim``)
DESIGN_SOURCES = ("runs.py", "plan.py", "table.py")
#: chunk of design points flown between two writes of the cache file
CHUNK = 12


def truncated_normal_ppf(u, lower: float, upper: float, mean: float, sd: float) -> np.ndarray:
    """Inverse CDF at ``u`` in [0, 1) of the normal ``(mean, sd)`` truncated to
    ``[lower, upper]`` (a mechanism's prior: design points and prior draws)."""
    from scipy.stats import truncnorm

    a, b = (lower - mean) / sd, (upper - mean) / sd
    return truncnorm.ppf(u, a, b, loc=mean, scale=sd)


@dataclass(frozen=True)
class Input:
    """One emulator input: name, physical bounds, grid quantum (0: continuous) and, for a
    mechanism, its prior (mean, sd of the truncated normal) the design is spread by."""

    name: str
    lower: float
    upper: float
    quantum: float = 0.0
    prior_mean: float | None = None
    prior_sd: float | None = None

    def scale(self, u: np.ndarray) -> np.ndarray:
        """Design coordinate in [0, 1) -> value: uniform on the bounds, or through the
        prior's inverse CDF when the input has one (snapped to the quantum)."""
        u = np.asarray(u, dtype=float)
        if self.prior_sd is not None:
            v = truncated_normal_ppf(u, self.lower, self.upper, self.prior_mean, self.prior_sd)
        else:
            v = self.lower + u * (self.upper - self.lower)
        if self.quantum > 0:
            v = np.round(np.round(v / self.quantum) * self.quantum, 12)
        return np.clip(v, self.lower, self.upper)

    def unit(self, v) -> np.ndarray:
        """Value -> unit-cube coordinate."""
        return (np.asarray(v, dtype=float) - self.lower) / (self.upper - self.lower)


def mechanism_inputs(parameters: Sequence) -> tuple[tuple[Input, ...], dict[str, float]]:
    """Continuous emulator inputs from search parameters (``name, lower, upper, quantum,
    prior_mean``) and the values the coarse ones are held at (module docstring)."""
    inputs, held = [], {}
    for p in parameters:
        levels = (p.upper - p.lower) / p.quantum + 1 if p.quantum > 0 else math.inf
        if levels < MIN_LEVELS:
            held[p.name] = float(p.snap(p.prior_mean))
        else:
            inputs.append(Input(p.name, float(p.lower), float(p.upper), float(p.quantum),
                                float(p.prior_mean), float(p.prior_sd)))
    return tuple(inputs), held


def reference_damping() -> float:
    """``b_ref`` [N m s]: the linear law of all three measured hover rates (eq. 3)."""
    from spinid.model.airframe import load_airframe
    from spinid.model.yaw_damping import (
        calibration_pairs,
        fit_yaw_damping,
        read_calibration_columns,
    )

    tau, omega = calibration_pairs(load_airframe(DEFAULT_AIRFRAME), read_calibration_columns())
    return float(fit_yaw_damping(tau, omega, "linear").b_n_m_s)


@dataclass(frozen=True)
class DesignSpec:
    """A design of experiments (module docstring): what is flown, where, how often.

    Parameters
    ----------
    mechanisms : tuple of Input
        Emulated mechanisms (bounds and grid).
    fixed : dict
        Profile settings of every run (held mechanisms and flags).
    n_train, n_test : int
        Sobol points to fit on and held-out points to measure the emulator's error on.
    seed : int
        Seed of both scrambled Sobol sequences (the runs' seeds derive from their keys).
    b_ref_n_m_s : float
        Reference linear yaw damping the scale multiplies [N m s].
    """

    mechanisms: tuple[Input, ...]
    fixed: Mapping[str, object] = field(default_factory=dict)
    n_train: int = 96
    n_test: int = 24
    seed: int = 0
    b_ref_n_m_s: float = 3.979e-3
    airframe: str = DEFAULT_AIRFRAME
    speeds_mps: tuple[float, ...] = SPEEDS_MPS
    hover_duration_s: float = HOVER_DURATION_S
    base_seed: int = 0
    #: the identified model the truth flies (``--params``, :mod:`spinid.sim.flown`), or None
    flown: object | None = None

    def __post_init__(self) -> None:
        if not (2 <= self.n_train <= 4096 and 0 <= self.n_test <= 4096):
            raise DesignError("emulator design: n_train must be in 2..4096 and n_test in "
                              "0..4096")

    @property
    def inputs(self) -> tuple[Input, ...]:
        """``alpha``, the yaw-damping scale, then the mechanisms."""
        return (Input(ALPHA, *ALPHA_BOUNDS), Input(YAW_SCALE, *YAW_SCALE_BOUNDS),
                *self.mechanisms)

    @property
    def names(self) -> tuple[str, ...]:
        """Input names in order."""
        return tuple(i.name for i in self.inputs)

    def recipe(self) -> dict:
        """Everything that fixes the design's numbers (the cache key's content)."""
        return {"inputs": [[i.name, i.lower, i.upper, i.quantum, i.prior_mean, i.prior_sd]
                           for i in self.inputs],
                "fixed": {k: self.fixed[k] for k in sorted(self.fixed)},
                "n_train": self.n_train, "n_test": self.n_test, "seed": self.seed,
                "b_ref_n_m_s": self.b_ref_n_m_s, "airframe": self.airframe,
                "speeds_mps": list(self.speeds_mps), "hover_duration_s": self.hover_duration_s,
                "base_seed": self.base_seed, "outputs": list(self.outputs),
                **({"flown": [self.flown.sha256, self.flown.source]} if self.flown else {})}

    @property
    def outputs(self) -> tuple[str, ...]:
        """The emulated quantities of this design."""
        return outputs_for(self.speeds_mps)

    def key(self) -> str:
        """SHA-256 of the recipe and of the sources that produce the numbers."""
        from spinid.sim.compile_cache import source_digest

        h = hashlib.sha256(json.dumps(self.recipe(), sort_keys=True).encode())
        h.update(source_digest().encode())
        design = files("spinid").joinpath("design")
        for name in DESIGN_SOURCES:
            h.update(design.joinpath(name).read_bytes())
        return h.hexdigest()

    def points(self) -> pd.DataFrame:
        """The design's points (``split`` = train / test), scaled and snapped."""
        from scipy.stats import qmc

        d = len(self.inputs)
        frames = []
        for split, n, seed in (("train", self.n_train, self.seed),
                               ("test", self.n_test, self.seed + 1)):
            if n == 0:
                continue
            u = qmc.Sobol(d, scramble=True, seed=seed).random_base2(int(math.ceil(
                math.log2(n))))[:n]
            df = pd.DataFrame({i.name: i.scale(u[:, k]) for k, i in enumerate(self.inputs)})
            df.insert(0, "split", split)
            frames.append(df)
        return pd.concat(frames, ignore_index=True)


def _profile(spec: DesignSpec, point: Mapping[str, float]):
    from spinid.model.yaw_damping import YawDampingLaw
    from spinid.sim.uncertainty import UncertaintyProfile

    law = YawDampingLaw("linear", b_n_m_s=float(point[YAW_SCALE]) * spec.b_ref_n_m_s)
    mech = {i.name: float(point[i.name]) for i in spec.mechanisms}
    return UncertaintyProfile(**spec.fixed, **mech, yaw_law=law, name="design point")


def _plan(spec: DesignSpec, alpha: float, law):
    from spinid.design.plan import SweepPlan
    from spinid.model.airframe import load_airframe

    return SweepPlan(load_airframe(spec.airframe), (float(alpha),), spec.speeds_mps,
                     base_seed=spec.base_seed, hover_duration_s=spec.hover_duration_s,
                     yaw_law=law, flown=spec.flown)


def fly_points(spec: DesignSpec, points: pd.DataFrame, runner: TaskRunner,
               desc: str = "emulator design") -> pd.DataFrame:
    """Fly every point (all runs of all points in one batch): the points with the
    :attr:`DesignSpec.outputs` columns (NaN when a run diverged) and ``diverged``."""
    from spinid.design.calibration import RunFailure, run_measurable
    from spinid.design.table import sweep_table

    items, plans = [], {}
    for i, row in points.iterrows():
        prof = _profile(spec, row)
        plans[i] = _plan(spec, row[ALPHA], prof.yaw_law)
        items += [(i, prof, t) for t in plans[i].survey_tasks()]
    done = runner.run(run_measurable, items, key=lambda it: (it[0], it[2].key), desc=desc).results
    out = points.copy()
    values = {q: [] for q in spec.outputs}
    diverged = []
    for i in points.index:
        got = {k: o for (j, k), o in done.items() if j == i}
        bad = any(isinstance(o, RunFailure) for o in got.values())
        diverged.append(bad)
        row = {} if bad else sweep_table(got, plans[i]).iloc[0].to_dict()
        for q in spec.outputs:
            values[q].append(float(row.get(q, math.nan)))
    for q in spec.outputs:
        out[q] = values[q]
    out["diverged"] = diverged
    return out


def _cache_path(spec: DesignSpec):
    from spinid.sim.compile_cache import cache_dir

    return cache_dir() / "emulator" / f"{spec.key()}.csv"


def is_cached(spec: DesignSpec) -> bool:
    """The cache holds every run of the design (nothing would be flown)."""
    path = _cache_path(spec)
    if not path.is_file():
        return False
    try:
        have = pd.read_csv(path, usecols=["diverged"])
    except (OSError, ValueError, pd.errors.ParserError):
        return False
    return len(have) == spec.n_train + spec.n_test


def design_runs(spec: DesignSpec, executor: ExecutorConfig | None = None,
                cache: bool = True, runner: TaskRunner | None = None) -> pd.DataFrame:
    """The flown design (train and test points), from the cache when it holds the recipe;
    chunks of :data:`CHUNK` points are written to the cache as they finish, so an
    interrupted design resumes where it stopped. ``runner``: an open runner to fly on
    (default: one of ``executor`` for this call)."""
    from spinid.atomic import atomic_write_bytes

    path = _cache_path(spec)
    points = spec.points()
    have = None
    if cache and path.is_file():
        have = pd.read_csv(path)
        if len(have) == len(points) and "diverged" in have.columns:
            return have
    todo = points if have is None else points.iloc[len(have):]
    done = [] if have is None else [have]
    with contextlib.nullcontext(runner) if runner is not None else TaskRunner(
            executor or ExecutorConfig()) as runner:
        offset = len(points) - len(todo)
        for start in range(0, len(todo), CHUNK):
            stop = min(start + CHUNK, len(todo))
            done.append(fly_points(spec, todo.iloc[start:stop], runner,
                                   desc=f"emulator design {offset + start + 1}-{offset + stop} "
                                        f"of {len(points)}"))
            if cache:
                path.parent.mkdir(parents=True, exist_ok=True)
                atomic_write_bytes(path, pd.concat(done, ignore_index=True)
                                   .to_csv(index=False).encode())
    return pd.concat(done, ignore_index=True)


#: restarts of the marginal-likelihood optimiser per output (seeded)
RESTARTS = 3
#: two-sided level of the stated predictive intervals
LEVEL = 0.90
Z90 = 1.6448536269514722


def _matern52(a: np.ndarray, b: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Matern nu = 5/2 correlation of the rows of ``a`` and ``b`` (ARD ``length``)."""
    a, b = a / length, b / length
    d2 = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * (a @ b.T)
    s = math.sqrt(5.0) * np.sqrt(np.maximum(d2, 0.0))
    return (1.0 + s + s * s / 3.0) * np.exp(-s)


@dataclass(frozen=True)
class OutputGP:
    """One output's fitted GP in closed form (standardised log output).

    ``amplitude`` and ``noise`` are variances of the standardised output; ``length`` the ARD
    length scales on the unit cube; ``y_mean``/``y_sd`` undo the standardisation.
    """

    amplitude: float
    length: np.ndarray
    noise: float
    y_mean: float
    y_sd: float
    x: np.ndarray = field(repr=False)
    y: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        k = self.amplitude * _matern52(self.x, self.x, self.length)
        k[np.diag_indices_from(k)] += self.noise + 1e-10
        chol = np.linalg.cholesky(k)
        alpha = np.linalg.solve(chol.T, np.linalg.solve(chol, (self.y - self.y_mean)
                                                         / self.y_sd))
        object.__setattr__(self, "_chol", chol)
        object.__setattr__(self, "_alpha", alpha)

    def predict(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Latent mean and standard deviation (log units) at unit-cube points ``u``; the
        simulator's seed scatter is :attr:`noise_sd`, not included."""
        from scipy.linalg import solve_triangular

        ks = self.amplitude * _matern52(np.atleast_2d(u), self.x, self.length)
        mean = ks @ self._alpha
        v = solve_triangular(self._chol, ks.T, lower=True, check_finite=False)
        var = np.maximum(self.amplitude - (v * v).sum(0), 1e-12)
        return self.y_mean + self.y_sd * mean, self.y_sd * np.sqrt(var)

    @property
    def noise_sd(self) -> float:
        """The simulator's seed-to-seed scatter of one run (log units)."""
        return float(self.y_sd * math.sqrt(self.noise))


@dataclass(frozen=True)
class Emulator:
    """GP emulator of :data:`OUTPUTS` over ``inputs`` (module docstring)."""

    inputs: tuple[Input, ...]
    gps: Mapping[str, OutputGP] = field(repr=False)
    held_out: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    n_diverged: int = 0

    @property
    def names(self) -> tuple[str, ...]:
        """Input names in order."""
        return tuple(i.name for i in self.inputs)

    def unit(self, x: Mapping[str, np.ndarray] | np.ndarray) -> np.ndarray:
        """Physical inputs (mapping of name -> values, or an array in input order) -> unit
        cube ``(m, d)``."""
        if isinstance(x, Mapping):
            cols = [np.atleast_1d(np.asarray(x[i.name], dtype=float)) for i in self.inputs]
            x = np.column_stack(np.broadcast_arrays(*cols))
        x = np.atleast_2d(np.asarray(x, dtype=float))
        return np.column_stack([i.unit(x[:, k]) for k, i in enumerate(self.inputs)])

    def predict(self, x) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """``({output: latent log mean}, {output: latent log sd})`` at physical inputs."""
        u = self.unit(x)
        mean, sd = {}, {}
        for q, gp in self.gps.items():
            mean[q], sd[q] = gp.predict(u)
        return mean, sd

    def median(self, x) -> dict[str, np.ndarray]:
        """Emulated quantities (the exponentiated latent mean: the median run)."""
        return {q: np.exp(m) for q, m in self.predict(x)[0].items()}

    def check(self, runs: pd.DataFrame) -> dict[str, dict[str, float]]:
        """Error on flown points: per output the RMS log error of the latent mean, its
        largest, and the share of runs inside the 90 % interval of one run (latent and seed
        variance)."""
        ok = runs[~runs["diverged"].astype(bool)]
        mean, sd = self.predict(ok[list(self.names)].to_numpy(dtype=float))
        out = {}
        for q, gp in self.gps.items():
            err = np.log(ok[q].to_numpy(dtype=float)) - mean[q]
            tot = np.sqrt(sd[q] ** 2 + gp.noise_sd ** 2)
            out[q] = {"rms_log_error": float(np.sqrt(np.mean(err ** 2))),
                      "max_abs_log_error": float(np.max(np.abs(err))),
                      "coverage_90": float(np.mean(np.abs(err) <= Z90 * tot)),
                      "seed_sd_log": gp.noise_sd, "n": int(len(err))}
        return out

    def to_dict(self) -> dict:
        """Plain data (TOML-able): inputs, each output's hyperparameters and training data."""
        first = next(iter(self.gps.values()))
        return {"inputs": [[i.name, i.lower, i.upper, i.quantum] for i in self.inputs],
                "x_unit": first.x.tolist(),
                "outputs": {q: {"amplitude": g.amplitude, "length": g.length.tolist(),
                                "noise": g.noise, "y_mean": g.y_mean, "y_sd": g.y_sd,
                                "y_log": g.y.tolist()} for q, g in self.gps.items()},
                "held_out": {q: dict(v) for q, v in self.held_out.items()},
                "n_diverged": self.n_diverged}

    @classmethod
    def from_dict(cls, doc: Mapping) -> Emulator:
        """Inverse of :meth:`to_dict` (no refit: the same numbers)."""
        try:
            inputs = tuple(Input(str(n), float(lo), float(hi), float(q))
                           for n, lo, hi, q in doc["inputs"])
            x = np.asarray(doc["x_unit"], dtype=float)
            gps = {q: OutputGP(float(g["amplitude"]), np.asarray(g["length"], dtype=float),
                               float(g["noise"]), float(g["y_mean"]), float(g["y_sd"]), x,
                               np.asarray(g["y_log"], dtype=float))
                   for q, g in doc["outputs"].items()}
        except (KeyError, TypeError, ValueError) as exc:
            raise DesignError(f"emulator record is malformed ({exc})") from None
        if not set(HOVER_OUTPUTS) <= set(gps) or x.ndim != 2 or x.shape[1] != len(inputs):
            raise DesignError("emulator record is malformed (outputs or input dimensions)")
        return cls(inputs, gps, doc.get("held_out", {}), int(doc.get("n_diverged", 0)))


def fit_emulator(runs: pd.DataFrame, inputs: Sequence[Input], seed: int = 0,
                 outputs: Sequence[str] | None = None) -> Emulator:
    """Fit one GP per output (default: every quantity column of ``runs`` among
    :func:`outputs_for` the speeds found) on the ``train`` runs (module docstring) and
    measure its error on the ``test`` runs; diverged runs are left out (and counted)."""
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel
    from threadpoolctl import threadpool_limits

    names = [i.name for i in inputs]
    train = runs[(runs["split"] == "train") & ~runs["diverged"].astype(bool)]
    if len(train) < 2 * len(names):
        raise DesignError(f"emulator: only {len(train)} usable design runs for {len(names)} "
                          "inputs (too many diverged)")
    u = np.column_stack([i.unit(train[i.name].to_numpy(dtype=float)) for i in inputs])
    if outputs is None:
        outputs = [c for c in runs.columns if c.startswith(("e_rmse_", "df_rms_", "u95_"))
                   or c in HOVER_OUTPUTS]
    gps = {}
    for q in outputs:
        y = np.log(train[q].to_numpy(dtype=float))
        mu, sd = float(y.mean()), float(y.std()) or 1.0
        kernel = (ConstantKernel(1.0, (1e-3, 1e2))
                  * Matern(np.full(len(names), 0.5), (1e-2, 1e2), nu=2.5)
                  + WhiteKernel(1e-2, (1e-6, 1.0)))
        with threadpool_limits(1):        # small matrices: threads only contend
            gp = GaussianProcessRegressor(kernel, n_restarts_optimizer=RESTARTS,
                                          random_state=seed).fit(u, (y - mu) / sd)
        k = gp.kernel_
        gps[q] = OutputGP(float(k.k1.k1.constant_value), np.asarray(k.k1.k2.length_scale,
                                                                     dtype=float),
                          float(k.k2.noise_level), mu, sd, u, y)
    emu = Emulator(tuple(inputs), gps, {}, int(runs["diverged"].astype(bool).sum()))
    test = runs[runs["split"] == "test"]
    if len(test):
        emu = Emulator(emu.inputs, gps, emu.check(test), emu.n_diverged)
    return emu
