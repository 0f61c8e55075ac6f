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
Each mode's damping rate is half its Rayleigh quotient in the damping matrix C (built
like K from the dashpots), g = v^T M^-1/2 C M^-1/2 v / 2, and the smallest damped limit over
the highest modes counts. Contacts that form later are covered by one more bound: a single
contact between a ball and the lightest ball or a wall, w^2 = k (1/m_i + 1/m_j). On the paper's case the estimate (5.10e-6 s) is
within 1 % of the step at which it measurably goes unstable (between 5.15e-6 and
5.21e-6 s, tests/test_time_step.py).

The highest modes of a big packing are localised: a light ball with many stiff contacts
rattles between its neighbours while the rest hardly moves, and many such modes, each in
its own corner, sit within a fraction of a percent of each other, so a Krylov solver needs
hundreds of products with the whole matrix to tell them apart. Above SPARSE_EXACT degrees of
freedom the estimate therefore looks where those modes live: around the PATCHES balls of
the largest stiffness per mass and the PATCHES balls of the smallest damped limit of their
own (the diagonals of the two matrices), the balls within RINGS contacts make a patch, whose
modes (a dense eigenproblem of some 100 degrees of freedom) have frequencies no higher than
the whole packing's (Cauchy's interlacing) and their own damping rates. The highest patch
mode, put into the whole packing, is refined by power iteration until its residual
|K v - theta v| is below POWER_TOLERANCE theta, and counts with theta + |K v - theta v|
(some eigenvalue lies within the residual of theta, though not surely the highest). The
smallest damped limit of all these modes, less LOCALISED_MARGIN of it, is the estimate: it
weighs the most damped modes of every patch, where ARPACK's MODES highest may not reach one.

The guard (check_time_step) needs the estimate only where the step is close to it: above
SPARSE_EXACT degrees of freedom it first takes Gershgorin's bound (network_bound), one pass
over the contacts, and a step below the bound passes without any eigenvalue.
"""

import math

import numpy as np

from .blocks import block_entries, block_matrix, projector_blocks, summed_blocks
from .case.rates import contact_coefficients, single_contact_rates
from .errors import CaseError, TimeStepError
from .limits import memory_problem, network_part
from .neighbours import close_pairs

NEAR_GAP = 0.05  # balls closer than this fraction of the smaller radius count as neighbours
DENSE_SIZE = 300  # degrees of freedom up to which the eigenvalue is found with a dense solver


def oscillator_limit(omega, gamma):
    """Largest stable leapfrog step (s) of an oscillator with frequency omega (rad/s)
    and damping rate gamma (1/s)."""
    zeta = gamma / omega
    return 2.0 / omega / (np.hypot(1.0, zeta) + zeta)  # = (2 / w)(sqrt(1 + z^2) - z), without cancellation


MODES = 8  # highest modes whose damped limits are compared (sparse solver)
SPARSE_EXACT = 6000  # degrees of freedom up to which ARPACK finds the highest modes (2000 balls, the
#                     largest generated cases, take it 0.3 s; 1e4 balls 2-4 s)
PATCHES = 16  # balls around which the localised search looks (above SPARSE_EXACT)
# the localised estimate's safety margin: forced onto 12 generated packings of 60-200 balls,
# before the margin it came out up to 5.6e-4 above ARPACK's limit (the refined mode need not
# be the highest one), and up to 1.7 % below it
LOCALISED_MARGIN = 2e-3
RINGS = 2  # contacts from such a ball to the edge of its patch
POWER_TOLERANCE = 1e-5  # the residual, relative to the Rayleigh quotient, that ends the refinement
POWER_STEPS = 500  # the refinement's most products with the matrix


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


def _blocks(case, network, which):
    """The 3 x 3 blocks of _assemble's matrix: (diagonal, (n, 3, 3)); off-diagonal, (m, 3, 3),
    at (i, j) and (j, i) of each pair)."""
    i, j, e, wall_ball, wall_normal = network
    (pair, wall) = [coefficients[which] for coefficients in contact_coefficients(case)]
    inverse = 1.0 / np.sqrt(case.masses)
    pair_blocks, wall_blocks = projector_blocks(*pair, e), projector_blocks(*wall, wall_normal)
    diagonal = summed_blocks(case.n_balls, *((balls, blocks * (inverse[balls] ** 2)[:, None, None])
                                             for balls, blocks in ((i, pair_blocks), (j, pair_blocks),
                                                                   (wall_ball, wall_blocks))))
    return diagonal, -pair_blocks * (inverse[i] * inverse[j])[:, None, None]


def _block_matrix(case, network, which):
    """The matrix of _assemble as a CSR matrix made from 3 x 3 blocks (blocks.block_matrix).
    For big packings."""
    diagonal, off = _blocks(case, network, which)
    return block_matrix(diagonal, network[0], network[1], off)


def _largest_row_sum(case, network, which):
    """The largest sum of |entries| over a row of _assemble's matrix: no eigenvalue of it is
    larger (Gershgorin's theorem)."""
    diagonal, off = _blocks(case, network, which)
    rows, across = np.abs(diagonal).sum(axis=2), np.abs(off).sum(axis=2)  # (n, 3), (m, 3): off is symmetric
    for a in range(3):
        rows[:, a] += np.bincount(network[0], across[:, a], len(rows)) + np.bincount(network[1], across[:, a], len(rows))
    return float(rows.max(initial=0.0))


def _assemble(case, network, which):
    """Mass-normalised M^-1/2 A M^-1/2 of the stiffness (which = 0) or damping (1) matrix of
    the network, as COO (rows, cols, values) over 3 degrees of freedom per ball."""
    i, j, e, wall_ball, wall_normal = network
    (pair, wall) = [coefficients[which] for coefficients in contact_coefficients(case)]
    pair_blocks, wall_blocks = projector_blocks(*pair, e), projector_blocks(*wall, wall_normal)
    rows, cols, values = block_entries(i, j, pair_blocks, wall_ball, wall_blocks)
    scale = np.repeat(1.0 / np.sqrt(case.masses), 3)
    return rows, cols, values * scale[rows] * scale[cols]


def _checked_network(case):
    """The case's contact network (_network) and its number of contacts, refused where the
    matrices of so many would not fit in memory."""
    network = _network(case)
    pairs = len(network[0]) + len(network[3])
    problem = memory_problem([network_part(pairs)]) if pairs else None
    if problem is not None:
        raise CaseError(case.path, "balls", f"the time-step estimate {problem}")
    return network, pairs


def network_bound(case):
    """A lower bound (s) of the limit network_limit estimates, within its model of damped modes
    (not always below the localised estimate, which has its own margin): no mode's squared
    frequency exceeds the largest row sum of |entries| of M^-1/2 K M^-1/2, nor its damping
    rate half that of M^-1/2 C M^-1/2 (Gershgorin), and a mode's limit 2 / (sqrt(w^2 + g^2)
    + g) falls as either grows. One pass over the contacts and no eigenvalue: the guard takes
    0.3 s at 1e5 balls where the estimate takes 7.6 s; 0.998 of the estimate on a block of
    equal balls, 0.47-0.63 of it on packings whose masses span decades."""
    network, pairs = _checked_network(case)
    if pairs == 0:
        return math.inf
    squared, rate = _largest_row_sum(case, network, 0), 0.5 * _largest_row_sum(case, network, 1)
    return float(oscillator_limit(math.sqrt(squared), rate)) if squared > 0.0 else math.inf


def network_limit(case):
    """The smallest damped leapfrog limit (s) over the highest modes of the contact network
    at the start (inf without contacts): each mode's damping rate is half its Rayleigh
    quotient in the damping matrix, g = v^T C v / 2 (v the mass-normalised mode)."""
    network, pairs = _checked_network(case)
    if pairs == 0:
        return math.inf
    size = 3 * case.n_balls
    if size > SPARSE_EXACT:
        k_matrix, damping_matrix = _block_matrix(case, network, 0), _block_matrix(case, network, 1)
        return localised_limit(k_matrix, damping_matrix, network, case.n_balls)
    stiffness, damping = _assemble(case, network, 0), _assemble(case, network, 1)
    if size <= DENSE_SIZE:
        matrices = []
        for rows, cols, values in (stiffness, damping):
            matrix = np.zeros((size, size))
            np.add.at(matrix, (rows, cols), values)
            matrices.append(matrix)
        squares, modes = np.linalg.eigh(matrices[0])
        damping_matrix = matrices[1]
    else:  # SciPy only for big scenes: importing it costs more than a small run
        import scipy.sparse
        import scipy.sparse.linalg

        k_matrix, damping_matrix = (scipy.sparse.csr_matrix((v, (r, c)), shape=(size, size))
                                    for r, c, v in (stiffness, damping))
        squares, modes = scipy.sparse.linalg.eigsh(k_matrix, k=min(MODES, size - 2), which="LA", tol=1e-8)
    return float(np.min(damped_limits(squares, modes, damping_matrix)))


def damped_limits(squares, modes, damping_matrix):
    """The damped leapfrog limit (s) of each vibrating mode (columns of `modes`, unit length,
    squared frequencies `squares`), its damping rate half its Rayleigh quotient in the
    damping matrix."""
    vibrating = squares > 0.0
    gamma = 0.5 * np.einsum("ik,ik->k", modes[:, vibrating], damping_matrix @ modes[:, vibrating])
    return oscillator_limit(np.sqrt(squares[vibrating]), np.maximum(gamma, 0.0))


def patch_centres(k_matrix, damping_matrix):
    """The balls around which the highest or most damped modes are sought: the PATCHES of the
    largest stiffness per mass, and the PATCHES of the smallest damped limit of their own
    diagonal (the ball shaken alone)."""
    stiffness = k_matrix.diagonal().reshape(-1, 3).max(1)
    damping = damping_matrix.diagonal().reshape(-1, 3).max(1)
    alone = oscillator_limit(np.sqrt(np.maximum(stiffness, 1e-300)), 0.5 * damping)
    return np.union1d(np.argsort(stiffness)[::-1][:PATCHES], np.argsort(alone)[:PATCHES])


def patch_limits(k_matrix, damping_matrix, network, n_balls):
    """(smallest damped limit (s) of every mode of every patch, the highest patch mode as a
    vector of the whole packing): a patch is the balls within RINGS contacts of a centre."""
    import scipy.sparse

    i, j = network[0], network[1]
    neighbours = scipy.sparse.csr_matrix((np.ones(2 * len(i)), (np.r_[i, j], np.r_[j, i])), shape=(n_balls, n_balls))
    smallest, highest, best = math.inf, -math.inf, np.zeros(3 * n_balls)
    for ball in patch_centres(k_matrix, damping_matrix):
        members = np.array([ball])
        for _ in range(RINGS):
            members = np.union1d(members, neighbours[members].indices)
        dofs = (3 * members[:, None] + np.arange(3)).ravel()
        squares, modes = np.linalg.eigh(k_matrix[dofs][:, dofs].toarray())
        smallest = min(smallest, float(np.min(damped_limits(squares, modes, damping_matrix[dofs][:, dofs].toarray()),
                                              initial=math.inf)))
        if squares[-1] > highest:
            highest, best = squares[-1], np.zeros(3 * n_balls)
            best[dofs] = modes[:, -1]
    return smallest, best


def refined(k_matrix, mode):
    """(theta + |K v - theta v|, v): the mode `mode` refined by power iteration (theta its
    Rayleigh quotient, v of unit length) until the residual is below POWER_TOLERANCE theta."""
    v = mode / np.linalg.norm(mode)
    for _ in range(POWER_STEPS):
        product = k_matrix @ v
        theta = float(v @ product)
        residual = float(np.linalg.norm(product - theta * v))
        if residual < POWER_TOLERANCE * theta:
            break
        v = product / np.linalg.norm(product)
    return theta + residual, v


def localised_limit(k_matrix, damping_matrix, network, n_balls):
    """The smallest damped limit (s) over the modes of the patches and the highest mode of
    the whole packing, refined from the best patch's (see the module docstring)."""
    smallest, best = patch_limits(k_matrix, damping_matrix, network, n_balls)
    square, mode = refined(k_matrix, best)
    limit = min(smallest, float(damped_limits(np.array([square]), mode[:, None], damping_matrix)[0]))
    return (1.0 - LOCALISED_MARGIN) * limit


def critical_time_step(case, bound=False):
    """Estimated critical step (s) of the case: the contact network's highest modes
    (network_limit; with `bound`, network_bound, a lower bound) and a single new contact
    between a ball and the lightest ball or a wall, each damped as its dashpots damp it."""
    limits = [network_bound(case) if bound else network_limit(case)]
    for squared, gamma in single_contact_rates(case).values():
        limits.append(float(oscillator_limit(math.sqrt(squared), gamma)))
    return min(limits)


class CriticalStep(float):
    """A critical step (s) with how it was found (`method`): "estimate" (critical_time_step)
    or "bound" (Gershgorin's, network_bound, where that already clears the case's step)."""

    def __new__(cls, seconds, method):
        step = super().__new__(cls, seconds)
        step.method = method
        return step


def check_time_step(case, dt=None):
    """Refuse a step above the estimate, stating it and a suggested value. Returns the estimate,
    or in a packing of more than SPARSE_EXACT degrees of freedom whose step is below the bound
    (network_bound), the bound: the step is safe, and the estimate is not needed."""
    dt = case.dt if dt is None else dt
    if 3 * case.n_balls > SPARSE_EXACT:
        bound = critical_time_step(case, bound=True)
        if dt <= bound:
            return CriticalStep(bound, "bound")
    limit = CriticalStep(critical_time_step(case), "estimate")
    if dt > limit:
        raise TimeStepError(
            f"{case.path}: [control.dt] {dt:.6g} s is above the estimated critical time step "
            f"{limit:.6g} s of this case (leapfrog, highest mode of the contact network and new "
            f"contacts); use dt <= {0.9 * limit:.3g} s, or override the guard on purpose with --unsafe-dt"
        )
    return limit


def time_step_limit(case, unsafe_dt=False):
    """The estimated critical step (s), or a bound of it that clears the case's step
    (check_time_step); unless `unsafe_dt` or the case's `[stability]
    override_time_step_guard`, a step above the estimate is refused."""
    if unsafe_dt or case.stability.override_time_step_guard:
        return CriticalStep(critical_time_step(case), "estimate")
    return check_time_step(case)
