"""Critical time step of the leapfrog scheme for linear spring-dashpot contacts.

For one oscillator x'' = -w^2 x - 2 g x' integrated by leapfrog with the dashpot
seeing the half-step velocity v(n-1/2), the scheme is stable for

    dt < (2 / w) (sqrt(1 + z^2) - z),   z = g / w.

A packing is many coupled oscillators. The estimate takes the highest frequency of the
contact network the case starts with (coordination: every pair and ball-wall pair within
a small gap), the largest eigenvalue of the mass-normalised stiffness matrix
M^-1/2 K M^-1/2 (3 degrees of freedom per ball, found with SciPy's sparse eigensolver):

    K = sum over contacts of k_n e e^T + k_t (1 + m R^2 / I) (1 - e e^T)

(a shear spring also turns the balls, which the factor 1 + m R^2 / I folds into the
translation; bonds add their springs the same way, a rotational one k_r as k_r m / I).
Each mode is damped in proportion to its stiffness, so its damping rate is
g = (c / k) w^2 / 2 with the largest ratio c / k of the scene's dashpots. Contacts that form
later are covered by one more bound: a single contact between a ball and the lightest
ball or a wall, w^2 = k (1/m_i + 1/m_j). On the paper's case the estimate (5.10e-6 s) is
within 1 % of the step at which it measurably goes unstable (between 5.15e-6 and
5.21e-6 s, tests/test_time_step.py).
"""

import math

import numpy as np

from .errors import TimeStepError
from .neighbours import close_pairs

NEAR_GAP = 0.05  # balls closer than this fraction of the smaller radius count as neighbours
DENSE_SIZE = 300  # degrees of freedom up to which the eigenvalue is found with a dense solver


def oscillator_limit(omega, gamma):
    """Largest stable leapfrog step (s) of an oscillator with frequency omega (rad/s)
    and damping rate gamma (1/s)."""
    zeta = gamma / omega
    return 2.0 / omega * (np.sqrt(1.0 + zeta * zeta) - zeta)


def _springs(case):
    """(normal, tangential) stiffness (N/m) of ball pairs and of ball-wall contacts, the
    tangential ones with their turning factor, and the largest damping-to-stiffness
    ratio (s) of the scene."""
    coupling = 1.0 + float(np.max(case.masses * case.radii * case.radii / case.inertias))
    laws = (case.ball_ball, case.ball_wall)
    normal = [law.normal_stiffness for law in laws]
    tangential = [coupling * law.shear_stiffness for law in laws]
    ratios = [law.normal_damping / law.normal_stiffness for law in laws]
    ratios += [law.tangential_damping / t for law, t in zip(laws, tangential) if t > 0.0]
    bonds = case.bonds
    if bonds is not None:  # a bond acts beside the contact of its pair
        rotational = float(np.max(case.masses / case.inertias)) * (bonds.bending_stiffness + bonds.twisting_stiffness)
        normal = [k + bonds.normal_stiffness + rotational for k in normal]
        tangential = [t + coupling * bonds.shear_stiffness + rotational for t in tangential]
        ratios.append(bonds.normal_damping / bonds.normal_stiffness)
    return normal, tangential, max(ratios)


def _network(case):
    """Index pairs (i, j) of balls within NEAR_GAP of touching, their unit vectors, and
    (ball, wall normal) of balls within NEAR_GAP of a wall."""
    x, radii = case.positions, case.radii
    i = j = np.zeros(0, dtype=int)
    if case.n_balls > 1:
        pairs = close_pairs(x, 2.0 * radii.max() * (1 + NEAR_GAP))
        i, j = pairs[:, 0], pairs[:, 1]
        gap = np.linalg.norm(x[j] - x[i], axis=1) - radii[i] - radii[j]
        near = gap < NEAR_GAP * np.minimum(radii[i], radii[j])
        i, j = i[near], j[near]
    e = x[j] - x[i]
    e /= np.linalg.norm(e, axis=1)[:, None]
    balls, normals = [], []
    for wall in case.walls:
        touching = np.flatnonzero((x - wall.point) @ wall.normal - radii < NEAR_GAP * radii)
        balls.append(touching)
        normals.append(np.tile(wall.normal, (len(touching), 1)))
    return i, j, e, np.concatenate(balls + [np.zeros(0, dtype=int)]), np.concatenate(normals + [np.zeros((0, 3))])


def network_frequency(case):
    """Highest angular frequency (rad/s) of the contact network at the start, 0 if none."""
    (kn_b, kn_w), (kt_b, kt_w), _ = _springs(case)
    i, j, e, wall_ball, wall_normal = _network(case)
    n = case.n_balls
    blocks_pair = kn_b * e[:, :, None] * e[:, None, :] + kt_b * (np.eye(3) - e[:, :, None] * e[:, None, :])
    wn = wall_normal
    blocks_wall = kn_w * wn[:, :, None] * wn[:, None, :] + kt_w * (np.eye(3) - wn[:, :, None] * wn[:, None, :])
    if len(i) + len(wall_ball) == 0:
        return 0.0
    rows, cols, values = [], [], []
    p, q = np.meshgrid(np.arange(3), np.arange(3), indexing="ij")
    for a, b, blocks, sign in ((i, i, blocks_pair, 1.0), (j, j, blocks_pair, 1.0), (i, j, blocks_pair, -1.0),
                               (j, i, blocks_pair, -1.0), (wall_ball, wall_ball, blocks_wall, 1.0)):
        rows.append((3 * a[:, None, None] + p).ravel())
        cols.append((3 * b[:, None, None] + q).ravel())
        values.append(sign * blocks.ravel())
    rows, cols, values = np.concatenate(rows), np.concatenate(cols), np.concatenate(values)
    scale = np.repeat(1.0 / np.sqrt(case.masses), 3)
    values = values * scale[rows] * scale[cols]  # M^-1/2 K M^-1/2
    if 3 * n <= DENSE_SIZE:
        matrix = np.zeros((3 * n, 3 * n))
        np.add.at(matrix, (rows, cols), values)
        largest = float(np.linalg.eigvalsh(matrix)[-1])
    else:  # SciPy only for big scenes: importing it costs more than a small run
        import scipy.sparse
        import scipy.sparse.linalg

        matrix = scipy.sparse.csr_matrix((values, (rows, cols)), shape=(3 * n, 3 * n))
        largest = float(scipy.sparse.linalg.eigsh(matrix, k=1, which="LA", return_eigenvectors=False, tol=1e-8)[0])
    return math.sqrt(max(largest, 0.0))


def critical_time_step(case):
    """Estimated critical step (s) of the case: the contact network's highest mode and a
    single new contact with the stiffest partner, damped as the scene's dashpots are."""
    (kn_b, kn_w), (kt_b, kt_w), ratio = _springs(case)
    m = case.masses
    omega = network_frequency(case)
    if case.n_balls > 1:  # a ball meeting the lightest ball
        omega = max(omega, math.sqrt((kn_b + kt_b) * float(np.max(1.0 / m + 1.0 / m.min()))))
    if case.walls:
        omega = max(omega, math.sqrt((kn_w + kt_w) / float(m.min())))
    if omega == 0.0:
        return math.inf
    return float(oscillator_limit(omega, 0.5 * ratio * omega * omega))


def check_time_step(case, dt=None):
    """Refuse a step above the estimate, stating it and a suggested value."""
    dt = case.dt if dt is None else dt
    limit = critical_time_step(case)
    if dt > limit:
        raise TimeStepError(
            f"{case.path}: [control.dt] {dt:.6g} s is above the estimated critical time step "
            f"{limit:.6g} s of this case (leapfrog, highest mode of the contact network and new "
            f"contacts); use dt <= {0.9 * limit:.3g} s, or override the guard on purpose with --unsafe-dt"
        )
    return limit


def time_step_limit(case, unsafe_dt=False):
    """The estimated critical step (s); unless `unsafe_dt` or the case's
    `[stability] override_time_step_guard`, a step above it is refused."""
    if unsafe_dt or case.stability.override_time_step_guard:
        return critical_time_step(case)
    return check_time_step(case)
