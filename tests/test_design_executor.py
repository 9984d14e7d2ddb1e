"""Executor: identical, key-ordered results for any worker count, locally and on Dask."""

import numpy as np
import pytest

from spinid.design.executor import ExecutorConfig, execute
from spinid.design.plan import RunKey, derive_seed
from spinid.errors import DesignError

KEYS = [RunKey("lemniscate", a, v, i) for a in (0.75, 0.5, 0.65) for v in (5.0, 2.0)
        for i in range(2)]


def seeded_work(key: RunKey) -> np.ndarray:
    """A cheap, seeded stand-in for a simulation: its output depends on the key's seed only."""
    rng = np.random.default_rng(derive_seed(key))
    x = rng.standard_normal(20_000)
    return np.array([x.mean(), x.std(), np.sort(x)[-3:].sum()])


def fail_on_alpha_half(key: RunKey) -> float:
    if key.alpha == 0.5:
        raise DesignError(f"task {key.label()} failed")
    return key.alpha


def check_same(a, b):
    assert list(a.results) == list(b.results)
    for k in a.results:
        np.testing.assert_array_equal(a.results[k], b.results[k])


def test_results_identical_and_ordered_for_1_and_2_workers():
    one = execute(seeded_work, KEYS, key=lambda k: k, config=ExecutorConfig(jobs=1))
    two = execute(seeded_work, KEYS, key=lambda k: k, config=ExecutorConfig(jobs=2))
    check_same(one, two)
    assert list(one.results) == sorted(KEYS) and one.workers == 1 and two.workers == 2
    assert 0 < two.efficiency <= 1.5 and one.busy_s > 0


def test_task_error_propagates_from_a_worker():
    with pytest.raises(DesignError, match=r"alpha=0.5 v=5 m/s seed#[01] failed"):
        execute(fail_on_alpha_half, KEYS[:6], key=lambda k: k, config=ExecutorConfig(jobs=2))


def test_dask_local_cluster_gives_the_same_results():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        dask = execute(seeded_work, KEYS, key=lambda k: k,
                       config=ExecutorConfig(kind="dask", scheduler=cluster.scheduler_address))
    local = execute(seeded_work, KEYS, key=lambda k: k, config=ExecutorConfig(jobs=1))
    check_same(dask, local)
    assert dask.workers == 2


def test_bad_executor_settings():
    with pytest.raises(DesignError, match="--jobs: must be >= 1"):
        ExecutorConfig(jobs=0)
    with pytest.raises(DesignError, match="--executor: must be one of process, dask"):
        ExecutorConfig(kind="ray")
    with pytest.raises(DesignError, match="--scheduler: only valid with --executor dask"):
        ExecutorConfig(scheduler="tcp://127.0.0.1:8786")
    with pytest.raises(DesignError, match="cannot reach Dask scheduler"):
        execute(seeded_work, KEYS[:1], key=lambda k: k,
                config=ExecutorConfig(kind="dask", scheduler="tcp://127.0.0.1:9",
                                      connect_timeout_s=1.0))


def test_runner_keeps_its_workers_across_batches():
    from spinid.design.executor import TaskRunner

    with TaskRunner(ExecutorConfig(jobs=2)) as runner:
        first = runner.run(seeded_work, KEYS[:5], key=lambda k: k)
        pool = runner._pool
        second = runner.run(seeded_work, KEYS[5:], key=lambda k: k)
        assert runner._pool is pool and pool is not None
    assert runner._pool is None
    whole = execute(seeded_work, KEYS, key=lambda k: k, config=ExecutorConfig(jobs=1))
    merged = {**first.results, **second.results}
    for k in whole.results:
        np.testing.assert_array_equal(whole.results[k], merged[k])
