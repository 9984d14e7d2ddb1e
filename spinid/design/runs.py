"""One sweep run in a worker: simulate the scenario, measure it, keep only what the table needs.

Hover runs are measured exactly as a real log would be: the spin rate comes from
:func:`spinid.identify.spin.estimate_spin_rate` applied to the simulated canonical flight
table over a ``spin_window_s`` steady-hover window (paper: 12 s), not from the simulator's
own metric (a hover that never settles falls back to the gyro statistics of its last 12 s,
flagged ``steady=False``). Flight runs keep the simulator's closed-loop metrics (e_RMSE,
df_RMS, U95).
The truth airframe is the task's (with the rotor-level terms of a ``--params`` model,
:mod:`spinid.sim.flown`), given the identified prototype-II aerodynamic coefficients
when it has none (:func:`spinid.sim.models.truth_airframe`); the controller's nominal model
is the simulator's documented mismatch of it (:func:`spinid.sim.models.nominal_airframe`).
"""

from __future__ import annotations

import numpy as np

from spinid.config import SPIN_WINDOW_S
from spinid.design.plan import HOVER, RunOutcome, RunTask
from spinid.errors import IdentificationError
from spinid.identify.spin import estimate_spin_rate
from spinid.logs import schema
from spinid.sim.models import truth_airframe
from spinid.sim.runner import ScenarioSpec, run_scenario
from spinid.sim.trajectories import make_trajectory
from spinid.sim.uncertainty import UncertaintyProfile, apply_uncertainty

#: rate of the downsampled traces kept for plots [Hz]
TRACE_RATE_HZ = 25.0


def _every(t: np.ndarray) -> int:
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    return max(1, int(round(1.0 / (TRACE_RATE_HZ * dt))))


def _trace(table, task: RunTask) -> dict[str, np.ndarray]:
    t = table[schema.TIME].to_numpy()
    step = _every(t)
    if task.key.task == HOVER:
        return {"t_s": t[::step], "omega_z_radps": table[schema.ANGULAR_RATE[2]].to_numpy()[::step]}
    pos = table[schema.POSITION].to_numpy()
    ref = table[schema.REFERENCE_POSITION].to_numpy()
    start = make_trajectory(task.key.task, task.key.speed_mps, task.duration_s).metric_start_s
    error = np.linalg.norm(pos - ref, axis=1)
    return {"t_s": t[::step], "pos_m": pos[::step], "ref_pos_m": ref[::step],
            "error_m": error[t >= start][::step]}


def _unsteady_spin(metrics: dict[str, float]) -> dict:
    """Spin figures of a hover that never settles (the estimator finds no steady window, e.g.
    a latency-driven yaw/tilt oscillation): the gyro yaw-rate mean and deviation over the
    simulator's last 12 s (:data:`spinid.config.SPIN_WINDOW_S`), flagged ``steady=False``.
    """
    mean, end = metrics["omega_z_mean_radps"], metrics["duration_s"]
    return {"omega_z_mean_radps": mean, "omega_z_std_radps": metrics["omega_z_std_radps"],
            "T_s_s": 2.0 * np.pi / abs(mean) if mean else float("inf"),
            "window": (max(end - SPIN_WINDOW_S, 0.0), end), "steady": False}


def run_task(task: RunTask, uncertainty: UncertaintyProfile | None = None) -> RunOutcome:
    """Simulate one run of the sweep plan and return its :class:`RunOutcome`.

    ``uncertainty`` (:mod:`spinid.sim.uncertainty`) adds its imperfections to the scenario;
    ``None`` keeps the simulator's defaults.
    """
    spec = ScenarioSpec(airframe=truth_airframe(task.airframe), trajectory=task.key.task,
                        speed_mps=task.key.speed_mps, duration_s=task.duration_s,
                        seed=task.seed, yaw_law=task.yaw_law, truth_rotor_aero=task.rotor_aero)
    result = run_scenario(apply_uncertainty(spec, uncertainty))
    metrics = {k: float(v) for k, v in result.metrics.items()
               if isinstance(v, int | float | np.floating | np.integer)}
    spin = None
    if task.key.task == HOVER:
        try:
            est = estimate_spin_rate(result.table, window_s=task.spin_window_s)
            spin = {"omega_z_mean_radps": float(est.omega_z_mean_radps),
                    "omega_z_std_radps": float(est.omega_z_std_radps), "T_s_s": float(est.T_s_s),
                    "window": tuple(float(x) for x in est.window)}
        except IdentificationError:
            spin = _unsteady_spin(metrics)
    return RunOutcome(task.key, task.seed, metrics, spin, _trace(result.table, task))
