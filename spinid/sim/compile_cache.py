"""The one on-disk cache of the simulator's compiled C libraries (NMPC QP builder, inner loop).

A library lives at ``<cache_dir>/<name>_<key>.so`` with a manifest ``<name>_<key>.json``
(``{"bytes": ..., "sha256": ...}`` of the library as built). ``key`` hashes the C source, the
compiler, its flags, the casadi version and, for ``-march=native`` builds, the CPU model and
flags, so a cache shared between machines never loads a library built for another ISA.

Every load validates the library against its manifest; a missing, truncated or altered entry
is rebuilt. Building and validating happen under an exclusive lock per entry
(``<name>_<key>.lock``), so concurrent processes build a library once and never load one that
is half written; library and manifest appear atomically (temporary file + ``os.replace``).

The cache directory is ``$SPINID_CACHE_DIR``, else ``$XDG_CACHE_HOME/spinid`` or
``~/.cache/spinid``.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import platform
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

NATIVE_FLAG = "-march=native"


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


def _digest(path: Path) -> tuple[int, str]:
    data = path.read_bytes()
    return len(data), hashlib.sha256(data).hexdigest()


def is_valid(library: Path) -> bool:
    """True when ``library`` and its manifest exist and its size and SHA-256 match."""
    try:
        meta = json.loads(library.with_suffix(".json").read_text())
        size = library.stat().st_size
    except (OSError, ValueError):
        return False
    if not isinstance(meta, dict) or size != meta.get("bytes"):
        return False
    return _digest(library) == (meta["bytes"], meta.get("sha256"))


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
