"""The one guard between a command's inputs and its outputs: nothing a user gave is lost.

Every command that writes a file declares, once, which of its parameters are inputs and
which are outputs; :func:`guarded` checks them before the command body runs:

* an output that resolves to an input (the same path after following symlinks, the same
  file through a hard link: equal ``st_dev``/``st_ino``, or a file inside an input
  directory such as a ROS 2 bag) is refused;
* two outputs that are the same file are refused;
* an output that is an existing directory, device, FIFO or socket is refused (atomic writes
  rename over the path: ``-o /dev/null`` would replace the device node), and so is a name
  component longer than 255 bytes;
* inputs listed in ``distinct`` (the logs of ``fit``/``validate``/``ingest``, coverage runs)
  must not repeat: the same resolved path twice, or two files with byte-identical content
  (equal size, then equal SHA-256), is refused. Refused rather than merged once with a
  warning because a log counted twice doubles its samples and falsely narrows every
  standard error (D/m stderr 0.0039 -> 0.0027 on the bundled logs), and a warning scrolls
  past in a pipeline such as ``make reproduce``; dropping the repeat is a one-word fix.
  Across formats too: a canonical ``.parquet`` table records the SHA-256 of the log(s) it
  was ingested from, so a log given beside its own table, or two tables of one log, are
  refused the same way.

Use it on a new command (``inputs``/``outputs``/``distinct`` are parameter names; values may be
None, a path or string, or a list of them; an input string ``NAME=PATH`` that is not itself
a file, as ``--airframe-file II=A.toml``, stands for ``PATH``; input strings that are not
existing files, such as the prototype names ``II`` or a profile name, are skipped). Every
option of a command that takes a file must be named (a test walks every command)::

    @app.command("metrics")
    @guarded(inputs=("logs", "airframe"), outputs=("output", "report"), distinct=("logs",))
    def metrics(logs: list[Path], airframe: str, output: Path, report: Path | None = None):
        ...

Outputs computed inside a command (defaults) can be checked with :func:`check_files`.
"""

from __future__ import annotations

import functools
import inspect
import os
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

from spinid.errors import SpinidError

#: how a parameter is spelled on the command line when its name is not ``--<name>``
NAME_MAX = 255   #: bytes per path component (Linux, macOS)
_LABELS = {"output": "-o", "logs": "log", "runs": "run", "csv": "csv", "log": "log"}


class OverwriteError(SpinidError):
    """An output would replace an input, or inputs repeat."""


def label(name: str) -> str:
    """Command-line spelling of a parameter (``grid_csv`` -> ``--grid-csv``)."""
    return _LABELS.get(name, "--" + name.replace("_", "-"))


def _paths(value: Any) -> list[Path]:
    if value is None:
        return []
    if isinstance(value, str | os.PathLike):
        return [Path(value)]
    if isinstance(value, Iterable):
        return [p for v in value for p in _paths(v)]
    return []


def _input_paths(value: Any) -> list[Path]:
    """:func:`_paths` of an input, ``NAME=PATH`` strings that are no file read as ``PATH``."""
    out = []
    for p in _paths(value):
        name, eq, rest = str(p).partition("=")
        named = eq and name.strip() and rest.strip() and not p.exists()
        out.append(Path(rest.strip()) if named else p)
    return out


def _same(a: Path, b: Path) -> bool:
    """Whether ``a`` names the file ``b`` (symlinks followed, hard links by inode)."""
    if a.resolve() == b.resolve():
        return True
    try:
        sa, sb = a.stat(), b.stat()
    except OSError:
        return False
    return (sa.st_dev, sa.st_ino) == (sb.st_dev, sb.st_ino)


def _inside(out: Path, directory: Path) -> bool:
    return directory.is_dir() and out.resolve().is_relative_to(directory.resolve())


def _check_distinct(name: str, paths: list[Path]) -> None:
    what = label(name)
    for i, a in enumerate(paths):
        for b in paths[:i]:
            if a.exists() and b.exists() and _same(a, b):
                raise OverwriteError(f"{what} {a} is given twice ({b} is the same file); "
                                     "give each once")
    from spinid.digest import file_sha256

    sha256 = functools.cache(file_sha256)     # a log is hashed once, for both checks
    files = [p for p in paths if p.is_file()]
    by_size: dict[int, list[Path]] = {}
    for p in files:
        by_size.setdefault(p.stat().st_size, []).append(p)
    for group in (g for g in by_size.values() if len(g) > 1):
        seen: dict[str, Path] = {}
        for p in group:                       # only files of equal size are hashed
            digest = sha256(p)
            if digest in seen:
                raise OverwriteError(f"{what} {p} has the same content as {seen[digest]} "
                                     f"(SHA-256 {digest[:12]}...): a log counted twice "
                                     "doubles its samples; give each once")
            seen[digest] = p
    _check_recorded_sources(what, paths, sha256)


def _check_recorded_sources(what: str, paths: list[Path],
                            sha256: Callable[[Path], str]) -> None:
    """Refuse a log beside a table ingested from it, or two tables holding one log (their
    recorded source SHA-256; a log is hashed, by ``sha256``, only when its size matches a
    source's)."""
    tables = [p for p in paths if p.suffix == ".parquet" and p.is_file()]
    if not tables:
        return
    from spinid.logs.ingest import log_files
    from spinid.logs.table import recorded_sources

    claimed: dict[str, Path] = {}
    sizes: set[int] = set()
    for table in tables:
        for src in recorded_sources(table):
            sizes.add(src["bytes"])
            other = claimed.setdefault(src["sha256"], table)
            if other != table:
                raise OverwriteError(f"{what} {table} and {other} hold the same flight "
                                     f"({src.get('path', '?')}, SHA-256 {src['sha256'][:12]}"
                                     "...): a log counted twice doubles its samples; give "
                                     "each once")
    for p in paths:
        if p in tables:
            continue
        for f in log_files(p):
            table = (claimed.get(sha256(f)) if f.is_file() and f.stat().st_size in sizes
                     else None)
            if table is not None:
                raise OverwriteError(f"{what} {p} is the source of the table {table} (its "
                                     "recorded SHA-256): a log counted twice doubles its "
                                     "samples; give either the log or its table")


def check_files(inputs: Mapping[str, Any], outputs: Mapping[str, Any],
                distinct: Iterable[str] = ()) -> None:
    """Refuse outputs that are inputs, each other or directories, and repeated inputs.

    Parameters
    ----------
    inputs, outputs : mapping of parameter name to value
        Values are None, a path/string or a list of them.
    distinct : iterable of str
        Names in ``inputs`` whose files must all differ (path and content).

    Raises
    ------
    OverwriteError
        One line naming the option, the output and the input it would replace.
    """
    ins = [(label(k), p) for k, v in inputs.items() for p in _input_paths(v) if p.exists()]
    seen_out: list[tuple[str, Path]] = []
    for key, value in outputs.items():
        for out in _paths(value):
            what = label(key)
            long = [part for part in out.parts if len(os.fsencode(part)) > NAME_MAX]
            if long:
                raise OverwriteError(f"{what} {out}: cannot write (File name too long: "
                                     f"{len(os.fsencode(long[0]))} bytes, the limit is "
                                     f"{NAME_MAX})")
            for in_label, src in ins:
                if _same(out, src) or _inside(out, src):
                    raise OverwriteError(f"{what} {out}: would overwrite the input "
                                         f"{in_label} {src}")
            if out.is_dir():
                raise OverwriteError(f"{what} {out}: is a directory; give a file path")
            if out.exists() and not out.is_file():
                raise OverwriteError(f"{what} {out}: is not a regular file (a device, FIFO or "
                                     "socket); outputs are written beside and renamed over")
            for other_label, other in seen_out:
                if _same(out, other):
                    raise OverwriteError(f"{what} {out}: is also the {other_label} output; "
                                         "give different files")
            seen_out.append((what, out))
    for name in distinct:
        _check_distinct(name, _paths(inputs.get(name)))


def guarded(*, inputs: Iterable[str] = (), outputs: Iterable[str] = (),
            distinct: Iterable[str] = ()) -> Callable:
    """Decorator: run :func:`check_files` on the named parameters before the command.

    Put it below the ``@app.command`` decorator; the signature is kept (``functools.wraps``),
    so typer sees the command's own options.
    """
    inputs, outputs, distinct = tuple(inputs), tuple(outputs), tuple(distinct)

    def decorate(fn: Callable) -> Callable:
        sig = inspect.signature(fn)
        unknown = [n for n in (*inputs, *outputs, *distinct) if n not in sig.parameters]
        if unknown:
            raise TypeError(f"{fn.__name__}: guarded names {unknown} are not parameters")

        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            bound = sig.bind(*args, **kwargs)
            bound.apply_defaults()
            arg = bound.arguments
            check_files({n: arg[n] for n in inputs}, {n: arg[n] for n in outputs}, distinct)
            return fn(*args, **kwargs)

        wrapper.spinid_guard = {"inputs": inputs, "outputs": outputs, "distinct": distinct}
        return wrapper

    return decorate
