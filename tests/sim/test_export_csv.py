"""The CSV files of a run (trace, sonar, tracks) have the bytes :mod:`csv`'s writer gives.

The writers of :mod:`mecanav.sim.export` format whole columns at once; the functions below
write the same tables row by row through ``csv.writer`` (what the writers did before), and
the files must be equal byte for byte: with and without modes, faults, covariances, echoes.
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from mecanav.runner import simulate
from mecanav.scenario.config import scenario_from_dict
from mecanav.sensing.base import Readings
from mecanav.sim.export import (
    DIRECTION_NAMES,
    _fault_specs,
    _mode_names,
    _quoted,
    trace_table,
    track_channels,
    write_sonar_csv,
    write_trace_csv,
    write_tracks_csv,
)
from mecanav.sim.faults import active_labels
from mecanav.sim.recording import Recording
from recorded_run import scenario_table


def _g(value: float) -> str:
    return "" if not np.isfinite(value) else f"{value:.6g}"


def rowwise_trace(rec: Recording, path: Path) -> None:
    cols, rows = trace_table(rec)
    values = np.round(rows, 9).tolist()
    modes = _mode_names(rec)
    if modes is not None:
        cols = [*cols, "mode"]
        values = [[*row, m] for row, m in zip(values, modes, strict=True)]
    specs = _fault_specs(rec)
    if specs:
        cols = [*cols, "faults"]
        labels = active_labels(specs, rec.t)
        values = [[*row, f] for row, f in zip(values, labels, strict=True)]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        w.writerows(values)


def rowwise_sonar(rec: Recording, path: Path) -> None:
    ranges = rec.channels[Readings.RANGES_CHANNEL][:, 0]
    fired = rec.channels[Readings.FIRED_CHANNEL][:, 0]
    pose = rec.channels["state"][:, 0, :3]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "sensor", "range_m", "x", "y", "theta"])
        for k, s in zip(*np.nonzero(fired), strict=True):
            x, y, th = pose[k]
            w.writerow(
                [f"{rec.t[k]:.6g}", s + 1, _g(ranges[k, s]), f"{x:.6g}", f"{y:.6g}", f"{th:.6g}"]
            )


def rowwise_tracks(rec: Recording, path: Path) -> None:
    ids, pos, vel, direction, cov = track_channels(rec)
    names = DIRECTION_NAMES
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(
            ["t", "track_id", "x", "y", "vx", "vy", "direction", "cov_xx", "cov_xy", "cov_yy"]
        )
        for k, j in zip(*np.nonzero(ids >= 0), strict=True):
            c = cov[k, j]
            w.writerow([
                f"{rec.t[k]:.6g}", int(ids[k, j]), f"{pos[k, j, 0]:.6g}", f"{pos[k, j, 1]:.6g}",
                f"{vel[k, j, 0]:.6g}", f"{vel[k, j, 1]:.6g}", names[int(direction[k, j])],
                _g(c[0, 0]), _g(c[0, 1]), _g(c[1, 1]),
            ])  # fmt: skip


FAULTS = [
    {"kind": "wheel_slip", "wheel": 2, "value": 0.4, "start_s": 1.0},
    {"kind": "sensor_dead", "sensor": 3, "start_s": 0.5, "end_s": 2.0},
    {"kind": "dropout_burst", "sensor": 1, "start_s": 1.5, "end_s": 3.0},
]


@pytest.fixture(scope="module")
def recordings() -> dict[str, Recording]:
    plain = simulate(scenario_from_dict(scenario_table()))
    faulty = simulate(scenario_from_dict(scenario_table() | {"faults": FAULTS}))
    return {"plain": plain, "faults": faulty}


def _variants(rec: Recording) -> list[Recording]:
    """The recording, and copies without modes or covariances, with odd values written in."""
    bare = {k: v for k, v in rec.channels.items() if k not in ("mode", "track_cov")}
    odd = {k: v.copy() for k, v in rec.channels.items()}
    odd["state"][3, 0, :3] = [-0.0, 1e-7, 123456789.0]
    odd["state"][5, 0, 0] = np.nan  # trace writes "nan"
    odd["state"][6, 0, 1] = np.inf
    odd["track_cov"][odd["track_id"] >= 0] *= -1e-5
    odd["track_cov"][np.nonzero(odd["track_id"] >= 0)[0][:3]] = np.inf
    empty = dict(rec.channels)  # no reading, no track: the header alone
    empty[Readings.FIRED_CHANNEL] = np.zeros_like(rec.channels[Readings.FIRED_CHANNEL])
    empty["track_id"] = np.full_like(rec.channels["track_id"], -1)
    return [
        rec,
        dataclasses.replace(rec, channels=bare),
        dataclasses.replace(rec, channels=odd),
        dataclasses.replace(rec, channels=empty),
    ]


@pytest.mark.parametrize("kind", ["plain", "faults"])
def test_files_have_the_rowwise_writers_bytes(
    recordings: dict[str, Recording], kind: str, tmp_path: Path
) -> None:
    rec = recordings[kind]
    assert bool(_fault_specs(rec)) == (kind == "faults")
    assert np.any(~np.isfinite(rec.channels[Readings.RANGES_CHANNEL]))  # silences: empty
    assert np.any(rec.channels["track_id"] >= 0)
    for i, r in enumerate(_variants(rec)):
        for new, old, name in [
            (write_trace_csv, rowwise_trace, "trace"),
            (write_sonar_csv, rowwise_sonar, "sonar"),
            (write_tracks_csv, rowwise_tracks, "tracks"),
        ]:
            new(r, tmp_path / f"{name}{i}.csv")
            old(r, tmp_path / f"{name}{i}-rowwise.csv")
            got = (tmp_path / f"{name}{i}.csv").read_bytes()
            assert got == (tmp_path / f"{name}{i}-rowwise.csv").read_bytes(), (name, i)
            header_only = i == 3 and name != "trace"
            assert got.count(b"\r\n") == 1 if header_only else got.count(b"\r\n") > 10
    header = (tmp_path / "trace0.csv").read_text().splitlines()[0].split(",")
    assert ("faults" in header) == (kind == "faults") and "mode" in header
    assert "mode" not in (tmp_path / "trace1.csv").read_text().splitlines()[0]


def test_text_fields_are_quoted_as_csv_does(tmp_path: Path) -> None:
    fields = ["a", "", "b,c", 'say "x"', "line\nbreak", "cr\r", "a;b:c", " lead", "tab\t"]
    with (tmp_path / "f.csv").open("w", newline="") as fh:
        csv.writer(fh).writerow(fields)
    assert ",".join(_quoted(fields)) + "\r\n" == (tmp_path / "f.csv").read_bytes().decode()
