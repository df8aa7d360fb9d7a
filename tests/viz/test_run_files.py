"""Reading a run folder back: the arrays match the files a run wrote; bad folders fail in one line."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from mecanav.viz.run_files import (
    OutputPathError,
    RunFilesError,
    load_run,
    prepare_output,
    temp_beside,
)
from recorded_run import write_run


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_run(tmp_path_factory.mktemp("run") / "recorded")


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def test_arrays_match_the_files(run_dir: Path) -> None:
    run = load_run(run_dir)
    trace = _rows(run_dir / "trace.csv")
    assert run.n_ticks == len(trace)
    k = len(trace) // 2
    assert run.pose[k].tolist() == [float(trace[k][c]) for c in ("x", "y", "theta")]
    assert run.obstacles.shape == (len(trace), 1, 2)
    assert run.mode[k] == trace[k]["mode"]
    sonar = _rows(run_dir / "sonar.csv")
    assert len(run.sonar.t_s) == len(sonar)
    no_echo = [r["range_m"] == "" for r in sonar]
    assert np.isnan(run.sonar.range_m).tolist() == no_echo
    assert any(no_echo) and not all(no_echo)
    meta = json.loads((run_dir / "run.json").read_text())
    assert run.robot_radius_m == meta["robot"]["radius_m"] == 0.25
    assert len(meta["sonar"]["mount_angle_rad"]) == 6
    assert run.obstacle_radius_m.tolist() == [0.15]


def test_tracks_carry_the_kalman_covariance(run_dir: Path) -> None:
    tracks = load_run(run_dir).tracks
    assert len(tracks.t_s) > 0
    cov = tracks.cov_m2
    assert np.all(np.isfinite(cov))
    assert np.all(cov[:, 0] > 0) and np.all(cov[:, 2] > 0)
    assert np.all(cov[:, 0] * cov[:, 2] >= cov[:, 1] ** 2 * (1 - 1e-5))  # positive semi-definite


def test_desired_path_runs_from_start_to_goal(run_dir: Path) -> None:
    run = load_run(run_dir)
    path = run.desired_path_m
    np.testing.assert_allclose(path[0], [0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(path[-1], [1.0, 0.6], atol=1e-6)
    assert np.all(np.hypot(*np.diff(path, axis=0).T) < 0.05)  # dense: a point every 0.1 s


def test_tick_at_picks_the_latest_tick_not_after(run_dir: Path) -> None:
    run = load_run(run_dir)
    t = run.t_s
    idx = run.tick_at(np.array([t[0], t[3] + 0.001, t[-1] + 5.0]))
    assert idx.tolist() == [0, 3, run.n_ticks - 1]


def test_bad_folders(tmp_path: Path, run_dir: Path) -> None:
    with pytest.raises(RunFilesError, match="no such run folder"):
        load_run(tmp_path / "missing")
    (tmp_path / "file.txt").write_text("x")
    with pytest.raises(RunFilesError, match="not a folder"):
        load_run(tmp_path / "file.txt")
    with pytest.raises(RunFilesError, match="not a run folder"):
        load_run(tmp_path)
    broken = tmp_path / "broken"
    broken.mkdir()
    for name in ("summary.json", "run.json"):
        (broken / name).write_text((run_dir / name).read_text())
    (broken / "trace.csv").write_text("t,x\n0,1\n")
    with pytest.raises(RunFilesError, match="missing column 'y'"):
        load_run(broken)


def test_outputs_are_checked_before_writing(tmp_path: Path) -> None:
    (tmp_path / "file.txt").write_text("x")
    with pytest.raises(OutputPathError, match="is not a folder"):
        prepare_output(tmp_path / "file.txt" / "a" / "out.gif")
    with pytest.raises(OutputPathError, match="is a folder"):
        prepare_output(tmp_path)
    prepare_output(tmp_path / "new" / "deeper" / "out.gif")
    assert (tmp_path / "new" / "deeper").is_dir()
    tmp = temp_beside(tmp_path / "out.mp4")
    assert tmp.parent == tmp_path and tmp.suffix == ".mp4" and tmp.name.startswith(".")
