"""The house: one installed package, each folder one subsystem, imports only downhill (docs/design.md, "Layout").

Reads every module's imports (its whole syntax tree, imports inside functions included) and checks them against the
table of which subsystem may import which; checks that the command line imports no heavy library at start-up, and
that the wheel installs the single top-level name ``pgv``.
"""

from __future__ import annotations

import ast
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Folder of each subpackage in the checkout (pyproject.toml's package-dir).
FOLDERS = {"pgv.cli": ROOT / "cli", "pgv.perceptibility": ROOT / "perceptibility", "pgv.reports": ROOT / "reports"}
FOUNDATION = {"pgv.errors", "pgv.atomic", "pgv.signals", "pgv.lock", "pgv._lazy", "pgv._version", "pgv.native_threads"}
#: Subsystem -> the subsystems it may import (its own always).
MAY_IMPORT = {
    "foundation": set(),
    "perceptibility": {"lazy"},
    "video": {"perceptibility", "foundation"},
    "reports": {"video", "perceptibility", "foundation"},
    "synthetic": {"video", "perceptibility", "foundation", "lazy"},
    "run": {"reports", "video", "perceptibility", "foundation"},
    "batch": {"evaluation", "synthetic", "run", "reports", "perceptibility", "foundation"},
    "evaluation": {"run", "synthetic", "reports", "video", "perceptibility", "foundation"},
    "api": {"run", "reports", "perceptibility", "foundation", "lazy"},
    "cli": {"api", "evaluation", "batch", "run", "synthetic", "reports", "video", "perceptibility", "foundation"},
    "package": {"cli", "foundation", "lazy"},
}
HEAVY = {"numpy", "cv2", "scipy", "pandas", "matplotlib", "dask", "distributed", "skimage", "av"}


def subsystem(module: str) -> str:
    """The subsystem of a ``pgv`` module name."""
    if module == "pgv._lazy":
        return "lazy"
    if module in FOUNDATION:
        return "foundation"
    if module in ("pgv", "pgv.__main__"):
        return "package"
    part = module.split(".")[1]
    return {"result": "run"}.get(part, part)


def modules() -> dict[str, Path]:
    """Every module of the package: name -> file."""
    found = {}
    for path in (ROOT / "pgv").rglob("*.py"):
        found[".".join(("pgv", *path.relative_to(ROOT / "pgv").with_suffix("").parts)).removesuffix(".__init__")] = path
    for package, folder in FOLDERS.items():
        for path in folder.rglob("*.py"):
            found[".".join((package, *path.relative_to(folder).with_suffix("").parts)).removesuffix(".__init__")] = path
    return found


def imports(path: Path, *, top_level_only: bool = False) -> set[str]:
    """Absolute module names imported by a file (``from X import y`` gives ``X`` and ``X.y``)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    names: set[str] = set()
    for node in nodes:
        if isinstance(node, ast.If) and top_level_only:  # `if TYPE_CHECKING:` blocks do not run
            continue
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names |= {f"{node.module}.{a.name}" for a in node.names}
    return names


def _pgv_subsystems(names: set[str], known: set[str]) -> set[str]:
    return {subsystem(n) for n in names if n in known}


def test_every_module_imports_only_downhill():
    found = modules()
    known = set(found)
    wrong = []
    for name, path in sorted(found.items()):
        mine = subsystem(name)
        for other in sorted(_pgv_subsystems(imports(path), known) - {mine}):
            if other not in MAY_IMPORT[mine]:
                wrong.append(f"{name} ({mine}) imports {other}")
    assert not wrong, wrong


def test_the_method_imports_no_io_or_plotting_library():
    allowed = {"numpy", "scipy", "cv2", "math", "dataclasses", "typing", "collections", "types", "functools",
               "itertools", "threading", "time", "json", "__future__", "pgv", "warnings", "enum", "heapq", "bisect",
               "operator", "contextlib", "importlib", "numbers"}
    for name, path in modules().items():
        if subsystem(name) == "perceptibility":
            bad = {n.split(".")[0] for n in imports(path)} - allowed
            assert not bad, f"{name} imports {sorted(bad)}"


def test_the_command_line_imports_no_heavy_library_when_it_loads():
    for name, path in modules().items():
        if subsystem(name) == "cli" and name != "pgv.cli.simulate":
            heavy = {n.split(".")[0] for n in imports(path, top_level_only=True)} & HEAVY
            assert not heavy, f"{name} imports {sorted(heavy)} at module level"


def test_help_and_version_import_no_heavy_library():
    for args in (["--help"], ["--version"], ["analyze", "--help"], ["batch", "--help"], ["plot", "--help"],
                 ["evaluate", "--help"], ["analyze", "--foas", "x", "v.mp4"]):
        # main() leaves with os._exit once the exit handlers have run: the modules are listed by one of them.
        code = (f"import atexit, sys; sys.argv = ['pgv', *{args!r}]\n"
                f"atexit.register(lambda: print(sorted({{m.split('.')[0] for m in sys.modules}} & "
                f"set({sorted(HEAVY)!r}))))\n"
                "import pgv.cli.app as a; a.main()\n")
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False).stdout
        assert out.strip().splitlines()[-1] == "[]", (args, out)


def test_the_folders_are_not_importable_under_their_own_names():
    for folder in ("cli", "perceptibility", "reports"):
        done = subprocess.run([sys.executable, "-c", f"import {folder}"], cwd=ROOT, capture_output=True, text=True,
                              check=False)
        assert done.returncode != 0, folder


@pytest.mark.slow
def test_the_wheel_installs_the_single_top_level_name_pgv(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(ROOT)],
                   check=True, capture_output=True)
    (wheel,) = tmp_path.glob("pgv_reef-*.whl")
    with zipfile.ZipFile(wheel) as zf:
        names = zf.namelist()
        (top,) = [n for n in names if n.endswith(".dist-info/top_level.txt")]
        assert zf.read(top).decode().split() == ["pgv"]
        entry = zf.read(next(n for n in names if n.endswith(".dist-info/entry_points.txt"))).decode()
    assert {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")} == {"pgv"}
    for module in ("pgv/cli/app.py", "pgv/perceptibility/measure.py", "pgv/reports/tables.py", "pgv/video/source.py"):
        assert module in names
    assert "pgv = pgv.cli.launch:main" in entry
