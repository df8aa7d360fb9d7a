"""The plainest ``mecanav run`` command lines, read without typer: the same arguments as
typer's, every other command line left to typer, the same exit codes and messages."""

from __future__ import annotations

import functools
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from mecanav import cli
from mecanav.cli_plain import call_plain, plain_run_args

PLAIN = [
    ["run", "s.toml"],
    ["run", "s.toml", "--out", "d"],
    ["run", "dir/s.toml", "-o", "out dir", "--plots", "path,wheels"],
    ["run", "s.toml", "--plots", "none", "--out", "runs/x"],
    ["run", "s.toml", "--plots", "bogus"],
]
NOT_PLAIN = [
    [],
    ["run"],
    ["run", ""],
    ["run", "--help"],
    ["run", "-h"],
    ["run", "s.toml", "--help"],
    ["run", "--out", "d", "s.toml"],
    ["run", "s.toml", "--out=d"],
    ["run", "s.toml", "--out", "a", "--out", "b"],
    ["run", "s.toml", "--out", "-x"],
    ["run", "s.toml", "--out", ""],
    ["run", "s.toml", "--plots"],
    ["run", "s.toml", "extra"],
    ["run", "s.toml", "--seed", "3"],
    ["run", "s.toml", "--set", "sonar.fov_deg=20"],
    ["run", "s.toml", "--animate"],
    ["plan", "s.toml"],
    ["--version"],
]


def _typer_args(argv: list[str], monkeypatch: pytest.MonkeyPatch) -> dict[str, Any]:
    """The keyword arguments typer calls the run command with for ``argv``."""
    seen: dict[str, Any] = {}
    info = next(c for c in cli.app.registered_commands if c.callback is cli.run)

    @functools.wraps(cli.run)
    def record(**kwargs: Any) -> None:
        seen.update(kwargs)

    monkeypatch.setattr(info, "callback", record)
    assert cli.app(argv, standalone_mode=False) is None
    return seen


@pytest.mark.parametrize("argv", PLAIN)
def test_a_plain_run_gets_the_arguments_typer_gives(
    argv: list[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    plain = plain_run_args(argv)
    assert plain is not None
    assert plain == _typer_args(argv, monkeypatch)


@pytest.mark.parametrize("argv", NOT_PLAIN)
def test_every_other_command_line_is_left_to_typer(argv: list[str]) -> None:
    assert plain_run_args(argv) is None


def test_a_shell_asking_for_completions_is_left_to_typer(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("_MECANAV_COMPLETE", "bash_complete")
    assert plain_run_args(PLAIN[0]) is None


def test_the_call_gives_the_exit_codes_typer_gives() -> None:
    import typer

    def leave(exc: BaseException) -> Any:
        def command() -> None:
            raise exc

        return call_plain(command, {})

    assert call_plain(lambda **kw: kw, {"a": 1}) == {"a": 1}
    assert leave(typer.Exit(2)) == 2
    assert leave(KeyboardInterrupt()) == 130
    with pytest.raises(typer.Abort):
        leave(EOFError())
    with pytest.raises(SystemExit) as broken:
        leave(BrokenPipeError(32, "Broken pipe"))
    assert broken.value.code == 1
    with pytest.raises(PermissionError):
        leave(PermissionError(13, "Permission denied"))


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ([], "mecanav: error: {s}: no such file"),
        (["--plots", "bogus"], "mecanav: error: --plots: unknown plot 'bogus'"),
    ],
)
def test_bad_input_is_one_line_and_exit_2_either_way(
    tmp_path: Path, extra: list[str], message: str
) -> None:
    missing = str(tmp_path / "missing.toml")
    lines = []
    for argv in (["run", missing, *extra], ["run", missing, *extra, "--seed", "1"]):
        res = subprocess.run(
            [sys.executable, "-m", "mecanav", *argv, "--out", str(tmp_path / "out")],
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
        assert res.returncode == 2 and res.stdout == ""
        lines.append(res.stderr.strip().splitlines())
        assert len(lines[-1]) == 1 and lines[-1][0].startswith(message.format(s=missing))
    assert not (tmp_path / "out").exists()


EXAMPLE = str(Path(__file__).resolve().parents[1] / "scenarios" / "paper_example1.toml")


@pytest.mark.parametrize(("scenario", "imported"), [([EXAMPLE], False), ([], True)])
def test_a_plain_run_imports_no_pydantic(
    tmp_path: Path, scenario: list[str], imported: bool
) -> None:
    argv = ["run", *scenario, "--plots", "none", "-o", str(tmp_path / "o")]
    code = (
        "import atexit, sys\n"
        "atexit.register(lambda: print('pydantic' in sys.modules))\n"
        "from mecanav.entry import main\n"
        f"sys.argv = ['mecanav', *{argv!r}]\n"
        "main()\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "o" / "summary.json").is_file()
    assert res.stdout.strip().splitlines()[-1] == str(imported)  # without a scenario: typer
