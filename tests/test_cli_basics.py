"""The command line answers --version and --help, and usage errors are one line with exit 2."""

import subprocess
import sys

from typer.testing import CliRunner

from pgv import __version__
from pgv.cli.app import app

runner = CliRunner()


def test_version_prints_the_package_version():
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0
    assert result.stdout.strip() == f"pgv {__version__}"


def test_help_lists_usage():
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    assert "Usage" in result.stdout


def test_unknown_command_is_one_line_usage_error():
    result = runner.invoke(app, ["no-such-command"])
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pgv: usage error:")


def test_python_dash_m_pgv_runs():
    proc = subprocess.run([sys.executable, "-m", "pgv", "--version"], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"pgv {__version__}"


def _main_with(argv: list[str], before: str = "") -> subprocess.CompletedProcess[str]:
    """``pgv.cli.app.main`` in a fresh interpreter, with ``before`` run first (e.g. an exit handler registered)."""
    script = f"import atexit, sys\n{before}\nsys.argv = {['pgv', *argv]!r}\nfrom pgv.cli.app import main\nmain()\n"
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)


def test_main_runs_exit_handlers_and_flushes_before_leaving():
    """main() skips the interpreter's teardown, not the exit handlers nor buffered output, and keeps the code."""
    handler = "atexit.register(lambda: print('handler ran', file=sys.stderr))\nprint('buffered', end='')"
    proc = _main_with(["--version"], before=handler)
    assert proc.returncode == 0
    assert proc.stdout == f"bufferedpgv {__version__}\n"  # the print before the command, unflushed, then its line
    assert proc.stderr == "handler ran\n"
    usage = _main_with(["no-such-command"], before=handler)
    assert usage.returncode == 2
    assert usage.stderr.splitlines()[-1] == "handler ran"


def test_main_sys_exit_with_a_message_prints_it_and_exits_1():
    proc = _main_with(["--version"], before="import typer\ntyper.echo = lambda *a, **k: sys.exit('gone')")
    assert proc.returncode == 1
    assert proc.stderr.strip() == "gone"


def test_main_gives_the_native_libraries_one_thread_unless_the_user_chose():
    """Set before any command imports numpy (pgv.native_threads); a value already in the environment is kept."""
    before = ("import os\nfor name in ('OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS'):\n    os.environ.pop(name, None)\n"
              "os.environ['OMP_NUM_THREADS'] = '3'\n"
              "atexit.register(lambda: print(os.environ['OPENBLAS_NUM_THREADS'], os.environ['MKL_NUM_THREADS'], "
              "os.environ['OMP_NUM_THREADS'], file=sys.stderr))")
    proc = _main_with(["--version"], before=before)
    assert proc.returncode == 0
    assert proc.stderr.split() == ["1", "1", "3"]


def test_main_waits_for_other_threads_and_a_pools_work_as_a_normal_exit_does():
    """A non-daemon thread still running when the command returns is joined, and a thread pool's pending work is
    done (concurrent.futures' thread-exit hook), before the process leaves."""
    before = ("import threading, time, concurrent.futures\n"
              "def late():\n    time.sleep(0.3); print('thread done', file=sys.stderr, flush=True)\n"
              "threading.Thread(target=late).start()\n"
              "pool = concurrent.futures.ThreadPoolExecutor(1)\n"
              "pool.submit(lambda: (time.sleep(0.3), print('pool done', file=sys.stderr, flush=True)))")
    proc = _main_with(["--version"], before=before)
    assert proc.returncode == 0
    assert sorted(proc.stderr.split("\n")[:-1]) == ["pool done", "thread done"], proc.stderr
