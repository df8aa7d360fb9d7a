"""Animate a recorded run into a GIF (Pillow) or an MP4 (imageio-ffmpeg).

Frames are drawn by :class:`~mecanav.viz.scene.Scene` from the run's files only. Frame f shows
the latest tick at or before simulated time ``t0 + f * speed / fps``; the last frame shows the
last tick. A GIF shares one palette over all frames (made from a few probe frames and the
scene's key colours), so the robot's colour is the same in every frame. The file is written
under a temporary name beside the target and renamed into place once complete.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.colors import to_rgb

from mecanav.viz.labels import BADGE_ALPHA
from mecanav.viz.run_files import RunFiles, load_run, prepare_output, temp_beside
from mecanav.viz.scene import MODE_COLOURS, OBSTACLE_COLOUR, OTHER_MODE_COLOUR, Scene

FORMATS = (".gif", ".mp4")
"""Animation file types, by suffix."""
DEFAULT_SIZE_PX = (640, 512)
"""Frame width and height [px]; multiples of 16, as H.264 encoders prefer."""
MAX_FRAMES = 20000
"""Refuse animations longer than this many frames (a typo in --fps or --speed)."""


class AnimationError(ValueError):
    """Bad animation request: unknown format, bad rate, missing optional dependency."""


@dataclass(frozen=True)
class AnimationResult:
    """What :func:`animate` wrote and how long it took.

    Attributes:
        path: The file written.
        n_frames: Frames in the file.
        size_px: Frame width and height [px].
        fps: Frames per second of playback.
        speed: Simulated seconds per second of playback.
        sim_span_s: Simulated time the animation covers [s].
        render_s: Wall time spent drawing frames [s].
        encode_s: Wall time spent encoding and writing [s].
    """

    path: Path
    n_frames: int
    size_px: tuple[int, int]
    fps: float
    speed: float
    sim_span_s: float
    render_s: float
    encode_s: float

    @property
    def total_s(self) -> float:
        """Wall time of drawing and writing [s]."""
        return self.render_s + self.encode_s

    def describe(self) -> str:
        """One line for a terminal."""
        w, h = self.size_px
        return (
            f"{self.path}: {self.n_frames} frames, {w}×{h} px, {self.sim_span_s:.2f} s simulated "
            f"at {self.fps:g} fps ×{self.speed:g}, in {self.total_s:.2f} s "
            f"(drawing {self.render_s:.2f} s, encoding {self.encode_s:.2f} s)"
        )


def frame_times(t_s: np.ndarray, fps: float, speed: float) -> np.ndarray:
    """Simulated time of each frame: every ``speed / fps`` seconds from the first tick on.

    Raises:
        AnimationError: for a non-positive rate or too many frames.
    """
    if not (np.isfinite(fps) and fps > 0):
        raise AnimationError(f"--fps: must be > 0 (got {fps:g})")
    if not (np.isfinite(speed) and speed > 0):
        raise AnimationError(f"--speed: must be > 0 (got {speed:g})")
    t0, t1 = float(t_s[0]), float(t_s[-1])
    step = speed / fps
    n = int(np.floor((t1 - t0) / step + 1e-9)) + 1
    if n > MAX_FRAMES:
        raise AnimationError(f"{n} frames is more than {MAX_FRAMES}: lower --fps or raise --speed")
    return t0 + step * np.arange(n)


def check_format(out: Path) -> str:
    """The animation format of ``out`` from its suffix.

    Raises:
        AnimationError: for a suffix other than .gif or .mp4.
    """
    suffix = out.suffix.lower()
    if suffix not in FORMATS:
        raise AnimationError(
            f"{out}: unknown animation format {suffix or '(no suffix)'!r} (use .gif or .mp4)"
        )
    return suffix


def _mp4_modules():
    """imageio's v2 API, checking that imageio-ffmpeg (its FFMPEG plugin's encoder) is there."""
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401
    except ImportError as exc:
        raise AnimationError(
            "MP4 needs imageio and imageio-ffmpeg: pip install 'mecanav[anim]' (or write a .gif)"
        ) from exc
    return imageio


def _mp4_writer(path: Path, fps: float):
    return _mp4_modules().get_writer(
        path, format="FFMPEG", mode="I", fps=fps, codec="libx264", pixelformat="yuv420p",
        macro_block_size=16, quality=7, ffmpeg_log_level="error",
    )  # fmt: skip


def _palette(scene: Scene, ticks: np.ndarray):
    """A 256-colour palette: the scene's key colours exactly, the rest fitted to probe frames."""
    from PIL import Image

    body = np.array([to_rgb(c) for c in (*MODE_COLOURS.values(), OTHER_MODE_COLOUR)])
    badge = BADGE_ALPHA * body + (1.0 - BADGE_ALPHA)  # the badge over white
    fixed = np.array([to_rgb(c) for c in (OBSTACLE_COLOUR, "#000000", "#ffffff")])
    keys = np.vstack([body, badge, fixed])
    key_rgb = (keys * 255).round().astype(np.uint8)
    picks = ticks[np.linspace(0, len(ticks) - 1, 5).astype(int)]
    probes = np.vstack([scene.draw(int(k))[::2, ::2, :3].copy() for k in picks])
    fitted = Image.fromarray(probes).quantize(256 - len(keys), method=Image.Quantize.MEDIANCUT)
    rest = np.array(fitted.getpalette()[: 3 * (256 - len(keys))], dtype=np.uint8)
    palette = Image.new("P", (1, 1))
    palette.putpalette(np.concatenate([key_rgb.ravel(), rest]).tolist())
    return palette


def _gif_frames(scene: Scene, ticks: np.ndarray, times: np.ndarray, palette) -> Iterator:
    from PIL import Image

    for k, t in zip(ticks, times, strict=True):
        rgba = Image.frombuffer("RGBA", scene.size_px, scene.draw(int(k), float(t)))
        yield rgba.convert("RGB").quantize(palette=palette, dither=Image.Dither.NONE)


def _frames_of(run: RunFiles, fps: float, speed: float) -> tuple[np.ndarray, np.ndarray]:
    times = frame_times(run.t_s, fps, speed)
    return run.tick_at(times), times


def animate(
    run: RunFiles | Path,
    out: Path,
    fps: float = 10.0,
    speed: float = 1.0,
    size_px: tuple[int, int] = DEFAULT_SIZE_PX,
) -> AnimationResult:
    """Draw a recorded run into ``out`` (.gif or .mp4).

    Args:
        run: The run, or its folder.
        out: The file to write; its suffix picks the format. Its folder is created if needed.
        fps: Frames per second of playback.
        speed: Simulated seconds per second of playback.
        size_px: Frame width and height [px].

    Returns:
        The file, frame count and timings.

    Raises:
        AnimationError: bad format or rate, or MP4 without imageio-ffmpeg.
        RunFilesError: the run folder cannot be read.
        OutputPathError: ``out`` is a folder or lies under a file.
        OSError: the file cannot be written (nothing is left behind).
    """
    out = Path(out)
    if out.is_dir():
        raise AnimationError(f"{out}: is a folder; give a file name ending in .gif or .mp4")
    fmt = check_format(out)
    if fmt == ".mp4":
        _mp4_modules()
    run = run if isinstance(run, RunFiles) else load_run(Path(run))
    ticks, times = _frames_of(run, fps, speed)
    prepare_output(out)
    tmp = temp_beside(out)
    try:
        render_s, encode_s = _write(run, tmp, fmt, ticks, times, fps, size_px)
        tmp.replace(out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    span = float(times[-1] - times[0]) if len(times) else 0.0
    return AnimationResult(out, len(ticks), size_px, fps, speed, span, render_s, encode_s)


def _write(
    run: RunFiles,
    path: Path,
    fmt: str,
    ticks: np.ndarray,
    times: np.ndarray,
    fps: float,
    size_px: tuple[int, int],
) -> tuple[float, float]:
    """Draw and encode every frame; (drawing, encoding) wall times [s].

    Drawing includes building the scene and, for a GIF, fitting the palette and mapping each
    frame to it; encoding is the writer's time.
    """
    t0 = time.perf_counter()
    scene = Scene(run, size_px)
    setup = time.perf_counter() - t0
    write = _write_mp4 if fmt == ".mp4" else _write_gif
    render, encode = write(scene, path, ticks, times, fps)
    return setup + render, encode


def _write_mp4(
    scene: Scene, path: Path, ticks: np.ndarray, times: np.ndarray, fps: float
) -> tuple[float, float]:
    """Stream the frames to an H.264 encoder; (drawing, encoding) wall times [s]."""
    writer = _mp4_writer(path, fps)
    render = encode = 0.0
    try:
        for k, t in zip(ticks, times, strict=True):
            a = time.perf_counter()
            frame = scene.draw(int(k), float(t))
            b = time.perf_counter()
            writer.append_data(frame)
            render += b - a
            encode += time.perf_counter() - b
    finally:
        c = time.perf_counter()
        writer.close()
        encode += time.perf_counter() - c
    return render, encode


def _write_gif(
    scene: Scene, path: Path, ticks: np.ndarray, times: np.ndarray, fps: float
) -> tuple[float, float]:
    """Quantize every frame to one palette, then let Pillow write the GIF; wall times [s]."""
    t0 = time.perf_counter()
    palette = _palette(scene, ticks)
    frames = list(_gif_frames(scene, ticks, times, palette))
    render = time.perf_counter() - t0
    c = time.perf_counter()
    duration_ms = max(10, round(1000.0 / fps / 10.0) * 10)  # GIF delays are centiseconds
    frames[0].save(
        path, format="GIF", save_all=True, append_images=frames[1:], duration=duration_ms,
        loop=0, optimize=False, disposal=1,
    )  # fmt: skip
    return render, time.perf_counter() - c
