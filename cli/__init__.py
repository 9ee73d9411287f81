"""The ``pgv`` command line (``pgv.cli``): thin typer commands, each mapping its options onto one core call."""

if __name__ != "pgv.cli":  # this folder installs as pgv.cli; a second copy would split state
    raise ImportError(f"the folder behind {__name__!r} is the package pgv.cli: import it by that name")
