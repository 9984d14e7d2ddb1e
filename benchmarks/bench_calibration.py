"""Benchmark of ``spinid calibrate-uncertainty --prototype I,II,III --leave-one-out``,
whole-process as a user runs it, against one 30 s ``spinid simulate`` lemniscate measured in
the same run (issue 22's targets: <= 120x cold, <= 20x with a warm emulator cache).

``python benchmarks/bench_calibration.py [--jobs 2] [--design-points 96 --design-test 24]``

The cache directory is a fresh temporary one holding a copy of the compiled simulator
libraries of the user's cache but no emulator entry: the first calibration builds the design
of experiments (cold), the second finds it (warm). ``--warm-only`` copies the user's
emulator entries too and times the warm run alone (no design is flown when the user's cache
holds it). Nothing in the user's cache is changed.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def timed(cmd: list[str], env: dict) -> float:
    """Wall time [s] of one whole process (its output discarded; a failure aborts)."""
    t0 = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    parser.add_argument("--design-points", type=int, default=96)
    parser.add_argument("--design-test", type=int, default=24)
    parser.add_argument("--warm-only", action="store_true", help="copy the user's emulator "
                        "cache too and time only the warm run")
    args = parser.parse_args()
    from spinid.sim.compile_cache import cache_dir

    spinid = str(Path(sys.executable).with_name("spinid"))
    with tempfile.TemporaryDirectory(prefix="spinid-bench-") as tmp:
        cache = Path(tmp) / "cache"
        user = cache_dir()
        skip = ("*.lock",) if args.warm_only else ("emulator", "*.lock")
        if user.is_dir():
            shutil.copytree(user, cache, ignore=shutil.ignore_patterns(*skip))
        else:
            cache.mkdir()
        env = {**os.environ, "SPINID_CACHE_DIR": str(cache)}
        sim = [spinid, "simulate", "--airframe", "II", "--trajectory", "lemniscate",
               "--speed", "3", "--duration", "30", "-o", str(Path(tmp) / "lem.mcap")]
        timed(sim, env)                                     # warm-up: libraries loaded
        base = timed(sim, env)
        print(f"baseline: spinid simulate lemniscate 30 s: {base:.2f} s")
        cal = [spinid, "calibrate-uncertainty", "--prototype", "I,II,III", "--leave-one-out",
               "--jobs", str(args.jobs), "--no-progress", "--design-points",
               str(args.design_points), "--design-test", str(args.design_test),
               "-o", str(Path(tmp) / "profile.toml")]
        if not args.warm_only:
            cold = timed(cal, env)
            print(f"calibrate-uncertainty --leave-one-out, cold emulator cache: {cold:.1f} s "
                  f"= {cold / base:.0f} x the baseline (target <= 120 x)")
        warm = timed(cal, env)
        print(f"calibrate-uncertainty --leave-one-out, warm emulator cache: {warm:.1f} s "
              f"= {warm / base:.1f} x the baseline (target <= 20 x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
