"""``mecanav animate`` and ``mecanav run --animate`` as a user runs them."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

from cli_helpers import mecanav
from recorded_run import write_run


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_run(tmp_path_factory.mktemp("run") / "recorded")


def test_animate_writes_the_gif_and_says_so(run_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "sub" / "a.gif"
    res = mecanav("animate", str(run_dir), "--out", str(out), "--fps", "4", "--speed", "2")
    assert res.returncode == 0, res.stderr
    duration = json.loads((run_dir / "summary.json").read_text())["duration_s"]
    frames = math.floor(duration * 4 / 2 + 1e-9) + 1  # 4 fps at 2 s/s: one frame per 0.5 s
    assert 10 <= frames <= 14  # the recorded run lasts about 6 s
    assert Image.open(out).n_frames == frames
    assert f"{frames} frames" in res.stdout and "640×512" in res.stdout


def _bad_cases(run_dir: Path, tmp: Path) -> list[tuple[list[str], str, Path]]:
    (tmp / "file.txt").write_text("x")
    (tmp / "empty").mkdir()
    return [
        (["animate", str(tmp / "missing")], "no such run folder", tmp / "missing"),
        (["animate", str(tmp / "empty")], "not a run folder", tmp / "empty" / "animation.gif"),
        (["animate", str(run_dir), "--out", str(tmp / "a.avi")], "unknown animation format",
         tmp / "a.avi"),
        (["animate", str(run_dir), "--out", str(tmp / "file.txt" / "a.gif")], "is not a folder",
         tmp / "file.txt" / "a.gif"),
        (["animate", str(run_dir), "--fps", "-3", "--out", str(tmp / "b.gif")], "--fps",
         tmp / "b.gif"),
    ]  # fmt: skip


@pytest.mark.parametrize("case", range(5))
def test_bad_input_is_one_line_exit_2_and_no_file(run_dir: Path, tmp_path: Path, case: int) -> None:
    args, needle, target = _bad_cases(run_dir, tmp_path)[case]
    res = mecanav(*args)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mecanav: error:") and needle in lines[0]
    assert not target.exists()
    assert "Traceback" not in res.stderr + res.stdout


def test_mp4_without_imageio_ffmpeg_exits_2(run_dir: Path, tmp_path: Path) -> None:
    shim = tmp_path / "shim"
    (shim / "imageio_ffmpeg").mkdir(parents=True)
    (shim / "imageio_ffmpeg" / "__init__.py").write_text("raise ImportError('hidden for a test')\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(shim), *sys.path]))
    out = tmp_path / "a.mp4"
    res = subprocess.run(
        [sys.executable, "-m", "mecanav.cli", "animate", str(run_dir), "--out", str(out)],
        capture_output=True, text=True, env=env, timeout=300,
    )  # fmt: skip
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "imageio-ffmpeg" in lines[0] and "mecanav[anim]" in lines[0]
    assert not out.exists()


def test_run_animate_leaves_animation_gif_in_the_run_folder(tmp_path: Path) -> None:
    scenario = tmp_path / "s.toml"
    scenario.write_text(
        'name = "anim"\n[path]\nshape = "polyline"\npoints_m = [[0, 0], [0.3, 0]]\nspeed_m_s = 0.3\n'
    )
    out = tmp_path / "out"
    res = mecanav("run", str(scenario), "--out", str(out), "--animate")
    assert res.returncode == 0, res.stderr
    assert Image.open(out / "animation.gif").n_frames >= 10
    assert "animation written" in res.stdout
