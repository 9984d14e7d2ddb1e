"""Rotor-thrust NMPC of the paper (Sec. V-A), solved as a real-time iteration.

Each :meth:`NMPC.step` performs one Gauss-Newton SQP iteration of

    min  sum_{i<N} (z_i^T Q z_i + du_i^T R_u du_i) + z_N^T Q_N z_N
    s.t. x_{i+1} = Phi(x_i, u_i),  u_min <= u_i <= u_max,

with ``z = [p - p_ref, (R e3 x b3_ref)_xy, v - v_ref, omega_xy - omega_xy_ref, f - f_ref]``
(yaw is free), ``du = u - u_ref``, the prediction model of eqs. (5)-(8), (11) with the
nominal airframe, and differential-flatness references (:mod:`spinid.sim.flatness`):

1. warm start: the previous input sequence shifted by the control period, by linear
   interpolation between nodes (at 100 Hz a step is a fifth of a shooting interval);
2. one compiled call (:mod:`spinid.sim.nmpc_codegen`) rolls the model out from the
   measured state, evaluates references and exact Jacobians, and condenses the QP;
3. daqp solves the dense QP in the input corrections with the thrust bounds;
4. the corrected sequence is kept for the next warm start; its first input is returned.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import daqp
import numpy as np

from spinid.errors import SpinidError
from spinid.model import state as S
from spinid.model.airframe import Airframe
from spinid.model.allocation import GRAVITY_MPS2, hover_thrusts
from spinid.sim import nmpc_codegen


@dataclass(frozen=True)
class NMPCConfig:
    """NMPC settings; defaults are the paper's Table I values for prototype II.

    Attributes
    ----------
    horizon : int
        Number of shooting intervals ``N``.
    dt_s : float
        Shooting-interval length ``Delta t`` [s].
    q_p, q_tilt, q_v, q_omega, q_f : float
        Diagonal weights of ``Q`` (position, thrust-axis tilt, velocity, ``omega_xy``,
        rotor thrust); ``Q_N = Q``.
    r_u : float
        Diagonal weight of ``R_u`` on ``u - u_ref``.
    substeps : int
        RK4 sub-steps of the rigid body per interval (the rotor lag, eq. 11, is integrated
        exactly inside each interval, so one sub-step is already stable).
    control_period_s : float
        Time between :meth:`NMPC.step` calls [s]; the warm start is shifted by it.
    """

    horizon: int = 20
    dt_s: float = 0.05
    q_p: float = 1000.0
    q_tilt: float = 10.0
    q_v: float = 1.0
    q_omega: float = 1.0
    q_f: float = 1.0
    r_u: float = 2.0
    substeps: int = 1
    control_period_s: float = 0.01

    def stage_weights(self, n_rotors: int) -> np.ndarray:
        """Diagonal of ``Q`` in the order of ``z``."""
        return np.concatenate([np.full(3, self.q_p), np.full(2, self.q_tilt),
                               np.full(3, self.q_v), np.full(2, self.q_omega),
                               np.full(n_rotors, self.q_f)])


class NMPC:
    """Real-time-iteration NMPC on rotor thrusts (paper Sec. V-A).

    Parameters
    ----------
    airframe : Airframe
        Nominal airframe: mass, inertia, allocation ``M`` (eq. 1), ``tau_m``, thrust bounds,
        and its ``aero`` coefficients (``D/m`` of eq. 5, ``c, A_v, B_omega`` of eq. 8; zero
        where unknown). ``tau_ip`` is modelled when ``k_t`` and ``I_r`` are given.
    config : NMPCConfig
        Horizon, weights and timing.
    compiled : bool
        Use the gcc-compiled QP builder (default); False evaluates it in casadi's virtual
        machine (the fallback and the benchmark baseline).
    """

    def __init__(self, airframe: Airframe, config: NMPCConfig = NMPCConfig(), *,
                 compiled: bool = True):
        if config.horizon < 2 or config.dt_s <= 0 or config.substeps < 1:
            raise SpinidError(f"NMPCConfig: need horizon >= 2, dt_s > 0, substeps >= 1 "
                              f"(got {config.horizon}, {config.dt_s}, {config.substeps})")
        if config.r_u <= 0:
            raise SpinidError(f"NMPCConfig.r_u must be > 0 (got {config.r_u}); it keeps the "
                              "condensed Hessian positive definite")
        self.airframe, self.config = airframe, config
        n, nr = config.horizon, airframe.n_rotors
        weights = config.stage_weights(nr)
        self._params = nmpc_codegen.pack_parameters(airframe, config.dt_s, weights, weights,
                                                     np.full(nr, config.r_u))
        self._qp, self._rollout = nmpc_codegen.evaluators(nr, n, config.substeps,
                                                          compiled=compiled)
        self._x0, self._u_bar, self._p_ref, self._v_ref, self._a_ref, par = self._qp.inputs
        np.copyto(par, self._params)
        self._hess, self._grad, self._x_bar, self._u_ref = self._qp.outputs
        self._u_min = np.full(n * nr, airframe.thrust_min_n)
        self._u_max = np.full(n * nr, airframe.thrust_max_n)
        self._shift = _shift_matrix(n, config.control_period_s / config.dt_s)
        self._lower, self._upper = np.empty(n * nr), np.empty(n * nr)
        self._no_rows = np.zeros((0, n * nr))
        self._u_plan: np.ndarray | None = None
        self._times_ms: list[float] = []
        self.qp_failures = 0

    def step(self, x: np.ndarray, p_ref: np.ndarray, v_ref: np.ndarray,
             a_ref: np.ndarray) -> np.ndarray:
        """One real-time iteration; returns the rotor-thrust command ``u`` [N].

        Parameters
        ----------
        x : (13 + N_rotors,) array
            Current state estimate ``[p (m, W), q (Hamilton w-first, B->W), v (m/s, W),
            omega (rad/s, B), f (N, rotor thrusts)]``; 16 values for the tricopter.
        p_ref, v_ref, a_ref : (N+1, 3) arrays
            Reference position [m], velocity [m/s], acceleration [m/s^2] in W at
            ``t + i Delta t``, ``i = 0..N``.

        Returns
        -------
        (N_rotors,) array
            First thrust command of the optimised sequence, within the airframe bounds.
        """
        start = time.perf_counter()
        for name, value, buf in (("x", x, self._x0), ("p_ref", p_ref, self._p_ref),
                                 ("v_ref", v_ref, self._v_ref), ("a_ref", a_ref, self._a_ref)):
            if np.shape(value) != buf.shape:
                raise SpinidError(f"NMPC.step: {name} has shape {np.shape(value)}, expected "
                                  f"{buf.shape}")
            np.copyto(buf, value)
        if not np.isfinite(self._x0).all():
            raise SpinidError(f"NMPC.step: state estimate x is not finite ({self._x0})")
        self._x0[S.Q] /= np.linalg.norm(self._x0[S.Q])
        if self._u_plan is None:
            lift = np.linalg.norm(self._a_ref[:-1] + [0.0, 0.0, GRAVITY_MPS2], axis=1)
            np.copyto(self._u_bar, np.outer(lift / GRAVITY_MPS2, hover_thrusts(self.airframe)))
        else:
            np.matmul(self._shift, self._u_plan, out=self._u_bar)
        np.clip(self._u_bar, self.airframe.thrust_min_n, self.airframe.thrust_max_n,
                out=self._u_bar)
        self._qp()
        u_flat = self._u_bar.ravel()
        np.subtract(self._u_min, u_flat, out=self._lower)
        np.subtract(self._u_max, u_flat, out=self._upper)
        # a fresh daqp solve of this 60-variable box QP is faster than Model.update + solve
        du, _, flag, _ = daqp.solve(self._hess, self._grad, self._no_rows, self._upper,
                                    self._lower)
        if flag < 0:  # keep the shifted plan rather than apply a failed step
            self.qp_failures += 1
            du = np.zeros_like(u_flat)
        plan = u_flat + du
        np.clip(plan, self._u_min, self._u_max, out=plan)
        self._u_plan = plan.reshape(self._u_bar.shape)
        self._times_ms.append((time.perf_counter() - start) * 1e3)
        return self._u_plan[0].copy()

    @property
    def timing_ms(self) -> np.ndarray:
        """Wall time of every :meth:`step` so far [ms]."""
        return np.asarray(self._times_ms)

    def predicted_states(self) -> np.ndarray:
        """``(N+1, 13 + N_rotors)`` prediction of the last step: the nominal model from the
        measured state under the optimised input sequence."""
        if self._u_plan is None:
            raise SpinidError("NMPC.predicted_states: step() has not been called yet")
        x0, u, par = self._rollout.inputs
        np.copyto(x0, self._x0)
        np.copyto(u, self._u_plan)
        np.copyto(par, self._params)
        self._rollout()
        return self._rollout.outputs[0].copy()


def _shift_matrix(horizon: int, shift_nodes: float) -> np.ndarray:
    """``S`` with ``U_new = S U_old``: piecewise-linear resampling of the node sequence at
    ``i + shift_nodes`` (the last node is held beyond the horizon)."""
    s = np.zeros((horizon, horizon))
    for i in range(horizon):
        pos = min(i + shift_nodes, horizon - 1.0)
        lo = int(np.floor(pos))
        frac = pos - lo
        s[i, lo] += 1.0 - frac
        if frac > 0:
            s[i, lo + 1] += frac
    return s
