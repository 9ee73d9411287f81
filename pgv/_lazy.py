"""Lazy re-exports for package ``__init__`` modules (PEP 562), so that importing a package costs nothing.

``pgv --help`` imports :mod:`pgv.cli`, which imports :mod:`pgv` and :mod:`pgv.perceptibility.params`: their
packages' ``__init__`` must not pull in numpy, OpenCV or scipy. A name is imported from its module the first
time it is asked for.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(package: str, exports: Mapping[str, str]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``__getattr__`` and ``__dir__`` for ``package``, where ``exports`` maps each public name to its module.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : mapping of str to str
        Public name -> module that defines it, relative to ``package`` (e.g. ``{"Camera": "camera"}``).
    """

    def getattr_(name: str) -> Any:
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{module}"), name)
        importlib.import_module(package).__dict__[name] = value  # later look-ups skip __getattr__
        return value

    def dir_() -> list[str]:
        return sorted({*importlib.import_module(package).__dict__, *exports})

    return getattr_, dir_
