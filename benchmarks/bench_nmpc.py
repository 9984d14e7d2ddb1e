"""NMPC step time on a 30 s lemniscate at 100 Hz, with baselines measured in the same run.

    .venv/bin/python benchmarks/bench_nmpc.py [--seconds 30] [--baseline-seconds 5]

The vehicle is prototype II (identified drag; roll/pitch rows of the residual) with a yaw
damping ``B_omega[z, z]`` that puts the hover spin at 8 rad/s; the plant is the same model
integrated at 10 ms with four RK4 sub-steps per control period, evaluated by casadi. Printed:

* the compiled NMPC's step time (median / p95 / max) and its parts (compiled QP build,
  daqp solve);
* baseline A: the same NMPC with its QP builder evaluated in casadi's virtual machine
  (un-compiled), closed loop over the first ``--baseline-seconds``;
* baseline B: the condensed QPs recorded from the run, solved by casadi's ``qpsol`` with
  osqp and qpOASES instead of daqp.
"""

from __future__ import annotations

import argparse
import time

import casadi as ca
import daqp
import numpy as np

from spinid.model.airframe import AeroCoefficients, load_airframe
from spinid.model.allocation import allocation_matrix, hover_thrusts
from spinid.sim import nmpc_codegen as cg
from spinid.sim.nmpc import NMPC, NMPCConfig

CONTROL_DT = 0.01
SPIN_RADPS = 8.0


def bench_airframe():
    """Prototype II, drag + roll/pitch residual rows, yaw damping for an 8 rad/s hover spin."""
    af = load_airframe("II")
    bias, vel, rate = af.aero.residual_or_zero()
    keep = np.diag([1.0, 1.0, 0.0])
    rate = keep @ rate
    rate[2, 2] = (allocation_matrix(af)[3] @ hover_thrusts(af)) / SPIN_RADPS
    return af.with_aero(AeroCoefficients(drag_over_mass=af.aero.drag_over_mass,
                                         residual_bias=keep @ bias,
                                         residual_velocity=keep @ vel, residual_rate=rate))


def lemniscate(t, speed=3.0):
    """Figure-eight with a 10 m x 6 m footprint, height 0.8-1.2 m, mean speed ``speed``."""
    s = np.linspace(0, 2 * np.pi, 4001)
    length = np.sum(np.hypot(np.diff(5 * np.sin(s)), np.diff(3 * np.sin(2 * s))))
    w = 2 * np.pi * speed / length
    th = w * t
    p = np.c_[5 * np.sin(th), 3 * np.sin(2 * th), 1 + 0.2 * np.sin(th)]
    v = np.c_[5 * w * np.cos(th), 6 * w * np.cos(2 * th), 0.2 * w * np.cos(th)]
    a = np.c_[-5 * w**2 * np.sin(th), -12 * w**2 * np.sin(2 * th),
              -0.2 * w**2 * np.sin(th)]
    return p, v, a


def plant_function(af):
    """``x(t + 10 ms) = plant(x, u)``: the model with 4 RK4 sub-steps, in casadi's VM."""
    cfg = NMPCConfig()
    par = cg.pack_parameters(af, CONTROL_DT, cfg.stage_weights(3), cfg.stage_weights(3),
                             np.full(3, cfg.r_u))
    x, u = ca.SX.sym("x", 16), ca.SX.sym("u", 3)
    nxt = cg.interval_map(x, u, cg.unpack_parameters(ca.DM(par), 3), 4)
    return ca.Function("plant", [x, u], [nxt])


def fly(ctrl, plant, x0, seconds, record=None):
    nodes = np.arange(ctrl.config.horizon + 1) * ctrl.config.dt_s
    x, err = x0.copy(), []
    for k in range(int(round(seconds / CONTROL_DT))):
        p, v, a = lemniscate(k * CONTROL_DT + nodes)
        u = ctrl.step(x, p, v, a)
        if record is not None:
            record.append((ctrl._hess.copy(), ctrl._grad.copy(), ctrl._lower.copy(),
                           ctrl._upper.copy()))
        err.append(np.linalg.norm(x[:3] - p[0]))
        x = np.array(plant(x, u)).ravel()
    return np.array(err)


def stats(ms):
    return f"median {np.median(ms):6.3f}  p95 {np.percentile(ms, 95):6.3f}  max {ms.max():6.3f} ms"


def time_calls(fn, n):
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t0) * 1e3)
    return np.array(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--baseline-seconds", type=float, default=5.0)
    args = ap.parse_args()
    af = bench_airframe()
    plant = plant_function(af)
    p0, _, _ = lemniscate(np.zeros(1))
    x0 = np.r_[p0[0], 1, 0, 0, 0, 0, 0, 0, 0, 0, SPIN_RADPS, hover_thrusts(af)]

    t_build = time.perf_counter()
    ctrl = NMPC(af)
    print(f"NMPC construction (build graph, load/compile library): "
          f"{time.perf_counter() - t_build:.2f} s")
    qps = []
    err = fly(ctrl, plant, x0, args.seconds, record=qps)
    steps = ctrl.timing_ms[1:]
    settled = err[int(2.0 / CONTROL_DT):]
    print(f"closed loop {args.seconds:.0f} s lemniscate @ 3 m/s, {len(steps) + 1} steps, "
          f"position RMSE after 2 s {np.sqrt(np.mean(settled ** 2)):.3f} m, "
          f"QP failures {ctrl.qp_failures}")
    print(f"  compiled NMPC step            {stats(steps)}")
    build = time_calls(ctrl._qp, 2000)
    print(f"    compiled QP build (replay)  {stats(build)}")
    daqp_ms = []
    for hess, grad, lo, up in qps:
        t0 = time.perf_counter()
        daqp.solve(hess, grad, np.zeros((0, grad.size)), up, lo)
        daqp_ms.append((time.perf_counter() - t0) * 1e3)
    daqp_ms = np.array(daqp_ms)
    print(f"    daqp solve (replay)         {stats(daqp_ms)}")

    base = NMPC(af, compiled=False)
    fly(base, plant, x0, args.baseline_seconds)
    base_steps = base.timing_ms[1:]
    ratio = np.median(base_steps) / np.median(steps)
    print(f"  baseline A: un-compiled casadi QP build + daqp, first {args.baseline_seconds:.0f} s")
    print(f"                                {stats(base_steps)}   -> compiled is {ratio:.1f}x "
          "faster (median)")

    n = qps[0][1].size
    sparsity = ca.Sparsity.dense(n, n)
    for plugin, opts in (("osqp", {"osqp": {"verbose": False, "eps_abs": 1e-6,
                                             "eps_rel": 1e-6}}),
                         ("qpoases", {"printLevel": "none"})):
        solver = ca.conic("qp", plugin, {"h": sparsity, "a": ca.Sparsity(0, n)},
                          {**opts, "error_on_fail": False})
        sample = qps[::5]
        ms = []
        for hess, grad, lo, up in sample:
            t0 = time.perf_counter()
            solver(h=hess, g=grad, lbx=lo, ubx=up)
            ms.append((time.perf_counter() - t0) * 1e3)
        ms = np.array(ms)
        print(f"  baseline B: casadi qpsol {plugin:8s} {stats(ms)}   -> daqp is "
              f"{np.median(ms) / np.median(daqp_ms[::5]):.1f}x faster (median)")


if __name__ == "__main__":
    main()
