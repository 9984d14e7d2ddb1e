"""Run independent tasks on local processes or a Dask cluster, results ordered by key.

The executor never influences the numbers: every task carries its own seed, so a run's
result depends only on the task. Results come back as a dict sorted by key, whatever the
worker count or the order in which tasks finished.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Hashable, Sequence
from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait
from dataclasses import dataclass
from functools import partial
from typing import Any

from tqdm import tqdm

from spinid.errors import DesignError

EXECUTORS = ("process", "dask")


@dataclass(frozen=True)
class ExecutorConfig:
    """Where tasks run.

    Parameters
    ----------
    kind : {"process", "dask"}
        ``process``: a ``concurrent.futures.ProcessPoolExecutor`` on this machine (``jobs = 1``
        runs in this process). ``dask``: a ``dask.distributed`` cluster.
    jobs : int or None
        Local worker processes (``process``, or the local Dask cluster started when no
        scheduler is given). None = ``os.cpu_count()``.
    scheduler : str or None
        Dask scheduler address (``tcp://host:8786``, ``inproc://...``); only with ``dask``.
        Its workers must have spinid installed.
    progress : bool or None
        Show a progress bar on stderr (None: only when stderr is a terminal).
    connect_timeout_s : float
        How long to wait for a Dask scheduler.
    """

    kind: str = "process"
    jobs: int | None = None
    scheduler: str | None = None
    progress: bool | None = False
    connect_timeout_s: float = 10.0

    def __post_init__(self) -> None:
        if self.kind not in EXECUTORS:
            raise DesignError(f"--executor: must be one of {', '.join(EXECUTORS)} "
                              f"(got {self.kind!r})")
        if self.jobs is not None and self.jobs < 1:
            raise DesignError(f"--jobs: must be >= 1 (got {self.jobs})")
        if self.scheduler is not None and self.kind != "dask":
            raise DesignError("--scheduler: only valid with --executor dask")

    @property
    def workers(self) -> int:
        """Local worker count (``jobs`` or the number of CPUs)."""
        return self.jobs or os.cpu_count() or 1


@dataclass(frozen=True)
class Execution:
    """Results of a batch, sorted by key, with the timing needed for parallel efficiency."""

    results: dict[Hashable, Any]
    elapsed_s: float
    busy_s: float
    workers: int

    @property
    def efficiency(self) -> float:
        """Busy time over available worker time, ``sum(task wall) / (workers * elapsed)``."""
        return self.busy_s / (self.workers * self.elapsed_s) if self.elapsed_s > 0 else 1.0


def _timed(fn: Callable[[Any], Any], item: Any) -> tuple[Any, float]:
    t0 = time.perf_counter()
    out = fn(item)
    return out, time.perf_counter() - t0


def _bar(cfg: ExecutorConfig, total: int, desc: str) -> tqdm:
    disable = None if cfg.progress is None else not cfg.progress    # None: only on a tty
    return tqdm(total=total, desc=desc, unit="run", disable=disable, file=sys.stderr,
                leave=False, dynamic_ncols=True)


def _run_local(call, items, cfg: ExecutorConfig, bar: tqdm) -> tuple[list, int]:
    if cfg.workers == 1 or len(items) == 1:
        out = []
        for item in items:
            out.append(call(item))
            bar.update()
        return out, 1
    workers = min(cfg.workers, len(items))
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(call, item) for item in items]
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_EXCEPTION)
            bar.update(len(done))
            for f in done:
                if f.exception() is not None:
                    for p in pending:
                        p.cancel()
                    raise f.exception()
        return [f.result() for f in futures], workers


def _run_dask(call, items, cfg: ExecutorConfig, bar: tqdm) -> tuple[list, int]:
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if cfg.scheduler is None:
        cluster = LocalCluster(n_workers=cfg.workers, threads_per_worker=1,
                               dashboard_address=None)
    try:
        try:
            client = Client(cfg.scheduler or cluster, timeout=f"{cfg.connect_timeout_s}s")
        except OSError as exc:
            raise DesignError(f"--scheduler: cannot reach Dask scheduler {cfg.scheduler} "
                              f"({exc})") from None
        with client:
            workers = max(1, sum(client.nthreads().values()))
            futures = client.map(call, items, pure=False)
            for _ in as_completed(futures):
                bar.update()
            return client.gather(futures), workers
    finally:
        if cluster is not None:
            cluster.close()


def execute(fn: Callable[[Any], Any], items: Sequence[Any], key: Callable[[Any], Hashable],
            config: ExecutorConfig, desc: str = "runs") -> Execution:
    """Apply ``fn`` to every item (in parallel) and return the results sorted by ``key``.

    ``fn`` and the items must be picklable (module-level function, plain data). Exceptions
    raised by a task propagate unchanged (remaining local tasks are cancelled).
    """
    keys = [key(item) for item in items]
    if len(set(keys)) != len(keys):
        raise DesignError("duplicate task keys in one batch")
    call = partial(_timed, fn)
    t0 = time.perf_counter()
    with _bar(config, len(items), desc) as bar:
        run = _run_dask if config.kind == "dask" else _run_local
        timed, workers = run(call, list(items), config, bar) if items else ([], 1)
    elapsed = time.perf_counter() - t0
    results = {k: out for k, (out, _) in sorted(zip(keys, timed, strict=True),
                                                key=lambda kv: kv[0])}
    return Execution(results, elapsed, sum(s for _, s in timed), workers)
