"""Lagrange dynamics of the Mecanum platform (paper Eqs. 5-11, corrected), batch-first.

State s = (x, y, theta, xdot, ydot, thetadot), shape (N, 6), world frame. Input: wheel torques
tau (N, 4) [N m], order FL, FR, RL, RR. The equations of motion are

    M(theta) q̈ + C(theta, thetadot) q̇ + F(q̇) = (1/r) Bᵀ(theta) tau_applied,

with M and C as re-derived in docs/model.md (the paper's C is only valid with M's theta-dependent
off-diagonal terms, and its third row is zero), B = J0 Rᵀ(theta), and friction at the wheels
F = (1/r) Bᵀ [b_v φ̇ + tau_c tanh(φ̇ / epsilon)]. The applied torque is the command clipped to
the motor's torque-speed envelope (stall torque at rest falling linearly to zero at the
no-load speed), which is how the wheel speed limit acts.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from mecanav.model.params import RobotParams


def _cs(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.cos(theta), np.sin(theta)


def input_matrix(theta: np.ndarray, params: RobotParams) -> np.ndarray:
    """B(theta) = J0 Rᵀ(theta), shape (N, 4, 3) (Eq. 10): wheel speeds = (1/r) B q̇."""
    c, s = _cs(np.asarray(theta, dtype=float))
    L = params.lever_m
    out = np.empty((*c.shape, 4, 3))
    out[..., 0, :2] = np.stack([c + s, s - c], axis=-1)
    out[..., 1, :2] = np.stack([c - s, c + s], axis=-1)
    out[..., 2, :2] = np.stack([c - s, c + s], axis=-1)
    out[..., 3, :2] = np.stack([c + s, s - c], axis=-1)
    out[..., :, 2] = np.array([-L, L, -L, L])
    return out


def mass_matrix(theta: np.ndarray, params: RobotParams) -> np.ndarray:
    """M(theta), symmetric positive definite, shape (N, 3, 3) [kg, kg m, kg m²]."""
    c, s = _cs(np.asarray(theta, dtype=float))
    m13, m23 = _offdiag(c, s, params)
    out = np.zeros((*c.shape, 3, 3))
    out[..., 0, 0] = out[..., 1, 1] = params.mass_bar_kg
    out[..., 2, 2] = params.inertia_bar_kg_m2
    out[..., 0, 2] = out[..., 2, 0] = m13
    out[..., 1, 2] = out[..., 2, 1] = m23
    return out


def _offdiag(c: np.ndarray, s: np.ndarray, params: RobotParams) -> tuple[np.ndarray, np.ndarray]:
    """M13 = -m_p (hx s + hy c) and M23 = m_p (hx c - hy s)."""
    mp, hx, hy = params.platform_mass_kg, params.com_offset_x_m, params.com_offset_y_m
    return -mp * (hx * s + hy * c), mp * (hx * c - hy * s)


def coriolis_matrix(theta: np.ndarray, thetadot: np.ndarray, params: RobotParams) -> np.ndarray:
    """C(theta, thetadot), shape (N, 3, 3); Ṁ - 2C is skew-symmetric."""
    c, s = _cs(np.asarray(theta, dtype=float))
    mp, hx, hy = params.platform_mass_kg, params.com_offset_x_m, params.com_offset_y_m
    out = np.zeros((*c.shape, 3, 3))
    out[..., 0, 2] = -mp * thetadot * (hx * c - hy * s)
    out[..., 1, 2] = -mp * thetadot * (hx * s + hy * c)
    return out


def _consts(params: RobotParams) -> SimpleNamespace:
    """Constants of the equations of motion, computed once per parameter set and kept on it."""
    k = params.__dict__.get("_dynamics_constants")
    if k is None:
        k = _make_consts(params)
        params.__dict__["_dynamics_constants"] = k
    return k


def _make_consts(params: RobotParams) -> SimpleNamespace:
    r = params.wheel_radius_m
    return SimpleNamespace(
        inertia=np.array([params.mass_bar_kg, params.mass_bar_kg, params.inertia_bar_kg_m2]),
        inv_inertia=1.0
        / np.array([params.mass_bar_kg, params.mass_bar_kg, params.inertia_bar_kg_m2]),
        r=r,
        inv_r=1.0 / r,
        lever=params.lever_m,
        inv_m=1.0 / params.mass_bar_kg,
        inv_i=1.0 / params.inertia_bar_kg_m2,
        offset=bool(params.com_offset_x_m or params.com_offset_y_m),
        bv=params.viscous_friction_nm_s,
        tc=params.coulomb_friction_nm,
        inv_eps=1.0 / params.coulomb_smoothing_rad_s,
        tmax=params.max_wheel_torque_nm,
        inv_l2=1.0 / params.lever_m**2,
        inv_wmax=1.0 / params.max_wheel_speed_rad_s,
    )


def _body_twist(c: np.ndarray, s: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    """Rᵀ(theta) q̇ for q̇ (N, 3) given cos and sin of theta."""
    body = np.empty_like(qdot)
    xd, yd = qdot[:, 0], qdot[:, 1]
    body[:, 0] = c * xd + s * yd
    body[:, 1] = c * yd - s * xd
    body[:, 2] = qdot[:, 2]
    return body


def _wheels_from_body(body: np.ndarray, k: SimpleNamespace) -> np.ndarray:
    """(1/r) J0 V_r written out per wheel (elementwise, so each row's rounding is its own)."""
    a = body[:, 0] - body[:, 1]
    b = body[:, 0] + body[:, 1]
    lw = k.lever * body[:, 2]
    out = np.empty((body.shape[0], 4))
    out[:, 0] = a - lw
    out[:, 1] = b + lw
    out[:, 2] = b - lw
    out[:, 3] = a + lw
    out *= k.inv_r
    return out


def _body_from_wheels(w: np.ndarray, k: SimpleNamespace) -> np.ndarray:
    """(1/r) J0ᵀ w written out: body force and yaw moment (N, 3) for wheel torques w (N, 4)."""
    s14 = w[:, 0] + w[:, 3]
    s23 = w[:, 1] + w[:, 2]
    out = np.empty((w.shape[0], 3))
    out[:, 0] = s14 + s23
    out[:, 1] = s23 - s14
    out[:, 2] = k.lever * ((w[:, 1] + w[:, 3]) - (w[:, 0] + w[:, 2]))
    out *= k.inv_r
    return out


def wheel_speeds(state: np.ndarray, params: RobotParams) -> np.ndarray:
    """Wheel speeds φ̇ = (1/r) J0 Rᵀ q̇ [rad/s], shape (N, 4), assuming no slip."""
    th = state[:, 2]
    return _wheels_from_body(_body_twist(np.cos(th), np.sin(th), state[:, 3:]), _consts(params))


def friction_torque(phidot: np.ndarray, params: RobotParams) -> np.ndarray:
    """Resisting torque at each wheel, b_v φ̇ + tau_c tanh(φ̇/epsilon) [N m], shape (N, 4)."""
    k = _consts(params)
    return k.bv * phidot + k.tc * np.tanh(phidot * k.inv_eps)


def motor_envelope(tau: np.ndarray, phidot: np.ndarray, params: RobotParams) -> np.ndarray:
    """Clip commanded torques to the DC motor's torque-speed envelope [N m], shape (N, 4).

    Driving torque falls linearly from the stall torque at rest to zero at the no-load speed;
    braking torque is limited by the stall torque only. This bounds the wheel speed smoothly.
    """
    k = _consts(params)
    tr = phidot * (k.tmax * k.inv_wmax)
    upper = np.minimum(np.maximum(k.tmax - tr, 0.0), k.tmax)
    lower = np.maximum(np.minimum(-k.tmax - tr, 0.0), -k.tmax)
    return np.minimum(np.maximum(tau, lower), upper)


def generalized_force(
    theta: np.ndarray, wheel_torque: np.ndarray, params: RobotParams
) -> np.ndarray:
    """Q = (1/r) Bᵀ(theta) w for wheel torques w (N, 4): world force and yaw moment (N, 3)."""
    return _rotate(np.cos(theta), np.sin(theta), _body_from_wheels(wheel_torque, _consts(params)))


def _rotate(c: np.ndarray, s: np.ndarray, body: np.ndarray) -> np.ndarray:
    """R(theta) applied to body-frame vectors (N, 3) (third component unchanged)."""
    out = np.empty_like(body)
    bx, by = body[:, 0], body[:, 1]
    out[:, 0] = c * bx - s * by
    out[:, 1] = s * bx + c * by
    out[:, 2] = body[:, 2]
    return out


def solve_mass(theta: np.ndarray, rhs: np.ndarray, params: RobotParams) -> np.ndarray:
    """Solve M(theta) x = rhs for x (N, 3) in closed form (Schur complement on the yaw row)."""
    k = _consts(params)
    if not k.offset:
        return rhs * k.inv_inertia
    c, s = np.cos(theta), np.sin(theta)
    m13, m23 = _offdiag(c, s, params)
    schur = params.inertia_bar_kg_m2 - (m13 * m13 + m23 * m23) * k.inv_m
    acc_th = (rhs[:, 2] - (m13 * rhs[:, 0] + m23 * rhs[:, 1]) * k.inv_m) / schur
    out = np.empty_like(rhs)
    out[:, 0] = (rhs[:, 0] - m13 * acc_th) * k.inv_m
    out[:, 1] = (rhs[:, 1] - m23 * acc_th) * k.inv_m
    out[:, 2] = acc_th
    return out


def coriolis_force(state: np.ndarray, params: RobotParams) -> np.ndarray:
    """C(theta, thetadot) q̇, shape (N, 3)."""
    c, s = np.cos(state[:, 2]), np.sin(state[:, 2])
    mp, hx, hy = params.platform_mass_kg, params.com_offset_x_m, params.com_offset_y_m
    w2 = mp * state[:, 5] ** 2
    out = np.zeros((state.shape[0], 3))
    out[:, 0] = -w2 * (hx * c - hy * s)
    out[:, 1] = -w2 * (hx * s + hy * c)
    return out


def applied_torque(state: np.ndarray, tau: np.ndarray, params: RobotParams) -> np.ndarray:
    """Torque the motors deliver for command tau at the current wheel speeds, (N, 4)."""
    return motor_envelope(tau, wheel_speeds(state, params), params)


def accelerations(state: np.ndarray, tau: np.ndarray, params: RobotParams) -> np.ndarray:
    """q̈ (N, 3) for state (N, 6) and commanded wheel torques (N, 4).

    Written out elementwise with c ± s (the entries of B), so that every world's arithmetic is
    its own: a row's result is bit-identical whatever the batch size.
    """
    k = _consts(params)
    th = state[:, 2]
    c, s = np.cos(th), np.sin(th)
    cp, cm = c + s, c - s
    xd, yd = state[:, 3], state[:, 4]
    lw = k.lever * state[:, 5]
    p = cp * xd - cm * yd
    q = cm * xd + cp * yd
    phidot = np.empty((state.shape[0], 4))
    phidot[:, 0] = p - lw
    phidot[:, 1] = q + lw
    phidot[:, 2] = q - lw
    phidot[:, 3] = p + lw
    phidot *= k.inv_r
    net = motor_envelope(tau, phidot, params) - friction_torque(phidot, params)
    a14 = net[:, 0] + net[:, 3]
    a23 = net[:, 1] + net[:, 2]
    rhs = np.empty((state.shape[0], 3))
    rhs[:, 0] = cp * a14 + cm * a23
    rhs[:, 1] = cp * a23 - cm * a14
    rhs[:, 2] = k.lever * ((net[:, 1] + net[:, 3]) - (net[:, 0] + net[:, 2]))
    rhs *= k.inv_r
    if k.offset:
        rhs -= coriolis_force(state, params)
    return solve_mass(th, rhs, params)


def derivative(state: np.ndarray, tau: np.ndarray, params: RobotParams) -> np.ndarray:
    """ṡ = (q̇, q̈), shape (N, 6)."""
    out = np.empty_like(state)
    out[:, :3] = state[:, 3:]
    out[:, 3:] = accelerations(state, tau, params)
    return out


def step(state: np.ndarray, tau: np.ndarray, dt: float, params: RobotParams) -> np.ndarray:
    """Advance the state by dt [s] with classic fixed-step RK4, torque held constant."""
    k1 = derivative(state, tau, params)
    k2 = derivative(state + (0.5 * dt) * k1, tau, params)
    k3 = derivative(state + (0.5 * dt) * k2, tau, params)
    k4 = derivative(state + dt * k3, tau, params)
    return state + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


def advance(
    state: np.ndarray,
    tau: np.ndarray,
    dt: float,
    substeps: int,
    params: RobotParams,
    compiled: bool = True,
) -> np.ndarray:
    """``substeps`` RK4 steps of dt [s] with torques ``tau`` (N, 4) held, from ``state`` (N, 6).

    With ``compiled`` the numba kernel of :mod:`mecanav.model.compiled` runs (it agrees with
    :func:`step` to about 1e-16 per step); otherwise :func:`step`, the numpy reference.
    """
    if compiled:
        from mecanav.model import compiled as kernels  # numba loads only when it is used

        return kernels.advance(state, tau, dt, substeps, params)
    for _ in range(substeps):
        state = step(state, tau, dt, params)
    return state


def kinetic_energy(state: np.ndarray, params: RobotParams) -> np.ndarray:
    """T = ½ q̇ᵀ M(theta) q̇ [J], shape (N,): platform, wheel hubs and wheel spin together."""
    qd = state[:, 3:]
    M = mass_matrix(state[:, 2], params)
    return 0.5 * np.einsum("ni,nij,nj->n", qd, M, qd)


def mass_times(theta: np.ndarray, v: np.ndarray, params: RobotParams) -> np.ndarray:
    """M(theta) v for v (N, 3), without forming M."""
    k = _consts(params)
    out = v * k.inertia
    if k.offset:
        c, s = np.cos(theta), np.sin(theta)
        m13, m23 = _offdiag(c, s, params)
        out[:, 0] += m13 * v[:, 2]
        out[:, 1] += m23 * v[:, 2]
        out[:, 2] += m13 * v[:, 0] + m23 * v[:, 1]
    return out


def coriolis_times(state: np.ndarray, v: np.ndarray, params: RobotParams) -> np.ndarray:
    """C(theta, thetadot) v for v (N, 3)."""
    c, s = np.cos(state[:, 2]), np.sin(state[:, 2])
    mp, hx, hy = params.platform_mass_kg, params.com_offset_x_m, params.com_offset_y_m
    w = mp * state[:, 5] * v[:, 2]
    out = np.zeros_like(v)
    out[:, 0] = -w * (hx * c - hy * s)
    out[:, 1] = -w * (hx * s + hy * c)
    return out


def min_norm_torque(theta: np.ndarray, Q: np.ndarray, params: RobotParams) -> np.ndarray:
    """Minimum-norm wheel torques tau = r B diag(1/4, 1/4, 1/(4L²)) Q, shape (N, 4)."""
    k = _consts(params)
    body = _body_twist(np.cos(theta), np.sin(theta), Q)
    body[:, 2] *= k.inv_l2
    return _wheels_from_body(body, k) * (0.25 * k.r * k.r)
