"""Plots chosen by name: --plots all|none|LIST, drawn lazily; matplotlib and numba load late."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from cli_helpers import mecanav
from mecanav.viz.plots import PLOTS, parse_plots

SHORT = """
name = "plots"
[path]
shape = "polyline"
points_m = [[0, 0], [0.6, 0]]
speed_m_s = 0.3
[[obstacles]]
radius_m = 0.15
position_m = [0.4, 0.8]
velocity_m_s = [0.0, -0.05]
"""
DATA = {"summary.json", "trace.csv", "sonar.csv", "tracks.csv", "run.json"}


def test_parse_plots() -> None:
    assert parse_plots("all") == tuple(PLOTS)
    assert parse_plots("none") == ()
    assert parse_plots(" wheels, path ,wheels") == ("wheels", "path")
    with pytest.raises(ValueError, match="did you mean 'wheels'"):
        parse_plots("wheel")
    with pytest.raises(ValueError, match="comma-separated"):
        parse_plots(",")


@pytest.mark.parametrize(
    ("spec", "pngs"),
    [("none", set()), ("path,sonar", {"path.png", "sonar.png"})],
)
def test_run_writes_only_the_plots_asked_for(tmp_path: Path, spec: str, pngs: set[str]) -> None:
    scenario = tmp_path / "s.toml"
    scenario.write_text(SHORT)
    out = tmp_path / "out"
    res = mecanav("run", str(scenario), "--out", str(out), "--plots", spec)
    assert res.returncode == 0, res.stderr
    assert {p.name for p in out.iterdir()} == DATA | pngs
    for name in pngs:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_unknown_plot_exits_2_with_one_line_and_no_output(tmp_path: Path) -> None:
    scenario = tmp_path / "s.toml"
    scenario.write_text(SHORT)
    out = tmp_path / "out"
    res = mecanav("run", str(scenario), "--out", str(out), "--plots", "path,trackin_error")
    assert res.returncode == 2
    assert "did you mean 'tracking_error'" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert not out.exists()


def _loaded_at_import(modules: tuple[str, ...]) -> str:
    code = (
        "import sys, mecanav.cli, mecanav.runner; "
        f"print(sorted(m for m in {modules!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return out.stdout.strip()


def test_importing_the_command_loads_neither_matplotlib_nor_scipy_sparse() -> None:
    assert _loaded_at_import(("matplotlib", "scipy.sparse")) == "[]"


def test_importing_the_command_does_not_load_numba() -> None:
    assert _loaded_at_import(("numba", "scipy.special")) == "[]"


def test_warmup_compiles_every_kernel() -> None:
    res = mecanav("warmup")
    assert res.returncode == 0, res.stderr
    from mecanav.warmup import KERNELS

    for name in ("dynamics (RK4)", "controller (backstepping)", "obstacles (motion)",
                 "sonar (ranges)", "tracker (kalman)", "planner (priority)",
                 "sensor health monitor"):  # fmt: skip
        assert name in KERNELS and name in res.stdout
    assert "bytecode of the package" in res.stdout


def test_byte_compile_writes_the_bytecode_of_every_module() -> None:
    import importlib.util

    import mecanav
    from mecanav.warmup import byte_compile

    assert byte_compile()
    sources = list(Path(mecanav.__file__).parent.rglob("*.py"))
    assert sources and all(Path(importlib.util.cache_from_source(str(p))).exists() for p in sources)
