"""The simulator's one compiled-library cache: validated loads, broken entries rebuilt, one
build under concurrency, and the NMPC and inner loop still run after their library is broken."""

from __future__ import annotations

import ctypes
import json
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


# ------------------------------------------------------- trust rule (issue 25: no planted code)


@pytest.mark.parametrize("where", ["cache", "parent"])
def test_a_cache_others_can_write_is_refused_before_anything_is_read(cache, where):
    calls = []
    lib = cc.recipe_library("r", ("twice",), lambda: calls.append(1) or SOURCE, cc.compiler(),
                            FLAGS, symbols=("spinid_twice",))
    victim = cache if where == "cache" else cache / "sub"
    if where == "parent":
        victim.mkdir()
        os.environ["SPINID_CACHE_DIR"] = str(victim / "spinid")
    victim.chmod(0o777)
    try:
        with pytest.raises(cc.UnsafeCacheError, match=r"writable by others \(mode 0777\); set "
                                                      r"SPINID_CACHE_DIR to a directory"):
            cc.recipe_library("r", ("twice",), lambda: calls.append(1) or SOURCE,
                              cc.compiler(), FLAGS)
        with pytest.raises(cc.UnsafeCacheError):
            cc.compiled_library("t", SOURCE, cc.compiler(), FLAGS)
    finally:
        victim.chmod(0o755)
    assert calls == [1] and cc.is_valid(lib)


def test_a_sticky_world_writable_parent_is_accepted_as_tmp_is(cache, monkeypatch):
    shared = cache / "shared"
    shared.mkdir()
    shared.chmod(0o1777)
    monkeypatch.setenv("SPINID_CACHE_DIR", str(shared / "mine"))
    assert cc.trusted_cache_dir() == shared / "mine"
    assert (shared / "mine").stat().st_mode & 0o777 == 0o700


@pytest.mark.parametrize("entry", ["library", "manifest", "index"])
def test_an_entry_others_can_write_is_ignored_and_rebuilt(cache, entry):
    calls = []

    def source() -> str:
        calls.append(1)
        return SOURCE

    lib = cc.recipe_library("r", ("twice",), source, cc.compiler(), FLAGS)
    path = {"library": lib, "manifest": lib.with_suffix(".json"),
            "index": next(cache.glob("r_recipe_*.json"))}[entry]
    path.chmod(0o666)
    assert cc.is_valid(lib) == (entry == "index")
    again = cc.recipe_library("r", ("twice",), source, cc.compiler(), FLAGS)
    assert again == lib and calls == [1, 1] and _twice(lib) == 3.0
    for p in cache.iterdir():
        assert p.stat().st_mode & 0o022 == 0, p


@pytest.mark.skipif(os.geteuid() != 0, reason="chown to another user needs root")
def test_an_entry_owned_by_another_user_is_ignored_and_rebuilt(cache):
    lib = cc.compiled_library("t", SOURCE, cc.compiler(), FLAGS)
    os.chown(lib, 65534, 65534)
    assert not cc.is_valid(lib)
    assert cc.compiled_library("t", SOURCE, cc.compiler(), FLAGS) == lib
    assert lib.stat().st_uid == 0 and cc.is_valid(lib)


def test_an_index_naming_another_valid_library_is_rebuilt(cache):
    """Before: "undefined symbol" from the caller and never rebuilt."""
    other = cc.compiled_library("o", "int spinid_other(void) { return 1; }\n", cc.compiler(),
                                FLAGS)
    lib = cc.recipe_library("r", ("twice",), lambda: SOURCE, cc.compiler(), FLAGS,
                            symbols=("spinid_twice",))
    index = next(cache.glob("r_recipe_*.json"))
    index.write_text(json.dumps({"library": other.name}))
    found = cc.recipe_library("r", ("twice",), lambda: SOURCE, cc.compiler(), FLAGS,
                              symbols=("spinid_twice",))
    assert found == lib and _twice(found) == 3.0
    assert json.loads(index.read_text()) == {"library": lib.name}


def test_files_written_under_umask_000_are_still_private_to_the_builder(cache):
    old = os.umask(0)
    try:
        lib = cc.recipe_library("r", ("twice",), lambda: SOURCE, cc.compiler(), FLAGS)
    finally:
        os.umask(old)
    assert cc.is_valid(lib)
    assert all(p.stat().st_mode & 0o022 == 0 for p in cache.iterdir() if p.is_file())


def test_group_write_is_refused_unless_the_group_is_the_users_private_one(cache, monkeypatch):
    """Under umask 002 (Debian/Ubuntu user-private groups) directories are group-writable
    for a group holding only the user: accepted, as Debian's ssh does; any other group
    writing the cache is refused."""
    shared = cache / "g"
    shared.mkdir(mode=0o700)
    shared.chmod(0o770)
    monkeypatch.setenv("SPINID_CACHE_DIR", str(shared))
    monkeypatch.setattr(cc, "_private_group", lambda gid: True)
    assert cc.trusted_cache_dir() == shared
    monkeypatch.setattr(cc, "_private_group", lambda gid: False)
    with pytest.raises(cc.UnsafeCacheError, match=r"writable by others \(mode 0770\)"):
        cc.trusted_cache_dir()


def test_the_private_group_is_named_as_the_user_without_other_members():
    import grp
    import pwd

    user = pwd.getpwuid(os.geteuid()).pw_name
    mine = [g for g in grp.getgrall() if g.gr_name == user and set(g.gr_mem) <= {user}]
    others = [g for g in grp.getgrall() if g.gr_name != user]
    if not mine or not others:
        pytest.skip("no user-private group, or no other group, on this machine")
    assert cc._private_group(mine[0].gr_gid)
    assert not cc._private_group(others[0].gr_gid)
