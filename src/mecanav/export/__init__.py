"""Export a recorded run to other tools' formats: a ROS 2 bag in MCAP (and a Foxglove layout).

Like :mod:`mecanav.viz`, exports read a run's recorded files only. Files are written under a
temporary name beside their target and renamed into place once complete, so a failed export
leaves nothing behind.
"""

from __future__ import annotations

import difflib
import json
from dataclasses import dataclass
from pathlib import Path

from mecanav.export.mcap import ExportError, ExportResult, write_mcap, writer_class
from mecanav.viz.run_files import RunFiles, load_run, prepare_output, temp_beside

EXPORT_FORMATS = ("mcap", "foxglove")
"""``mcap``: the MCAP file; ``foxglove``: the MCAP file and a Foxglove layout beside it."""

__all__ = ["EXPORT_FORMATS", "ExportError", "ExportResult", "Exported", "export_run"]


@dataclass(frozen=True)
class Exported:
    """The files of one export."""

    mcap: ExportResult
    layout: Path | None


def check_format(fmt: str) -> str:
    """``fmt`` if it is an export format.

    Raises:
        ExportError: naming the nearest format.
    """
    if fmt in EXPORT_FORMATS:
        return fmt
    near = difflib.get_close_matches(fmt, EXPORT_FORMATS, n=1)
    hint = f"did you mean {near[0]!r}? " if near else ""
    raise ExportError(
        f"--format: unknown format {fmt!r} ({hint}available: {', '.join(EXPORT_FORMATS)})"
    )


def layout_path(mcap_path: Path) -> Path:
    """Where the Foxglove layout of ``mcap_path`` goes: ``NAME.layout.json`` beside it."""
    return mcap_path.with_name(mcap_path.stem + ".layout.json")


def export_run(run: RunFiles | Path, fmt: str = "mcap", out: Path | None = None) -> Exported:
    """Export a run folder.

    Args:
        run: The run, or its folder.
        fmt: One of :data:`EXPORT_FORMATS`.
        out: The MCAP file [default: RUN_DIR/run.mcap]; its folder is created if needed.

    Raises:
        ExportError: unknown format, or the mcap libraries are missing.
        OutputPathError: ``out`` is a folder or lies under a file.
        RunFilesError: the run folder cannot be read.
        OSError: the files cannot be written (nothing is left behind).
    """
    check_format(fmt)
    run = run if isinstance(run, RunFiles) else load_run(Path(run))
    writer_class()  # the libraries are there, before anything is written
    out = Path(out) if out is not None else run.folder / "run.mcap"
    prepare_output(out)
    temps: list[tuple[Path, Path]] = []
    try:
        tmp = temp_beside(out)
        temps.append((tmp, out))
        result = write_mcap(run, tmp)
        layout_file = None
        if fmt == "foxglove":
            from mecanav.export.foxglove import layout

            layout_file = layout_path(out)
            tmp_layout = temp_beside(layout_file)
            temps.append((tmp_layout, layout_file))
            tmp_layout.write_text(json.dumps(layout(run), indent=2) + "\n")
        for tmp_file, final in temps:
            tmp_file.replace(final)
    except BaseException:
        for tmp_file, _ in temps:
            tmp_file.unlink(missing_ok=True)
        raise
    return Exported(ExportResult(out, result.counts, result.span_s), layout_file)
