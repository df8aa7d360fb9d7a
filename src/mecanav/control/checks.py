"""Conformance checks for tracking controllers: what every registered controller must satisfy.

:func:`check_controller` builds a registered controller with the default robot and checks it
on robot states near and far from references along a smooth curve:

* shapes and types: torques are (N, 4) finite floats within the wheel's stall torque when the
  controller saturates (any controller must keep them finite);
* purity: ``torque`` changes neither the state nor the reference (both are handed over
  read-only, so a write in place raises);
* determinism and no hidden state: the same input gives the same torques, however many times
  and in whatever order it is asked;
* independence: world i of a batch gets, bit for bit, the torques it gets alone and in another
  batch order.

A failure raises :class:`ControllerCheckError` naming the controller and the rule.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mecanav.control.registry import Controller, make_controller
from mecanav.model.params import RobotParams
from mecanav.types import Reference


class ControllerCheckError(AssertionError):
    """A controller broke one of the rules of :func:`check_controller`."""


def _lissajous(t: np.ndarray) -> Reference:
    """A smooth reference (a Lissajous curve, heading turning with it) at times t (N,)."""
    w = np.array([0.35, 0.5, 0.3])
    amp = np.array([1.5, 1.0, 2.0])
    phase = np.array([0.0, 0.5, 1.0])
    arg = w * t[:, None] + phase
    pose = amp * np.sin(arg)
    pose[:, 2] = (pose[:, 2] + np.pi) % (2 * np.pi) - np.pi
    return Reference(pose, amp * w * np.cos(arg), -amp * w * w * np.sin(arg))


def check_inputs(n_worlds: int = 12, seed: int = 0) -> tuple[np.ndarray, Reference]:
    """Robot states (N, 6) and references (N, 3 each) for the checks.

    The references are points of a smooth curve at different times; the states are near them
    (small pose and velocity errors), except a few far away (the torques saturate) and one with
    a heading error across ±pi.
    """
    rng = np.random.default_rng(seed)
    ref = _lissajous(rng.uniform(0.0, 30.0, n_worlds))
    state = np.zeros((n_worlds, 6))
    state[:, :3] = ref.pose + rng.normal(0.0, [0.03, 0.03, 0.05], (n_worlds, 3))
    state[:, 3:] = ref.velocity + rng.normal(0.0, 0.05, (n_worlds, 3))
    state[: n_worlds // 4, :2] += rng.uniform(-2.0, 2.0, (n_worlds // 4, 2))
    state[-1, 2] = np.pi - 0.01
    pose = ref.pose.copy()
    pose[-1, 2] = -np.pi + 0.01
    return state, Reference(pose, ref.velocity, ref.acceleration)


def _readonly(*arrays: np.ndarray) -> list[np.ndarray]:
    out = []
    for a in arrays:
        a = np.array(a)
        a.flags.writeable = False
        out.append(a)
    return out


def _fail(name: str, rule: str) -> ControllerCheckError:
    return ControllerCheckError(f"controller {name!r}: {rule}")


def _torque(ctl: Controller, name: str, state: np.ndarray, ref: Reference) -> np.ndarray:
    """Torques for read-only copies of the inputs, checking that nothing changed."""
    s, p, v, a = _readonly(state, ref.pose, ref.velocity, ref.acceleration)
    try:
        tau = ctl.torque(s, Reference(p, v, a))
    except ValueError as exc:
        if "read-only" in str(exc):
            raise _fail(name, f"torque writes into its input ({exc})") from exc
        raise
    tau = np.asarray(tau)
    if tau.shape != (len(state), 4) or tau.dtype.kind != "f" or not np.all(np.isfinite(tau)):
        raise _fail(name, f"torques must be finite floats of shape ({len(state)}, 4)")
    return tau


def check_controller(
    name: str, options: Any = None, params: RobotParams | None = None, seed: int = 0
) -> None:
    """Check the registered controller ``name`` (see the module docstring).

    Args:
        name: A registered controller.
        options: Its options object or a dict of them (default: the defaults).
        params: Robot parameters (default: the default robot).
        seed: Seed of the synthetic inputs.

    Raises:
        ControllerCheckError: naming the controller and the first rule it breaks.
    """
    params = RobotParams() if params is None else params
    ctl = make_controller(name, {} if options is None else options, params)
    state, ref = check_inputs(seed=seed)
    n = len(state)
    tau = _torque(ctl, name, state, ref)
    if getattr(getattr(ctl, "gains", None), "saturate", False) and np.any(
        np.abs(tau) > params.max_wheel_torque_nm * (1 + 1e-12)
    ):
        raise _fail(name, "saturated torques exceed the stall torque")
    order = np.arange(n)[::-1]
    flipped = _torque(ctl, name, state[order], _rows(ref, order))
    for i in range(n):
        alone = _torque(ctl, name, state[i : i + 1], _rows(ref, np.array([i])))
        if alone.tobytes() != tau[i : i + 1].tobytes():
            raise _fail(name, f"world {i} alone differs from world {i} of the batch")
    if flipped[order].tobytes() != tau.tobytes():
        raise _fail(name, "a world depends on the order of the batch")
    if _torque(ctl, name, state, ref).tobytes() != tau.tobytes():
        raise _fail(name, "the same input gave other torques (hidden state?)")


def _rows(ref: Reference, rows: np.ndarray) -> Reference:
    return Reference(ref.pose[rows], ref.velocity[rows], ref.acceleration[rows])
