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


class TaskRunner:
    """Workers that stay up across batches (one process pool or Dask client per sweep).

    Use as a context manager; :meth:`run` may be called several times. With one worker the
    tasks run in this process, in order.
    """

    def __init__(self, config: ExecutorConfig) -> None:
        self.config = config
        self._pool: ProcessPoolExecutor | None = None
        self._client = None
        self._cluster = None

    def __enter__(self) -> TaskRunner:
        cfg = self.config
        if cfg.kind == "dask":
            from distributed import Client, LocalCluster

            if cfg.scheduler is None:
                self._cluster = LocalCluster(n_workers=cfg.workers, threads_per_worker=1,
                                             dashboard_address=None)
            try:
                self._client = Client(cfg.scheduler or self._cluster,
                                      timeout=f"{cfg.connect_timeout_s}s")
            except OSError as exc:
                self.__exit__(None, None, None)
                raise DesignError(f"--scheduler: cannot reach Dask scheduler {cfg.scheduler} "
                                  f"({exc})") from None
        elif cfg.workers > 1:
            self._pool = ProcessPoolExecutor(max_workers=cfg.workers)
        return self

    def __exit__(self, *exc_info) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        if self._client is not None:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    @property
    def workers(self) -> int:
        """Workers tasks are spread over."""
        if self._client is not None:
            return max(1, sum(self._client.nthreads().values()))
        return self.config.workers if self._pool is not None else 1

    def _local(self, call, items, bar: tqdm) -> list:
        if self._pool is None:
            out = []
            for item in items:
                out.append(call(item))
                bar.update()
            return out
        futures = [self._pool.submit(call, item) for item in items]
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_EXCEPTION)
            bar.update(len(done))
            for f in done:
                if f.exception() is not None:
                    for p in pending:
                        p.cancel()
                    raise f.exception()
        return [f.result() for f in futures]

    def _dask(self, call, items, bar: tqdm) -> list:
        from distributed import as_completed

        futures = self._client.map(call, items, pure=False)
        for _ in as_completed(futures):
            bar.update()
        return self._client.gather(futures)

    def run(self, fn: Callable[[Any], Any], items: Sequence[Any],
            key: Callable[[Any], Hashable], desc: str = "runs") -> Execution:
        """Apply ``fn`` to every item and return the results sorted by ``key``.

        ``fn`` and the items must be picklable (module-level function, plain data).
        Exceptions raised by a task propagate unchanged (remaining local tasks are cancelled).
        """
        keys = [key(item) for item in items]
        if len(set(keys)) != len(keys):
            raise DesignError("duplicate task keys in one batch")
        call = partial(_timed, fn)
        t0 = time.perf_counter()
        with _bar(self.config, len(items), desc) as bar:
            run = self._dask if self._client is not None else self._local
            timed = run(call, list(items), bar) if items else []
        elapsed = time.perf_counter() - t0
        results = {k: out for k, (out, _) in sorted(zip(keys, timed, strict=True),
                                                    key=lambda kv: kv[0])}
        return Execution(results, elapsed, sum(sec for _, sec in timed), self.workers)


def execute(fn: Callable[[Any], Any], items: Sequence[Any], key: Callable[[Any], Hashable],
            config: ExecutorConfig, desc: str = "runs") -> Execution:
    """One batch on fresh workers: ``TaskRunner(config).run(fn, items, key, desc)``."""
    with TaskRunner(config) as runner:
        return runner.run(fn, items, key, desc)
