"""The ``pgv`` command line: a thin typer app; each command maps its options onto one core call."""
