"""The process entry: exit codes, exit functions and flushed output without the teardown."""

from __future__ import annotations

import subprocess
import sys

import pytest

from mecanav import __version__
from mecanav.entry import exit_code


def _python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )


@pytest.mark.parametrize(("code", "expected"), [(None, 0), (0, 0), (2, 2), (130, 130)])
def test_exit_code_of_a_system_exit(code: int | None, expected: int) -> None:
    assert exit_code(SystemExit(code)) == expected


def test_exit_code_of_a_message_is_one_and_the_message_goes_to_stderr(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert exit_code(SystemExit("went wrong")) == 1
    assert capsys.readouterr().err == "went wrong\n"


def test_the_entry_runs_exit_functions_and_flushes_before_it_ends() -> None:
    # stdout is a pipe here, so it is block-buffered: only a flush gets the lines out
    res = _python(
        "import atexit, sys\n"
        "atexit.register(lambda: print('exit function ran'))\n"
        "from mecanav.entry import main\n"
        "sys.argv = ['mecanav', '--version']\n"
        "main()\n"
        "print('never reached')\n"
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines() == [f"mecanav {__version__}", "exit function ran"]


def test_the_entry_keeps_the_exit_code_and_the_one_line_error() -> None:
    res = _python(
        "import sys\n"
        "from mecanav.entry import main\n"
        "sys.argv = ['mecanav', 'run', 'no_such_file.toml']\n"
        "main()\n"
    )
    assert res.returncode == 2
    assert res.stderr.strip().splitlines() == ["mecanav: error: no_such_file.toml: no such file"]
    assert res.stdout == ""


def test_python_m_mecanav_cli_ends_through_the_entry() -> None:
    res = subprocess.run(
        [sys.executable, "-m", "mecanav.cli", "--version"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert (res.returncode, res.stdout.strip(), res.stderr) == (0, f"mecanav {__version__}", "")
