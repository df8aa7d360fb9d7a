"""Resuming and distributing a benchmark gives the same rows as one uninterrupted local run."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from bench_helpers import TINY_ARGS, TINY_SET

from mecanav.bench import Store, resolve, run_bench
from mecanav.bench.store import comparable
from mecanav.scenario.overrides import parse_overrides

TOTAL = 4


def tiny_config():
    return resolve(
        families=["head_on"],
        methods=["none", "priority"],
        perceptions=["kalman"],
        runs=2,
        seed=3,
        overrides=parse_overrides(TINY_SET),
    )


def contents(out: Path) -> tuple[list[dict], list[dict]]:
    with Store(out / "results.sqlite", create=False) as store:
        return comparable(store.rows()), store.trajectories()


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[dict], list[dict]]:
    """One uninterrupted in-process run, one episode per batch."""
    out = tmp_path_factory.mktemp("reference")
    outcome = run_bench(tiny_config(), out, workers=1, batch_size=1)
    assert outcome.computed == outcome.stored == TOTAL
    return contents(out)


def start(out: Path, runs: int = 2) -> subprocess.Popen:
    """The tiny bench (``runs`` episodes per method) in a process of its own, one row a batch."""
    args = [str(runs) if a == "2" and TINY_ARGS[i - 1] == "--runs" else a
            for i, a in enumerate(TINY_ARGS)]  # fmt: skip
    cmd = [sys.executable, "-m", "mecanav.cli", "bench", *args, "--out", str(out),
           "--workers", "1", "--batch-size", "1", "--no-report"]  # fmt: skip
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def rows_in(out: Path) -> int:
    path = out / "results.sqlite"
    if not path.exists():
        return 0
    try:
        with sqlite3.connect(path, timeout=5) as conn:
            return int(conn.execute("SELECT COUNT(*) FROM runs").fetchone()[0])
    except sqlite3.OperationalError:  # the table is not created yet
        return 0


def wait_for_rows(proc: subprocess.Popen, out: Path, n: int, timeout_s: float = 240) -> int:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        count = rows_in(out)
        if count >= n or proc.poll() is not None:
            return count
        time.sleep(0.05)
    raise AssertionError("no rows stored in time")


def test_killed_run_resumes_to_the_same_rows(tmp_path: Path, reference) -> None:
    proc = start(tmp_path)
    seen = wait_for_rows(proc, tmp_path, 1)
    assert proc.poll() is None, "the run ended before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    kept = rows_in(tmp_path)
    assert seen <= kept < TOTAL
    outcome = run_bench(tiny_config(), tmp_path, workers=1, batch_size=2)
    assert outcome.computed == TOTAL - kept and outcome.stored == TOTAL
    assert contents(tmp_path) == reference
    assert run_bench(tiny_config(), tmp_path, workers=1).computed == 0


def test_ctrl_c_stops_cleanly_and_says_how_to_resume(tmp_path: Path) -> None:
    proc = start(tmp_path, runs=20)  # 40 episodes: the signal comes while they run
    wait_for_rows(proc, tmp_path, 1)
    assert proc.poll() is None, "the run ended before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    stored = rows_in(tmp_path)
    assert f"{stored} rows stored" in err and "run the same command again" in err


def test_dask_local_cluster_gives_the_same_rows(tmp_path: Path, reference) -> None:
    outcome = run_bench(tiny_config(), tmp_path, workers=1, scheduler="local", batch_size=2)
    assert outcome.computed == TOTAL
    assert contents(tmp_path) == reference


def test_process_pool_gives_the_same_rows(tmp_path: Path, reference) -> None:
    outcome = run_bench(tiny_config(), tmp_path, workers=2, batch_size=2)
    assert outcome.computed == TOTAL
    assert contents(tmp_path) == reference


def test_rows_of_other_method_settings_are_not_reused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A method whose resolved settings differ (new defaults, another version) gets its rows
    computed again; the report then reads only the settings stored last."""
    import mecanav.bench.run as bench_run
    from mecanav.bench.episodes import BatchSpec, method_hash
    from mecanav.scenario.families import make_family

    out = tmp_path / "b"
    assert run_bench(tiny_config(), out, workers=1).computed == TOTAL
    assert run_bench(tiny_config(), out, workers=1).computed == 0  # same settings: reused
    real = bench_run.method_hash
    monkeypatch.setattr(bench_run, "method_hash", lambda e, s: real(e, s) + "-changed")
    assert run_bench(tiny_config(), out, workers=1).computed == TOTAL
    with Store(out / "results.sqlite", create=False) as store:
        assert store.count() == 2 * TOTAL
        latest = store.rows(latest=True)
        assert len(latest) == TOTAL
        assert {r["method_hash"] for r in latest} == {
            h for h in (r["method_hash"] for r in store.rows()) if h.endswith("-changed")
        }
    # the hash follows the method's settings, defaults included, and nothing else
    episode = make_family("head_on").episode(3, 0)
    spec = BatchSpec("head_on", None, "x", "priority", "kalman", 3, ())
    assert method_hash(episode, spec) == method_hash(episode, spec)
    other = BatchSpec("head_on", None, "x", "priority_predictive", "kalman", 3, ())
    assert method_hash(episode, spec) != method_hash(episode, other)
    changed = BatchSpec("head_on", None, "x", "priority", "kalman", 3, (),
                        parse_overrides(["avoidance.clearance_m=0.2"]))  # fmt: skip
    assert method_hash(episode, spec) != method_hash(episode, changed)


def test_ctrl_c_while_the_report_is_drawn_says_every_row_is_stored(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import typer

    import mecanav.bench.report as bench_report
    from mecanav.bench.command import bench_run

    def interrupted(out: Path) -> list[Path]:
        raise KeyboardInterrupt

    monkeypatch.setattr(bench_report, "write_report", interrupted)
    with pytest.raises(typer.Exit) as exit_info:
        bench_run(tiny_config(), tmp_path, 1, None, 2, report=True)
    assert exit_info.value.exit_code == 130
    err = " ".join(capsys.readouterr().err.split())
    assert f"{TOTAL} rows stored" in err and "run the same command again to draw it" in err
    assert rows_in(tmp_path) == TOTAL


def test_a_signal_recorded_inside_the_kernel_compiler_stops_the_run_after_its_batch(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A signal that arrives while numba compiles is only recorded (an exception raised there
    would be lost); the run stops at the end of that batch, its rows stored."""
    from mecanav import interrupts
    from mecanav.bench.run import BenchInterruptedError, NoProgress

    class SignalDuringFirstBatch(NoProgress):
        def advance(self, n: int) -> None:
            interrupts._state["signum"] = signal.SIGINT  # as the handler does in the compiler

    monkeypatch.setitem(interrupts._state, "signum", None)
    with pytest.raises(BenchInterruptedError) as info:
        run_bench(
            tiny_config(), tmp_path, workers=1, batch_size=1, progress=SignalDuringFirstBatch()
        )
    assert info.value.stored == rows_in(tmp_path) == 1
