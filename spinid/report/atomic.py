"""Atomic file output: write a temporary sibling, fsync, then ``os.replace`` it into place."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` so readers see either the old file or the complete new one.

    The bytes go to a temporary file in the same directory, which is flushed, fsynced and
    renamed over ``path`` with :func:`os.replace`. On any failure the temporary file is
    removed and an existing ``path`` is left untouched.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file; its parent directory must exist.
    data : bytes
        Complete file contents.

    Returns
    -------
    pathlib.Path
        The destination path.
    """
    dest = Path(path)
    fd, tmp_name = tempfile.mkstemp(dir=dest.parent, prefix=f".{dest.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp_name, 0o644)
        os.replace(tmp_name, dest)
    except BaseException:
        try:
            os.unlink(tmp_name)
        except FileNotFoundError:
            pass
        raise
    return dest
