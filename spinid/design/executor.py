"""Run independent tasks on local processes or a Dask cluster, results ordered by key.

The executor never influences the numbers: every task carries its own seed, so a run's
result depends only on the task. Results come back as a dict sorted by key, whatever the
worker count or the order in which tasks finished.

Workers never outlive the run: local workers ignore SIGINT (the parent decides), and when
the parent leaves a :class:`TaskRunner` through an exception (an error, or
:class:`spinid.shutdown.Stopped` on SIGINT/SIGTERM) it terminates them, and the local Dask
cluster is closed. A worker whose parent died without cleaning up (SIGKILL) notices within
a second and exits. A worker that dies under a run (killed: the kernel's out-of-memory
killer sends SIGKILL) ends the run with one :class:`WorkerLost` line naming the signal. The
worker count is clamped to the CPUs and to the tasks of the run.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Hashable, Iterator, Sequence
from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from functools import partial
from typing import Any

from tqdm import tqdm

from spinid.errors import DesignError, SpinidError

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
        """Local worker count: ``jobs`` clamped to the number of CPUs (which is the default)."""
        cpus = os.cpu_count() or 1
        return min(self.jobs or cpus, cpus)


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


def _watch_parent(parent_pid: int) -> None:
    while True:
        time.sleep(1.0)
        if os.getppid() != parent_pid:
            os._exit(1)


def _worker_init(parent_pid: int) -> None:
    """Process-pool worker set-up: SIGINT is the parent's business, SIGTERM ends the worker,
    and the worker exits when its parent is gone."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()


@contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Ignore SIGINT for the block (main thread only): processes forked meanwhile inherit
    the ignored disposition, so a Ctrl-C to the process group reaches only this process,
    which then shuts them down."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _spawn(cluster, n: int, timeout_s: float) -> list:
    """Scale a local Dask cluster to ``n`` workers and return as soon as their processes
    exist (forked, not yet ready), so the SIGINT-ignoring window lasts milliseconds."""
    before = set(multiprocessing.active_children())
    cluster.scale(n)
    deadline = time.monotonic() + timeout_s
    while len(set(multiprocessing.active_children()) - before) < n:
        if time.monotonic() > deadline:
            raise DesignError(f"--executor dask: {n} local workers did not start within "
                              f"{timeout_s:g} s")
        time.sleep(0.005)
    return list(set(multiprocessing.active_children()) - before)


def _bar(cfg: ExecutorConfig, total: int, desc: str) -> tqdm:
    disable = None if cfg.progress is None else not cfg.progress    # None: only on a tty
    return tqdm(total=total, desc=desc, unit="run", disable=disable, file=sys.stderr,
                leave=False, dynamic_ncols=True)


class WorkerLost(SpinidError):
    """A worker process died during a run (killed by a signal or exited abruptly)."""


def _lost(procs: Sequence) -> WorkerLost:
    """The one line for a run whose pool broke: which worker died and how."""
    dead = [p for p in procs if p.exitcode not in (None, 0)]
    if dead and dead[0].exitcode < 0:
        try:
            how = f"was killed by {signal.Signals(-dead[0].exitcode).name}"
        except ValueError:
            how = f"was killed by signal {-dead[0].exitcode}"
    elif dead:
        how = f"exited with status {dead[0].exitcode}"
    else:
        how = "died"
    return WorkerLost(f"worker process {dead[0].pid if dead else '?'} {how} during the run "
                      "(SIGKILL: often the out-of-memory killer); nothing was written; run "
                      "again, with fewer --jobs if memory is short")


class TaskRunner:
    """Workers that stay up across batches (one process pool or Dask client per sweep).

    Use as a context manager; :meth:`run` may be called several times. With one worker the
    tasks run in this process, in order. ``max_tasks`` (the largest batch to come) caps the
    local worker count, so five runs never start more than five workers.
    """

    def __init__(self, config: ExecutorConfig, max_tasks: int | None = None) -> None:
        self.config = config
        self._n_local = max(1, min(config.workers, max_tasks or config.workers))
        self._pool: ProcessPoolExecutor | None = None
        self._client = None
        self._cluster = None
        self._procs: list = []     #: the local Dask cluster's worker processes

    def __enter__(self) -> TaskRunner:
        cfg = self.config
        if cfg.kind == "dask":
            from distributed import Client, LocalCluster

            if cfg.scheduler is None:
                try:
                    self._cluster = LocalCluster(n_workers=0, threads_per_worker=1,
                                                 dashboard_address=None,
                                                 silence_logs=logging.ERROR)
                    with _sigint_ignored():           # only until the workers are forked
                        self._procs = _spawn(self._cluster, self._n_local,
                                             cfg.connect_timeout_s)
                    self._client = Client(self._cluster, timeout=f"{cfg.connect_timeout_s}s")
                    self._client.wait_for_workers(self._n_local)
                except BaseException as exc:          # Ctrl-C/SIGTERM during start-up too
                    self.__exit__(type(exc), exc, None)
                    raise
                return self
            try:
                self._client = Client(cfg.scheduler, timeout=f"{cfg.connect_timeout_s}s")
            except OSError as exc:
                self.__exit__(None, None, None)
                raise DesignError(f"--scheduler: cannot reach Dask scheduler {cfg.scheduler} "
                                  f"({exc})") from None
        elif self._n_local > 1:
            self._pool = ProcessPoolExecutor(max_workers=self._n_local, initializer=_worker_init,
                                             initargs=(os.getpid(),))
        return self

    def __exit__(self, exc_type=None, exc=None, tb=None) -> None:
        if self._pool is not None:
            if exc_type is not None:
                self._terminate_pool()
            else:
                self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        abort = exc_type is not None and bool(self._procs)
        if abort:                  # failed or stopped: no graceful drain, no nanny laments
            logging.disable(logging.CRITICAL)
            for proc in self._procs:
                proc.terminate()
        try:
            if self._client is not None:
                self._client.close()
                self._client = None
            if self._cluster is not None:
                self._cluster.close()
                self._cluster = None
        finally:
            self._procs = []
            if abort:
                logging.disable(logging.NOTSET)

    def _terminate_pool(self) -> None:
        """Stop the local workers now (the run failed or was stopped): SIGTERM, then SIGKILL."""
        procs = list(getattr(self._pool, "_processes", {}).values())  # no public accessor
        for proc in procs:
            proc.terminate()
        self._pool.shutdown(wait=False, cancel_futures=True)
        for proc in procs:
            proc.join(timeout=5.0)
            if proc.is_alive():
                proc.kill()
                proc.join(timeout=5.0)

    @property
    def workers(self) -> int:
        """Workers tasks are spread over."""
        if self._client is not None:
            return max(1, sum(self._client.nthreads().values()))
        return self._n_local if self._pool is not None else 1

    def _local(self, call, items, bar: tqdm) -> list:
        if self._pool is None:
            out = []
            for item in items:
                out.append(call(item))
                bar.update()
            return out
        futures = [self._pool.submit(call, item) for item in items]
        procs = list(getattr(self._pool, "_processes", {}).values())  # no public accessor
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_EXCEPTION)
            bar.update(len(done))
            for f in done:
                if f.exception() is not None:
                    for p in pending:
                        p.cancel()
                    if isinstance(f.exception(), BrokenProcessPool):
                        for proc in procs:
                            proc.join(timeout=5.0)
                        raise _lost(procs) from None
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
    with TaskRunner(config, max_tasks=len(items)) as runner:
        return runner.run(fn, items, key, desc)
