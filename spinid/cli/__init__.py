"""The ``spinid`` command line: thin wrappers that parse, call the library and print.

Each command group lives in its own module and registers itself on :data:`app`.
Errors that are the input's fault (:class:`spinid.errors.SpinidError`) print one line and
exit non-zero; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import sys

import click
import typer

from spinid import __version__
from spinid.errors import SpinidError

app = typer.Typer(
    name="spinid",
    help="System identification and airframe design for passively self-rotating multirotors.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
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
    from spinid.cli import airframe, fit, logs, perception, sim, sweep

    for module in (airframe, logs, fit, sim, sweep, perception):
        module.register(app)


_register_commands()


def main(argv: list[str] | None = None) -> int:
    """Console entry point; returns the process exit code."""
    args = sys.argv[1:] if argv is None else argv
    debug = "--debug" in args
    try:
        rc = app(args=args, prog_name="spinid", standalone_mode=False)
    except click.exceptions.Exit as exc:
        rc = exc.exit_code
    except click.ClickException as exc:
        exc.show()
        rc = exc.exit_code
    except click.exceptions.Abort:
        typer.echo("spinid: aborted", err=True)
        rc = 130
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
    rc = rc if isinstance(rc, int) else 0
    if argv is None:
        sys.exit(rc)
    return rc
