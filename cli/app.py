"""The typer application behind ``pgv`` and ``python -m pgv``.

Every command module registers one command here. Errors never surface as tracebacks: :class:`PgvGroup`
turns them into one line on stderr and the exit code of SPEC §11 (0 success, 1 an input failed,
2 usage error, 130 interrupted). Set ``PGV_DEBUG=1`` to see the traceback of an unexpected error.
"""

from __future__ import annotations

import os
import sys
import traceback
from typing import Annotated, Any

import typer
from typer.core import TyperGroup

from cli import analyze, batch, evaluate, plot, simulate
from pgv import __version__
from pgv.errors import PgvError

# Typer >= 0.20 vendors its own copy of click; take the exception classes from wherever typer's come from.
_click = sys.modules[typer.BadParameter.__module__]


def _fail(message: str, code: int) -> None:
    line = " ".join(part.strip() for part in message.splitlines() if part.strip())  # OpenCV errors span lines
    typer.echo(f"pgv: {line}", err=True)
    sys.exit(code)


class PgvGroup(TyperGroup):
    """Typer group whose ``main`` reports every failure as one line (also under ``CliRunner``)."""

    def main(self, *args: Any, standalone_mode: bool = True, **kwargs: Any) -> Any:
        try:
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
            if os.environ.get("PGV_DEBUG"):
                traceback.print_exc()
            _fail(f"internal error: {type(exc).__name__}: {exc} (set PGV_DEBUG=1 for details)", 1)
        code = rv if isinstance(rv, int) else 0
        if standalone_mode:
            sys.exit(code)
        return code


app = typer.Typer(
    cls=PgvGroup,
    name="pgv",
    help="Analyze underwater dive videos: visual attention, FOA tracking, motion-perceptibility classification.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)
app.command("analyze")(analyze.analyze)
app.command("plot")(plot.plot)
app.command("batch")(batch.batch)
app.command("simulate")(simulate.simulate)
app.command("evaluate")(evaluate.evaluate)


def _version(value: bool) -> None:
    if value:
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
    """Console-script entry point (``pgv``)."""
    app(prog_name="pgv")
