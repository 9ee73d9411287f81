"""Options shared through a TOML config file (``--config pgv.toml``): command line > file > defaults.

The file holds option names as keys (``foas = 10``, ``rule = "contribution"``; dashes or underscores),
either at the top level (shared by every command) or in a table named after the command
(``[analyze]``, ``[batch]``), which wins over the top level::

    hfov = 100
    [analyze]
    foas = 12
    rule = "contribution"

Every command declares its options with a default of ``None``; :func:`resolve` fills in what the command
line left unset from the file, then from the defaults of :mod:`pgv.perceptibility.params`.
"""

from __future__ import annotations

import importlib
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pgv.errors import UsageError

__all__ = ["COMMAND_TABLES", "check_values", "load_config", "resolve"]

#: The tables a config file may have: one per command that reads the file.
COMMAND_TABLES = ("analyze", "batch")


def load_config(path: Path | None, command: str) -> dict[str, Any]:
    """Read ``path`` and return the options that apply to ``command`` (keys with underscores).

    Raises
    ------
    UsageError
        If the file is missing, is not valid TOML, has a table not named after a command (``[analyse]``), or a
        non-table entry named like a command.
    """
    if path is None:
        return {}
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UsageError(f"config file {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"config file {path} cannot be read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"config file {path} is not valid TOML: {exc}") from None
    tables = sorted(k for k, v in data.items() if isinstance(v, dict) and k not in COMMAND_TABLES)
    if tables:
        raise UsageError(f"config file {path}: unknown table [{tables[0]}] (tables are named after a command: "
                         f"{', '.join(f'[{c}]' for c in COMMAND_TABLES)})")
    shared = {_key(k): v for k, v in data.items() if not isinstance(v, dict)}
    section = data.get(command, {})
    if not isinstance(section, dict):
        raise UsageError(f"config file {path}: [{command}] must be a table")
    return {**shared, **{_key(k): v for k, v in section.items()}}


def _key(name: str) -> str:
    return name.replace("-", "_")


#: Config keys that have no command-line option (they shape the analysis all the same): their kind of value.
CONFIG_ONLY: dict[str, str] = {"pitch_kp": "float", "pitch_kd": "float", "aim": "str", "derivative": "str"}
_KINDS = {"int": "an integer", "float": "a number", "str": "a string", "Path": "a path (a string)",
          "bool": "true or false"}


def _kind(param: Any) -> tuple[str, tuple[str, ...], bool]:
    """(kind, choices, several) of a command-line option: what a config value for it must be."""
    descriptor = getattr(param, "type_descriptor", None)
    choices = tuple(str(c) for c in (getattr(descriptor, "choices", None) or ())) if descriptor else ()
    if getattr(param, "is_flag", False):
        return "bool", (), False
    bare = param.bare_type() if hasattr(param, "bare_type") else "str"
    several = bool(getattr(param, "multiple", False))
    if several and bare.startswith("list[") and bare.endswith("]"):
        bare = bare[5:-1]
    return ("str" if choices else bare), choices, several


def _fits(value: Any, kind: str) -> bool:
    if kind == "bool":
        return isinstance(value, bool)
    if isinstance(value, bool):  # a TOML true is not the integer 1
        return False
    if kind == "int":
        return isinstance(value, int)
    if kind == "float":
        return isinstance(value, (int, float))
    return isinstance(value, str)


def check_values(config: Mapping[str, Any], params: Mapping[str, Any], source: str) -> None:
    """Check each config value as the command line checks its option: the same type, the same choices.

    Parameters
    ----------
    config : mapping
        Key -> value from :func:`load_config`.
    params : mapping
        Option name -> the command's click parameter (:func:`command_params`); keys of :data:`CONFIG_ONLY` need none.
    source : str
        The config file's name, for the message.

    Raises
    ------
    UsageError
        Naming the file and the key: ``foas = 3.7`` is not an integer, ``rule = "pape"`` not one of the rules.
    """
    for key, value in config.items():
        if key in params:
            kind, choices, several = _kind(params[key])
        elif key in CONFIG_ONLY:
            kind, choices, several = CONFIG_ONLY[key], (), False
        else:
            continue
        values = value if several and isinstance(value, list) else [value]
        expected = _KINDS.get(kind, kind) + (" or a list of them" if several else "")
        if choices:
            expected = f"one of {', '.join(choices)}"
        if not values or not all(_fits(v, kind) and (not choices or v in choices) for v in values):
            raise UsageError(f"config file {source}: {key} = {_toml(value)} must be {expected}")


def _toml(value: Any) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    return str(value)


def command_params() -> dict[str, Any]:
    """The options of the command being run, by name (empty outside a command, e.g. in a test calling resolve)."""
    import typer

    click_globals = importlib.import_module(typer.BadParameter.__module__.rsplit(".", 1)[0] + ".globals")
    ctx = click_globals.get_current_context(silent=True)
    if ctx is None or ctx.command is None:
        return {}
    return {p.name: p for p in ctx.command.params if p.name}


def resolve(cli: Mapping[str, Any], config: Mapping[str, Any], known: set[str], source: str) -> dict[str, Any]:
    """Merge command-line values over config values; ``None`` on the command line means "not given".

    Parameters
    ----------
    cli : mapping
        Option name -> value as parsed (``None`` when the option was not given).
    config : mapping
        Option name -> value from :func:`load_config`.
    known : set of str
        Option names the command accepts; an unknown key in the config file is a usage error, since a
        typo there would otherwise be ignored silently.
    source : str
        The config file's name, for the error message.
    """
    unknown = sorted(set(config) - known)
    if unknown:
        raise UsageError(f"config file {source}: unknown option(s) {', '.join(unknown)}")
    check_values(config, command_params(), source)
    merged = dict(config)
    merged.update({k: v for k, v in cli.items() if v is not None})
    return merged
