"""Tests of the tracker settings: the shared config, each method's options, their validation."""

from __future__ import annotations

from pathlib import Path

import pytest

from mecanav.perception import (
    KalmanOptions,
    OracleOptions,
    PerceptionConfig,
    TwoPointOptions,
    perception_config,
)
from mecanav.scenario.config import load_scenario
from mecanav.scenario.validate import ConfigError


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("pose_source", "gps"),
        ("max_tracks", 0),
        ("obstacle_radius_m", -1.0),
        ("measurement_model", "beam"),
        ("miss_prob", 1.0),
        ("track_timeout_s", 0.0),
    ],
)
def test_config_validation(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        perception_config(**{field: value})


@pytest.mark.parametrize(
    ("field", "value"),
    [("range_min_m", 5.0), ("locus_range_m", -1.0), ("crowd_stale_s", -0.1)],
)
def test_new_config_fields_validated(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        perception_config(**{field: value})


def test_flat_keys_split_into_shared_settings_and_the_method_options() -> None:
    cfg = perception_config(method="two_point", gate_m=0.3, max_tracks=4, pose_source="odometry")
    assert cfg.method == "two_point" and cfg.max_tracks == 4 and cfg.pose_source == "odometry"
    assert cfg.options == TwoPointOptions(gate_m=0.3)
    assert perception_config() == PerceptionConfig() == PerceptionConfig(options=KalmanOptions())
    assert PerceptionConfig(method="oracle", options={"range_m": 2.0}).options == OracleOptions(2.0)
    with pytest.raises(ValueError, match=r"gate_chi2: not an option of tracker 'two_point' "):
        perception_config(method="two_point", gate_chi2=4.0)
    with pytest.raises(ValueError, match="options: tracker 'kalman' takes KalmanOptions"):
        PerceptionConfig(options=TwoPointOptions())
    with pytest.raises(ValueError, match="method: unknown tracker 'nope'"):
        PerceptionConfig(method="nope")


def _perception_table(tmp_path: Path, body: str) -> PerceptionConfig:
    path = tmp_path / "scenario.toml"
    path.write_text(f'name = "x"\n[perception]\n{body}\n')
    return load_scenario(path).perception


def test_scenario_table_reads_the_method_options_through_the_registry(tmp_path: Path) -> None:
    cfg = _perception_table(
        tmp_path, 'method = "kalman"\ngate_chi2 = 5.0\nmax_tracks = 6\npose_source = "odometry"'
    )
    assert cfg.options == KalmanOptions(gate_chi2=5.0)
    assert (cfg.max_tracks, cfg.pose_source) == (6, "odometry")
    assert _perception_table(tmp_path, 'method = "oracle"\nrange_m = 1.5').options.range_m == 1.5
    assert _perception_table(tmp_path, "").options == KalmanOptions()


@pytest.mark.parametrize(
    ("body", "message"),
    [
        (
            'method = "kalman"\ngate_chi = 4',
            "perception.gate_chi: unknown key; did you mean 'gate_chi2'?",
        ),
        ("max_track = 4", "perception.max_track: unknown key; did you mean 'max_tracks'?"),
        (
            'method = "two_point"\nmiss_prob = 0.2',
            "perception.miss_prob: not an option of tracker 'two_point' (an option of kalman)",
        ),
        ('method = "oracle"\nrange_m = -1.0', "perception.range_m: must be > 0"),
        ('method = "kalman"\nmiss_prob = "high"', "perception.miss_prob: must be a number"),
        ("max_tracks = 0", "perception.max_tracks: must be >= 1"),
    ],
)
def test_scenario_table_errors_name_the_key(tmp_path: Path, body: str, message: str) -> None:
    with pytest.raises(ConfigError) as info:
        _perception_table(tmp_path, body)
    assert message in str(info.value) and "\n" not in str(info.value)
