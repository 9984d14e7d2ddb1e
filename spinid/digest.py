"""SHA-256 of a file, streamed in 4 MiB blocks (any size, constant memory).

The one file hash of spinid: the provenance of ingested logs and reports, duplicate-input
detection and the validation of cached compiled libraries all call :func:`file_sha256`.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

BLOCK_BYTES = 1 << 22


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of the file's bytes."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for block in iter(lambda: fh.read(BLOCK_BYTES), b""):
            digest.update(block)
    return digest.hexdigest()
