"""Every bad input gets one line: declared ranges, budgets, cross-section checks, the CLI's answer."""

from __future__ import annotations

import dataclasses
import signal
import sys
import time
import warnings
from pathlib import Path

import pytest

from cli_helpers import mecanav
from mecanav import cli
from mecanav.bounds import Bounds, bounded, bounds_table, check_bounds, field_bounds
from mecanav.model.params import RobotParams
from mecanav.scenario.config import scenario_from_dict
from mecanav.scenario.limits import MEMORY_BUDGET_BYTES, check_workload, workload
from mecanav.scenario.validate import ConfigError, build
from mecanav.sim.simulator import SimConfig


def test_bounds_parse_contain_and_describe() -> None:
    b = Bounds.parse("(0, 3600]", "s")
    assert (b.lo, b.hi, b.lo_open, b.hi_open, b.unit) == (0.0, 3600.0, True, False, "s")
    assert b.contains(3600.0) and b.contains(1e-300)
    assert not b.contains(0.0) and not b.contains(3600.1)
    assert not b.contains(float("nan")) and not b.contains(float("inf"))
    assert b.problem(float("inf")) == "must be finite and in (0, 3600] (got inf)"
    unbounded = Bounds.parse("(-inf, inf)")
    assert unbounded.contains(-1e308) and not unbounded.contains(float("-inf"))
    with pytest.raises(ValueError, match="interval"):
        Bounds.parse("0..1")
    with pytest.raises(ValueError, match="order"):
        Bounds.parse("[2, 1]")


def test_ranges_are_read_from_the_field_metadata() -> None:
    b = field_bounds(SimConfig, "duration_s")
    assert b is not None and b.interval() == "(0, 3600]" and b.unit == "s"
    assert b.describe() == "(0, 3600] s" and field_bounds(SimConfig, "seed").describe() == (
        "[0, 9223372036854775807]"
    )
    assert field_bounds(SimConfig, "record") is None
    table = bounds_table(RobotParams)
    assert table["wheel_radius_m"].unit == "m" and "radius_m" in table
    with pytest.raises(KeyError):
        field_bounds(SimConfig, "no_such_field")


@dataclasses.dataclass(frozen=True)
class _Options:
    """A dataclass the validator has never seen: its metadata alone gives the ranges."""

    gain: float = bounded(1.0, "(0, 10]", "1/s")
    pair: tuple[float, float] = bounded((0.0, 0.0), "[-1, 1]", "m")
    free: float = 0.0


def test_validator_reads_any_dataclass_metadata() -> None:
    assert build(_Options, {"gain": 10, "pair": [1, -1]}, "x") == _Options(10.0, (1.0, -1.0))
    cases = [
        ({"gain": 0}, "x.gain: must be finite and in (0, 10] (got 0)"),
        ({"gain": float("nan")}, "x.gain: must be finite and in (0, 10] (got nan)"),
        ({"pair": [0, 2]}, "x.pair[1]: must be finite and in [-1, 1] (got 2)"),
        ({"free": float("-inf")}, "x.free: must be finite (got -inf)"),
    ]
    for table, message in cases:
        with pytest.raises(ConfigError) as info:
            build(_Options, table, "x")
        assert str(info.value) == message


def test_dataclasses_check_their_own_ranges_when_built_directly() -> None:
    with pytest.raises(ValueError, match=r"duration_s: must be finite and in \(0, 3600\]"):
        SimConfig(duration_s=float("inf"))
    with pytest.raises(ValueError, match="wheel_radius_m"):
        RobotParams(wheel_radius_m=1e-300)
    check_bounds(_Options())  # defaults are in range


def test_simulation_duration_message_is_the_documented_one() -> None:
    with pytest.raises(ConfigError) as info:
        scenario_from_dict({"name": "x", "simulation": {"duration_s": float("inf")}})
    assert str(info.value) == "simulation.duration_s: must be finite and in (0, 3600] (got inf)"


def test_workload_counts_what_scales_and_refuses_beyond_budget() -> None:
    sc = scenario_from_dict({"name": "x", "simulation": {"duration_s": 10.0}})
    w = workload(sc)
    assert w.ticks == 501 and w.substeps == 1 and w.path_points == 6
    assert w.tracks == 8 and w.sensors == 6
    assert 0 < w.memory_bytes < MEMORY_BUDGET_BYTES and 0 < w.wall_s < 60
    heavier = dataclasses.replace(
        sc, simulation=dataclasses.replace(sc.simulation, control_period_s=0.0001, dt_s=0.0001)
    )
    assert workload(heavier).ticks > 100 * w.ticks
    assert check_workload(sc) == w


POLYLINE = 'name = "x"\n[path]\nshape = "polyline"\npoints_m = [[0, 0], [1, 0]]\n'
FAR_POLYLINE = (
    "name = 'x'\n[path]\nshape = 'polyline'\npoints_m = ["
    + ", ".join(f"[{0.01 * i:.2f}, {0.001 * (i % 2)}]" for i in range(10_000))
    + "]\n"
)
OBSTACLE = "[[obstacles]]\nradius_m = 0.2\nposition_m = [1, 0]\n"
FAULT = '[[faults]]\nkind = "wheel_dead"\nwheel = 1\n'

BAD_INPUTS = [
    # non-finite or overflowing numbers
    ('name = "x"\n[simulation]\nduration_s = inf\n', "simulation.duration_s: must be finite"),
    ('name = "x"\n[simulation]\ncontrol_period_s = inf\n', "simulation.control_period_s"),
    ('name = "x"\n[simulation]\ndt_s = nan\n', "simulation.dt_s"),
    ('name = "x"\n[simulation]\ninitial_pose = [nan, 0, 0]\n', "simulation.initial_pose[0]"),
    ('name = "x"\n[simulation]\ninitial_pose = [0, 1e308, 0]\n', "simulation.initial_pose[1]"),
    ('name = "x"\n[path]\nspeed_m_s = inf\n', "path.speed_m_s"),
    ('name = "x"\n[path]\nheading_deg = -inf\n', "path.heading_deg"),
    ('name = "x"\n[robot]\nplatform_mass_kg = inf\n', "robot.platform_mass_kg"),
    ('name = "x"\n[robot]\ncoulomb_friction_nm = nan\n', "robot.coulomb_friction_nm"),
    ('name = "x"\n[robot]\nwheel_radius_m = 1e-300\n', "robot.wheel_radius_m"),
    ('name = "x"\n[controller]\nk1_xy_1_s = inf\n', "controller.k1_xy_1_s"),
    ('name = "x"\n[controller]\nk2_xy_n_s_m = 1e308\n', "controller.k2_xy_n_s_m"),
    (
        'name = "x"\n[[obstacles]]\nradius_m = 0.1\nposition_m = [5, 5]\nvelocity_m_s = [1e308, 0]\n',
        "obstacles[1].velocity_m_s[0]",
    ),
    (
        'name = "x"\n[[obstacles]]\nradius_m = 0.1\nposition_m = [5, 5]\nacceleration_m_s2 = [0, inf]\n',
        "obstacles[1].acceleration_m_s2",
    ),
    ('name = "x"\n[sonar]\ncycle_s = 1e-300\n', "sonar.cycle_s"),
    ('name = "x"\n[sonar]\nnoise_std_m = inf\n', "sonar.noise_std_m"),
    ('name = "x"\n[planner]\nclearance_m = inf\n', "planner.clearance_m"),
    ('name = "x"\n[controller.reallocation]\nwindow_s = nan\n', "controller.reallocation.window_s"),
    # numbers that ask for absurd work
    ('name = "x"\n[path]\nspeed_m_s = 1e-9\n', "raise path.speed_m_s"),
    ('name = "x"\n[simulation]\nduration_s = 1e9\n', "simulation.duration_s"),
    ('name = "x"\n[simulation]\ndt_s = 1e-7\ncontrol_period_s = 1e-7\n', "of memory"),
    ('name = "x"\n[simulation]\ndt_s = 1e-6\n', "raise simulation.dt_s"),
    ('name = "x"\n[perception]\nmax_tracks = 1000000000\n', "perception tracks"),
    ('name = "x"\n[avoidance]\nmethod = "priority"\nhorizon_samples = 1000000000\n', "budget"),
    ('name = "x"\n[planner]\ncolony_size = 1000000\n', "planner.colony_size"),
    ('name = "x"\n[planner]\nmax_cycles = 1000000000\n', "planner.max_cycles"),
    ('name = "x"\n[planner]\nvia_points = 1000000\n', "planner.via_points"),
    (
        'name = "x"\n[path]\nshape = "optimized"\npoints_m = [[0, 0], [1, 0]]\n'
        "[planner]\ncolony_size = 10000\nmax_cycles = 1000000\nvia_points = 1000\n",
        "lower planner.colony_size",
    ),
    (
        'name = "x"\n[path]\nshape = "optimized"\npoints_m = [[0, 0], [500, 0]]\n'
        "[planner]\nresample_spacing_m = 0.0001\n",
        "raise planner.resample_spacing_m",
    ),
    (FAR_POLYLINE, "path points"),
    # rules checked only later before
    (
        'name = "x"\n[path]\nshape = "polyline"\npoints_m = [[0, 0], [1, 0], [1, 0], [2, 0]]\n',
        "path.points_m[2]: consecutive points must differ",
    ),
    ('name = "x"\n[simulation]\nseed = -1\n', "simulation.seed"),
    ('name = "x"\n[planner]\nseed = -5\n', "planner.seed"),
    ('name = "x"\n[path]\nblend_s = 40\n', "path.blend_s: must be shorter"),
    ('name = "x"\n[robot]\nviscous_friction_nm_s = 100\n', "robot.viscous_friction_nm_s"),
    (POLYLINE + OBSTACLE, "inside this static obstacle's footprint"),
    # names
    ('name = "a\\u0000b"\n', "name: must be printable"),
    ('name = "a\\nb"\n', "name: must be printable"),
    ('name = "   "\n', "name: must not be empty"),
    (f'name = "{"n" * 300}"\n', "name: must be at most"),
    # faults
    ('name = "x"\n[[faults]]\nkind = "wheel_gone"\nwheel = 1\n', "faults[1].kind: must be one of"),
    ('name = "x"\n[[faults]]\nkind = "wheel_dead"\nwheel = 5\n', "faults[1].wheel"),
    ('name = "x"\n[[faults]]\nkind = "wheel_dead"\n', "faults[1].wheel: required"),
    ('name = "x"\n[[faults]]\nkind = "wheel_slip"\nwheel = 2\n', "faults[1].value: kind"),
    ('name = "x"\n[[faults]]\nkind = "wheel_slip"\nwheel = 2\nvalue = 1.5\n', "faults[1].value"),
    ('name = "x"\n[[faults]]\nkind = "sensor_dead"\nsensor = 7\n', "faults[1].sensor"),
    ('name = "x"\n[[faults]]\nkind = "sensor_dead"\nwheel = 1\n', "faults[1].sensor: required"),
    ('name = "x"\n' + FAULT + "start_s = 5\nend_s = 2\n", "faults[1].end_s: must be after"),
    ('name = "x"\n' + FAULT + "start_s = nan\n", "faults[1].start_s"),
    ('name = "x"\n' + FAULT + "whel = 1\n", "did you mean 'wheel'?"),
    (
        'name = "x"\n[sonar]\nenabled = false\n[[faults]]\nkind = "dropout_burst"\nsensor = 1\n',
        "sonar",
    ),
    ('name = "x"\nfaults = 3\n', "faults: must be an array of tables"),
    # types and keys
    ('name = "x"\n[simulation]\nduraton_s = 3\n', "did you mean 'duration_s'?"),
    (
        'name = "x"\n[perception]\ntracker = "oracle"\n',
        "perception.tracker: unknown key; did you mean 'method'?",
    ),
    ('name = "x"\n[robot]\nradius_m = "big"\n', "robot.radius_m: must be a number"),
    ('name = "x"\n[planner]\nvia_points = 2.5\n', "planner.via_points: must be an integer"),
]


@pytest.fixture
def in_process(monkeypatch: pytest.MonkeyPatch, tmp_path: Path):
    """Call ``mecanav ARGS`` in this process from ``tmp_path``: (exit code, stdout, stderr, s)."""
    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    monkeypatch.chdir(tmp_path)

    def accepted(*args: object, **kwargs: object) -> None:
        raise AssertionError("the input was accepted: it would run")

    monkeypatch.setattr("mecanav.runner.run_scenario", accepted)
    monkeypatch.setattr("mecanav.scenario.optimized.plan_for", accepted)
    monkeypatch.setattr("mecanav.scenario.build.plan_for", accepted)

    def call(capsys: pytest.CaptureFixture, *args: str) -> tuple[int, str, str, float]:
        monkeypatch.setattr(sys, "argv", ["mecanav", *args])
        t0 = time.perf_counter()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with pytest.raises(SystemExit) as info:
                cli.main()
        wall = time.perf_counter() - t0
        assert not caught, [str(w.message) for w in caught]
        out = capsys.readouterr()
        return info.value.code, out.out, out.err, wall

    yield call
    for sig, handler in saved.items():
        signal.signal(sig, handler)


@pytest.mark.parametrize(("content", "fragment"), BAD_INPUTS)
def test_bad_input_one_line_exit_2_nothing_written(
    in_process, capsys: pytest.CaptureFixture, tmp_path: Path, content: str, fragment: str
) -> None:
    (tmp_path / "bad.toml").write_text(content)
    code, out, err, wall = in_process(capsys, "run", "bad.toml", "--out", "out")
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("mecanav: error: bad.toml: ") and fragment in lines[0], lines[0]
    assert "Traceback" not in err and "Warning" not in err and out == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]
    assert wall < 5.0


def test_moving_obstacle_over_the_goal_is_one_warning_line() -> None:
    from mecanav.scenario.limits import check_goal

    sc = scenario_from_dict(
        {
            "name": "x",
            "path": {"shape": "polyline", "points_m": [[0, 0], [1, 0]]},
            "obstacles": [
                {"radius_m": 0.2, "position_m": [1, -2], "velocity_m_s": [0, 0.1]},
                {"radius_m": 0.2, "waypoints_m": [[3, 3], [3, 4]], "speed_m_s": 0.1},
            ],
        }
    )
    (line,) = check_goal(sc)
    assert line.startswith("obstacles[1]: this moving obstacle passes over the goal")


def test_cli_bad_inputs_in_a_real_process(tmp_path: Path) -> None:
    """A few classes end to end (start-up included): one line, exit 2, nothing written."""
    for i, (content, fragment) in enumerate(BAD_INPUTS[:: len(BAD_INPUTS) // 3][:3]):
        scenario = tmp_path / f"bad{i}.toml"
        scenario.write_text(content)
        res = mecanav("run", str(scenario), "--out", str(tmp_path / "out"))
        assert res.returncode == 2
        assert len(res.stderr.strip().splitlines()) == 1 and fragment in res.stderr
        assert res.stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad0.toml", "bad1.toml", "bad2.toml"]


def test_a_sonar_that_drops_every_reading_is_warned_about() -> None:
    from mecanav.scenario.config import scenario_from_dict
    from mecanav.scenario.limits import check_scenario

    base = {
        "name": "blind",
        "path": {"points_m": [[0, 0], [3, 0]]},
        "obstacles": [{"radius_m": 0.2, "position_m": [1.5, 1.0]}],
    }
    blind = scenario_from_dict({**base, "sonar": {"dropout_prob": 1.0}})
    assert any("blind to every obstacle" in w for w in check_scenario(blind))
    assert not check_scenario(scenario_from_dict({**base, "sonar": {"dropout_prob": 0.5}}))
