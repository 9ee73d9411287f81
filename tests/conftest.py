"""Settings of the whole test session: the order in which ``make test``'s workers are handed the test files."""

from __future__ import annotations

from collections import Counter

import pytest


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under pytest-xdist, put the files that hold a ``slow`` test first; elsewhere keep the collection order.

    ``make test`` runs the suite on every CPU with ``--dist loadfile``: a file runs whole on one worker, and a worker
    is handed the next file in this order when it is nearly done with its own. A long file handed out last keeps one
    worker busy while the others have nothing left to do. xdist's own order (files with the most tests first) puts
    the long files of one or a few tests (``slow``: the fuzzing, the accuracy runs, the browser) last; here they go
    first, then the other files in xdist's order, so the short few-test files fill in at the end. Every worker
    collects the same files and sorts them the same way (a stable sort on the file only, so each file's tests keep
    their order), as xdist requires; ``--no-loadscope-reorder`` (pyproject.toml) keeps xdist from re-sorting them.

    Parameters
    ----------
    config : pytest.Config
        The session's configuration; ``config.workerinput`` exists only in an xdist worker.
    items : list of pytest.Item
        The collected tests, sorted in place.
    """
    if not hasattr(config, "workerinput"):
        return
    slow_files = {item.path for item in items if item.get_closest_marker("slow") is not None}
    tests_in = Counter(item.path for item in items)
    items.sort(key=lambda item: (item.path not in slow_files, -tests_in[item.path]))
