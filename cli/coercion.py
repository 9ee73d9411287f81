"""Command-line values converted without building pydantic validators (start-up of every command).

Typer 0.29 converts each parameter's value through a pydantic ``TypeAdapter`` built on first use; importing
pydantic and building the adapters of ``pgv analyze``'s ~25 options costs ~0.15 s a command, more than decoding
a 100-frame HD clip (``benchmarks/bench_startup.py``, ``benchmarks/bench_throughput.py``). pgv's options take only
plain values: ``str``, ``int``, ``float``, ``bool``, ``Path``, a ``Literal`` choice, or a list of one of these, with
no range, parser or path check. :class:`PlainRuntime` converts the values that have one obvious meaning (``"12"``
for an ``int``, ``"0.5"`` or ``"1e-3"`` for a ``float``, a choice spelled exactly, a non-empty path) itself, to what
typer's adapter returns for them, and hands every other value, and every other kind of parameter, to typer's own
conversion: its results and its error messages stay typer's (``tests/test_cli_coercion.py`` compares the two on
every parameter of every command). It builds on typer's runtime-conversion classes (``typer._coercion``), which
is why typer is pinned to the tested minor release (pyproject.toml).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Literal, get_args, get_origin

from typer._coercion import RuntimeParam, TypeDescriptor, build_runtime_param

__all__ = ["PlainRuntime", "use_plain_values"]

#: Integers and decimal floats as typed on a command line, ASCII only (anything else goes to typer).
_INT = re.compile(r"[+-]?[0-9]+\Z")
_FLOAT = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\Z")
#: A value :func:`_convert` leaves to typer.
_TYPER = object()


def _convert(kind: Any, value: Any) -> Any:
    """``value`` as the parameter's ``kind`` if it has one obvious meaning, else :data:`_TYPER`."""
    if kind is str:
        return value if isinstance(value, str) else _TYPER
    if kind is bool:  # a flag's value (typer itself converts the strings of a boolean option)
        return value if isinstance(value, bool) else _TYPER
    if kind is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        return int(value) if isinstance(value, str) and _INT.match(value) else _TYPER
    if kind is float:
        if isinstance(value, float):
            return value
        if isinstance(value, int) and not isinstance(value, bool):
            return float(value)
        return float(value) if isinstance(value, str) and _FLOAT.match(value) else _TYPER
    if kind is Path:
        if isinstance(value, Path):
            return value
        return Path(value) if isinstance(value, str) and value and "\0" not in value else _TYPER
    if isinstance(kind, frozenset):  # a Literal's choices, spelled exactly
        return value if isinstance(value, str) and value in kind else _TYPER
    return _TYPER


def _kind(annotation: Any) -> Any:
    """What :func:`_convert` takes for a leaf annotation, or None where typer must convert."""
    if annotation in (str, bool, int, float, Path):
        return annotation
    if get_origin(annotation) is Literal and all(isinstance(c, str) for c in get_args(annotation)):
        return frozenset(get_args(annotation))
    return None


def _plain_kind(descriptor: TypeDescriptor) -> tuple[Any, bool] | None:
    """``(kind, is_list)`` of a parameter whose values :class:`PlainRuntime` can convert, or None (then it converts
    only a missing value, None, itself)."""
    info = descriptor.parameter_info
    if (
        descriptor.is_file or info.parser is not None or info.min is not None or info.max is not None
        or info.exists or info.resolve_path or info.path_type is not None or info.allow_dash
        or not info.case_sensitive or not info.file_okay or not info.dir_okay or info.writable or not info.readable
    ):
        return None
    annotation = descriptor.annotation
    if get_origin(annotation) is list and len(get_args(annotation)) == 1:
        kind = _kind(get_args(annotation)[0])
        return None if kind is None else (kind, True)
    kind = _kind(annotation)
    return None if kind is None else (kind, False)


class PlainRuntime(RuntimeParam):
    """Typer's runtime conversion of one parameter, with plain values converted here (module docstring).

    Typer's own conversion (:func:`typer._coercion.build_runtime_param`) is built only for a value this one leaves
    to it; then the result, or the error, is typer's. A missing value (None) is converted as typer does, to ``()``
    for a parameter of several values and None otherwise, whatever the parameter.
    """

    def __init__(self, descriptor: TypeDescriptor) -> None:
        object.__setattr__(self, "parameter_info", descriptor.parameter_info)
        object.__setattr__(self, "annotation", descriptor.annotation)
        object.__setattr__(self, "_descriptor", descriptor)
        object.__setattr__(self, "_plain", _plain_kind(descriptor))
        object.__setattr__(self, "_typer", None)

    def _typer_param(self) -> RuntimeParam:
        if self._typer is None:
            object.__setattr__(self, "_typer", build_runtime_param(self._descriptor))
        return self._typer

    def coerce(self, value: Any, param: Any, ctx: Any) -> Any:
        multi = param.multiple or param.nargs == -1
        if value is None:  # as typer's RuntimeParam.coerce
            return () if multi else None
        if self._plain is not None and not (isinstance(value, str) and multi):
            kind, is_list = self._plain
            if getattr(ctx, "token_normalize_func", None) is None:
                if is_list and isinstance(value, (list, tuple)):
                    items = [_convert(kind, item) for item in value]
                    if all(item is not _TYPER for item in items):
                        return items
                elif not is_list:
                    one = _convert(kind, value)
                    if one is not _TYPER:
                        return one
        return self._typer_param().coerce(value, param=param, ctx=ctx)

    def _coerce_value(self, value: Any, param: Any, ctx: Any) -> Any:
        return self._typer_param()._coerce_value(value, param=param, ctx=ctx)


def use_plain_values(param: Any) -> Any:
    """Give the typer parameter ``param`` a :class:`PlainRuntime`, unless it has its conversion already (or is not
    a typer parameter); returns ``param``."""
    if getattr(param, "type_descriptor", None) is not None and getattr(param, "_runtime_param", 0) is None:
        param._runtime_param = PlainRuntime(param.type_descriptor)
    return param
