"""Memory budget of a simulated flight, checked before the simulator allocates its arrays.

A closed-loop flight keeps every INDI tick of its inputs, outputs, sensor streams and the
canonical table in memory: measured at about 1 MB per simulated second for the simulation
and 0.9 MB/s more while the log is written (prototype II, default 100/500/1000 Hz loop
rates, tracemalloc peaks of 5 s and 20 s hovers and a 20 s lemniscate). The budget takes
2 MiB per simulated second, so the default 8 GiB limit of :mod:`spinid.limits` allows flights
of about an hour per worker.
"""

from __future__ import annotations

from spinid.limits import check_memory

#: estimated peak memory per simulated second of one flight [bytes]
BYTES_PER_SIMULATED_S = 2 * 2**20


def check_flight(duration_s: float, what: str, lower: str, workers: int = 1) -> None:
    """Refuse flights of ``duration_s`` seconds (on ``workers`` concurrent workers) whose
    memory estimate exceeds the limit; ``what``/``lower`` word the one-line error."""
    check_memory(workers * duration_s * BYTES_PER_SIMULATED_S, what, lower)
