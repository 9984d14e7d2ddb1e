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

Trust rule (as ssh's ``StrictModes`` and git's ``safe.directory``): a cached library is code
that runs as the invoking user, so it is loaded only from a cache nobody else can write.
The cache directory and every existing directory above it must be owned by the invoking
user or root and writable by nobody else (a directory above it may be world-writable with
the sticky bit, as ``/tmp``; group write is allowed for the user's private group, a group
named as the user with no other members, as Debian's ssh allows under umask 002);
otherwise :func:`trusted_cache_dir` refuses the cache with one line naming the directory
and the fix (:class:`UnsafeCacheError`, exit 2) and nothing in it is read. Inside a trusted
directory every entry (library, manifest, recipe index) must be a regular file owned by the
invoking user or root that nobody else can write; any other entry is ignored and rebuilt.
A library's manifest digest is thus kept where only its builder can write. A library found
through a recipe must export the symbols its caller asks for; one that does not (an index
pointing at another valid library) is rebuilt.
"""

from __future__ import annotations

import fcntl
import functools
import hashlib
import json
import os
import platform
import shutil
import stat
import subprocess
import tempfile
from collections.abc import Callable, Sequence
from importlib.resources import files
from pathlib import Path

from spinid.digest import file_sha256
from spinid.errors import SpinidError

NATIVE_FLAG = "-march=native"
GENERATING_PACKAGES = ("model", "sim")
"""spinid subpackages whose sources generate the simulator's C code (the recipe's digest)."""


#: mode bits that let someone other than the owner change a directory's entries or a file
_OTHERS_WRITE = stat.S_IWGRP | stat.S_IWOTH


class UnsafeCacheError(SpinidError):
    """The library cache (or a directory above it) can be written by another user."""


def cache_dir() -> Path:
    """Per-user cache directory of the compiled libraries (not checked: see
    :func:`trusted_cache_dir`)."""
    env = os.environ.get("SPINID_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "spinid"


def _trusted_owner(st: os.stat_result) -> bool:
    return st.st_uid in (os.geteuid(), 0)


def _private_group(gid: int) -> bool:
    """Whether ``gid`` is the invoking user's private group (named as the user, no other
    members): group write then gives nobody else access."""
    import grp
    import pwd

    try:
        user, group = pwd.getpwuid(os.geteuid()).pw_name, grp.getgrgid(gid)
    except KeyError:
        return False
    return group.gr_name == user and set(group.gr_mem) <= {user}


def _others_can_write(st: os.stat_result) -> bool:
    """Write permission for someone other than the owner (group write of the user's private
    group excepted)."""
    if st.st_mode & stat.S_IWOTH:
        return True
    return bool(st.st_mode & stat.S_IWGRP) and not _private_group(st.st_gid)


def trusted_cache_dir() -> Path:
    """:func:`cache_dir`, created if absent, after checking nobody else can write it.

    Raises
    ------
    UnsafeCacheError
        When the directory, or an existing directory above it, is owned by another user
        (not root) or is writable by group or others (above it: unless sticky, as ``/tmp``).
    """
    directory = cache_dir()
    try:
        directory.mkdir(parents=True, exist_ok=True, mode=0o700)
        real = directory.resolve(strict=True)
    except OSError as exc:
        raise UnsafeCacheError(f"compile cache {directory}: cannot use it "
                               f"({exc.strerror or exc})") from None
    fix = ("set SPINID_CACHE_DIR to a directory of your own (mode 0700), or fix the owner "
           "and mode: a library there would run as you")
    for level in (real, *real.parents):
        st = level.stat()
        where = "" if level == real else f" (above it: {level})"
        if not _trusted_owner(st):
            raise UnsafeCacheError(f"compile cache {directory}{where}: owned by uid "
                                   f"{st.st_uid}, not by you (uid {os.geteuid()}); {fix}")
        sticky = level != real and st.st_mode & stat.S_ISVTX
        if _others_can_write(st) and not sticky:
            raise UnsafeCacheError(f"compile cache {directory}{where}: writable by others "
                                   f"(mode {stat.S_IMODE(st.st_mode):04o}); {fix}")
    return directory


def _trusted_file(path: Path) -> bool:
    """A regular file (not a link) owned by this user or root, writable by nobody else."""
    try:
        st = path.lstat()
    except OSError:
        return False
    return stat.S_ISREG(st.st_mode) and _trusted_owner(st) and not _others_can_write(st)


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
    """True when ``library`` and its manifest exist, are trusted entries (the module's trust
    rule) and the library's size and SHA-256 match the manifest."""
    manifest = library.with_suffix(".json")
    if not (_trusted_file(library) and _trusted_file(manifest)):
        return False
    try:
        meta = json.loads(manifest.read_text())
        size = library.stat().st_size
    except (OSError, ValueError):
        return False
    if not isinstance(meta, dict) or size != meta.get("bytes"):
        return False
    return file_sha256(library) == meta.get("sha256")


def _atomic_write(path: Path, data: bytes) -> None:
    part = path.with_suffix(f"{path.suffix}.{os.getpid()}.tmp")
    try:
        part.unlink(missing_ok=True)
        with open(os.open(part, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644), "wb") as fh:
            fh.write(data)
        os.chmod(part, stat.S_IMODE(part.stat().st_mode) & ~_OTHERS_WRITE)  # umask 000 too
        os.replace(part, path)
    finally:
        part.unlink(missing_ok=True)


def compiler_failure(exc: BaseException, limit: int = 200) -> str:
    """Why a build failed, on one line: the compiler's stderr decoded (not a bytes repr),
    else the exception, whitespace collapsed, at most ``limit`` characters."""
    raw = getattr(exc, "stderr", None) or b""
    text = raw.decode("utf-8", "replace") if isinstance(raw, bytes) else str(raw)
    text = " ".join((text or str(exc)).split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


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
    target = trusted_cache_dir() / f"{name}_{key}.so"
    if is_valid(target):
        return target
    with open(os.open(target.with_suffix(".lock"), os.O_WRONLY | os.O_CREAT, 0o600),
              "w") as lock:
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


def exports(library: Path, symbols: Sequence[str]) -> bool:
    """Whether the (trusted, validated) ``library`` defines every one of ``symbols``."""
    import ctypes

    try:
        lib = ctypes.CDLL(str(library))
    except OSError:
        return False
    return all(hasattr(lib, s) for s in symbols)


def recipe_library(name: str, recipe: Sequence[str], source: Callable[[], str], cc: str,
                   flags: Sequence[str], *, extra_key: Sequence[str] = (),
                   libs: Sequence[str] = ("-lm",), symbols: Sequence[str] = ()) -> Path:
    """:func:`compiled_library` of ``source()``, found by ``recipe`` without calling
    ``source`` when the cache holds a valid library for it.

    Parameters
    ----------
    name, cc, flags, extra_key, libs : as :func:`compiled_library`.
    recipe : strings that, with :func:`source_digest`, determine the C source (e.g. the
        generator's arguments).
    source : generates the C source; called only on a miss or a broken library.
    symbols : functions the library must export; a library found through the index without
        them (the index names another library) is rebuilt from ``source()``.

    Raises
    ------
    UnsafeCacheError
        When another user can write the cache (:func:`trusted_cache_dir`).
    """
    host = _host_signature() if NATIVE_FLAG in flags else ""
    key = hashlib.sha256("\n".join([*recipe, source_digest(), cc, *flags, *extra_key, *libs,
                                    host]).encode()).hexdigest()[:20]
    directory = trusted_cache_dir()
    index = directory / f"{name}_recipe_{key}.json"
    try:
        library = json.loads(index.read_text())["library"] if _trusted_file(index) else ""
        target = directory / library
        if (library and Path(library).name == library and is_valid(target)
                and exports(target, symbols)):
            return target
    except (OSError, ValueError, KeyError, TypeError):
        pass
    target = compiled_library(name, source(), cc, flags, extra_key=extra_key, libs=libs)
    _atomic_write(index, json.dumps({"library": target.name}).encode())
    return target
