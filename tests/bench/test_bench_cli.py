"""``mecanav bench`` as a user runs it: the quick suite, resuming, redrawing, bad input."""

from __future__ import annotations

import re
from pathlib import Path

from bench_helpers import TINY_SET

from cli_helpers import mecanav

QUICK = [
    "bench", "--suite", "quick", "--families", "crossing,static_clutter", "--methods",
    "none,priority", "--perception", "kalman", "--runs", "1", "--workers", "1",
    *(a for item in TINY_SET for a in ("--set", item)),
]  # fmt: skip


def test_quick_suite_writes_store_report_and_figures(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    res = mecanav(*QUICK, "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert "4 episodes computed, 4 rows" in res.stdout
    assert "4/4" in res.stderr  # the progress bar's last state
    report = (out / "report.md").read_text()
    for heading in ("## Success rate", "## crossing", "## static_clutter"):
        assert heading in report
    rows = [
        line
        for line in report.splitlines()
        if re.match(r"\| (none|priority) \| kalman \| 1 \|", line)
    ]
    assert len(rows) >= 4  # one line per method in each family's table
    for name in ("crossing_speed.png", "crossing_bearing.png", "crossing_examples.png",
                 "static_clutter_examples.png"):  # fmt: skip
        assert (out / "figures" / name).stat().st_size > 0
    assert not (out / "figures" / "static_clutter_speed.png").exists()  # static: no speed axis

    again = mecanav(*QUICK, "--out", str(out), "--no-report")
    assert again.returncode == 0, again.stderr
    assert "0 episodes computed, 4 rows" in again.stdout

    (out / "report.md").unlink()
    redraw = mecanav("bench", "--report", str(out))
    assert redraw.returncode == 0, redraw.stderr
    assert (out / "report.md").read_text() == report


def test_bad_bench_input_is_one_line_and_exit_2(tmp_path: Path) -> None:
    out = tmp_path / "never"
    for args, message in [
        (["--families", "crossing,obliqe"], "did you mean 'oblique'"),
        (["--set", "crossing.speed=1"], "did you mean 'speed_m_s'"),
        (["--workers", "0", "--families", "crossing", "--runs", "1"], "--workers: must be >= 1"),
        (["--families", "crossing", "--runs", "1", "--scheduler", "tcp://127.0.0.1:1"],
         "--scheduler tcp://127.0.0.1:1: cannot connect"),
    ]:  # fmt: skip
        res = mecanav("bench", "--out", str(out), *args)
        assert res.returncode == 2, (args, res.stderr)
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and message in lines[0], (args, res.stderr)
    assert not out.exists()
    (tmp_path / "a_file").write_text("")
    res = mecanav("bench", "--suite", "quick", "--out", str(tmp_path / "a_file"))
    assert res.returncode == 2 and res.stderr.strip() == (
        f"mecanav: error: --out {tmp_path / 'a_file'}: exists and is not a folder"
    ), res.stderr
    res = mecanav("bench", "--report", str(tmp_path / "nothing"))
    assert res.returncode == 2 and "no such benchmark store" in res.stderr
