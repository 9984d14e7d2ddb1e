"""Bayesian calibration of the simulator's mechanisms on the emulator, and predictions from it.

Statistical model of prototype ``r``'s measured quantity ``q`` (natural logs; the emulator
``eta`` of :mod:`spinid.design.emulator`)::

    ln y_rq = ln eta_q(alpha_r, s_r, theta) + delta_g(q)(ln Omega_r) + e_emu,rq + e_meas,rq

``theta`` (mechanisms)
    Each with the truncated-normal prior of its search parameter (physical bounds, prior
    mean and spread from physics or a datasheet, never from Table II).
``s_r`` (per-prototype yaw damping, issue 21.4)
    The truth yaw damping of prototype ``r`` is ``D_r(Omega) = s_r b_ref Omega``: the arm
    geometry changes with alpha, so the coefficient may too. Prior: ``ln s(alpha)`` is a
    Gaussian process in alpha, mean 0, sd :data:`YAW_PRIOR_SD`, squared-exponential kernel of
    length :data:`YAW_LENGTH_ALPHA` (the stated form of the interpolation: an unflown alpha
    gets the GP's conditional mean and variance given the flown prototypes' ``ln s``,
    :func:`spinid.model.yaw_damping.interpolate_log_scale`).
``delta_g`` (model discrepancy: what no mechanism explains)
    A multiplicative error common to the quantities of one group ``g`` (:data:`GROUPS`:
    the e_RMSE at every speed share one, as the measured penalty of prototype I over II is
    the same factor at every speed), a Gaussian process in the hover spin ``ln Omega``
    (emulated) with squared-exponential kernel of length :data:`SPIN_LENGTH` and amplitude
    ``sigma_g`` (half-normal prior, scale :data:`DISCREPANCY_SCALE`). The length is argued
    from physics, not from the table: a spin-coupled cause that grows like ``Omega^p``,
    ``p ~ 1-2``, changes its share by ``e^(p/2)`` over 0.5 in ``ln Omega``, so prototypes
    whose spins differ by more than a factor 1.65 are only loosely tied. The hover mean
    rate has no discrepancy term (``s_r`` carries it).
``e_emu``
    The emulator's own latent standard deviation at that input.
``e_meas`` (measurement noise per quantity, :data:`NOISE_LOG_SD`)
    Stated flight-to-flight scatter of one lap's value (``spinid metrics`` reports no
    lap-to-lap spread yet, so these are stated, at least the simulator's own seed scatter):
    e_RMSE 10 %, Delta f_RMS 10 %, U95 3 %, sigma(Omega) 25 % (a standard deviation from a
    12 s window of correlated jitter); the hover mean's is its measured ``sigma / Omega``.

The discrepancy is integrated out analytically (Kennedy-O'Hagan): per group the residual
vector over (row, quantity) is Gaussian with covariance ``sigma_g^2 K_spin (x) 1 +
diag(emulator and measurement variances)``. The posterior over ``(theta, ln s, sigma_g)`` is
sampled with emcee's affine-invariant ensemble sampler (seeded). Predictions at any alpha
(a held-out prototype, the sweep's grid) are drawn jointly from the posterior predictive:
``ln s`` and ``delta_g`` from their Gaussian conditionals given each sample's residuals,
the emulator error from its GP variance, and, for a *measurement*, its noise.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from spinid.design.emulator import (
    ALPHA,
    LEVEL,
    YAW_SCALE,
    YAW_SCALE_BOUNDS,
    Emulator,
    truncated_normal_ppf,
)
from spinid.errors import DesignError
from spinid.model.yaw_damping import YAW_LENGTH_ALPHA, YAW_PRIOR_SD, interpolate_log_scale

#: discrepancy groups (by column prefix): quantities sharing one multiplicative discrepancy
GROUPS = {"tracking": "e_rmse_", "correction": "df_rms_", "utilisation": "u95_",
          "spin_jitter": "omega_z_std_radps"}
#: half-normal prior scale of each group's discrepancy amplitude (log units: 25 %)
DISCREPANCY_SCALE = 0.25
#: upper bound of a discrepancy amplitude (log units)
DISCREPANCY_MAX = 1.5
#: length of the discrepancy GP in ln Omega (module docstring)
SPIN_LENGTH = 0.5
#: stated measurement noise (log sd) of one flight's value (module docstring)
NOISE_LOG_SD = {"e_rmse": 0.10, "df_rms": 0.10, "u95": 0.03, "omega_z_std_radps": 0.25}
#: numerical jitter of the small covariance matrices
JITTER = 1e-9
MEAN = "omega_z_mean_radps"


def noise_sd(quantity: str) -> float:
    """Stated measurement noise (log sd) of ``quantity`` (not the hover mean's)."""
    for prefix, sd in NOISE_LOG_SD.items():
        if quantity.startswith(prefix):
            return sd
    raise DesignError(f"no measurement-noise model for {quantity}")


def group_of(quantity: str) -> str | None:
    """The discrepancy group of ``quantity`` (``None`` for the hover mean)."""
    return next((g for g, prefix in GROUPS.items() if quantity.startswith(prefix)), None)


@dataclass(frozen=True)
class Prior:
    """Truncated-normal prior of one mechanism (from its search parameter)."""

    name: str
    lower: float
    upper: float
    mean: float
    sd: float

    @classmethod
    def of(cls, p) -> Prior:
        """From a search parameter (``name, lower, upper, prior_mean, prior_sd``)."""
        return cls(p.name, float(p.lower), float(p.upper), float(p.prior_mean), float(p.prior_sd))

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` draws (inverse-CDF of the truncated normal)."""
        return truncated_normal_ppf(rng.uniform(size=n), self.lower, self.upper, self.mean,
                                    self.sd)


def _se(a: np.ndarray, b: np.ndarray, length: float) -> np.ndarray:
    """Squared-exponential correlation of the last axis' entries (broadcast)."""
    return np.exp(-0.5 * ((a[..., :, None] - b[..., None, :]) / length) ** 2)


@dataclass(frozen=True)
class Data:
    """The measured rows the posterior conditions on.

    ``alpha`` (n,); ``quantities``: the observed (row, quantity) pairs; ``log_y`` their
    logs; ``noise``: their measurement noise (log sd).
    """

    prototypes: tuple[str, ...]
    alpha: np.ndarray
    obs: tuple[tuple[int, str], ...]
    log_y: np.ndarray
    noise: np.ndarray

    @classmethod
    def from_rows(cls, rows: Sequence, outputs: Sequence[str]) -> Data:
        """From :class:`~spinid.design.calibration.MeasuredRow` objects (their quantities
        among the emulator's ``outputs``)."""
        obs, ly, noise = [], [], []
        for r, row in enumerate(rows):
            for q in outputs:
                v = row.values.get(q)
                if v is None or not v > 0:
                    continue
                if q == MEAN:
                    sd = row.values.get("omega_z_std_radps")
                    sd = sd / v if sd else noise_sd("omega_z_std_radps") / 5
                else:
                    sd = noise_sd(q)
                obs.append((r, q))
                ly.append(math.log(v))
                noise.append(sd)
        return cls(tuple(r.prototype for r in rows), np.array([r.alpha for r in rows]),
                   tuple(obs), np.array(ly), np.array(noise))

    def subset(self, keep: Sequence[int]) -> Data:
        """The data of rows ``keep`` only."""
        idx = {r: k for k, r in enumerate(keep)}
        sel = [i for i, (r, _) in enumerate(self.obs) if r in idx]
        return Data(tuple(self.prototypes[r] for r in keep), self.alpha[list(keep)],
                    tuple((idx[self.obs[i][0]], self.obs[i][1]) for i in sel),
                    self.log_y[sel], self.noise[sel])


class Model:
    """Log posterior of ``phi = (theta, ln s_1..n, sigma_g...)`` (module docstring)."""

    def __init__(self, emulator: Emulator, priors: Sequence[Prior], data: Data,
                 fixed: Mapping[str, float] | None = None,
                 groups: Sequence[str] | None = None) -> None:
        self.emulator, self.data = emulator, data
        mech = [n for n in emulator.names if n not in (ALPHA, YAW_SCALE)]
        by_name = {p.name: p for p in priors}
        missing = [n for n in mech if n not in by_name and n not in (fixed or {})]
        if missing:
            raise DesignError(f"posterior: no prior for mechanism(s) {', '.join(missing)}")
        self.fixed = {n: float(v) for n, v in (fixed or {}).items() if n in mech}
        self.priors = tuple(by_name[n] for n in mech if n not in self.fixed)
        self.n_rows = len(data.alpha)
        lo, hi = emulator.inputs[0].lower, emulator.inputs[0].upper
        if np.any(data.alpha < lo - 1e-9) or np.any(data.alpha > hi + 1e-9):
            raise DesignError(f"posterior: a prototype's alpha is outside the emulator's "
                              f"design range [{lo:g}, {hi:g}]")
        self.groups = tuple(groups) if groups is not None else tuple(
            g for g in GROUPS if any(group_of(q) == g for _, q in data.obs))
        self._obs = {g: [i for i, (_, q) in enumerate(data.obs) if group_of(q) == g]
                     for g in self.groups}
        k = YAW_PRIOR_SD ** 2 * _se(data.alpha, data.alpha, YAW_LENGTH_ALPHA)
        self._yaw_chol = np.linalg.cholesky(k + 1e-8 * np.eye(self.n_rows))

    # -- parameter vector layout
    @property
    def names(self) -> tuple[str, ...]:
        """Names of the sampled parameters, in order."""
        return (*(p.name for p in self.priors),
                *(f"log_yaw_scale_{p}" for p in self.data.prototypes),
                *(f"discrepancy_{g}" for g in self.groups))

    @property
    def ndim(self) -> int:
        """Number of sampled parameters."""
        return len(self.names)

    def split(self, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(theta (w, m), ln s (w, n), sigma (w, G))`` of parameter rows ``phi``."""
        m = len(self.priors)
        return phi[:, :m], phi[:, m:m + self.n_rows], phi[:, m + self.n_rows:]

    def inputs(self, theta: np.ndarray, alpha: np.ndarray, log_s: np.ndarray) -> np.ndarray:
        """Emulator input rows for ``w`` samples at ``a`` alphas: ``(w * a, d)``."""
        w, a = log_s.shape
        cols = {ALPHA: np.broadcast_to(alpha, (w, a)), YAW_SCALE: np.exp(log_s)}
        for k, p in enumerate(self.priors):
            cols[p.name] = np.broadcast_to(theta[:, k:k + 1], (w, a))
        for n, v in self.fixed.items():
            cols[n] = np.full((w, a), v)
        return np.column_stack([np.asarray(cols[n]).reshape(-1) for n in self.emulator.names])

    # -- densities
    def log_prior(self, phi: np.ndarray) -> np.ndarray:
        """Log prior of each row of ``phi`` (``-inf`` outside the support)."""
        theta, log_s, sigma = self.split(phi)
        out = np.zeros(len(phi))
        for k, p in enumerate(self.priors):
            v = theta[:, k]
            out += -0.5 * ((v - p.mean) / p.sd) ** 2
            out[(v < p.lower) | (v > p.upper)] = -np.inf
        z = np.linalg.solve(self._yaw_chol, log_s.T)
        out += -0.5 * (z * z).sum(0)
        lo, hi = np.log(YAW_SCALE_BOUNDS)
        out[np.any((log_s < lo) | (log_s > hi), axis=1)] = -np.inf
        out += -0.5 * ((sigma / DISCREPANCY_SCALE) ** 2).sum(1)
        out[np.any((sigma <= 0) | (sigma > DISCREPANCY_MAX), axis=1)] = -np.inf
        return out

    def emulate_rows(self, phi: np.ndarray) -> tuple[dict, dict]:
        """Emulator latent mean and sd of every output at every row: ``{q: (w, n)}``."""
        theta, log_s, _ = self.split(phi)
        mean, sd = self.emulator.predict(self.inputs(theta, self.data.alpha, log_s))
        w = len(phi)
        return ({q: v.reshape(w, -1) for q, v in mean.items()},
                {q: v.reshape(w, -1) for q, v in sd.items()})

    def group_system(self, phi: np.ndarray, mean: dict, sd: dict, g: str
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Group ``g``'s residuals ``(w, K)``, covariance ``(w, K, K)``, observed rows ``(K,)``
        and row spins ``(w, n)`` (log emulated hover rate)."""
        _, _, sigma = self.split(phi)
        sig = sigma[:, self.groups.index(g)]
        idx = self._obs[g]
        rows = np.array([self.data.obs[i][0] for i in idx])
        qs = [self.data.obs[i][1] for i in idx]
        pred = np.column_stack([mean[q][:, r] for r, q in zip(rows, qs, strict=True)])
        esd = np.column_stack([sd[q][:, r] for r, q in zip(rows, qs, strict=True)])
        resid = self.data.log_y[idx] - pred
        spin = mean[MEAN]
        lw = spin[:, rows]
        cov = sig[:, None, None] ** 2 * _se(lw, lw, SPIN_LENGTH)
        diag = esd ** 2 + self.data.noise[idx] ** 2 + JITTER
        cov = cov + diag[:, :, None] * np.eye(len(idx))
        return resid, cov, rows, spin

    def log_likelihood(self, phi: np.ndarray) -> np.ndarray:
        """Log likelihood of each row of ``phi`` (discrepancy integrated out)."""
        mean, sd = self.emulate_rows(phi)
        out = np.zeros(len(phi))
        for g in self.groups:
            resid, cov, _, _ = self.group_system(phi, mean, sd, g)
            chol = np.linalg.cholesky(cov)
            z = np.linalg.solve(chol, resid[:, :, None])[:, :, 0]
            out += -0.5 * (z * z).sum(1) - np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(1) \
                - 0.5 * resid.shape[1] * math.log(2 * math.pi)
        idx = [i for i, (_, q) in enumerate(self.data.obs) if q == MEAN]
        if idx:
            rows = [self.data.obs[i][0] for i in idx]
            var = sd[MEAN][:, rows] ** 2 + self.data.noise[idx] ** 2
            r = self.data.log_y[idx] - mean[MEAN][:, rows]
            out += (-0.5 * r * r / var - 0.5 * np.log(2 * math.pi * var)).sum(1)
        return out

    def __call__(self, phi: np.ndarray) -> np.ndarray:
        """Log posterior (emcee's vectorised callable)."""
        phi = np.atleast_2d(phi)
        lp = self.log_prior(phi)
        ok = np.isfinite(lp)
        if ok.any():
            lp[ok] += self.log_likelihood(phi[ok])
        return lp

    def draw_prior(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` parameter rows from the prior."""
        theta = [p.draw(rng, n) for p in self.priors]
        log_s = (self._yaw_chol @ rng.standard_normal((self.n_rows, n))).T
        log_s = np.clip(log_s, *(np.log(YAW_SCALE_BOUNDS) * 0.999))
        sigma = np.abs(rng.standard_normal((n, len(self.groups)))) * DISCREPANCY_SCALE
        return np.column_stack([*theta, log_s, np.clip(sigma, 1e-3, DISCREPANCY_MAX)])


@dataclass(frozen=True)
class Posterior:
    """Samples of a :class:`Model`'s posterior and how they were drawn."""

    model: Model = field(repr=False)
    samples: np.ndarray
    log_prob: np.ndarray
    acceptance: float
    n_walkers: int
    n_steps: int
    seed: int

    @property
    def map(self) -> np.ndarray:
        """The sample of highest posterior density."""
        return self.samples[int(np.argmax(self.log_prob))]

    def summary(self) -> dict[str, dict]:
        """``{parameter: {mean, median, ci90: [lo, hi]}}`` (yaw scales as ``s``, not ln s)."""
        out = {}
        lo, hi = 50 * (1 - LEVEL), 50 * (1 + LEVEL)
        for k, name in enumerate(self.model.names):
            v = self.samples[:, k]
            if name.startswith("log_yaw_scale_"):
                v, name = np.exp(v), name.replace("log_yaw_scale_", "yaw_damping_scale_")
            out[name] = {"mean": float(v.mean()), "median": float(np.median(v)),
                         "ci90": [float(np.percentile(v, lo)), float(np.percentile(v, hi))]}
        return out

    def thinned(self, n: int) -> np.ndarray:
        """``n`` samples evenly spread over the chain (all when fewer)."""
        if len(self.samples) <= n:
            return self.samples
        return self.samples[np.linspace(0, len(self.samples) - 1, n).round().astype(int)]

    def table(self):
        """Every kept sample and its log posterior density (a DataFrame)."""
        import pandas as pd

        df = pd.DataFrame(self.samples, columns=list(self.model.names))
        df["log_posterior"] = self.log_prob
        return df

    def to_dict(self, n: int = 400) -> dict:
        """Plain data for the profile TOML: names, ``n`` samples, sampler settings."""
        return {"parameters": list(self.model.names),
                "prototypes": list(self.model.data.prototypes),
                "alpha": self.model.data.alpha.tolist(),
                "samples": self.thinned(n).tolist(), "acceptance": self.acceptance,
                "walkers": self.n_walkers, "steps": self.n_steps, "seed": self.seed,
                "fixed": dict(self.model.fixed), "summary": self.summary()}


def sample(model: Model, seed: int = 0, n_walkers: int | None = None, n_steps: int = 2000,
           burn: float = 0.5) -> Posterior:
    """emcee ensemble sampling of ``model`` (walkers started at the best of 2000 prior draws,
    the first ``burn`` share of every chain discarded)."""
    import emcee

    rng = np.random.default_rng(seed)
    n_walkers = n_walkers or max(32, 2 * model.ndim + 2)
    pool = model.draw_prior(rng, 2000)
    lp = model(pool)
    start = pool[np.argsort(-lp)[:n_walkers]]
    if not np.all(np.isfinite(lp[np.argsort(-lp)[:n_walkers]])):
        raise DesignError("posterior: no prior draw has a finite likelihood")
    from threadpoolctl import threadpool_limits

    sampler = emcee.EnsembleSampler(n_walkers, model.ndim, model, vectorize=True)
    sampler.random_state = np.random.RandomState(seed).get_state()
    with threadpool_limits(1):            # small batched matrices: threads only contend
        sampler.run_mcmc(start, n_steps, progress=False)
    discard = int(burn * n_steps)
    chain = sampler.get_chain(discard=discard, flat=True)
    logp = sampler.get_log_prob(discard=discard, flat=True)
    return Posterior(model, chain, logp, float(np.mean(sampler.acceptance_fraction)),
                     n_walkers, n_steps, seed)


def predict(model: Model, phi: np.ndarray, alphas: Sequence[float], rng: np.random.Generator,
            measured: bool = False) -> dict[str, np.ndarray]:
    """Joint posterior-predictive draws at ``alphas``: ``{q: (w, a)}`` of the quantities
    (not logs; ``T_s_s`` added), one draw per parameter row of ``phi``.

    ``measured`` adds each quantity's measurement noise (a flight's value); without it the
    draws are of the vehicle's true expected value (module docstring).
    """
    alphas = np.asarray(alphas, dtype=float)
    lo, hi = model.emulator.inputs[0].lower, model.emulator.inputs[0].upper
    if np.any(alphas < lo - 1e-9) or np.any(alphas > hi + 1e-9):
        raise DesignError(f"alpha outside the emulator's design range [{lo:g}, {hi:g}]")
    w, a = len(phi), len(alphas)
    theta, log_s_rows, _ = model.split(phi)
    m_log_s, cov_log_s = interpolate_log_scale(alphas, model.data.alpha, log_s_rows)
    chol = np.linalg.cholesky(cov_log_s + 1e-10 * np.eye(a))
    log_s = m_log_s + rng.standard_normal((w, a)) @ chol.T
    log_s = np.clip(log_s, *np.log(YAW_SCALE_BOUNDS))
    mean, sd = model.emulator.predict(model.inputs(theta, alphas, log_s))
    latent = {q: (mean[q] + sd[q] * rng.standard_normal(mean[q].shape)).reshape(w, a)
              for q in mean}
    spin_new = mean[MEAN].reshape(w, a)
    row_mean, row_sd = model.emulate_rows(phi)
    _, _, sigma = model.split(phi)
    for g in model.groups:
        resid, cov, rows, spin = model.group_system(phi, row_mean, row_sd, g)
        sig = sigma[:, model.groups.index(g)]
        c = sig[:, None, None] ** 2 * _se(spin_new, spin[:, rows], SPIN_LENGTH)   # (w, a, K)
        knew = sig[:, None, None] ** 2 * _se(spin_new, spin_new, SPIN_LENGTH)      # (w, a, a)
        chol_k = np.linalg.cholesky(cov)
        v = np.linalg.solve(chol_k, np.swapaxes(c, 1, 2))                           # (w, K, a)
        z = np.linalg.solve(chol_k, resid[:, :, None])                              # (w, K, 1)
        cmean = (np.swapaxes(v, 1, 2) @ z)[:, :, 0]
        ccov = knew - np.swapaxes(v, 1, 2) @ v + 1e-9 * np.eye(a)
        ccov = 0.5 * (ccov + np.swapaxes(ccov, 1, 2))
        vals, vecs = np.linalg.eigh(ccov)
        root = vecs * np.sqrt(np.clip(vals, 0.0, None))[:, None, :]
        _add_to_group(latent, g, cmean + (root @ rng.standard_normal((w, a, 1)))[:, :, 0])
    if measured:
        _add_noise(latent, rng)
    out = {q: np.exp(v) for q, v in latent.items()}
    out["T_s_s"] = 2 * math.pi / out[MEAN]
    return out


def explained_shares(model: Model, phi: np.ndarray, defaults: Mapping[str, float]) -> list[dict]:
    """What share of each measured quantity each mechanism explains (issue 21.3), at one
    parameter row ``phi`` (the point estimate).

    For every observed (prototype ``r``, quantity ``q``) the measured departure from the
    simulator without mechanisms, ``T = ln y_rq - ln eta_q(alpha_r, s_r, theta_0)``
    (``theta_0``: every mechanism at its :attr:`~spinid.sim.mechanisms.Mechanism.default`,
    the prototype's own yaw scale kept), is split into

    * ``c_k = ln eta_q(theta) - ln eta_q(theta with mechanism k at its default)``: mechanism
      ``k``'s one-at-a-time effect at ``theta``;
    * ``interaction``: the mechanisms' joint effect ``ln eta_q(theta) - ln eta_q(theta_0)``
      less the sum of the ``c_k``;
    * ``discrepancy``: the conditional mean of ``delta_g(q)`` given the residuals (the model
      discrepancy's share, module docstring; none for the hover mean rate);
    * ``residual``: what is left, ``T`` less all of the above (measurement noise and the
      emulator's error).

    Returns one dict per observation: ``prototype``, ``quantity``, ``total_log`` (``T``) and
    ``shares`` ``{part: part / T}`` (``NaN`` where ``|T| < 1e-9``).
    """
    phi = np.atleast_2d(np.asarray(phi, dtype=float))[:1]
    theta, log_s, sigma = model.split(phi)
    names = [p.name for p in model.priors]
    variants = [theta]
    for k, n in enumerate(names):
        v = theta.copy()
        v[0, k] = defaults[n]
        variants.append(v)
    variants.append(np.array([[defaults[n] for n in names]]))
    stacked = np.vstack(variants)
    rows = np.broadcast_to(log_s, (len(stacked), log_s.shape[1]))
    mean, sd = model.emulator.predict(model.inputs(stacked, model.data.alpha, rows))
    mean = {q: v.reshape(len(stacked), -1) for q, v in mean.items()}
    point_mean, point_sd = model.emulate_rows(phi)
    delta = np.zeros(len(model.data.obs))
    for g in model.groups:
        resid, cov, obs_rows, spin = model.group_system(phi, point_mean, point_sd, g)
        sig = sigma[0, model.groups.index(g)]
        k_obs = sig ** 2 * _se(spin[0, obs_rows], spin[0, obs_rows], SPIN_LENGTH)
        delta[model._obs[g]] = k_obs @ np.linalg.solve(cov[0], resid[0])
    out = []
    for i, (r, q) in enumerate(model.data.obs):
        at_point, base = mean[q][0, r], mean[q][-1, r]
        effects = {n: at_point - mean[q][1 + k, r] for k, n in enumerate(names)}
        total = float(model.data.log_y[i] - base)
        parts = {**effects, "interaction": at_point - base - sum(effects.values()),
                 "discrepancy": delta[i]}
        parts["residual"] = total - sum(parts.values())
        share = {n: float(v / total) if abs(total) >= 1e-9 else math.nan
                 for n, v in parts.items()}
        out.append({"prototype": model.data.prototypes[r], "quantity": q,
                    "total_log": total, "shares": share})
    return out


def _add_to_group(logs: dict, g: str, delta: np.ndarray) -> None:
    """Add one discrepancy draw to every (log) quantity of group ``g``, in place."""
    for q in logs:
        if group_of(q) == g:
            logs[q] = logs[q] + delta


def _add_noise(logs: dict, rng: np.random.Generator) -> None:
    """Add each quantity's measurement noise to its logs, in place (the hover mean's is the
    draw's own ``sigma / Omega``)."""
    rel = np.exp(logs["omega_z_std_radps"] - logs[MEAN])
    for q in logs:
        logs[q] = logs[q] + (rel if q == MEAN else noise_sd(q)) * rng.standard_normal(
            logs[q].shape)


def interval(draws: np.ndarray) -> tuple[float, float, float]:
    """``(median, lo, hi)`` of the central :data:`~spinid.design.emulator.LEVEL` interval."""
    lo, hi = 50 * (1 - LEVEL), 50 * (1 + LEVEL)
    return (float(np.median(draws)), float(np.percentile(draws, lo)),
            float(np.percentile(draws, hi)))


@dataclass(frozen=True)
class _Row:
    prototype: str
    alpha: float
    values: dict


def model_from_profile(profile) -> tuple[Model, np.ndarray]:
    """The model and the posterior samples a calibrated profile carries (its ``[posterior]``
    and ``[emulator]`` tables, the priors and targets of its provenance)."""
    rec = profile.posterior
    if not rec:
        raise DesignError(f"uncertainty profile {profile.name!r} has no posterior (calibrate "
                          "it with spinid calibrate-uncertainty)")
    post, prov = rec["samples"], profile.provenance
    try:
        emulator = Emulator.from_dict(rec["emulator"])
        priors = [Prior(k, float(v["bounds"][0]), float(v["bounds"][1]),
                        float(v["prior_mean"]), float(v["prior_sd"]))
                  for k, v in prov["search"].items()]
        rows = [_Row(p, float(a), dict(prov["targets"][p]))
                for p, a in zip(post["prototypes"], post["alpha"], strict=True)]
        model = Model(emulator, priors, Data.from_rows(rows, list(emulator.gps)),
                      post.get("fixed", {}))
        samples = np.asarray(post["samples"], dtype=float)
    except (KeyError, TypeError, ValueError) as exc:
        raise DesignError(f"uncertainty profile {profile.name!r}: malformed posterior record "
                          f"({exc})") from None
    if samples.ndim != 2 or samples.shape[1] != model.ndim \
            or list(post["parameters"]) != list(model.names):
        raise DesignError(f"uncertainty profile {profile.name!r}: posterior samples do not "
                          "match its parameters")
    return model, samples


def simulate_rows(model: Model, phi: np.ndarray, rng: np.random.Generator,
                  noise: bool = True, emulator_error: bool = True) -> list[_Row]:
    """Measured rows of the model's prototypes as the statistical model says they come
    about from the parameters ``phi`` (one row): the simulator as one draw of the emulator
    (its latent mean plus its own error, which is what the emulator says it does not know),
    one draw of the discrepancy functions at the rows' spins, and (``noise``) the measurement
    noise; the hover mean's noise is its own ``sigma / Omega``. ``emulator_error=False``
    takes the emulator's mean as the simulator. For simulate-and-recover studies."""
    theta, log_s, sigma = model.split(np.atleast_2d(phi))
    mean, sd = model.emulator.predict(model.inputs(theta, model.data.alpha, log_s))
    logs = {q: v + (sd[q] * rng.standard_normal(v.shape) if emulator_error else 0.0)
            for q, v in mean.items()}
    spin = mean[MEAN]
    for k, g in enumerate(model.groups):
        cov = sigma[0, k] ** 2 * _se(spin, spin, SPIN_LENGTH) + 1e-10 * np.eye(len(spin))
        _add_to_group(logs, g, np.linalg.cholesky(cov) @ rng.standard_normal(len(spin)))
    if noise:
        _add_noise(logs, rng)
    return [_Row(p, float(a), {q: float(np.exp(v[r])) for q, v in logs.items()})
            for r, (p, a) in enumerate(zip(model.data.prototypes, model.data.alpha,
                                           strict=True))]


def coverage_study(emulator: Emulator, priors: Sequence[Prior], alphas: Sequence[float],
                   n_truths: int = 24, quantity: str = "e_rmse_5_m", seed: int = 0,
                   n_steps: int = 600, fixed: Mapping[str, float] | None = None) -> dict:
    """Simulate-and-recover coverage of the leave-one-out predictive interval.

    For each of ``n_truths`` truths drawn from the prior (mechanisms, yaw scales and
    discrepancy amplitudes), prototypes at ``alphas`` are "flown" (:func:`simulate_rows`),
    one of them (in turn) is left out, the posterior of the others is sampled and the 90 %
    predictive interval of the left-out prototype's measured ``quantity`` is checked against
    its simulated measurement. Returns the coverage, the median interval width (hi / lo) and
    each case.
    """
    names = tuple(f"P{k}" for k in range(len(alphas)))
    shell = [_Row(n, float(a), {}) for n, a in zip(names, alphas, strict=True)]
    outputs = list(emulator.gps)
    full = Model(emulator, priors, Data.from_rows(shell, outputs), fixed, groups=tuple(GROUPS))
    rng = np.random.default_rng(seed)
    cases = []
    for t in range(n_truths):
        truth = full.draw_prior(rng, 1)[0]
        rows = simulate_rows(full, truth, rng)
        h = t % len(alphas)
        keep = [r for k, r in enumerate(rows) if k != h]
        model = Model(emulator, priors, Data.from_rows(keep, outputs), fixed)
        post = sample(model, seed + t, n_steps=n_steps)
        draws = predict(model, post.thinned(300), [alphas[h]], rng, measured=True)[quantity]
        med, lo, hi = interval(draws[:, 0])
        y = rows[h].values[quantity]
        cases.append({"truth": t, "held_out": h, "measured": y, "median": med, "lo": lo,
                      "hi": hi, "inside": bool(lo <= y <= hi)})
    inside = [c["inside"] for c in cases]
    return {"coverage": float(np.mean(inside)), "n": len(cases),
            "median_width_ratio": float(np.median([c["hi"] / c["lo"] for c in cases])),
            "cases": cases}
