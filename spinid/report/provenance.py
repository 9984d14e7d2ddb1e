"""Provenance of a report: who made it, how, when, from what (issue 7, item 2)."""

from __future__ import annotations

import datetime as _dt
import hashlib
import os
import platform
import subprocess
import sys
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from spinid import __version__
from spinid.digest import file_sha256
from spinid.errors import SpinidError

#: Packages whose versions decide the numbers in a report.
KEY_PACKAGES = ("numpy", "scipy", "pandas", "casadi", "daqp", "rosbags", "mcap", "cvxpy",
                "matplotlib", "bokeh")


def utc_now() -> _dt.datetime:
    """Current UTC time, or ``SOURCE_DATE_EPOCH`` when set (reproducible builds)."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch is not None and epoch.strip().isdigit():
        return _dt.datetime.fromtimestamp(int(epoch), tz=_dt.UTC)
    return _dt.datetime.now(tz=_dt.UTC).replace(microsecond=0)


def package_versions(names: tuple[str, ...] = KEY_PACKAGES) -> dict[str, str]:
    """Installed distribution versions, ``"not installed"`` for the missing ones."""
    versions = {}
    for name in names:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def source_revision() -> str | None:
    """``git describe --always --dirty`` of the spinid checkout, or None when not in one."""
    root = Path(__file__).resolve().parents[2]
    if not (root / ".git").exists():
        return None
    try:
        out = subprocess.run(["git", "-C", str(root), "describe", "--always", "--dirty"],
                             capture_output=True, text=True, timeout=5, check=True)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def default_command() -> tuple[str, ...]:
    """``sys.argv`` with the program reduced to its file name (``spinid fit ...``)."""
    if not sys.argv:
        return ()
    return (Path(sys.argv[0]).name, *sys.argv[1:])


@dataclass(frozen=True)
class Provenance:
    """Everything needed to say how a report was produced."""

    spinid_version: str
    source_revision: str | None
    command: tuple[str, ...]
    date_utc: str
    seeds: dict
    python: str
    platform: str
    packages: dict[str, str]

    @classmethod
    def collect(cls, command: list[str] | None = None, seeds: dict | None = None) -> Provenance:
        """Collect provenance now; ``command`` defaults to :func:`default_command`."""
        cmd = default_command() if command is None else tuple(str(c) for c in command)
        return cls(
            spinid_version=__version__,
            source_revision=source_revision(),
            command=cmd,
            date_utc=utc_now().strftime("%Y-%m-%d %H:%M:%S UTC"),
            seeds=dict(seeds or {}),
            python=f"{platform.python_implementation()} {platform.python_version()}",
            platform=f"{platform.system()} {platform.machine()}",
            packages=package_versions(),
        )


@dataclass(frozen=True)
class InputFile:
    """One input of a report: path, size and SHA-256 (directories hash their sorted files)."""

    path: str
    kind: str
    size_bytes: int
    sha256: str

    @classmethod
    def of(cls, path: str | os.PathLike) -> InputFile:
        """Hash a file, or a directory (e.g. a rosbag2 folder) as its sorted relative files.

        Raises
        ------
        SpinidError
            If ``path`` does not exist.
        """
        p = Path(path)
        if p.is_file():
            return cls(str(p), "file", p.stat().st_size, file_sha256(p))
        if p.is_dir():
            files = sorted(f for f in p.rglob("*") if f.is_file())
            digest = hashlib.sha256()
            for f in files:
                digest.update(f.relative_to(p).as_posix().encode() + b"\0")
                digest.update(file_sha256(f).encode() + b"\n")
            size = sum(f.stat().st_size for f in files)
            return cls(str(p), f"directory, {len(files)} files", size, digest.hexdigest())
        raise SpinidError(f"{p}: report input does not exist")


def human_size(n_bytes: int) -> str:
    """``1536`` → ``"1.5 KiB"``."""
    size = float(n_bytes)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if size < 1024 or unit == "GiB":
            return f"{int(size)} {unit}" if unit == "B" else f"{size:.1f} {unit}"
        size /= 1024
    raise AssertionError("unreachable")
