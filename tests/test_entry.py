"""The process entry: exit codes, exit functions and flushed output without the teardown."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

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


def test_the_collector_is_held_while_the_command_starts_and_released_once() -> None:
    res = _python(
        "import atexit, gc\n"
        "from mecanav import entry\n"
        "seen = []\n"
        "def command():\n"
        "    seen.append(gc.isenabled())\n"
        "    entry.release_collector()\n"
        "    seen.append((gc.isenabled(), gc.get_freeze_count() > 0))\n"
        "    gc.disable()\n"
        "    entry.release_collector()  # released already: a second call changes nothing\n"
        "    seen.append(gc.isenabled())\n"
        "atexit.register(lambda: print(seen))\n"
        "entry.main(command)\n"
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[False, (True, True), False]"


def test_a_collector_turned_off_by_the_caller_stays_off() -> None:
    res = _python(
        "import atexit, gc\n"
        "from mecanav import entry\n"
        "gc.disable()\n"
        "def command():\n"
        "    entry.release_collector()\n"
        "atexit.register(lambda: print(gc.isenabled()))\n"
        "entry.main(command)\n"
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "False"


@pytest.mark.parametrize(
    "argv", [["methods", "tracker"], ["run", "--plots", "none", "--out", "OUT"]]
)
def test_the_commands_run_with_the_collector_back_on(argv: list[str], tmp_path: Path) -> None:
    # mecanav run releases it after its first tick, every other command when it starts
    argv = [str(tmp_path / "run") if a == "OUT" else a for a in argv]
    res = _python(
        "import atexit, gc, sys\n"
        "import mecanav.cli\n"
        "seen = []\n"
        "real = mecanav.cli.console.print\n"
        "def look(*args, **kwargs):\n"
        "    seen.append(gc.isenabled())\n"
        "    return real(*args, **kwargs)\n"
        "mecanav.cli.console.print = look\n"
        "atexit.register(lambda: sys.stderr.write(f'collector on: {set(seen)}'))\n"
        "from mecanav.entry import main\n"
        f"sys.argv = ['mecanav', *{argv!r}]\n"
        "main()\n"
    )
    assert res.returncode == 0, res.stderr
    assert res.stderr.strip().endswith("collector on: {True}")


@pytest.mark.parametrize(
    ("argv", "env", "expected"),
    [
        (["mecanav", "run", "s.toml"], {}, "1"),
        (["mecanav", "warmup"], {}, None),
        (["mecanav"], {}, None),
        (["mecanav", "run", "s.toml"], {"OPENBLAS_NUM_THREADS": "2"}, "2"),
        (["mecanav", "run", "s.toml"], {"OMP_NUM_THREADS": "3"}, None),
    ],
)
def test_run_asks_for_one_blas_thread_unless_the_caller_chose(
    argv: list[str], env: dict[str, str], expected: str | None, monkeypatch: pytest.MonkeyPatch
) -> None:
    from mecanav.entry import BLAS_THREAD_VARIABLES, one_blas_thread

    for name in BLAS_THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    assert one_blas_thread(argv) == (expected == "1" and not env)
    assert os.environ.get("OPENBLAS_NUM_THREADS") == expected


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="counts threads in /proc")
def test_numpy_imported_after_the_entry_has_one_blas_thread() -> None:
    code = (
        "import os\n"
        "from mecanav.entry import BLAS_THREAD_VARIABLES, one_blas_thread\n"
        "for v in BLAS_THREAD_VARIABLES: os.environ.pop(v, None)\n"
        "import sys; assert 'numpy' not in sys.modules\n"
        "one_blas_thread(['mecanav', 'run'])\n"
        "import numpy\n"
        "print(len(os.listdir('/proc/self/task')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "1"  # the interpreter's thread alone: no BLAS thread started
