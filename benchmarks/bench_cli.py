"""Whole-process times of the command line, against ``python -c pass`` measured in the same run.

    .venv/bin/python benchmarks/bench_cli.py [--repeat 5] [--only help,show,simulate,fit]

Each case runs ``--repeat`` times as a fresh process (the installed ``spinid`` script beside
this interpreter); printed: median wall time, peak RSS, ratio to the baseline and the target:

* ``help``: ``spinid --help`` <= 0.3 s;
* ``show``: ``spinid airframe show II`` <= 0.5 s;
* ``simulate``: ``spinid simulate`` of a 30 s lemniscate written as mcap <= 2.0 s (one warm-up
  run first, so the compiled NMPC / inner-loop libraries are cached);
* ``fit``: ``spinid fit logs`` of the bundled prototype-II fit set <= 1.5 x ``spinid ingest``
  of the same logs (both measured here).

The baseline ``python -c pass`` is the floor of any Python process on this machine: on a
loaded machine every figure grows with it, so read the ratios too.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
SPINID = str(BIN / "spinid")
FIT_LOGS = sorted(str(p) for p in (ROOT / "datasets" / "fit" / "II").glob("*.mcap"))


def run(argv: list[str]) -> tuple[float, float]:
    """Wall time [s] and peak RSS [MB] of one process."""
    start = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode()
    proc.stderr.close()
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed ({proc.returncode}): {err.strip()}")
    return wall, usage.ru_maxrss / 1024.0


def median_of(argv: list[str], repeat: int) -> tuple[float, float]:
    runs = [run(argv) for _ in range(repeat)]
    return statistics.median(w for w, _ in runs), max(m for _, m in runs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--only", default="help,show,simulate,fit")
    args = ap.parse_args()
    cases = set(args.only.split(","))
    tmp = Path(tempfile.mkdtemp(prefix="spinid-bench-cli-"))
    base, base_mb = median_of([sys.executable, "-c", "pass"], args.repeat)
    print(f"load average {os.getloadavg()[0]:.1f}; baseline `python -c pass` {base:.3f} s "
          f"({base_mb:.0f} MB)")
    print(f"{'case':<40} {'median s':>9} {'peak MB':>8} {'x base':>7}  target")

    def report(name: str, argv: list[str], target: str, repeat: int = args.repeat) -> float:
        wall, mb = median_of(argv, repeat)
        print(f"{name:<40} {wall:9.3f} {mb:8.0f} {wall / base:7.1f}  {target}", flush=True)
        return wall

    if "help" in cases:
        report("spinid --help", [SPINID, "--help"], "<= 0.3 s")
    if "show" in cases:
        report("spinid airframe show II", [SPINID, "airframe", "show", "II"], "<= 0.5 s")
    if "simulate" in cases:
        sim = [SPINID, "simulate", "--airframe", "II", "--trajectory", "lemniscate",
               "--speed", "3", "--duration", "30", "--seed", "1", "-o", str(tmp / "run.mcap")]
        run(sim)                                        # warm-up: compile caches
        report("spinid simulate 30 s lemniscate -o mcap", sim, "<= 2.0 s",
               max(1, args.repeat // 2))
    if "fit" in cases:
        ingest = report(f"spinid ingest ({len(FIT_LOGS)} fit logs)",
                        [SPINID, "ingest", *FIT_LOGS, "-o", str(tmp / "t.parquet")], "")
        fit = report("spinid fit logs (same logs)",
                     [SPINID, "fit", "logs", *FIT_LOGS, "--airframe", "II",
                      "-o", str(tmp / "p.toml")], "<= 1.5 x ingest")
        print(f"fit logs / ingest = {fit / ingest:.2f} (target <= 1.5)")
    for f in tmp.iterdir():
        f.unlink()
    tmp.rmdir()


if __name__ == "__main__":
    main()
