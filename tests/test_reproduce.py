"""mecanav reproduce: every promised file of the paper's two examples."""

from __future__ import annotations

import json
from pathlib import Path

from mecanav.reproduce import VARIANTS


def test_reproduce_writes_every_promised_file(tmp_path: Path) -> None:
    from mecanav.reproduce import reproduce

    _, files = reproduce(tmp_path / "rep")
    names = {p.relative_to(tmp_path / "rep").as_posix() for p in files}
    for n in (1, 2):
        for run in ("free", *VARIANTS):
            for f in ("summary.json", "trace.csv", "path.png", "tracking_error.png", "wheels.png"):
                assert f"example{n}/{run}/{f}" in names
    for f in ("report.md", "reproduce.json", "fig7_example1_tracking_error.png", "fig8_example1_paths.png",
              "fig9_example2_tracking_error.png", "fig10_example2_paths.png", "example1.gif",
              "example2.gif"):  # fmt: skip
        assert f in names
    report = (tmp_path / "rep" / "report.md").read_text()
    assert "Table 2" in report and "Table 3" in report and "0.368" in report and "0.626" in report
    data = json.loads((tmp_path / "rep" / "reproduce.json").read_text())
    for n in (1, 2):
        for m in VARIANTS:
            s = data[f"example{n}"][m]
            assert {
                "extra_length_m",
                "extra_time_s",
                "encounters",
                "collisions",
                "mode_time_s",
            } <= set(s)
