"""The typer application behind ``pgv`` and ``python -m pgv``.

Commands are loaded lazily: :data:`COMMANDS` names each command's module and its line in ``pgv --help``, and a
command's module is imported only when that command runs (or its help, or its completion, is asked for), so
``pgv --help``, ``pgv --version`` and a usage error cost little more than importing typer (docs/design.md §11;
``benchmarks/bench_startup.py``). Errors never surface as tracebacks: :class:`PgvGroup` turns them into one line
on stderr and the exit code of design §11 (0 success, 1 an input failed, 2 usage error, 130 interrupted). Set
``PGV_DEBUG=1`` to see the traceback of an unexpected error.
"""

from __future__ import annotations

import importlib
import os
import sys
import traceback
from typing import Annotated, Any

import typer
from typer.core import TyperArgument, TyperCommand, TyperGroup, TyperOption

from pgv.cli import output
from pgv.cli.coercion import use_plain_values
from pgv.errors import PgvError
from pgv.native_threads import one_thread_each
from pgv.signals import terminate_as_interrupt

#: The commands, in the order ``pgv --help`` lists them: name -> (module under pgv.cli, its line in the listing).
#: Each module defines a function of the command's name.
COMMANDS: dict[str, tuple[str, str]] = {
    "analyze": ("analyze", "Analyze dive videos: attention, FOA tracking, hull classification, servo; a run folder "
                "per video."),
    "plot": ("plot", "Draw a run's figures: the paper's Fig. 5-9 per segment, overall perceptibility and the servo."),
    "batch": ("batch", "Analyze a dive archive in parallel: complete runs skipped, failures kept apart, a summary."),
    "simulate": ("simulate", "Render a synthetic reef approach with its ground truth (open or closed loop)."),
    "evaluate": ("evaluate", "Measure a run against its dive's truth: tracking, attention, exit prediction, servo."),
    "export": ("export", "Export runs' FOA tracks and tables: VIAME CSV (DIVE), MOTChallenge, Parquet."),
    "report": ("report", "Write the HTML page of a run (RUN/report.html) or of a batch (BATCH/index.html)."),
}

# Typer >= 0.20 vendors its own copy of click; take the exception classes from wherever typer's come from.
_click = sys.modules[typer.BadParameter.__module__]


def _fail(message: str, code: int) -> None:
    line = " ".join(part.strip() for part in message.splitlines() if part.strip())  # OpenCV errors span lines
    line = line.replace("Value error, ", "")  # typer's prefix on a refused choice
    typer.echo(f"pgv: {line}", err=True)
    if _wants_json() and not output.json_printed():  # --json: a JSON document on stdout, whatever happened
        output.print_json({"error": line.split(": ", 1)[1] if ": " in line else line, "exit_code": code})
    sys.exit(code)


def _wants_json() -> bool:
    """Whether the command line asked for --json (before a ``--``), read from the arguments being parsed."""
    args = _ARGS[-1] if _ARGS else sys.argv[1:]
    head = args[: args.index("--")] if "--" in args else args
    return "--json" in head


#: The arguments of the command lines being run (a stack: CliRunner may nest).
_ARGS: list[list[str]] = []

#: Metavar of an option's value by its type, in click's spelling (``--foas INTEGER``).
_TYPE_METAVARS = {"int": "INTEGER", "float": "FLOAT", "str": "TEXT", "Path": "PATH", "bool": "BOOLEAN"}


class _Argument(TyperArgument):
    """An argument shown as its metavar alone: ``VIDEO...`` (not ``{videos}...``, ``videos... <list[Path]>``)."""

    def _rich_display_name(self) -> str:
        name = self.metavar or (self.name or "").upper()
        return name if self.nargs == 1 or name.endswith("...") else f"{name}..."

    def _usage_display_name(self) -> str:
        name = self._rich_display_name()
        return name if self.required else f"[{name}]"

    def display_type_rich(self, ctx: Any) -> str:
        return ""

    def get_error_hint(self, ctx: Any = None) -> str:
        return f"'{self._rich_display_name()}'"


class _Option(TyperOption):
    """An option whose value is shown by its metavar, its choices, or click's type name (``--foas INTEGER``)."""

    def display_type_rich(self, ctx: Any) -> str:
        if self.metavar:
            return self.metavar
        descriptor = self.type_descriptor
        if descriptor.is_choice:
            return "[" + "|".join(str(c) for c in descriptor.choices or ()) + "]"
        bare = self.bare_type()
        if bare.startswith("list[") and bare.endswith("]"):
            bare = bare[5:-1]
        return _TYPE_METAVARS.get(bare, bare.upper())


class _Command(TyperCommand):
    """A command whose help option, made when a command line is parsed, converts its value as the others do."""

    def get_help_option(self, ctx: Any) -> Any:
        return use_plain_values(super().get_help_option(ctx))


def _clean_metavars(command: Any) -> Any:
    if type(command) is TyperCommand:
        command.__class__ = _Command
    for param in command.params:
        use_plain_values(param)
        if type(param) is TyperArgument:
            param.__class__ = _Argument
        elif type(param) is TyperOption:
            param.__class__ = _Option
    return command
def _interrupted(exc: BaseException) -> bool:
    """Whether ``exc`` was raised while handling, or because of, a KeyboardInterrupt (its cause or context chain)."""
    seen: set[int] = set()
    link: BaseException | None = exc
    while link is not None and id(link) not in seen:
        if isinstance(link, KeyboardInterrupt):
            return True
        seen.add(id(link))
        link = link.__cause__ or link.__context__
    return False


def load_command(name: str) -> Any:
    """The click command ``name``, built from its module (imported now)."""
    module, short_help = COMMANDS[name]
    function = getattr(importlib.import_module(f"pgv.cli.{module}"), name)
    one = typer.Typer(add_completion=False, pretty_exceptions_enable=False, rich_markup_mode=None)
    one.command(name, short_help=short_help, context_settings={"help_option_names": ["-h", "--help"]})(function)
    return _clean_metavars(typer.main.get_command(one))


class PgvGroup(TyperGroup):
    """Typer group whose commands load lazily and whose ``main`` reports every failure as one line."""

    def list_commands(self, ctx: Any) -> list[str]:
        return list(COMMANDS)

    def get_help_option(self, ctx: Any) -> Any:
        return use_plain_values(super().get_help_option(ctx))

    def get_command(self, ctx: Any, cmd_name: str) -> Any:
        return load_command(cmd_name) if cmd_name in COMMANDS else None

    def format_commands(self, ctx: Any, formatter: Any) -> None:
        with formatter.section("Commands"):  # from the table: listing the commands imports none of them
            formatter.write_dl([(name, line) for name, (_, line) in COMMANDS.items()])

    def main(self, *args: Any, standalone_mode: bool = True, **kwargs: Any) -> Any:
        arguments = kwargs.get("args", args[0] if args else None)
        for param in self.params:  # the group's own options (--version, completion): values as the commands'
            use_plain_values(param)
        _ARGS.append(list(arguments) if arguments is not None else sys.argv[1:])
        output.reset()
        try:
            return self._main(*args, standalone_mode=standalone_mode, **kwargs)
        finally:
            _ARGS.pop()

    def _main(self, *args: Any, standalone_mode: bool = True, **kwargs: Any) -> Any:
        try:
            with terminate_as_interrupt():  # SIGTERM unwinds every command like Ctrl-C: temporary files removed
                rv = super().main(*args, standalone_mode=False, **kwargs)
        except _click.NoArgsIsHelpError as exc:
            typer.echo(exc.ctx.get_help() if exc.ctx else str(exc), err=True)
            sys.exit(2)
        except _click.UsageError as exc:
            hint = f" (see '{exc.ctx.command_path} --help')" if exc.ctx is not None else ""
            _fail(f"usage error: {exc.format_message()}{hint}", 2)
        except (typer.Abort, KeyboardInterrupt):
            _fail("interrupted", 130)
        except PgvError as exc:
            _fail(f"error: {exc}", exc.exit_code)
        except _click.ClickException as exc:
            _fail(f"error: {exc.format_message()}", exc.exit_code)
        except Exception as exc:  # the last line of defence: never a traceback
            if _interrupted(exc):  # a library that wrapped the KeyboardInterrupt of a Ctrl-C or SIGTERM
                _fail("interrupted", 130)
            if os.environ.get("PGV_DEBUG"):
                traceback.print_exc()
            _fail(f"internal error: {type(exc).__name__}: {exc} (set PGV_DEBUG=1 for details)", 1)
        code = rv if isinstance(rv, int) else 0
        if code == 130:  # typer turns a KeyboardInterrupt in a command (Ctrl-C, SIGTERM) into 130, silently
            _fail("interrupted", 130)
        if standalone_mode:
            sys.exit(code)
        return code


app = typer.Typer(
    cls=PgvGroup,
    name="pgv",
    help="Analyze underwater dive videos: visual attention, FOA tracking, motion-perceptibility classification.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version(value: bool) -> None:
    if value:
        from pgv._version import __version__

        typer.echo(f"pgv {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit."),
    ] = False,
) -> None:
    """pgv: motion perceptibility for visual AUV guidance, on dive videos."""


def main() -> None:
    """Console-script entry point (``pgv``, ``python -m pgv``): runs the command, then leaves without tearing down.

    The native libraries' thread pools are set to one thread first (:mod:`pgv.native_threads`), before a command
    imports numpy.

    Once the command has returned, every output is closed and in place (pgv writes through
    :mod:`pgv.atomic`), so the interpreter's teardown (freeing numpy, OpenCV, PyAV and every module one by one,
    ~0.05–0.1 s after an analysis) is skipped: the other threads are waited for, the exit handlers run (``atexit``:
    pools, temporary folders, ``weakref.finalize``), both streams are flushed, and the process exits with the
    command's code.
    """
    one_thread_each()  # before any command imports numpy: pgv's parallelism is processes (pgv.native_threads)
    try:
        app(prog_name="pgv")
        code: int = 0
    except SystemExit as exc:
        if exc.code is None or isinstance(exc.code, int):
            code = exc.code or 0
        else:  # sys.exit("message"): printed, exit 1, as the interpreter does
            print(exc.code, file=sys.stderr)
            code = 1
    _leave(code)


def _leave(code: int) -> None:
    """What the interpreter does at exit before its teardown, then ``os._exit(code)`` (see :func:`main`): the
    threads' exit hooks and a join of every non-daemon thread (``threading._shutdown``: a pool's pending work is
    finished, as on a normal exit), the exit handlers, and both streams flushed."""
    import atexit
    import threading

    try:
        threading._shutdown()  # type: ignore[attr-defined]
        atexit._run_exitfuncs()
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):  # a closed pipe (pgv ... | head): nothing more can be said
                pass
        os._exit(code)
