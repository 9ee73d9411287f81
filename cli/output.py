"""What a command prints on stdout: results, and with ``--json`` exactly one JSON document (design §11).

Commands print their ``--json`` document with :func:`print_json`; when a command fails before it has printed one,
the command line prints ``{"error": ..., "exit_code": ...}`` instead (:mod:`pgv.cli.app`), so ``--json`` always
gives one JSON document on stdout. Progress, warnings and errors go to stderr.
"""

from __future__ import annotations

import json
from typing import Any

import typer

__all__ = ["json_printed", "print_json", "print_json_text", "reset"]

_printed: list[bool] = [False]


def print_json(document: Any) -> None:
    """Print ``document`` as indented JSON on stdout, once per command line."""
    typer.echo(json.dumps(document, indent=2))
    _printed[0] = True


def print_json_text(text: str) -> None:
    """Print a JSON document already serialized (``text``) on stdout."""
    typer.echo(text, nl=not text.endswith("\n"))
    _printed[0] = True


def json_printed() -> bool:
    """Whether the command being run has printed its JSON document."""
    return _printed[0]


def reset() -> None:
    """Forget the previous command line's document (a new one starts)."""
    _printed[0] = False
