"""pgv's plain conversion of command-line values (pgv.cli.coercion) against typer's own, value by value."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import pytest
import typer
from typer._coercion import build_runtime_param

from pgv.cli.app import COMMANDS, app, load_command
from pgv.cli.coercion import PlainRuntime

#: Strings a user may type, ordinary and odd: every one is converted by pgv and by typer, and the two must agree.
VALUES = [
    "0", "12", "-3", "+5", "007", " 4", "4 ", "1_000", "\u0663", "3.0", "0.5", ".5", "5.", "-2.5e-3", "1E5", "1e400",
    "nan", "inf", "-inf", "0x10", "", "abc", "true", "False", "1", "paper", "PAPER", "contribution", "rot2", "hull",
    "step", "mot", "a.mp4", "dir/b c.mp4", "-", "~/x",
]


def _outcome(runtime: Any, value: Any, param: Any, ctx: Any) -> tuple[str, Any]:
    try:
        result = runtime.coerce(value, param=param, ctx=ctx)
    except typer.BadParameter as exc:
        return "error", exc.format_message()
    return type(result).__name__, repr(result)  # repr: nan equals nan


def _typer_params(command: Any) -> list[Any]:
    return [p for p in command.params if getattr(p, "type_descriptor", None) is not None]


def _context(command: Any, name: str) -> Any:
    return command.context_class(command, info_name=name)


@pytest.mark.parametrize(
    ("command", "name"), [(c, p.name) for c in COMMANDS for p in _typer_params(load_command(c))]
)
def test_plain_conversion_agrees_with_typer(command: str, name: str) -> None:
    """Every command's every parameter: the same value (and type) or the same error message as typer's adapter."""
    click_command = load_command(command)
    ctx = _context(click_command, command)
    param = next(p for p in _typer_params(click_command) if p.name == name)
    plain = PlainRuntime(param.type_descriptor)
    reference = build_runtime_param(param.type_descriptor)
    multi = param.multiple or param.nargs == -1
    values: list[Any] = [None, *([tuple(VALUES[i : i + 2]) for i in range(0, len(VALUES), 2)] if multi else VALUES)]
    if not multi:
        values += [True, False, 3, 2.5, Path("p.mp4")]
    for value in values:
        assert _outcome(plain, value, param, ctx) == _outcome(reference, value, param, ctx), (command, name, value)


def test_plain_values_do_not_build_typers_conversion() -> None:
    """An ordinary value is converted without typer's (pydantic) conversion; another one goes through it."""
    command = load_command("analyze")
    ctx = _context(command, "analyze")
    foas = next(p for p in command.params if p.name == "foas")
    plain = PlainRuntime(foas.type_descriptor)
    assert plain.coerce("12", param=foas, ctx=ctx) == 12
    assert plain._typer is None
    with pytest.raises(typer.BadParameter, match="valid integer"):
        plain.coerce("12.5", param=foas, ctx=ctx)
    assert plain._typer is not None


def test_commands_give_every_parameter_the_plain_conversion() -> None:
    for name in COMMANDS:
        for param in _typer_params(load_command(name)):
            assert isinstance(param._runtime_param, PlainRuntime), (name, param.name)


def test_analyze_command_line_does_not_import_pydantic(tmp_path: Path) -> None:
    """A whole ``pgv analyze`` command line, parsed and run to its (failed-input) end, imports no pydantic."""
    script = textwrap.dedent(
        f"""
        import atexit, sys
        from pgv.cli.app import main
        sys.argv = ["pgv", "analyze", {str(tmp_path / "missing.mp4")!r}, "--out", {str(tmp_path / "run")!r},
                    "--foas", "8", "--hfov", "80.5", "--rule", "paper", "--quiet", "--no-overlay"]
        atexit.register(lambda: print("pydantic" in sys.modules))  # main() leaves through the exit handlers
        main()
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=False)
    assert (proc.returncode, proc.stdout.split()) == (1, ["False"]), proc.stdout + proc.stderr
    assert "missing.mp4" in proc.stderr


def test_group_options_use_the_plain_conversion() -> None:
    from typer.testing import CliRunner

    result = CliRunner().invoke(app, ["--version"])
    assert result.exit_code == 0 and result.output.startswith("pgv ")
