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
