"""One hour of flight through `spinid ingest` and `spinid fit logs`, whole-process.

    .venv/bin/python benchmarks/bench_fit_hour.py [--minutes 60] [--keep DIR]

The hour is made from the bundled prototype-II fit logs (``datasets/fit/II``, hover + four
lemniscates): their messages are repeated back to back, every copy shifted in time (log time
and the CDR header stamp rewritten) with a 1 s gap between copies, so ingest splits the copies
into segments instead of joining unrelated states; written as one zstd-chunked ROS 2 MCAP
(:func:`spinid.sim.mcapbulk.write_mcap`). Then, each as a fresh process:

* baseline: ``python -c pass``;
* ``spinid ingest HOUR.mcap -o table.parquet``;
* ``spinid fit logs HOUR.mcap --airframe II -o params.toml``.

Printed: wall time and peak RSS of each, ``fit / ingest``, and peak RSS of the fit over the
in-memory size of the canonical table (``DataFrame.memory_usage(deep=True)`` of the parquet
the ingest wrote). Targets (issue 16): fit <= 90 s and <= 2.5 x the table's memory.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
FIT_LOGS = sorted((ROOT / "datasets" / "fit" / "II").glob("*.mcap"))
GAP_NS = 1_000_000_000


def read_streams(path: Path) -> dict:
    """topic -> (msgtype, msgdef, log times [ns], (n, size) raw CDR) of one log."""
    import numpy as np
    from rosbags.highlevel import AnyReader

    from spinid.logs.typestore import make_typestore

    out = {}
    with AnyReader([path], default_typestore=make_typestore()) as reader:
        for conn in reader.connections:
            times, rows = [], []
            for _, t, raw in reader.messages(connections=[conn]):
                times.append(t)
                rows.append(np.frombuffer(raw, dtype=np.uint8))
            out[conn.topic] = (conn.msgtype, conn.msgdef.data, np.array(times, np.int64),
                               np.stack(rows))
    return out


def shifted(raw, times, offset_ns: int):
    """``raw`` with the CDR header stamp (bytes 4-12: int32 sec, uint32 nanosec, the first
    field of every message of the simulator profile) moved to ``times + offset_ns``."""
    out = raw.copy()
    ns = times + offset_ns
    out[:, 4:8] = (ns // 1_000_000_000).astype("<i4").view("u1").reshape(-1, 4)
    out[:, 8:12] = (ns % 1_000_000_000).astype("<u4").view("u1").reshape(-1, 4)
    return out


def make_hour(target: Path, seconds: float) -> tuple[int, float]:
    """Write the tiled log; (messages, duration [s])."""
    import numpy as np

    from spinid.sim.mcapbulk import BulkStream, write_mcap

    logs = [read_streams(p) for p in FIT_LOGS]
    spans = [max(s[2][-1] for s in log.values()) - min(s[2][0] for s in log.values())
             for log in logs]
    parts: dict[str, list] = {}
    offset, k = 0, 0
    while offset < seconds * 1e9:
        log, span = logs[k % len(logs)], spans[k % len(logs)]
        start = min(s[2][0] for s in log.values())
        for topic, (msgtype, msgdef, times, raw) in log.items():
            moved = times - start + offset
            parts.setdefault(topic, [msgtype, msgdef, [], []])
            parts[topic][2].append(moved)
            parts[topic][3].append(shifted(raw, times, offset - start))
        offset += span + GAP_NS
        k += 1
    streams = [BulkStream(topic, msgtype, msgdef, np.concatenate(t), np.concatenate(r))
               for topic, (msgtype, msgdef, t, r) in parts.items()]
    with target.open("wb") as fh:
        write_mcap(fh, streams, compress=True)
    return sum(len(s.stamps_ns) for s in streams), offset / 1e9


def run(argv: list[str]) -> tuple[float, float]:
    """Wall time [s] and peak RSS [MB] of one process (fails loudly if it fails)."""
    start = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    if status != 0:
        sys.exit(f"{' '.join(argv)} failed: {proc.stderr.read().decode()[-2000:]}")
    return wall, usage.ru_maxrss / 1024


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--keep", type=Path, help="directory for the tiled log and outputs")
    ap.add_argument("--make-only", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.make_only:                     # the child that writes the log (see below)
        n_msgs, duration = make_hour(args.make_only, args.minutes * 60)
        print(f"{n_msgs} messages, {duration / 60:.1f} min of flight", end="")
        return
    with tempfile.TemporaryDirectory() as scratch:
        tmp = args.keep or Path(scratch)
        tmp.mkdir(parents=True, exist_ok=True)
        hour = tmp / "hour.mcap"
        # a child writes the log, so this process stays small: a child's peak RSS counts the
        # parent's pages it forked from
        start = time.perf_counter()
        made = subprocess.run([sys.executable, __file__, "--minutes", str(args.minutes),
                               "--make-only", str(hour)], check=True, capture_output=True,
                              text=True).stdout
        print(f"tiled log: {made}, {hour.stat().st_size / 1e6:.0f} MB, written in "
              f"{time.perf_counter() - start:.1f} s; load average {os.getloadavg()[0]:.1f}")
        base, base_mb = run([sys.executable, "-c", "pass"])
        ingest, ingest_mb = run([str(BIN / "spinid"), "ingest", str(hour),
                                 "-o", str(tmp / "table.parquet")])
        fit, fit_mb = run([str(BIN / "spinid"), "fit", "logs", str(hour), "--airframe", "II",
                           "-o", str(tmp / "params.toml")])
        import pandas as pd

        table = pd.read_parquet(tmp / "table.parquet")
        table_mb = table.memory_usage(deep=True).sum() / 1e6
    print(f"{'case':40s} {'wall s':>8s} {'peak MB':>8s}")
    print(f"{'python -c pass (baseline)':40s} {base:8.2f} {base_mb:8.0f}")
    print(f"{'spinid ingest':40s} {ingest:8.2f} {ingest_mb:8.0f}")
    print(f"{'spinid fit logs':40s} {fit:8.2f} {fit_mb:8.0f}   target <= 90 s")
    print(f"canonical table {len(table)} rows x {table.shape[1]} columns = {table_mb:.0f} MB in "
          f"memory; fit peak / table = {fit_mb / table_mb:.2f} (target <= 2.5); "
          f"fit / ingest = {fit / ingest:.2f}")


if __name__ == "__main__":
    main()
