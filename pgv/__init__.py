"""pgv: batch analyzer for underwater dive videos (motion perceptibility for visual AUV guidance).

The distribution ships four packages: ``perceptibility`` (the pure core), ``reports`` (files, figures,
video), ``cli`` (the ``pgv`` command) and this one, which holds the version and ``python -m pgv``.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("pgv")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
