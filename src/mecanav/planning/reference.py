"""Time-parameterized reference paths for the tracking controller.

A :class:`TimedPolyline` moves along a polyline at a constant nominal speed. Every change of
velocity (the start from rest, each corner, the stop at the goal) is blended over a short
window with a cubic smoothstep of the velocity, centred on the instant the unblended motion
would pass the vertex. The blend keeps the timing exact (after a corner the reference is where
the sharp-cornered motion would be), keeps velocity and acceleration continuous, and cuts each
corner by only |Δv| T_b / 8 or so, which is what lets the robot take a 90° corner without the
overshoot of a reference whose velocity jumps.

The desired heading either follows the path's direction ("tangent", so the forward sensors look
where the robot goes) with each turn spread over a quintic smoothstep, or stays fixed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mecanav.model.kinematics import wrap_angle
from mecanav.types import Reference


def _smoothstep_parts(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cubic smoothstep sigma(u) = 3u² - 2u³ on [0, 1], its integral and derivative."""
    uc = np.clip(u, 0.0, 1.0)
    sigma = uc * uc * (3.0 - 2.0 * uc)
    integral = uc**3 - 0.5 * uc**4
    dsigma = np.where((u > 0) & (u < 1), 6.0 * uc * (1.0 - uc), 0.0)
    return sigma, integral, dsigma


def _quintic_parts(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic smoothstep S(u) = 10u³ - 15u⁴ + 6u⁵, with S' and S''."""
    uc = np.clip(u, 0.0, 1.0)
    inside = (u > 0) & (u < 1)
    s = uc**3 * (10.0 - 15.0 * uc + 6.0 * uc * uc)
    ds = np.where(inside, 30.0 * uc**2 * (1.0 - uc) ** 2, 0.0)
    dds = np.where(inside, 60.0 * uc * (1.0 - uc) * (1.0 - 2.0 * uc), 0.0)
    return s, ds, dds


@dataclass(frozen=True)
class TimedPolyline:
    """A polyline followed at a constant nominal speed with blended velocity changes.

    Attributes:
        points_m: Vertices (P, 2) [m], P >= 2.
        speed_m_s: Nominal speed along the path [m/s].
        blend_s: Duration of each velocity blend (start, corners, stop) [s].
        heading: "tangent" (desired heading along the path) or "fixed".
        fixed_heading_rad: Desired heading when heading == "fixed" [rad].
        heading_blend_s: Duration over which the tangent heading turns at a corner [s].
    """

    points_m: np.ndarray
    speed_m_s: float
    blend_s: float = 0.5
    heading: str = "tangent"
    fixed_heading_rad: float = 0.0
    heading_blend_s: float = 2.0
    _t: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        pts = np.asarray(self.points_m, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise ValueError(f"points_m: need at least two [x, y] points (got shape {pts.shape})")
        seg = np.diff(pts, axis=0)
        seg_len = np.hypot(seg[:, 0], seg[:, 1])
        if np.any(seg_len <= 1e-9):
            raise ValueError("points_m: consecutive points must differ")
        if not self.speed_m_s > 0:
            raise ValueError(f"speed_m_s: must be > 0 (got {self.speed_m_s})")
        if not self.blend_s > 0 or not self.heading_blend_s > 0:
            raise ValueError("blend_s and heading_blend_s: must be > 0")
        if self.heading not in ("tangent", "fixed"):
            raise ValueError(f"heading: must be 'tangent' or 'fixed' (got {self.heading!r})")
        object.__setattr__(self, "points_m", pts)
        self._build(pts, seg, seg_len)

    def _build(self, pts: np.ndarray, seg: np.ndarray, seg_len: np.ndarray) -> None:
        v = self.speed_m_s
        seg_t = seg_len / v
        blend = min(self.blend_s, float(seg_t.min()))
        vel = seg / seg_len[:, None] * v
        vels = np.vstack([np.zeros(2), vel, np.zeros(2)])
        t_vertex = blend / 2 + np.concatenate([[0.0], np.cumsum(seg_t)])
        dirs = np.arctan2(seg[:, 1], seg[:, 0])
        turns = wrap_angle(np.diff(dirs))
        hblend = min(self.heading_blend_s, float(seg_t.min()))
        self._t.update(
            dv=np.diff(vels, axis=0),
            tv=t_vertex,
            blend=blend,
            theta0=float(dirs[0]),
            turns=turns,
            t_turn=t_vertex[1:-1],
            hblend=hblend,
            seg_len=seg_len,
        )

    @property
    def length_m(self) -> float:
        """Length of the polyline [m] (Eq. 21 over its vertices)."""
        return float(self._t["seg_len"].sum())

    @property
    def duration_s(self) -> float:
        """Time from the start at rest to the stop at the goal [s]."""
        return float(self._t["tv"][-1] + self._t["blend"] / 2)

    @property
    def goal_m(self) -> np.ndarray:
        """Last vertex (2,) [m]."""
        return self.points_m[-1]

    @property
    def last_corner_time_s(self) -> float:
        """Time at which the reference passes its last interior vertex [s]."""
        return float(self._t["tv"][-2])

    @property
    def initial_heading_rad(self) -> float:
        """Desired heading at t = 0 [rad]."""
        return self._t["theta0"] if self.heading == "tangent" else self.fixed_heading_rad

    def packed(self) -> np.ndarray:
        """The reference as one flat array for compiled samplers (planning/reference_kernel.py):
        blend_s, heading_blend_s, theta0, 1.0 if the heading is constant, P, K, the first vertex
        (2), then the vertex times (P), velocity steps x (P) and y (P), turn angles (K) and turn
        times (K)."""
        k = self._t
        constant = self.heading == "fixed" or len(k["turns"]) == 0
        theta = self.initial_heading_rad if constant else k["theta0"]
        head = [k["blend"], k["hblend"], theta, float(constant), len(k["tv"]), len(k["turns"])]
        return np.concatenate(
            [head, self.points_m[0], k["tv"], k["dv"][:, 0], k["dv"][:, 1], k["turns"], k["t_turn"]]
        ).astype(float)

    def sample(self, t: np.ndarray | float) -> Reference:
        """Desired pose, velocity and acceleration at times t (N,) or scalar -> (N, 3) each.

        A time's sample does not depend on the other times sampled with it, bit for bit.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if len(t) == 1:  # a one-row matrix product takes another path whose last bit differs
            two = self.sample(np.repeat(t, 2))
            return Reference(two.pose[:1], two.velocity[:1], two.acceleration[:1])
        k = self._t
        u = (t[:, None] - k["tv"][None, :]) / k["blend"] + 0.5
        sigma, integral, dsigma = _smoothstep_parts(u)
        dv = k["dv"]
        pos = self.points_m[0] + (integral * k["blend"]) @ dv
        after = u > 1.0
        pos += (np.where(after, t[:, None] - k["tv"][None, :] - 0.5 * k["blend"], 0.0)) @ dv
        vel = sigma @ dv
        acc = (dsigma / k["blend"]) @ dv
        th, om, al = self._heading(t)
        return Reference(
            pose=np.column_stack([pos, th]),
            velocity=np.column_stack([vel, om]),
            acceleration=np.column_stack([acc, al]),
        )

    def _heading(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        k = self._t
        if self.heading == "fixed" or len(k["turns"]) == 0:
            th0 = self.initial_heading_rad
            return np.full_like(t, th0), np.zeros_like(t), np.zeros_like(t)
        h = k["hblend"]
        u = (t[:, None] - k["t_turn"][None, :]) / h + 0.5
        s, ds, dds = _quintic_parts(u)
        th = k["theta0"] + s @ k["turns"]
        return wrap_angle(th), (ds / h) @ k["turns"], (dds / h**2) @ k["turns"]
