"""``mecanav export`` as a user runs it."""

from __future__ import annotations

from pathlib import Path

import pytest

from cli_helpers import mecanav
from recorded_run import write_run


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_run(tmp_path_factory.mktemp("run") / "recorded")


def test_export_writes_the_bag_and_the_layout(run_dir: Path) -> None:
    pytest.importorskip("mcap_ros2")
    res = mecanav("export", str(run_dir), "--format", "foxglove")
    assert res.returncode == 0, res.stderr
    assert (run_dir / "run.mcap").stat().st_size > 0
    assert (run_dir / "run.layout.json").is_file()
    assert "12 topics" in res.stdout and "Foxglove layout" in res.stdout


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--format", "rosbag"], "unknown format 'rosbag'"),
        (["--out", "{tmp}/file.txt/a.mcap"], "is not a folder"),
    ],
)
def test_bad_input_is_one_line_exit_2(run_dir: Path, tmp_path: Path, args, needle) -> None:
    (tmp_path / "file.txt").write_text("x")
    res = mecanav("export", str(run_dir), *[a.format(tmp=tmp_path) for a in args])
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mecanav: error:") and needle in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]


def test_missing_run_folder(tmp_path: Path) -> None:
    res = mecanav("export", str(tmp_path / "nope"))
    assert res.returncode == 2 and "no such run folder" in res.stderr
    assert not (tmp_path / "nope").exists()
