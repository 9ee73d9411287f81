"""The console command's entry point (pgv.cli.launch.main) decides the exit status, whatever the interpreter recorded.

CPython 3.11-3.13 record a KeyboardInterrupt that leaves an ``exec`` of source text as unhandled even when it is
caught, and under ``python -m`` then end the process by SIGINT instead of with the program's status. The entry point
clears that record (:func:`pgv.cli.launch.forget_stale_interrupt`). Each case runs ``python -m`` on a small module
that puts a command in place of pgv's command line and calls the entry point, as ``python -m pgv`` does.
"""

import subprocess
import sys
import textwrap

import pytest

_PROBE = textwrap.dedent(
    """\
    import signal, sys
    import pgv.cli.app as app
    from pgv.cli import launch

    signal.signal(signal.SIGINT, signal.default_int_handler)  # even if this test run started with SIGINT ignored

    def through_exec():  # Ctrl-C while an exec of source text runs (dataclasses and namedtuple build methods so)
        exec("import os, signal\\nos.kill(os.getpid(), signal.SIGINT)\\nfor _ in range(100000): pass")

    def swallowed():  # the same interrupt, caught by the command, which then succeeds
        try:
            through_exec()
        except KeyboardInterrupt:
            pass

    command, clear = sys.argv[1:]
    app.main = {"interrupted": through_exec, "swallowed": swallowed}[command]
    if clear == "no":
        launch.forget_stale_interrupt = lambda: None
    launch.main()
    """
)


def _run_probe(tmp_path, command: str, clear: str) -> subprocess.CompletedProcess[str]:
    (tmp_path / "pgv_probe.py").write_text(_PROBE)
    return subprocess.run([sys.executable, "-m", "pgv_probe", command, clear], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize(("command", "status", "stderr"), [("interrupted", 130, "pgv: interrupted\n"),
                                                           ("swallowed", 0, "")])
def test_the_exit_status_is_the_commands_after_an_interrupt_inside_exec(tmp_path, command, status, stderr):
    done = _run_probe(tmp_path, command, "yes")
    assert (done.returncode, done.stderr) == (status, stderr)


@pytest.mark.skipif(sys.version_info[:2] != (3, 11), reason="the record is CPython 3.11's (as checked here)")
def test_without_the_clearing_the_interpreter_ends_by_sigint(tmp_path):
    """The control: the same command without the clearing is killed by SIGINT after its own line."""
    done = _run_probe(tmp_path, "interrupted", "no")
    assert (done.returncode, done.stderr) == (-2, "pgv: interrupted\n")
