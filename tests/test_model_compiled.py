"""The compiled RK4 kernel against the numpy reference: agreement, batch independence."""

from __future__ import annotations

import numpy as np
import pytest

from mecanav.model import compiled
from mecanav.model import dynamics as dyn
from mecanav.model.params import RobotParams


def _states(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    state = rng.normal(size=(n, 6)) * [1.0, 1.0, 3.0, 0.5, 0.5, 2.0]
    return state, rng.normal(scale=1.5, size=(n, 4))


def _reference(state: np.ndarray, tau: np.ndarray, substeps: int, p: RobotParams) -> np.ndarray:
    for _ in range(substeps):
        state = dyn.step(state, tau, 0.01, p)
    return state


@pytest.mark.parametrize("offset", [False, True])
def test_compiled_steps_agree_with_the_numpy_reference(offset: bool) -> None:
    p = RobotParams(com_offset_x_m=0.03, com_offset_y_m=-0.02) if offset else RobotParams()
    state, tau = _states(500, 1)
    got = compiled.advance(state, tau, 0.01, 3, p)
    want = _reference(state, tau, 3, p)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)
    assert not np.array_equal(got, state)  # it moved
    np.testing.assert_array_equal(state, _states(500, 1)[0])  # the input is left unchanged


@pytest.mark.parametrize("offset", [False, True])
def test_without_coulomb_friction_the_kernel_is_bit_identical(offset: bool) -> None:
    """Every operation is the reference's; only tanh (in the Coulomb term) may differ by 1 ulp."""
    p = RobotParams(coulomb_friction_nm=0.0, com_offset_x_m=0.03 if offset else 0.0)
    state, tau = _states(300, 2)
    np.testing.assert_array_equal(
        compiled.advance(state, tau, 0.01, 2, p), _reference(state, tau, 2, p)
    )


def test_world_i_does_not_depend_on_the_batch() -> None:
    p = RobotParams(com_offset_x_m=0.01)
    state, tau = _states(37, 3)
    batch = compiled.advance(state, tau, 0.02, 4, p)
    for i in range(37):
        alone = compiled.advance(state[i : i + 1], tau[i : i + 1], 0.02, 4, p)
        np.testing.assert_array_equal(batch[i : i + 1], alone)


def test_substeps_equal_repeated_single_steps() -> None:
    p = RobotParams()
    state, tau = _states(8, 4)
    one_by_one = state
    for _ in range(5):
        one_by_one = compiled.advance(one_by_one, tau, 0.004, 1, p)
    np.testing.assert_array_equal(compiled.advance(state, tau, 0.004, 5, p), one_by_one)


def test_advance_dispatches_to_either_path() -> None:
    p = RobotParams()
    state, tau = _states(4, 5)
    np.testing.assert_array_equal(
        dyn.advance(state, tau, 0.02, 2, p, compiled=False), _reference_dt(state, tau, p)
    )
    np.testing.assert_array_equal(
        dyn.advance(state, tau, 0.02, 2, p), compiled.advance(state, tau, 0.02, 2, p)
    )


def _reference_dt(state: np.ndarray, tau: np.ndarray, p: RobotParams) -> np.ndarray:
    return dyn.step(dyn.step(state, tau, 0.02, p), tau, 0.02, p)


def test_non_contiguous_inputs_are_accepted() -> None:
    p = RobotParams()
    state, tau = _states(10, 6)
    wide = np.zeros((10, 12))
    wide[:, ::2] = state
    np.testing.assert_array_equal(
        compiled.advance(wide[:, ::2], tau, 0.02, 1, p), compiled.advance(state, tau, 0.02, 1, p)
    )


def test_every_input_layout_uses_one_compiled_signature() -> None:
    p = RobotParams()
    state, tau = _states(3, 7)
    readonly = state.copy()
    readonly.setflags(write=False)
    for s, t in (
        (state, tau),
        (readonly, tau),
        (np.asfortranarray(state), tau[:, ::-1]),
        (np.broadcast_to(state[0], (3, 6)), np.broadcast_to(tau[0], (3, 4))),
        (state.astype(np.float32), tau.tolist()),
    ):
        compiled.advance(s, t, 0.02, 1, p)
    assert len(compiled.rk4_steps.signatures) == 1


def test_the_scenario_chooses_the_kernels() -> None:
    from mecanav.scenario.config import scenario_from_dict
    from mecanav.scenario.validate import ConfigError

    assert scenario_from_dict({"name": "k"}).simulation.kernels == "compiled"
    sc = scenario_from_dict({"name": "k", "simulation": {"kernels": "numpy"}})
    assert sc.simulation.kernels == "numpy"
    with pytest.raises(ConfigError, match=r"simulation\.kernels: must be one of"):
        scenario_from_dict({"name": "k", "simulation": {"kernels": "fast"}})
