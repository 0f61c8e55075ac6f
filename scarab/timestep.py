"""Critical time step of the leapfrog scheme for linear spring-dashpot contacts.

For one oscillator x'' = -w^2 x - 2 g x' integrated by leapfrog with the dashpot
seeing the half-step velocity v(n-1/2), the scheme is stable for

    dt < (2 / w) (sqrt(1 + z^2) - z),   z = g / w.

For a packing, w^2 and 2 g are bounded by Gershgorin's theorem applied to the
mass-normalised stiffness and damping matrices, ball by ball:

    w_i^2 <= sum_j k_ij (1/m_i + 1/sqrt(m_i m_j)) + sum_walls k_w / m_i

(with k = k_n + k_t (1 + m R^2 / I) where shear springs also turn the balls, plus the
springs of bonds, a rotational one k_r counting as k_r m / I)

(likewise 2 g_i with c in place of k), over the contacts of ball i: its
neighbours within a small gap at the start (the coordination), and at least one
contact with the stiffest partner that can reach it (the lightest ball or a wall)
so that impacts that happen later are covered. The bound is an upper bound on
the true highest frequency, so the estimate is on the safe side.
"""

import math

import numpy as np

from .errors import TimeStepError
from .neighbours import close_pairs

NEAR_GAP = 0.05  # balls closer than this fraction of the smaller radius count as neighbours


def oscillator_limit(omega, gamma):
    """Largest stable leapfrog step (s) of an oscillator with frequency omega (rad/s)
    and damping rate gamma (1/s)."""
    zeta = gamma / omega
    return 2.0 / omega * (np.sqrt(1.0 + zeta * zeta) - zeta)


def critical_time_step(case):
    """Estimated critical step (s) of the case, from stiffnesses, masses and coordination."""
    m, radii, x = case.masses, case.radii, case.positions
    # a shear spring k_t acts on translation and, through the lever R, on rotation: it adds
    # k_t (1 + m R^2 / I) (3.5 k_t for solid spheres) to the stiffness a ball feels
    coupling = 1.0 + float(np.max(m * radii * radii / case.inertias))
    bb, bw = case.ball_ball, case.ball_wall
    kb = bb.normal_stiffness + coupling * bb.shear_stiffness
    kw = bw.normal_stiffness + coupling * bw.shear_stiffness
    cb = bb.normal_damping + coupling * bb.tangential_damping
    cw = bw.normal_damping + coupling * bw.tangential_damping
    bonds = case.bonds
    if bonds is not None:  # a bond acts beside the contact of its pair; a rotational spring
        # k_r (N m/rad) on a ball of inertia I acts like a spring k_r m / I on its mass
        k_bond = bonds.normal_stiffness + coupling * bonds.shear_stiffness
        k_bond += float(np.max(m / case.inertias)) * (bonds.bending_stiffness + bonds.twisting_stiffness)
        kb, kw = kb + k_bond, kw + k_bond
        cb, cw = cb + bonds.normal_damping, cw + bonds.normal_damping
    n = case.n_balls

    pair_weight = np.zeros(n)  # sum_j (1/m_i + 1/sqrt(m_i m_j)) over near neighbours
    if n > 1:
        pairs = close_pairs(x, 2.0 * radii.max() * (1 + NEAR_GAP))
        i, j = pairs[:, 0], pairs[:, 1]
        gap = np.linalg.norm(x[j] - x[i], axis=1) - radii[i] - radii[j]
        near = gap < NEAR_GAP * np.minimum(radii[i], radii[j])
        i, j = i[near], j[near]
        cross = 1.0 / np.sqrt(m[i] * m[j])
        pair_weight += np.bincount(i, 1.0 / m[i] + cross, n) + np.bincount(j, 1.0 / m[j] + cross, n)
    wall_weight = np.zeros(n)
    for wall in case.walls:
        gap = (x - wall.point) @ wall.normal - radii
        wall_weight += np.where(gap < NEAR_GAP * radii, 1.0 / m, 0.0)

    if n > 1:  # one more contact with the lightest ball, which can come at any time
        pair_weight = np.maximum(pair_weight, 1.0 / m + 1.0 / np.sqrt(m * m.min()))
    if case.walls:
        wall_weight = np.maximum(wall_weight, 1.0 / m)
    omega2 = kb * pair_weight + kw * wall_weight
    two_gamma = cb * pair_weight + cw * wall_weight
    loaded = omega2 > 0.0
    if not loaded.any():
        return math.inf
    return float(np.min(oscillator_limit(np.sqrt(omega2[loaded]), 0.5 * two_gamma[loaded])))


def check_time_step(case, dt=None):
    """Refuse a step above the estimate, stating it and a suggested value."""
    dt = case.dt if dt is None else dt
    limit = critical_time_step(case)
    if dt > limit:
        raise TimeStepError(
            f"{case.path}: [control.dt] {dt:.6g} s is above the estimated critical time step "
            f"{limit:.6g} s of this case (leapfrog, stiffest contacts and lightest balls); "
            f"use dt <= {0.9 * limit:.3g} s, or override the guard on purpose with --unsafe-dt"
        )
    return limit
