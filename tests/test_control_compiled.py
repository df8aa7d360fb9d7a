"""The compiled backstepping law against the numpy reference, and whole runs on both paths."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from mecanav.control.backstepping import BacksteppingGains, backstepping_torque
from mecanav.control.compiled import backstepping_torque_compiled
from mecanav.control.registry import BacksteppingController, with_kernels
from mecanav.model.params import RobotParams
from mecanav.scenario.build import build_batch
from mecanav.scenario.config import load_scenario
from mecanav.sim.simulator import run
from mecanav.types import AVOIDING, Reference

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def _inputs(n: int, seed: int) -> tuple[np.ndarray, Reference]:
    rng = np.random.default_rng(seed)
    state = rng.normal(size=(n, 6)) * [1.0, 1.0, 4.0, 0.3, 0.3, 1.0]
    ref = Reference(
        rng.normal(size=(n, 3)) * [1.0, 1.0, 4.0],
        rng.normal(scale=0.3, size=(n, 3)),
        rng.normal(scale=0.1, size=(n, 3)),
    )
    return state, ref


@pytest.mark.parametrize("offset", [False, True])
@pytest.mark.parametrize("saturate", [False, True])
def test_compiled_torques_agree_with_the_reference(offset: bool, saturate: bool) -> None:
    p = RobotParams(com_offset_x_m=0.03, com_offset_y_m=-0.02) if offset else RobotParams()
    gains = BacksteppingGains(saturate=saturate)
    state, ref = _inputs(400, 1)
    got = backstepping_torque_compiled(state, ref, gains, p)
    want = backstepping_torque(state, ref, gains, p)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)
    if saturate:
        assert np.abs(got).max() <= p.max_wheel_torque_nm + 1e-12
    # without the Coulomb term (the only tanh) every bit is the reference's
    p0 = p.with_updates(coulomb_friction_nm=0.0)
    np.testing.assert_array_equal(
        backstepping_torque_compiled(state, ref, gains, p0),
        backstepping_torque(state, ref, gains, p0),
    )


def test_broadcast_reference_rows_and_batch_independence() -> None:
    p, gains = RobotParams(), BacksteppingGains()
    state, ref = _inputs(9, 2)
    one = Reference(
        *(np.broadcast_to(a[0], (9, 3)) for a in (ref.pose, ref.velocity, ref.acceleration))
    )
    batch = backstepping_torque_compiled(state, one, gains, p)
    for i in range(9):
        row = Reference(ref.pose[:1], ref.velocity[:1], ref.acceleration[:1])
        np.testing.assert_array_equal(
            batch[i : i + 1], backstepping_torque_compiled(state[i : i + 1], row, gains, p)
        )


def test_with_kernels_switches_the_controller() -> None:
    c = BacksteppingController(BacksteppingGains(), RobotParams())
    assert c.compiled and not with_kernels(c, False).compiled
    state, ref = _inputs(5, 3)
    np.testing.assert_array_equal(
        with_kernels(c, False).torque(state, ref),
        backstepping_torque(state, ref, c.gains, c.params),
    )


@pytest.mark.parametrize("example", ["paper_example1", "paper_example2"])
def test_paper_examples_record_the_same_on_both_paths(example: str) -> None:
    """The first 8 s of each example (one encounter, avoidance active): channels within 1e-12."""
    sc = load_scenario(SCENARIOS / f"{example}.toml")
    recs = {}
    for kernels in ("numpy", "compiled"):
        cfg = dataclasses.replace(sc.simulation, duration_s=8.0, kernels=kernels)
        recs[kernels] = run(build_batch([sc]), cfg)
    a, b = recs["numpy"], recs["compiled"]
    assert (a.channels["mode"] == AVOIDING).any()
    assert a.channels.keys() == b.channels.keys()
    for name, x in a.channels.items():
        y = b.channels[name]
        if x.dtype.kind == "f":
            np.testing.assert_allclose(y, x, rtol=0, atol=1e-12, err_msg=name)
        else:
            np.testing.assert_array_equal(y, x, err_msg=name)


def test_every_input_layout_uses_one_compiled_signature() -> None:
    from mecanav.control.compiled import torque_rows

    p, gains = RobotParams(), BacksteppingGains()
    state, ref = _inputs(3, 4)
    readonly = Reference(*(np.array(a) for a in (ref.pose, ref.velocity, ref.acceleration)))
    for a in (readonly.pose, readonly.velocity, readonly.acceleration):
        a.setflags(write=False)
    for s, r in ((state, ref), (state[:, :], readonly), (np.asfortranarray(state), ref)):
        backstepping_torque_compiled(s, r, gains, p)
    assert len(torque_rows.signatures) == 1
