"""The ``spinid`` command line: thin wrappers that parse, call the library and print.

Each command group lives in its own module and registers itself on :data:`app`.
Errors that are the input's fault (:class:`spinid.errors.SpinidError`) print one line and
exit non-zero; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import sys

import typer

from spinid import __version__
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
) -> None:
    """spinid: fit, validate and design passively self-rotating multirotors."""


def _register_commands() -> None:
    from spinid.cli import airframe, fit, logs, metrics, perception, sim, sweep

    for module in (airframe, logs, fit, sim, metrics, sweep, perception):
        module.register(app)


_register_commands()


def main(argv: list[str] | None = None) -> int:
    """Console entry point; returns the process exit code.

    Usage errors (missing argument, malformed number) are click's own: one line, exit 2.
    """
    args = sys.argv[1:] if argv is None else argv
    debug = "--debug" in args
    try:
        app(args=args, prog_name="spinid")   # standalone: click reports usage errors itself
        rc = 0
    except SystemExit as exc:
        rc = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except SpinidError as exc:
        if debug:
            raise
        typer.echo(f"spinid: error: {exc}", err=True)
        rc = exc.exit_code
    except Exception as exc:  # a bug: still one line unless --debug
        if debug:
            raise
        typer.echo(f"spinid: internal error: {type(exc).__name__}: {exc} "
                   "(re-run with --debug for the traceback)", err=True)
        rc = 1
    if argv is None:
        sys.exit(rc)
    return rc
