"""The numbers the compiled Kalman kernels read: the options as one float vector, the nodes.

Every constant is formed here in Python exactly as the numpy reference forms it (the same
grouping of the same operations), so that the kernels see the same doubles. The kernels read
only the names of this module (indices into the vector), so their disk cache is renewed
whenever this file changes.
"""

from __future__ import annotations

import math

import numpy as np

from mecanav.perception.kalman.correction import TRUNCATE_MIN_ALPHA
from mecanav.perception.kalman.locus import _node_products, locus_nodes
from mecanav.perception.kalman.options import KalmanOptions
from mecanav.perception.kalman.update import (
    _FOLD_SPREAD_FRAC,
    _LINEAR_SPREAD_FRAC,
    MANEUVER_OFF,
)

# Indices into the constants vector (see kalman_constants()).
(
    R, CH, SH, FOV, GATE, LOCUS_R, EDGE_STD, E2, MISS, RMIN, RMAX, RSTD, RFRAC, QV,
    VSTD2, VALONG2, MAXPOS2, BIRTH_R, MERGE_R2, CROWD, TIMEOUT, ITERS, LIN_SPREAD,
    FOLD_SPREAD, R_EDGE5, R_MIN, R_MIN2, SQRT24, LOGI, KEEP_MISS, MIN_DEPTH, R2, ALPHA2,
    MIN_ALPHA, FE_K, FN, HALF_PI, SEE_C, SEN_R2, SEN_C, SNN_SA, SNN_CA, M2R, H_PLUS,
    H_MINUS, CC, SS, K2CS, FN_SA, MIN_SPEED2, DIR_SIGMA, DIR_SIGMA2, SQRT_2_PI, SQRT2,
    MERGE_V2, GATE_OFFSET, MAN_CHI2, MAN_POS, MAN_CROSS, MAN_VEL, COAST_F, COAST_S,
    N_CONSTANTS,
) = range(63)  # fmt: skip

# Rows of the node table (see node_table()).
(
    A_RHO, A_R, A_0, C_RHO, C_R, C_0, U_A, U_C, COS_PHI, DS_RHO, DS_0, UAA, UAC2, UCC, UAC,
    COS2, N_NODE_ROWS,
) = range(17)  # fmt: skip


def kalman_constants(cfg: KalmanOptions, min_speed_m_s: float) -> np.ndarray:
    """The options (and the shared minimum speed) as the vector the kernels read."""
    k = np.zeros(N_CONSTANTS)
    radius, half = cfg.obstacle_radius_m, 0.5 * cfg.fov_rad
    ca, sa = math.cos(half), math.sin(half)
    k[R], k[CH], k[SH], k[FOV] = radius, ca, sa, cfg.fov_rad
    k[GATE], k[LOCUS_R] = cfg.gate_chi2, cfg.locus_range_m
    k[EDGE_STD], k[E2], k[MISS] = cfg.cone_edge_std_m, cfg.cone_edge_std_m**2, cfg.miss_prob
    k[RMIN], k[RMAX] = cfg.range_min_m, cfg.range_max_m
    k[RSTD], k[RFRAC] = cfg.range_std_m, cfg.range_noise_frac
    k[QV] = cfg.range_quantization_m**2 / 12.0
    k[VSTD2], k[VALONG2] = cfg.init_velocity_std_m_s**2, cfg.init_velocity_along_std_m_s**2
    k[MAXPOS2] = cfg.max_position_std_m**2
    k[BIRTH_R], k[MERGE_R2] = cfg.birth_radius_m, cfg.merge_radius_m**2
    k[MERGE_V2] = cfg.merge_velocity_chi2
    k[GATE_OFFSET] = 1.0 if cfg.gate_along_offset else 0.0
    k[MAN_CHI2] = cfg.maneuver_chi2 if cfg.maneuver_chi2 < MANEUVER_OFF else np.inf
    k[MAN_POS], k[MAN_CROSS], k[MAN_VEL] = cfg.maneuver_noise()
    k[COAST_F], k[COAST_S] = cfg.coast_noise_factor, cfg.coast_after_s
    k[CROWD], k[TIMEOUT], k[ITERS] = cfg.crowd_stale_s, cfg.track_timeout_s, cfg.range_iterations
    k[LIN_SPREAD], k[FOLD_SPREAD] = _LINEAR_SPREAD_FRAC * radius, _FOLD_SPREAD_FRAC * radius
    k[R_EDGE5] = radius + 5.0 * cfg.cone_edge_std_m
    k[R_MIN], k[R_MIN2] = radius + cfg.range_min_m, (radius + cfg.range_min_m) ** 2
    k[SQRT24], k[LOGI] = math.sqrt(24.0), 1.702 / cfg.cone_edge_std_m
    k[KEEP_MISS], k[MIN_DEPTH], k[R2] = 1.0 - cfg.miss_prob, 0.25 * radius, radius**2
    k[ALPHA2], k[MIN_ALPHA] = TRUNCATE_MIN_ALPHA**2, TRUNCATE_MIN_ALPHA
    # range_locus_moments, grouped as there.
    fn, snn = 0.5 * radius**2, radius**3 / 3.0
    k[FE_K], k[FN], k[HALF_PI] = 0.25 * math.pi * radius, fn, 0.5 * math.pi
    k[SEE_C], k[SEN_R2], k[SEN_C] = (2.0 / 3.0) * radius**2, radius**2, radius / 3.0
    k[SNN_SA], k[SNN_CA] = sa * sa * snn, ca * ca * snn
    k[M2R], k[H_PLUS], k[H_MINUS] = 2.0 * radius, half + sa * ca, half - sa * ca
    k[CC], k[SS], k[K2CS], k[FN_SA] = ca * ca, sa * sa, 2.0 * ca * sa, fn * sa
    k[MIN_SPEED2] = min_speed_m_s**2
    k[DIR_SIGMA], k[DIR_SIGMA2] = cfg.direction_sigma, cfg.direction_sigma**2
    k[SQRT_2_PI], k[SQRT2] = math.sqrt(2.0 / math.pi), math.sqrt(2.0)
    return k


def node_table(cfg: KalmanOptions) -> np.ndarray:
    """(16, m) C-contiguous table of the locus quadrature nodes and their products."""
    nodes = locus_nodes(cfg)
    uaa, uac2, ucc, uac, cos2 = _node_products(cfg)
    rows = [
        nodes.a_rho, nodes.a_r, nodes.a_0, nodes.c_rho, nodes.c_r, nodes.c_0,
        nodes.u_along, nodes.u_across, nodes.cos_phi, nodes.ds_rho, nodes.ds_0,
        uaa, uac2, ucc, uac, cos2,
    ]  # fmt: skip
    return np.ascontiguousarray(np.stack(rows))
