"""Benchmark: start-up of the ``pgv`` command against ``python -c "import typer"`` (docs/design.md §12).

A command that only prints its help, its version or a usage error must not pay for numpy, OpenCV, scipy, pandas or
matplotlib: those are imported inside the commands that use them. This script times whole processes, each round
running every command once in turn (so that a slower minute of the machine hits all of them alike), and prints the
median of each and its ratio to the baseline ``python -c "import typer"`` run in the same rounds:

* ``pgv --help`` (target: at most 3x the baseline),
* ``pgv --version`` (target: at most 2x),
* ``pgv analyze --foas x nothing.mp4``, a usage error (exit 2; reported, no target).

Also prints which heavy modules each command imported (``python -X importtime``), which should be none.
Exit status 1 when a target is missed.

Run: ``.venv/bin/python benchmarks/bench_startup.py [--rounds 15]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from bytecode import ensure_bytecode

HEAVY = ("numpy", "cv2", "scipy", "pandas", "matplotlib", "dask", "skimage")


def _pgv() -> list[str]:
    script = Path(sys.executable).with_name("pgv")
    return [str(script)] if script.exists() else [sys.executable, "-m", "pgv"]


def _commands() -> dict[str, list[str]]:
    pgv = _pgv()
    return {
        "import typer": [sys.executable, "-c", "import typer"],
        "pgv --help": [*pgv, "--help"],
        "pgv --version": [*pgv, "--version"],
        "pgv usage error": [*pgv, "analyze", "--foas", "x", "nothing.mp4"],
    }


def _time(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
    return time.perf_counter() - t0


def heavy_imports(cmd: list[str]) -> list[str]:
    """Top-level heavy packages that ``cmd`` imports (read from ``-X importtime`` of the same command)."""
    if cmd[0] != sys.executable:  # the console script: run its module under the same interpreter
        cmd = [sys.executable, "-m", "pgv", *cmd[1:]]
    env = {**os.environ, "PYTHONPROFILEIMPORTTIME": "1"}
    err = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False).stderr
    names = {line.split("|")[-1].strip().split(".")[0] for line in err.splitlines() if line.startswith("import time:")}
    return sorted(names & set(HEAVY))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=15, help="rounds of all commands (default 15)")
    args = parser.parse_args(argv)
    ensure_bytecode()
    commands = _commands()
    for cmd in commands.values():  # warm the file cache
        _time(cmd)
    times: dict[str, list[float]] = {name: [] for name in commands}
    for _ in range(args.rounds):
        for name, cmd in commands.items():
            times[name].append(_time(cmd))
    base = statistics.median(times["import typer"])
    targets = {"pgv --help": 3.0, "pgv --version": 2.0}
    print(f"{'command':<18} {'median ms':>10} {'min ms':>8} {'ratio':>6}  target  heavy imports")
    ok = True
    for name, values in times.items():
        ratio = statistics.median(values) / base
        target = targets.get(name)
        ok &= target is None or ratio <= target
        heavy = "-" if name == "import typer" else ", ".join(heavy_imports(commands[name])) or "none"
        print(f"{name:<18} {1000 * statistics.median(values):>10.1f} {1000 * min(values):>8.1f} {ratio:>6.2f}  "
              f"{f'<= {target:.0f}x' if target else '      '}  {heavy}")
    print(f"{args.rounds} rounds; ratios are medians against 'python -c \"import typer\"' in the same rounds")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
