"""The simulator's one compiled-library cache: validated loads, broken entries rebuilt, one
build under concurrency, and the NMPC and inner loop still run after their library is broken."""

from __future__ import annotations

import ctypes
import multiprocessing
import os

import numpy as np
import pytest

from spinid.sim import compile_cache as cc
from spinid.sim import inner
from spinid.sim import nmpc_codegen as cg

SOURCE = "double spinid_twice(double x) { return 2.0 * x; }\n"
FLAGS = ("-O2", "-shared", "-fPIC")


@pytest.fixture
def cache(monkeypatch, tmp_path):
    monkeypatch.setenv("SPINID_CACHE_DIR", str(tmp_path))
    if cc.compiler() is None:
        pytest.skip("no C compiler on this machine (the fallback is tested in test_nmpc.py)")
    return tmp_path


def _twice(path) -> float:
    fn = ctypes.CDLL(str(path)).spinid_twice
    fn.restype, fn.argtypes = ctypes.c_double, [ctypes.c_double]
    return fn(1.5)


def test_a_library_is_built_once_with_a_manifest_and_validated(cache):
    lib = cc.compiled_library("t", SOURCE, cc.compiler(), FLAGS)
    assert lib.parent == cache and cc.is_valid(lib) and _twice(lib) == 3.0
    stamp = lib.stat().st_mtime_ns
    assert cc.compiled_library("t", SOURCE, cc.compiler(), FLAGS) == lib
    assert lib.stat().st_mtime_ns == stamp                     # reused, not rebuilt
    other = cc.compiled_library("t", SOURCE.replace("2.0", "3.0"), cc.compiler(), FLAGS)
    assert other != lib                                        # the key names the source


@pytest.mark.parametrize("damage", ["truncate", "flip", "manifest", "delete-manifest"])
def test_a_broken_entry_is_rebuilt(cache, damage):
    lib = cc.compiled_library("t", SOURCE, cc.compiler(), FLAGS)
    good = lib.read_bytes()
    if damage == "truncate":
        lib.write_bytes(good[: len(good) // 3])
    elif damage == "flip":                                    # same size, other bytes
        lib.write_bytes(good[:100] + bytes([good[100] ^ 0xFF]) + good[101:])
    elif damage == "manifest":
        lib.with_suffix(".json").write_text("{not json")
    else:
        lib.with_suffix(".json").unlink()
    assert not cc.is_valid(lib)
    again = cc.compiled_library("t", SOURCE, cc.compiler(), FLAGS)
    assert again == lib and cc.is_valid(lib) and _twice(lib) == 3.0


def test_a_recipe_finds_its_library_without_generating_the_source(cache, monkeypatch):
    """Start-up skips building the casadi graph: the second lookup never calls ``source``;
    a broken library, another recipe or edited generating sources call it again."""
    calls = []

    def source() -> str:
        calls.append(1)
        return SOURCE

    lib = cc.recipe_library("r", ("twice", "1"), source, cc.compiler(), FLAGS)
    assert calls == [1] and _twice(lib) == 3.0
    assert cc.recipe_library("r", ("twice", "1"), source, cc.compiler(), FLAGS) == lib
    assert calls == [1]                                        # found by its recipe
    data = lib.read_bytes()                  # broken (a new file: this process maps the old)
    lib.unlink()
    lib.write_bytes(data[:64])
    assert cc.recipe_library("r", ("twice", "1"), source, cc.compiler(), FLAGS) == lib
    assert calls == [1, 1] and cc.is_valid(lib) and _twice(lib) == 3.0
    cc.recipe_library("r", ("twice", "2"), source, cc.compiler(), FLAGS)
    assert calls == [1, 1, 1]                                  # another recipe
    monkeypatch.setattr(cc, "source_digest", lambda: "edited")
    cc.recipe_library("r", ("twice", "1"), source, cc.compiler(), FLAGS)
    assert len(calls) == 4                                     # sources changed


def test_the_source_digest_covers_the_generating_packages():
    from importlib.resources import files

    names = {e.name for e in files("spinid").joinpath("sim").iterdir()}
    assert "nmpc_codegen.py" in names and len(cc.source_digest()) == 64


def _build(args) -> str:
    os.environ["SPINID_CACHE_DIR"] = args
    return str(cc.compiled_library("c", SOURCE, cc.compiler(), FLAGS))


def test_concurrent_processes_share_one_valid_build(cache):
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        paths = pool.map(_build, [str(cache)] * 4)
    assert len(set(paths)) == 1
    assert cc.is_valid(cache / os.path.basename(paths[0]))
    assert not list(cache.glob("*.tmp"))


def _evaluate(cache_dir: str) -> list:
    """In a fresh process: the small NMPC QP on fixed inputs and one inner-loop block call."""
    os.environ["SPINID_CACHE_DIR"] = cache_dir
    qp, _ = cg.evaluators(3, 4, 1)                    # a small size: quick to compile
    assert isinstance(qp, cg.NativeEvaluator)
    rng = np.random.default_rng(0)
    for buf in qp.inputs:
        np.copyto(buf, rng.normal(size=buf.shape))
    qp()
    block = inner.compiled_block(3, 2, 1)
    args = [rng.normal(size=block.size_in(i)) for i in range(block.n_in())]
    return [o.copy() for o in qp.outputs] + [np.asarray(v) for v in block.call(args)]


def test_nmpc_and_inner_loop_run_after_their_cached_library_is_truncated(cache):
    """Issue 16: a truncated cached library made every later simulate fail."""
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(1) as pool:
        first = pool.apply(_evaluate, (str(cache),))
    libs = sorted(cache.glob("*.so"))
    assert len(libs) == 2
    for lib in libs:                                  # truncated, as by a full disk
        lib.write_bytes(lib.read_bytes()[:64])
    with ctx.Pool(1) as pool:
        again = pool.apply(_evaluate, (str(cache),))
    assert sorted(cache.glob("*.so")) == libs and all(cc.is_valid(lib) for lib in libs)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)
