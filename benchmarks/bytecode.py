"""Make sure the pgv a benchmark times runs from current bytecode, as an installed pgv does.

A regular installation (``pip install .``) compiles every module once, at install time. An editable one (``make``'s
``.venv``) leaves that to the first import, and where ``PYTHONDONTWRITEBYTECODE`` is set (some CI images and
sandboxes set it) the interpreter never writes the ``.pyc`` files: every command then compiles the ~27 pgv
modules it imports again, ~50 ms of its start-up on a 2-core machine (measured: ``python -c 'import pgv.run,
pgv.cli.app'``, best of 8, 262 ms with stale bytecode against 215 ms with current). ``make``'s installation step
compiles them; a module edited since is compiled again here, so that a benchmark times the code, not its
compilation.
"""

from __future__ import annotations

import subprocess
import sys

__all__ = ["ensure_bytecode"]

# Run by the interpreter under test: the folders of pgv's packages (the design card's folders in an editable
# installation), compiled where a module is newer than its bytecode. compileall writes the files whatever
# PYTHONDONTWRITEBYTECODE says.
_COMPILE = """
import compileall, importlib.util, sys
folders = set()
for name in ("pgv", "pgv.cli", "pgv.perceptibility", "pgv.reports"):
    spec = importlib.util.find_spec(name)
    folders.update(spec.submodule_search_locations or ())
ok = all(compileall.compile_dir(folder, quiet=1) for folder in sorted(folders))
sys.exit(0 if ok else 1)
"""


def ensure_bytecode(python: str = sys.executable) -> None:
    """Compile the modules of the pgv that ``python`` imports where their bytecode is missing or stale.

    Parameters
    ----------
    python : str
        The interpreter whose pgv the benchmark runs (another checkout's, with ``--baseline-python``).
    """
    proc = subprocess.run([python, "-c", _COMPILE], capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        sys.exit(f"could not compile the bytecode of {python}'s pgv:\n{proc.stdout}{proc.stderr}")
