"""Atomic file output: write a temporary sibling, fsync, then ``os.replace`` it into place.

Every command's outputs (tables, params, logs, reports, CSVs) go through here, so a failure
never leaves a half-written file and an existing file is only ever replaced whole, keeping
its permission bits (a 0600 file stays 0600); a new file gets ``0666`` less the umask, as
``open`` would create it (umask 077: 0600). An OS
error while writing (read-only directory, full disk, file-size limit, name too long) becomes
one :class:`~spinid.errors.OutputError` line naming the destination and the cause.
"""

from __future__ import annotations

import os
import re
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from spinid.errors import OutputError

#: characters of the destination name kept in the temporary name (NAME_MAX: 255 bytes)
_PREFIX_CHARS = 50


def os_cause(exc: BaseException) -> OSError | None:
    """The :class:`OSError` that ``exc`` is or was raised from (libraries wrap them)."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, OSError):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def write_error(dest: str | os.PathLike, exc: OSError) -> OutputError:
    """One-line error for an OS failure writing ``dest`` (the errno's own words when known:
    pyarrow raises ``OSError("... Detail: [errno 27] File too large")`` without ``errno``)."""
    code = exc.errno
    if code is None:
        found = re.search(r"\[errno (\d+)\]", str(exc))
        code = int(found.group(1)) if found else None
    return OutputError(f"{dest}: cannot write ({os.strerror(code) if code else exc})")


def _umask() -> int:
    mask = os.umask(0o077)
    os.umask(mask)
    return mask


def output_mode(dest: Path) -> int:
    """Permission bits for a file about to replace ``dest``: those of the existing file, else
    ``0o666`` less the process umask."""
    try:
        return stat.S_IMODE(dest.stat().st_mode)
    except OSError:
        return 0o666 & ~_umask()


@contextmanager
def atomic_output(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it replaces ``path`` atomically.

    The caller writes the complete file to the yielded path (with any library). On leaving
    the block the file is fsynced, given :func:`output_mode` (``mkstemp`` creates 0600) and
    renamed over ``path`` with :func:`os.replace`. On any failure the temporary file is
    removed and an existing ``path`` is left untouched.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file; its parent directory must exist.
    """
    dest = Path(path)
    if len(os.fsencode(dest.name)) > 255:
        raise OutputError(f"{dest}: cannot write (File name too long: "
                          f"{len(os.fsencode(dest.name))} bytes, the limit is 255)")
    try:
        fd, tmp_name = tempfile.mkstemp(dir=dest.parent, prefix=f".{dest.name[:_PREFIX_CHARS]}.",
                                        suffix=".tmp")
    except OSError as exc:
        raise write_error(dest, exc) from None
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        with tmp.open("rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, output_mode(dest))
        os.replace(tmp, dest)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        cause = os_cause(exc) if isinstance(exc, Exception) else None
        if cause is not None and not isinstance(exc, OutputError):
            raise write_error(dest, cause) from None
        raise


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` so readers see either the old file or the complete new one.

    Returns
    -------
    pathlib.Path
        The destination path.
    """
    with atomic_output(path) as tmp, os.fdopen(os.open(tmp, os.O_WRONLY | os.O_TRUNC),
                                               "wb") as fh:
        fh.write(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """:func:`atomic_write_bytes` of UTF-8 ``text`` with ``\\n`` line endings."""
    return atomic_write_bytes(path, text.encode("utf-8"))
