"""pgv's version: the one place it is stated (``pyproject.toml`` reads it from here when the package is built).

Read without looking up the installed metadata, so ``pgv --version`` costs nothing; ``tests/test_api.py`` checks
that the metadata agrees.
"""

__version__ = "0.2.0"

#: Name of the distribution on the package index (the command and the import name are ``pgv``).
DISTRIBUTION = "pgv-reef"
