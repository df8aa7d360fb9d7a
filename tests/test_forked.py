"""Forked children: results and errors come back, nothing is printed, no child outlives its
parent, and ``mecanav run`` writes the same files with them as without."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from mecanav import forked
from mecanav.forked import ChildError, Forked

pytestmark = pytest.mark.skipif(not forked.available(), reason="forking is used on Linux only")


def _twice(x: int) -> int:
    return 2 * x


def _fail(message: str) -> None:
    raise OSError(28, message)


def _alive(pid: int) -> bool:
    """Whether ``pid`` is a process that has not ended (a zombie has ended)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _sleeping(pid: int | None) -> bool:
    """Whether ``pid`` sleeps in the kernel (state S: blocked in a read, say)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] == "S"
    except FileNotFoundError:
        return False


def _children_of(pid: int | None) -> list[int]:
    """Live processes whose parent is ``pid``."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                found.append(int(entry.name))
    return found


def test_a_job_sent_later_and_a_job_given_at_the_fork_both_return() -> None:
    with Forked() as child:
        child.send(_twice, 21)
        assert child.result() == 42
    data = list(range(5))
    with Forked(job=lambda: sum(data)) as child:
        assert child.result() == 10


def test_an_exception_in_the_child_is_raised_in_the_parent() -> None:
    with Forked() as child:
        child.send(_fail, "disk full")
        with pytest.raises(OSError, match="disk full") as info:
            child.result()
    assert info.value.errno == 28


def test_a_child_that_dies_raises_child_error_and_close_waits_for_it() -> None:
    child = Forked(job=lambda: os._exit(3))
    with pytest.raises(ChildError):
        child.result()
    pid = child.pid
    child.close()
    assert pid is not None and not _alive(pid)


def test_close_kills_a_busy_child_and_its_own_child() -> None:
    def nested() -> None:
        with Forked(job=lambda: time.sleep(60)) as inner:
            inner.result()

    child = Forked(job=nested)
    for _ in range(200):  # until the grandchild exists and the child waits for it, having
        # sent its pid up (it exists a moment before that: a kill in between loses the pid)
        if _children_of(child.pid) and _sleeping(child.pid):
            break
        time.sleep(0.025)
    pid = child.pid
    assert pid is not None and _alive(pid)
    child.close()
    assert not _alive(pid)
    assert len(child._grandchildren) == 1  # read from the dead child's pipe
    assert not _alive(child._grandchildren[0])


CHILD_PRINTS = """
import os, sys, time
sys.path.insert(0, {src!r})
from mecanav.forked import Forked

def noisy():
    print("from the child")
    sys.stderr.write("child stderr\\n")
    raise ValueError("a child's error")

with Forked(job=noisy) as c:
    try:
        c.result()
    except ValueError as exc:
        print("parent got:", exc)
with Forked(job=lambda: time.sleep(60)) as c:
    print(c.pid, flush=True)
    os.kill(os.getpid(), 9)
"""


def test_children_print_nothing_and_die_with_a_killed_parent(tmp_path: Path) -> None:
    src = str(Path(forked.__file__).parents[1])
    code = textwrap.dedent(CHILD_PRINTS.format(src=src))
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == -signal.SIGKILL
    lines = res.stdout.splitlines()
    assert lines[0] == "parent got: a child's error"
    assert res.stderr == ""
    pid = int(lines[1])
    for _ in range(100):  # the parent-death signal is sent as the parent ends
        if not _alive(pid):
            break
        time.sleep(0.05)
    assert not _alive(pid)


def _descendants(session: int) -> list[int]:
    """Live processes of a session (the command and every child it forked)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except (FileNotFoundError, ProcessLookupError):
            continue
        if int(fields[3]) == session and fields[0] != "Z":
            found.append(int(entry.name))
    return found


SCENARIO = """
name = "forked"
[simulation]
duration_s = 3.0
[path]
shape = "polyline"
points_m = [[0, 0], [0.9, 0]]
speed_m_s = 0.3
[[obstacles]]
radius_m = 0.15
position_m = [0.5, 0.8]
velocity_m_s = [0.0, -0.1]
"""


@pytest.mark.parametrize(("sig", "delay_s"), [(signal.SIGTERM, 0.1), (signal.SIGINT, 0.8)])
def test_an_interrupted_run_leaves_no_process(tmp_path: Path, sig: int, delay_s: float) -> None:
    scenario = tmp_path / "s.toml"
    scenario.write_text(SCENARIO)
    proc = subprocess.Popen(
        [sys.executable, "-m", "mecanav", "run", str(scenario), "--out", str(tmp_path / "o")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    for _ in range(400):  # until the plot worker is up beside the command
        if len(_descendants(proc.pid)) >= 2 or proc.poll() is not None:
            break
        time.sleep(0.025)
    time.sleep(delay_s)
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode in (0, 128 + sig), stderr
    assert _descendants(proc.pid) == []
    assert "Traceback" not in stderr
    assert not list(tmp_path.rglob(".mecanav-*"))


def test_the_files_are_the_same_with_forked_workers(tmp_path: Path) -> None:
    from mecanav.runner import run_scenario
    from mecanav.scenario.config import load_scenario
    from mecanav.viz.plot_workers import PlotWorkers

    scenario = tmp_path / "s.toml"
    scenario.write_text(SCENARIO)
    sc = load_scenario(scenario)
    serial = run_scenario(sc, tmp_path / "serial")
    with PlotWorkers() as workers:
        beside = run_scenario(sc, tmp_path / "beside", workers=workers, twin_beside=True)
    names = [p.name for p in serial.files]
    assert names == [p.name for p in beside.files]
    assert {"path.png", "tracking_error.png", "wheels.png", "sonar.png", "estimates.png"} <= set(
        names
    )
    assert serial.twin is not None and beside.twin is not None
    assert serial.summary.keys() == beside.summary.keys()
    for key in serial.summary:
        if key != "wall_time_s":
            assert serial.summary[key] == beside.summary[key], key
    for name in names:
        if name != "summary.json":
            a = (tmp_path / "serial" / name).read_bytes()
            assert a == (tmp_path / "beside" / name).read_bytes(), name


def test_the_plots_are_shared_in_two_groups_of_about_equal_time() -> None:
    from mecanav.viz.plot_workers import COST, share
    from mecanav.viz.plots import PLOTS

    a, b = share(list(PLOTS))
    assert sorted(a + b) == sorted(PLOTS) and not set(a) & set(b)
    load = sorted(sum(COST[p] for p in g) for g in (a, b))
    assert load[1] - load[0] <= min(COST.values())
    assert share(["path"]) == (["path"], [])
    assert share([]) == ([], [])


def test_the_queue_gives_the_groups_when_the_times_are_as_measured() -> None:
    from mecanav.viz.plot_workers import COST, queue_order, share
    from mecanav.viz.plots import PLOTS

    order = queue_order(list(PLOTS))
    assert sorted(order) == sorted(PLOTS)
    done = [0, 0]  # two workers taking the next plot when free, with the times of COST
    drawn: list[list[str]] = [[], []]
    for p in order:
        w = 0 if done[0] <= done[1] else 1
        drawn[w].append(p)
        done[w] += COST[p]
    assert sorted(map(sorted, drawn)) == sorted(map(sorted, share(list(PLOTS))))
    assert queue_order(["path"]) == ["path"] and queue_order([]) == []


def test_two_workers_share_the_queue_and_draw_each_plot_once(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from mecanav.viz import plot_workers, plots

    def fake_pngs(rec: object, name: str, chosen: list[str]) -> dict[str, bytes]:
        time.sleep(0.05)  # the other process takes plots meanwhile
        return {p: str(os.getpid()).encode() for p in chosen}

    monkeypatch.setattr(plots, "plot_pngs", fake_pngs)
    names = list(plots.PLOTS)
    pngs = plot_workers._draw_shared(None, "x", names)  # type: ignore[arg-type]
    assert sorted(pngs) == sorted(names)
    drawers = set(pngs.values())
    assert str(os.getpid()).encode() in drawers and len(drawers) == 2


def test_mecanav_fork_never_turns_forking_off(monkeypatch: pytest.MonkeyPatch) -> None:
    assert forked.available()
    monkeypatch.setenv(forked.FORK_ENV, "never")
    assert not forked.available()


def test_the_twin_is_forked_after_the_main_runs_first_tick(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from mecanav.runner import run_scenario
    from mecanav.scenario.config import load_scenario

    scenario = tmp_path / "s.toml"
    scenario.write_text(SCENARIO)
    sc = load_scenario(scenario)
    ticks: list[float] = []
    forked_at: list[int] = []
    real = forked.Forked

    def spy(*args: object, **kwargs: object) -> Forked:
        forked_at.append(len(ticks))
        return real(*args, **kwargs)

    monkeypatch.setattr(forked, "Forked", spy)
    beside = run_scenario(sc, None, progress=lambda what, t, h: ticks.append(t), twin_beside=True)
    assert forked_at == [1]  # one child, forked once the first tick is reported
    assert len(ticks) > 100
    serial = run_scenario(sc, None)
    assert beside.twin is not None and serial.twin is not None
    for name, channel in serial.twin.channels.items():
        assert np.array_equal(channel, beside.twin.channels[name], equal_nan=True), name
    assert beside.summary.keys() == serial.summary.keys()
