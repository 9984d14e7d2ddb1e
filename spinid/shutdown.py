"""How the ``spinid`` process ends: signals, OS errors and a broken stdout, each one line.

* SIGINT and SIGTERM raise :class:`Stopped` in the main thread, so every ``finally`` and
  context manager runs: worker pools are terminated (:mod:`spinid.design.executor`),
  temporary files and directories are removed (:mod:`spinid.atomic`, the simulator's log
  writer). Further SIGINT/SIGTERM are ignored while that cleanup runs. The exit code is
  ``128 + signal`` (130 for SIGINT, 143 for SIGTERM).
* SIGXFSZ (a file-size limit, ``ulimit -f``) is ignored, so the write fails with ``EFBIG``
  and is reported like any full disk instead of killing the process mid-write.
* :func:`describe_os_error` turns an :class:`OSError` into ``PATH: cause``.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator

HANDLED = (signal.SIGINT, signal.SIGTERM)


class Stopped(BaseException):  # noqa: N818 - not an error: the user asked to stop
    """The process received SIGINT or SIGTERM."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def exit_code(self) -> int:
        """``128 + signal number`` (shell convention)."""
        return 128 + self.signum


def _raise(signum: int, frame) -> None:
    for s in HANDLED:               # one stop: cleanup is not interrupted by a second signal
        signal.signal(s, signal.SIG_IGN)
    raise Stopped(signum)


@contextlib.contextmanager
def handled_signals() -> Iterator[None]:
    """Install the handlers for the block (main thread only), restore the old ones after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.getsignal(s) for s in (*HANDLED, signal.SIGXFSZ)}
    for s in HANDLED:
        signal.signal(s, _raise)
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def describe_os_error(exc: OSError) -> str:
    """``PATH: cause`` for an OS error (``stdout`` when no file name is attached)."""
    where = exc.filename if exc.filename is not None else "stdout"
    return f"{os.fsdecode(where)}: {exc.strerror or exc}"


def stdout_broken() -> OSError | None:
    """The error flushing stdout raises now (closed pipe, full device), or None."""
    try:
        if sys.stdout is not None:
            sys.stdout.flush()
    except OSError as exc:
        return exc
    return None


def silence_stdout() -> None:
    """Point fd 1 at /dev/null so the interpreter's final flush cannot fail again."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
