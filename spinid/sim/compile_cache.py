"""The one on-disk cache of the simulator's compiled C libraries (NMPC QP builder, inner loop).

A library lives at ``<cache_dir>/<name>_<key>.so`` with a manifest ``<name>_<key>.json``
(``{"bytes": ..., "sha256": ...}`` of the library as built). ``key`` hashes the C source, the
compiler, its flags, the casadi version and, for ``-march=native`` builds, the CPU model and
flags, so a cache shared between machines never loads a library built for another ISA.

Every load validates the library against its manifest; a missing, truncated or altered entry
is rebuilt. Building and validating happen under an exclusive lock per entry
(``<name>_<key>.lock``), so concurrent processes build a library once and never load one that
is half written; library and manifest appear atomically (temporary file + ``os.replace``).

Generating a library's C source means building its casadi graph (about 0.4 s for the NMPC
and the inner loop together), which a start-up should not pay when the library is cached:
:func:`recipe_library` finds the library from a *recipe* instead (the arguments of the code
generator plus :func:`source_digest`, the hash of the spinid sources that generate the code)
through an index entry ``<name>_recipe_<key>.json`` naming the library, and generates the
source only on a miss or a broken library.

The cache directory is ``$SPINID_CACHE_DIR``, else ``$XDG_CACHE_HOME/spinid`` or
``~/.cache/spinid``.
"""

from __future__ import annotations

import fcntl
import functools
import hashlib
import json
import os
import platform
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Sequence
from importlib.resources import files
from pathlib import Path

from spinid.digest import file_sha256

NATIVE_FLAG = "-march=native"
GENERATING_PACKAGES = ("model", "sim")
"""spinid subpackages whose sources generate the simulator's C code (the recipe's digest)."""


def cache_dir() -> Path:
    """Per-user cache directory of the compiled libraries."""
    env = os.environ.get("SPINID_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "spinid"


def compiler() -> str | None:
    """``$CC`` if it is on PATH, else ``gcc`` or ``cc``; None without a C compiler."""
    cc = os.environ.get("CC")
    if cc and shutil.which(cc):
        return cc
    return shutil.which("gcc") or shutil.which("cc")


def _host_signature() -> str:
    """CPU model and feature flags (``/proc/cpuinfo``), or the platform string."""
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return platform.platform() + platform.processor()
    keep = [ln for ln in lines if ln.startswith(("model name", "flags"))]
    return "\n".join(sorted(set(keep))) or platform.platform()


def is_valid(library: Path) -> bool:
    """True when ``library`` and its manifest exist and its size and SHA-256 match."""
    try:
        meta = json.loads(library.with_suffix(".json").read_text())
        size = library.stat().st_size
    except (OSError, ValueError):
        return False
    if not isinstance(meta, dict) or size != meta.get("bytes"):
        return False
    return file_sha256(library) == meta.get("sha256")


def _atomic_write(path: Path, data: bytes) -> None:
    part = path.with_suffix(f"{path.suffix}.{os.getpid()}.tmp")
    try:
        part.write_bytes(data)
        os.replace(part, path)
    finally:
        part.unlink(missing_ok=True)


def _build(source: str, cc: str, flags: Sequence[str], target: Path, libs: Sequence[str]) -> None:
    with tempfile.TemporaryDirectory(prefix="spinid_cc_") as tmp:
        src = Path(tmp) / f"{target.stem}.c"
        src.write_text(source)
        out = Path(tmp) / target.name
        subprocess.run([cc, *flags, str(src), "-o", str(out), *libs], check=True,
                       capture_output=True)
        data = out.read_bytes()
    target.with_suffix(".json").unlink(missing_ok=True)     # never valid while replaced
    _atomic_write(target, data)
    _atomic_write(target.with_suffix(".json"), json.dumps(
        {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest(), "compiler": cc,
         "flags": list(flags)}).encode())


def compiled_library(name: str, source: str, cc: str, flags: Sequence[str], *,
                     extra_key: Sequence[str] = (), libs: Sequence[str] = ("-lm",)) -> Path:
    """Path of the validated library of ``source`` built with ``cc flags``, building it first
    when it is absent or broken.

    Parameters
    ----------
    name : file-name stem of the library.
    source : C source.
    cc, flags : compiler and its flags (``-shared -fPIC`` included by the caller).
    extra_key : further strings the library depends on (e.g. the casadi version).
    libs : link flags after the output.

    Raises
    ------
    OSError, subprocess.CalledProcessError
        When the compiler cannot build it (callers fall back to casadi's virtual machine).
    """
    host = _host_signature() if NATIVE_FLAG in flags else ""
    key = hashlib.sha256("\n".join([source, cc, *flags, *extra_key, *libs, host])
                         .encode()).hexdigest()[:20]
    target = cache_dir() / f"{name}_{key}.so"
    if is_valid(target):
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    with open(target.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not is_valid(target):
            _build(source, cc, flags, target, libs)
    return target


@functools.lru_cache(maxsize=1)
def source_digest() -> str:
    """SHA-256 of the Python sources of :data:`GENERATING_PACKAGES` (paths and bytes): any
    edit there gives new recipe keys, so a library is never found for code it was not built
    from."""
    digest = hashlib.sha256()
    root = files("spinid")
    for package in GENERATING_PACKAGES:
        for entry in sorted((e for e in root.joinpath(package).iterdir()
                             if e.name.endswith(".py")), key=lambda e: e.name):
            digest.update(f"{package}/{entry.name}\0".encode())
            digest.update(entry.read_bytes())
    return digest.hexdigest()


def recipe_library(name: str, recipe: Sequence[str], source: Callable[[], str], cc: str,
                   flags: Sequence[str], *, extra_key: Sequence[str] = (),
                   libs: Sequence[str] = ("-lm",)) -> Path:
    """:func:`compiled_library` of ``source()``, found by ``recipe`` without calling
    ``source`` when the cache holds a valid library for it.

    Parameters
    ----------
    name, cc, flags, extra_key, libs : as :func:`compiled_library`.
    recipe : strings that, with :func:`source_digest`, determine the C source (e.g. the
        generator's arguments).
    source : generates the C source; called only on a miss or a broken library.
    """
    host = _host_signature() if NATIVE_FLAG in flags else ""
    key = hashlib.sha256("\n".join([*recipe, source_digest(), cc, *flags, *extra_key, *libs,
                                    host]).encode()).hexdigest()[:20]
    index = cache_dir() / f"{name}_recipe_{key}.json"
    try:
        library = json.loads(index.read_text())["library"]
        target = cache_dir() / library
        if Path(library).name == library and is_valid(target):
            return target
    except (OSError, ValueError, KeyError, TypeError):
        pass
    target = compiled_library(name, source(), cc, flags, extra_key=extra_key, libs=libs)
    _atomic_write(index, json.dumps({"library": target.name}).encode())
    return target
