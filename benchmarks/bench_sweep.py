"""Benchmark of ``spinid sweep-alpha``: wall time and parallel efficiency.

``python benchmarks/bench_sweep.py [--jobs 2] [--skip-range]``

1. warm-up: one short hover (compiles/loads the simulator's generated code, not timed);
2. baseline: the default sweep (alpha 0.50, 0.65, 0.75 x speeds 2-5 m/s + hovers + the gate
   task at the selected alpha) on ONE worker;
3. the same sweep on ``--jobs`` workers -- target <= 60 s on 2 cores; its speed-up over the
   baseline and the parallel efficiency ``T_1 / (jobs T_jobs)`` are printed, and the two
   tables are checked to be identical;
4. a 21-point alpha range (0.40:0.90:0.025) on ``--jobs`` workers -- target <= 5 min.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import pandas as pd

from spinid.design.executor import ExecutorConfig
from spinid.design.grid import parse_alpha_range
from spinid.design.plan import SweepPlan
from spinid.design.runs import run_task
from spinid.design.sweep import run_sweep
from spinid.model.airframe import PROTOTYPES, load_airframe

SPEEDS = (2.0, 3.0, 4.0, 5.0)


def timed_sweep(alphas, jobs: int):
    plan = SweepPlan(load_airframe("II"), tuple(alphas), SPEEDS)
    t0 = time.perf_counter()
    result = run_sweep(plan, executor=ExecutorConfig(jobs=jobs, progress=None))
    return result, time.perf_counter() - t0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    parser.add_argument("--skip-range", action="store_true", help="skip the 21-point range")
    args = parser.parse_args()
    print(f"machine: {os.cpu_count()} CPUs; parallel runs use {args.jobs} workers")

    t0 = time.perf_counter()
    warm = SweepPlan(load_airframe("II"), (0.65,), (2.0,), hover_duration_s=13.0)
    run_task(warm.survey_tasks()[0])
    print(f"warm-up (one 13 s hover, generated code loaded/compiled): "
          f"{time.perf_counter() - t0:.1f} s")

    prototypes = [load_airframe(p).alpha for p in PROTOTYPES]
    base, t1 = timed_sweep(prototypes, 1)
    n_runs = len(base.outcomes)
    print(f"default sweep, 1 worker   : {t1:6.1f} s  ({n_runs} runs, "
          f"{t1 / n_runs:.2f} s/run)  [baseline]")
    par, tn = timed_sweep(prototypes, args.jobs)
    speedup = t1 / tn
    print(f"default sweep, {args.jobs} workers  : {tn:6.1f} s  speed-up {speedup:.2f}x, "
          f"parallel efficiency {speedup / args.jobs:.0%} (busy/available inside the "
          f"executor: {par.efficiency:.0%})  target <= 60 s: "
          f"{'met' if tn <= 60 else 'MISSED'}")
    same = base.table.equals(par.table)
    print(f"tables identical for 1 and {args.jobs} workers: {same}")
    print(f"selected alpha {par.selection.alpha:g}")
    with pd.option_context("display.width", 200, "display.max_columns", 30):
        print(par.table.iloc[:, :14].to_string(index=False, float_format=lambda v: f"{v:.3f}"))

    if not args.skip_range:
        grid = parse_alpha_range("0.40:0.90:0.025")
        rng, tr = timed_sweep(grid, args.jobs)
        print(f"{len(grid)}-point alpha range, {args.jobs} workers: {tr:6.1f} s "
              f"({len(rng.outcomes)} runs, efficiency {rng.efficiency:.0%})  target <= 300 s: "
              f"{'met' if tr <= 300 else 'MISSED'}; selected alpha {rng.selection.alpha:g}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
