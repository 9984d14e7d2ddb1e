"""Cross-links between the reports of one job (``spinid link-reports``, ``make reproduce``).

Every report page carries an empty ``<!--spinid:related-->...<!--/spinid:related-->`` slot in
its navigation bar (:mod:`spinid.report.template`). :func:`link_reports` fills the slot of each
given report with links to the others (relative paths, so a directory of reports stays
self-contained when moved or archived) and rewrites each file atomically. Reports are linked
after the job, because a step that runs first (the fit) cannot know which later steps ran.
"""

from __future__ import annotations

import html
import os
import re
from collections.abc import Sequence
from pathlib import Path

from spinid.atomic import atomic_write_bytes
from spinid.errors import SpinidError

_SLOT = re.compile(r"<!--spinid:related-->.*?<!--/spinid:related-->", re.S)
_TITLE = re.compile(r"<title>(.*?)</title>", re.S)


def _read(path: Path) -> str:
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise SpinidError(f"{path}: not a spinid HTML report (not UTF-8 text)") from None
    if not _SLOT.search(text):
        raise SpinidError(f"{path}: not a spinid HTML report (no related-reports slot in its "
                          "navigation bar)")
    return text


def _href(target: Path, page: Path) -> str:
    """``target`` relative to the directory of ``page`` (POSIX separators)."""
    return Path(os.path.relpath(target, page.parent)).as_posix()


def link_reports(paths: Sequence[str | os.PathLike]) -> list[Path]:
    """Link each report to every other one (module docstring); returns the files rewritten.

    Raises
    ------
    SpinidError
        A path is not a spinid report (checked for all before any file is rewritten), or is
        given twice.
    """
    files = [Path(p) for p in paths]
    if len({f.resolve() for f in files}) != len(files):
        raise SpinidError("link-reports: a report is given twice")
    pages = {f: _read(f) for f in files}
    titles = {f: html.unescape(m.group(1)).strip() if (m := _TITLE.search(t)) else f.name
              for f, t in pages.items()}
    for f, text in pages.items():
        links = "".join(
            f'<a class="related" href="{html.escape(_href(o, f))}" '
            f'title="{html.escape(titles[o])}">{html.escape(o.stem)} report</a>'
            for o in files if o != f)
        slot = f"<!--spinid:related-->{links}<!--/spinid:related-->"
        atomic_write_bytes(f, _SLOT.sub(lambda _m, s=slot: s, text, count=1).encode("utf-8"))
    return files
