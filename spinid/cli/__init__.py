"""The ``spinid`` command line: thin wrappers that parse, call the library and print.

Each command group lives in its own module and registers itself with ``register(app)``. The
modules load lazily (:class:`LazyGroup`, table :data:`COMMANDS`): ``spinid --help`` imports
none of them and ``spinid <command>`` only the module of that command, which itself imports
the library inside the command function, so each command loads only what it needs.
Errors that are the input's fault (:class:`spinid.errors.SpinidError`) print one line and
exit non-zero; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import importlib
import sys
import warnings

import typer
import typer.main
from typer.core import TyperGroup

from spinid import __version__
from spinid.errors import SpinidError
from spinid.shutdown import (
    Stopped,
    describe_os_error,
    handled_signals,
    silence_stdout,
    stdout_broken,
)

#: command -> (module of :mod:`spinid.cli` registering it, the start of its help for the
#: ``--help`` listing, which shows about this much); a test checks each is the start of the
#: command's own docstring, so a docstring may grow without touching this table
COMMANDS: dict[str, tuple[str, str]] = {
    "inspect": ("logs", "Show topics, types, counts, rates, duration"),
    "ingest": ("logs", "Read logs into one canonical flight table"),
    "simulate": ("sim", "Simulate a closed-loop flight"),
    "simulate-bench": ("sim", "Simulate a static thrust-stand sweep of one rotor"),
    "metrics": ("metrics", "Position RMSE, INDI correction, thrust utilisation"),
    "plot": ("plot", "Plot canonical-table signals of one or more logs as one offline"),
    "sweep-alpha": ("sweep", "Sweep the rear-arm parameter alpha and select it"),
    "calibrate-uncertainty": ("sweep", "Fit ONE uncertainty profile to several prototypes'"),
    "screen-mechanisms": ("screen", "Screen the registered mechanisms: which make tracking"),
    "fov": ("perception", "Swept-FoV envelope, S_FoV, refresh and obstacle capture"),
    "coverage": ("perception", "Relative coverage C_3D, C_3m and time-normalised rates"),
    "airframe": ("airframe", "Inspect and check airframe description files."),
    "fit": ("fit", "Identify model parameters (paper Sec. IV-B)."),
    "validate": ("fit", "Validate identified models on held-out logs (Sec. VI-C)."),
    "link-reports": ("reports", "Link the HTML reports of one job to each other"),
}
#: settings of the root app and of every command module's commands
_SETTINGS = {"pretty_exceptions_enable": False, "add_completion": False,
             "rich_markup_mode": None}   # plain click usage errors: "Error: <one line>", exit 2


def module_commands(module: str) -> dict:
    """The click commands that ``spinid.cli.<module>.register`` adds, by name."""
    sub = typer.Typer(**_SETTINGS)
    importlib.import_module(f"spinid.cli.{module}").register(sub)
    return dict(typer.main.get_group(sub).commands)


class LazyGroup(TyperGroup):
    """Root group that imports a command's module only when the command is looked up;
    ``--help`` lists :data:`COMMANDS` without importing any."""

    def list_commands(self, ctx) -> list[str]:
        return list(COMMANDS)

    def get_command(self, ctx, cmd_name: str):
        if cmd_name in COMMANDS and cmd_name not in self.commands:
            self.commands.update(module_commands(COMMANDS[cmd_name][0]))
        return super().get_command(ctx, cmd_name)

    def format_commands(self, ctx, formatter) -> None:
        from typer._click.utils import make_default_short_help

        limit = formatter.width - 6 - max(map(len, COMMANDS))
        with formatter.section("Commands"):
            formatter.write_dl([(name, make_default_short_help(
                text if text.endswith(".") else f"{text}...", limit))
                for name, (_, text) in COMMANDS.items()])


app = typer.Typer(
    name="spinid",
    help="System identification and airframe design for passively self-rotating multirotors.",
    no_args_is_help=True,
    cls=LazyGroup,
    **_SETTINGS,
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


def main(argv: list[str] | None = None) -> int:
    """Console entry point; returns the process exit code.

    Usage errors (missing argument, malformed number) are click's own: one line, exit 2.
    Input errors and OS errors (naming the path) are one line, exit 2; SIGINT/SIGTERM end
    the run cleanly with 130/143 (:mod:`spinid.shutdown`).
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


def one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """``warnings.showwarning`` of the CLI: ``spinid: warning: <message>`` on one line of
    stderr (Python's default adds the source location and line; library messages may span
    lines or carry raw bytes)."""
    text = " ".join(str(message).split())
    typer.echo(f"spinid: warning: {text}", err=True)


def _run(args: list[str], debug: bool) -> int:
    with warnings.catch_warnings():
        if not debug:
            warnings.showwarning = one_line_warning
        return _run_command(args, debug)


def _run_command(args: list[str], debug: bool) -> int:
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
