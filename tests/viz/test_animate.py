"""Animations: frame count and size, the robot drawn where the trace puts it, clean failures."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from PIL import Image

from mecanav.viz.animate import AnimationError, animate, frame_times
from mecanav.viz.run_files import load_run
from mecanav.viz.scene import MODE_COLOURS, Scene
from recorded_run import write_run


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_run(tmp_path_factory.mktemp("run") / "recorded")


@pytest.fixture(scope="module")
def gif(run_dir: Path) -> tuple[Path, object]:
    out = run_dir / "anim.gif"
    return out, animate(run_dir, out, fps=10, speed=1.0)


def _frames(path: Path) -> list[np.ndarray]:
    im = Image.open(path)
    frames = []
    for i in range(im.n_frames):
        im.seek(i)
        frames.append(np.asarray(im.convert("RGB")))
    return frames


def _blob(frame: np.ndarray, colour: str, tol: int = 4) -> tuple[np.ndarray, int]:
    """Centroid (column, row) and pixel count of the pixels of one colour."""
    rgb = np.round(np.array(to_rgb(colour)) * 255).astype(int)
    mask = np.all(np.abs(frame.astype(int) - rgb) <= tol, axis=2)
    rows, cols = np.nonzero(mask)
    return np.array([cols.mean(), rows.mean()]) if len(rows) else np.full(2, np.nan), len(rows)


def test_frame_times_cover_the_run_at_the_rate() -> None:
    t = np.arange(0, 296) * 0.02  # 5.9 s of ticks
    times = frame_times(t, fps=10, speed=1.0)
    assert len(times) == 60 and times[0] == 0.0 and times[-1] <= t[-1]
    np.testing.assert_allclose(np.diff(times), 0.1)
    assert len(frame_times(t, fps=10, speed=2.0)) == 30
    with pytest.raises(AnimationError, match="--fps"):
        frame_times(t, fps=0, speed=1.0)
    with pytest.raises(AnimationError, match="--speed"):
        frame_times(t, fps=10, speed=-1.0)


def test_gif_has_one_frame_per_step_at_the_frame_size(run_dir: Path, gif) -> None:
    path, result = gif
    run = load_run(run_dir)
    expected = len(frame_times(run.t_s, 10, 1.0))
    im = Image.open(path)
    assert im.n_frames == result.n_frames == expected
    assert im.size == result.size_px == (640, 512)
    assert im.info["duration"] == 100
    assert not [p.name for p in run_dir.iterdir() if p.name.startswith(".")]  # no temp left


def test_robot_body_is_drawn_at_the_traced_pose(run_dir: Path, gif) -> None:
    path, result = gif
    run = load_run(run_dir)
    scene = Scene(run, result.size_px)  # the same view, for the world -> pixel mapping
    ticks = run.tick_at(frame_times(run.t_s, 10, 1.0))
    frames = _frames(path)
    radius_px = run.robot_radius_m * abs(np.diff(scene.pixel_of(np.array([[0, 0], [1, 0]]))[:, 0]))
    modes = set()
    for f in np.linspace(0, len(frames) - 1, 7).astype(int):
        k = int(ticks[f])
        mode = str(run.mode[k])
        modes.add(mode)
        centre, count = _blob(frames[f], MODE_COLOURS[mode])
        assert count > 0.6 * np.pi * radius_px[0] ** 2  # the body, in its mode's colour
        np.testing.assert_allclose(centre, scene.pixel_of(run.pose[k, :2]), atol=1.5)
    assert len(modes) >= 2  # the run changes mode, and the colour follows


def test_speed_shortens_the_animation(run_dir: Path, tmp_path: Path) -> None:
    result = animate(run_dir, tmp_path / "fast.gif", fps=5, speed=4.0)
    assert Image.open(tmp_path / "fast.gif").n_frames == result.n_frames
    assert result.n_frames == len(frame_times(load_run(run_dir).t_s, 5, 4.0))


def test_mp4_frames_and_size(run_dir: Path, tmp_path: Path) -> None:
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / "anim.mp4"
    result = animate(run_dir, out, fps=10, speed=2.0)
    n_frames, _ = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert n_frames == result.n_frames
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)
    reader.close()
    assert tuple(meta["size"]) == result.size_px


def test_mp4_without_imageio_ffmpeg_is_a_clear_error(
    run_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    with pytest.raises(AnimationError, match=r"imageio-ffmpeg.*mecanav\[anim\]"):
        animate(run_dir, tmp_path / "out" / "anim.mp4")
    assert not (tmp_path / "out").exists()


def test_bad_requests_write_nothing(run_dir: Path, tmp_path: Path) -> None:
    with pytest.raises(AnimationError, match=r"unknown animation format '\.avi'"):
        animate(run_dir, tmp_path / "a.avi")
    with pytest.raises(AnimationError, match="is a folder"):
        animate(run_dir, tmp_path)
    assert list(tmp_path.iterdir()) == []
