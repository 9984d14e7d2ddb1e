"""The ``spinid`` command line: thin wrappers that parse, call the library and print.

Each command group lives in its own module and registers itself on :data:`app`.
Errors that are the input's fault (:class:`spinid.errors.SpinidError`) print one line and
exit non-zero; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import sys

import typer

from spinid import __version__
from spinid.cli.signals import (
    Stopped,
    describe_os_error,
    handled_signals,
    silence_stdout,
    stdout_broken,
)
from spinid.errors import SpinidError

app = typer.Typer(
    name="spinid",
    help="System identification and airframe design for passively self-rotating multirotors.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,   # plain click usage errors: "Error: <one line>", exit 2
    add_completion=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"spinid {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
    debug: bool = typer.Option(False, "--debug", help="Show full tracebacks on errors."),
    max_memory: float = typer.Option(
        None, "--max-memory", metavar="GIB", help="Refuse requests whose memory estimate "
        "exceeds this many GiB [default: $SPINID_MAX_MEMORY_GIB, else 8 GiB capped at half "
        "the RAM]."),
) -> None:
    """spinid: fit, validate and design passively self-rotating multirotors."""
    if max_memory is not None:
        from spinid.limits import set_memory_limit

        set_memory_limit(max_memory)


def _register_commands() -> None:
    from spinid.cli import airframe, fit, logs, metrics, perception, sim, sweep

    for module in (airframe, logs, fit, sim, metrics, sweep, perception):
        module.register(app)


_register_commands()


def main(argv: list[str] | None = None) -> int:
    """Console entry point; returns the process exit code.

    Usage errors (missing argument, malformed number) are click's own: one line, exit 2.
    Input errors and OS errors (naming the path) are one line, exit 2; SIGINT/SIGTERM end
    the run cleanly with 130/143 (:mod:`spinid.cli.signals`).
    """
    args = sys.argv[1:] if argv is None else argv
    debug = "--debug" in args
    if sys.stdout is None:       # started with stdout closed (`>&-`): the result would be lost
        typer.echo("spinid: error: stdout: is closed; nothing could be printed", err=True)
        rc = 2
    else:
        rc = _run(args, debug)
    if argv is None:
        sys.exit(rc)
    return rc


def _run(args: list[str], debug: bool) -> int:
    try:
        with handled_signals():
            app(args=args, prog_name="spinid")   # standalone: click reports usage errors itself
            broken = stdout_broken()
            if broken is not None:
                raise broken
        return 0
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except Stopped as exc:
        typer.echo(f"spinid: stopped by {exc}", err=True)
        return exc.exit_code
    except SpinidError as exc:
        if debug:
            raise
        typer.echo(f"spinid: error: {exc}", err=True)
        return exc.exit_code
    except OSError as exc:
        if debug:
            raise
        if exc.filename is None and stdout_broken() is not None:
            silence_stdout()
        typer.echo(f"spinid: error: {describe_os_error(exc)}", err=True)
        return 2
    except MemoryError:
        if debug:
            raise
        typer.echo("spinid: error: out of memory (see the --max-memory limit)", err=True)
        return 2
    except Exception as exc:  # a bug: still one line unless --debug
        if debug:
            raise
        typer.echo(f"spinid: internal error: {type(exc).__name__}: {exc} "
                   "(re-run with --debug for the traceback)", err=True)
        return 1
