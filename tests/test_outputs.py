"""Output folders: names are labels, --out is checked first, folders appear whole or not at all,
and SIGINT or SIGTERM at any moment leaves nothing partial."""

from __future__ import annotations

import errno
import io
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console

from cli_helpers import mecanav
from mecanav import cli, interrupts
from mecanav.outputs import OutputError, check_out_dir, folder_name, write_outputs

SHORT = """
name = "{name}"
[simulation]
duration_s = {duration}
[path]
shape = "polyline"
points_m = [[0, 0], [0.5, 0]]
speed_m_s = 0.3
[sonar]
enabled = false
"""
PROMISED = {"summary.json", "trace.csv", "path.png", "tracking_error.png", "wheels.png"}


def _scenario(tmp_path: Path, name: str = "short", duration: float = 1.0) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(SHORT.format(name=name, duration=duration))
    return path


def _leftovers(root: Path) -> list[Path]:
    return [p for p in root.rglob(".mecanav-*")]


def test_folder_name_is_one_safe_component() -> None:
    cases = {
        "../../escape": "_.._escape",
        "/abs/path": "_abs_path",
        "a b\tc": "a_b_c",
        "..": "run",
        "...hidden": "hidden",
        "ok-name_1.2": "ok-name_1.2",
        "∂x": "_x",
        "/": "run",
    }
    for name, expected in cases.items():
        out = folder_name(name)
        assert out == expected, name
        assert "/" not in out and not out.startswith(".") and out not in ("", "..")
    assert len(folder_name("n" * 500)) == 100


def test_name_is_a_label_never_a_path(tmp_path: Path) -> None:
    work = tmp_path / "work"
    work.mkdir()
    scenario = _scenario(work, name="../../escape")
    res = mecanav("run", str(scenario), cwd=work)
    assert res.returncode == 0, res.stderr
    (folder,) = (work / "runs").iterdir()
    assert folder.name == "_.._escape" and {p.name for p in folder.iterdir()} >= PROMISED
    assert sorted(p.name for p in tmp_path.iterdir()) == ["work"]
    assert sorted(p.name for p in work.iterdir()) == ["runs", "s.toml"]


def _unwritable(tmp_path: Path) -> Path:
    if os.geteuid() == 0:  # root may write anywhere a normal file system allows
        return Path("/sys/mecanav_unwritable_out")
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    return locked / "out"


@pytest.mark.parametrize("case", ["existing file", "below a file", "unwritable"])
def test_out_problems_are_the_users_and_checked_first(tmp_path: Path, case: str) -> None:
    scenario = _scenario(tmp_path)
    blocker = tmp_path / "file.txt"
    blocker.write_text("keep me")
    out = {
        "existing file": blocker,
        "below a file": blocker / "sub" / "out",
        "unwritable": _unwritable(tmp_path),
    }[case]
    t0 = time.perf_counter()
    with pytest.raises(OutputError) as info:
        check_out_dir(out)
    assert str(info.value).startswith(f"cannot write {out}: ")
    assert time.perf_counter() - t0 < 1.0
    res = mecanav("run", str(scenario), "--out", str(out))
    assert res.returncode == 2
    assert res.stderr.strip() == f"mecanav: error: {info.value}"
    assert "files written" not in res.stdout and blocker.read_text() == "keep me"
    assert not _leftovers(tmp_path)


def test_read_only_and_full_disk_leave_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "out"

    def full(d: Path) -> None:
        (d / "a.txt").write_text("partial")
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(OutputError, match=r"cannot write .*: no space left on device"):
        write_outputs(out, [lambda d: (d / "ok.txt").write_text("x"), full])
    assert not out.exists() and not _leftovers(tmp_path)

    def read_only(*args: object, **kwargs: object) -> str:
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr("tempfile.mkdtemp", read_only)
    with pytest.raises(OutputError, match=r"cannot write .*: read-only file system"):
        check_out_dir(out)
    with pytest.raises(OutputError, match="read-only file system"):
        write_outputs(out, [lambda d: None])
    assert not out.exists()


def test_folder_appears_whole_with_default_permissions(tmp_path: Path) -> None:
    out = tmp_path / "deep" / "out"
    files = write_outputs(out, [lambda d: (d / "a.txt").write_text("a"), lambda d: None])
    assert [p.name for p in files] == ["a.txt"] and (out / "a.txt").read_text() == "a"
    assert out.stat().st_mode & 0o777 == 0o777 & ~_umask()
    again = write_outputs(out, [lambda d: (d / "b.txt").write_text("b")])
    assert [p.name for p in again] == ["b.txt"] and (out / "a.txt").exists()
    assert not _leftovers(tmp_path)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_progress_only_on_a_terminal_after_a_delay(monkeypatch: pytest.MonkeyPatch) -> None:
    buffer = io.StringIO()
    monkeypatch.setattr(cli, "err_console", Console(file=buffer, force_terminal=False))
    quiet = cli.RunProgress(delay_s=0.0)
    quiet("simulating", 1.0, 10.0)
    assert quiet.bar is None and buffer.getvalue() == ""
    term = io.StringIO()
    monkeypatch.setattr(cli, "err_console", Console(file=term, force_terminal=True, width=80))
    late = cli.RunProgress(delay_s=3600.0)
    late("simulating", 1.0, 10.0)
    assert late.bar is None
    shown = cli.RunProgress(delay_s=0.0)
    shown("simulating", 1.0, 10.0)
    shown("simulating the obstacle-free twin", 2.0, 10.0)
    assert shown.bar is not None and len(shown.bar.tasks) == 2
    shown.close()
    assert "simulating" in term.getvalue()


def interrupt_run(tmp_path: Path, sig: int, delay_s: float) -> subprocess.CompletedProcess:
    """``mecanav run`` interrupted by ``sig`` after ``delay_s``; checks nothing partial is left."""
    scenario = _scenario(tmp_path)
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "mecanav", "run", str(scenario), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    time.sleep(delay_s)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=300)
    res = subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)
    assert not _leftovers(tmp_path), stderr
    if res.returncode == 0:  # finished before the signal: the folder is complete
        assert {p.name for p in out.iterdir()} >= PROMISED
    elif res.returncode == 1 and "init_import_site" in stderr:
        # SIGINT while the interpreter itself starts (site-packages, before any mecanav code):
        # Python exits 1 on its own; nothing was written
        assert sig == signal.SIGINT and not out.exists()
    else:
        # 128 + signal, or killed by it before the handler was installed (the shell's 128 + n)
        assert res.returncode in (128 + sig, -sig), stderr
        assert "Traceback" not in stderr or res.returncode == -sig
        assert not out.exists() or {p.name for p in out.iterdir()} >= PROMISED
    return res


MOMENTS = np.random.default_rng(14).uniform(0.0, 3.0, size=4).round(2).tolist()


@pytest.mark.parametrize(
    ("sig", "delay_s"),
    [
        (signal.SIGINT, 0.3),
        (signal.SIGTERM, MOMENTS[0]),
        (signal.SIGINT, MOMENTS[1]),
        (signal.SIGTERM, MOMENTS[2]),
        (signal.SIGINT, MOMENTS[3]),
    ],
)
def test_signal_at_any_moment_leaves_nothing_partial(
    tmp_path: Path, sig: int, delay_s: float
) -> None:
    res = interrupt_run(tmp_path, sig, delay_s)
    if res.returncode == 128 + sig:
        assert res.stderr.strip().splitlines()[-1] == "mecanav: interrupted"


def test_a_signal_inside_a_critical_section_waits_for_its_end(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    for key, value in (("signum", None), ("depth", 0), ("pending", 0)):
        monkeypatch.setitem(interrupts._state, key, value)
    saved = {sig: signal.getsignal(sig) for sig in interrupts.SIGNALS}
    try:
        interrupts.install()
        done = []
        with pytest.raises(interrupts.Interrupted) as info, interrupts.deferred():
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(100):  # the handler runs here and must not raise
                time.sleep(0.001)
            os.kill(os.getpid(), signal.SIGINT)  # a second signal is ignored
            time.sleep(0.01)
            done.append(True)
        assert done and info.value.exit_code == 143 and interrupts.exit_code() == 143
        with pytest.raises(interrupts.Interrupted):
            interrupts.check()  # a swallowed interrupt comes back at the next checkpoint
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)
