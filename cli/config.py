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

import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pgv.errors import UsageError

__all__ = ["load_config", "resolve"]


def load_config(path: Path | None, command: str) -> dict[str, Any]:
    """Read ``path`` and return the options that apply to ``command`` (keys with underscores).

    Raises
    ------
    UsageError
        If the file is missing, is not valid TOML, or has a non-table entry named like a command.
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
    shared = {_key(k): v for k, v in data.items() if not isinstance(v, dict)}
    section = data.get(command, {})
    if not isinstance(section, dict):
        raise UsageError(f"config file {path}: [{command}] must be a table")
    return {**shared, **{_key(k): v for k, v in section.items()}}


def _key(name: str) -> str:
    return name.replace("-", "_")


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
    merged = dict(config)
    merged.update({k: v for k, v in cli.items() if v is not None})
    return merged
