"""The installed distribution's version (``pgv.__version__``)."""

from importlib.metadata import PackageNotFoundError, version

#: Name of the distribution on the package index (the command and the import name are ``pgv``).
DISTRIBUTION = "pgv-reef"

try:
    __version__ = version(DISTRIBUTION)
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+unknown"
