"""What a run writes and draws (``pgv.reports``): the CSV tables and their one schema, the run manifest, the
run-folder reader, the figures, the frame annotations and the overlay video (docs/design.md, "Layout")."""

if __name__ != "pgv.reports":  # this folder installs as pgv.reports; a second copy would split state
    raise ImportError(f"the folder behind {__name__!r} is the package pgv.reports: import it by that name")
