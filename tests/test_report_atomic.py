"""Reports are written atomically: a failure leaves no output and keeps the previous file."""

from __future__ import annotations

import os

import pytest
from matplotlib.figure import Figure

from spinid import atomic
from spinid.errors import OutputError
from spinid.report import Report


def _report(title: str) -> Report:
    rep = Report(title)
    rep.summary(f"summary of {title}")
    fig = Figure(figsize=(3, 2))
    fig.add_subplot().plot([0, 1], [1, 0])
    rep.figure(fig)
    return rep


def _listing(directory):
    return sorted(p.name for p in directory.iterdir())


def test_write_replaces_and_creates_parents(tmp_path):
    out = tmp_path / "deep" / "dir" / "r.html"
    assert _report("first").write(out) == out
    assert "summary of first" in out.read_text(encoding="utf-8")
    _report("second").write(out)
    text = out.read_text(encoding="utf-8")
    assert "summary of second" in text and "summary of first" not in text
    assert _listing(out.parent) == ["r.html"]
    assert oct(out.stat().st_mode & 0o777) == "0o644"


def test_failure_mid_write_leaves_previous_file(tmp_path, monkeypatch):
    out = tmp_path / "r.html"
    _report("old").write(out)
    old = out.read_bytes()
    seen = {}

    def failing_fsync(fd):
        # the new content has been written into the temporary file by now
        seen["tmp"] = [p for p in _listing(tmp_path) if p.endswith(".tmp")]
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "fsync", failing_fsync)
    with pytest.raises(OutputError, match=r"r\.html: cannot write \(No space left"):
        _report("new").write(out)
    assert len(seen["tmp"]) == 1  # the failure really happened mid-write
    assert out.read_bytes() == old
    assert _listing(tmp_path) == ["r.html"]


def test_failure_mid_write_leaves_no_file(tmp_path, monkeypatch):
    out = tmp_path / "r.html"

    def failing_replace(src, dst):
        raise OSError(18, "Invalid cross-device link")

    monkeypatch.setattr(atomic.os, "replace", failing_replace)
    with pytest.raises(OutputError, match=r"r\.html: cannot write \(Invalid cross-device"):
        _report("new").write(out)
    assert _listing(tmp_path) == []


def test_failure_while_writing_bytes(tmp_path, monkeypatch):
    out = tmp_path / "r.html"
    _report("old").write(out)
    old = out.read_bytes()
    real_fdopen = os.fdopen

    class Truncating:
        """File wrapper that writes half the data, then fails like a full disk."""

        def __init__(self, fh):
            self.fh = fh

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

        def write(self, data):
            self.fh.write(data[: len(data) // 2])
            raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "fdopen", lambda fd, mode: Truncating(real_fdopen(fd, mode)))
    with pytest.raises(OutputError, match="No space left"):
        _report("new").write(out)
    assert out.read_bytes() == old
    assert _listing(tmp_path) == ["r.html"]


def test_render_failure_writes_nothing(tmp_path):
    rep = Report("no summary")
    with pytest.raises(ValueError, match="summary"):
        rep.write(tmp_path / "r.html")
    assert _listing(tmp_path) == []


def test_an_existing_file_keeps_its_mode_and_a_new_one_honours_the_umask(tmp_path):
    """Issue 25: every output used to be forced to 0644 (a 0600 file became world-readable)."""
    private = tmp_path / "private.toml"
    private.write_text("old")
    private.chmod(0o600)
    atomic.atomic_write_text(private, "new")
    assert private.read_text() == "new" and private.stat().st_mode & 0o777 == 0o600
    old = os.umask(0o077)
    try:
        atomic.atomic_write_text(tmp_path / "new.csv", "x")
        _report("r").write(tmp_path / "r.html")
    finally:
        os.umask(old)
    assert (tmp_path / "new.csv").stat().st_mode & 0o777 == 0o600
    assert (tmp_path / "r.html").stat().st_mode & 0o777 == 0o600
    os.umask(0o022)
    try:
        assert atomic.output_mode(tmp_path / "absent") == 0o644
    finally:
        os.umask(old)
