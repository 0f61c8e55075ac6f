"""Exact static equilibrium of a case under its final loads, without time integration.

The equilibrium minimises the total potential energy

    P(x) = sum_contacts U(overlap) - sum_balls (F_i + m_i g) . x_i

with U = 1/2 k_n overlap^2 for linear springs, 2/5 K overlap^(5/2) for Hertz's (scarab.hertz;
only conservative forces: dashpots do no work at rest). Its gradient is minus the net
force on each ball, r(x) = -grad P, and its exact Hessian (sparse; dense below 300
degrees of freedom) is, with f = U' the spring force and k = U'' its tangent stiffness
(k_n, or 3/2 K sqrt(overlap)),

    pair:  k e e^T - (f / |l|) (I - e e^T)   (blocks +H on i,i and j,j, -H on i,j)
    wall:  k n n^T

The method is a Levenberg-Marquardt-damped Newton iteration on P: each iteration solves
(H + lambda D) p = r, D the diagonal of H, scales the step so that no ball moves more than
half the smallest radius, and accepts it only where P falls by at least a small part of
what the quadratic model promised. After a good step lambda shrinks, so close to the
solution the steps are Newton's (quadratic convergence); after a bad one it grows, and the
step turns into steepest descent on the energy from the current iterate. Where H + lambda D
is not positive definite (a packing that rearranges, or a ball balanced on a ball: the
contacts' curvature makes some motions fall), its factorisation shows a negative pivot;
such a step need not descend, and solving it again for the contacts it closes cycles, so it
is tried as first solved (on generated closed boxes of 270-1479 balls this cuts the wall
clock 2-8 times: most rejected steps had been such steps, each solved eight times over). The contact set
is re-read at every iterate, so contacts may open or close on the way. Where STALL_WINDOW
iterations do not halve the residual (a packing that rearranges: its damped steps stay a
few hundredths of a radius), the search hands over to energy minimisation (FIRE) from its
iterate, and Newton goes on from where that left.

Two details keep this working where a plain Newton iteration stalls:
- the energy change of a trial step is summed from the change of each overlap, computed
  from the step itself (|l1| - |l0| = dl . (l0 + l1) / (|l0| + |l1|)), not as a
  difference of two energies: P itself has lost all its digits long before the residual
  reaches round-off (on the paper's case, a residual of 1e-3 N changes P by 1e-14 of it);
- convergence is judged on each ball against the round-off of its own residual, eps times
  the forces that cancel in it (every contact's k_n times the coordinates' size, plus its
  force, plus the external force): a light ball among heavy ones, or a scene of forces of
  a few newtons, is judged on its own scale. The iteration stops once every ball is below
  that floor and Newton's last step no longer halved the residual, or no step from there
  lowers the energy (it is round-off).

Free directions (a frictionless ball on a floor can slide) have no stiffness: with the
damping floor they take no step while nothing pushes along them. Balls that carry no load
and touch nothing (rattlers) stay where they are. If something does push a ball where no
contact or wall holds it, its energy falls without bound: once a ball has moved farther
than the scene's size, the solver stops and names the balls that have no equilibrium.
"""

import dataclasses
import functools
import math
import time

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg
from threadpoolctl import threadpool_limits

from .version import __version__
from .blocks import block_matrix, dense_block_matrix, projector_blocks, summed_blocks
from . import fire, hertz
from .errors import ScarabError
from .forces import magnitudes, normal_contacts, row_dot, sum_onto_balls, sum_per_body
from .neighbours import build
from .results import RunResult, attach_contact_points, contacts_in_touch, write_result
from .runfolder import claim, write_manifest
from .solver import Setup

EPS = np.finfo(float).eps
LAMBDA_START = 1e-8   # initial damping, relative to the Hessian's diagonal: a Newton step
LAMBDA_MIN = 1e-9     # the least damping (keeps H + lambda D regular in free directions)
LAMBDA_MAX = 1e20     # beyond this no step lowers the energy: the iterate is at round-off
D_FLOOR = 1e-6        # the damping metric's floor, relative to the largest diagonal stiffness
ROUND_OFF_UNITS = 8.0  # the residual floor, in units of eps times the forces that cancel in it
STALL_LIMIT = 1e3     # where no step lowers the energy, a residual up to this many floors is round-off
AGREE_POSITION, AGREE_FORCE = 1e-12, 1e-9  # round-off of positions (per scene size) and forces (per mean force)
ACCEPT = 1e-4         # a step must realise this fraction of the predicted energy decrease
DIRECT_ITERATIONS = 100  # the most a round of Newton iterations takes before FIRE or the continuation
FIRE_STEPS = 20000    # energy-minimisation steps a stage may take before Newton takes over again
FIRE_TOLERANCE = 1e-6  # FIRE stops where the largest residual is this part of the largest external force
SOFT_STRAIN = 0.01    # overlap per smallest radius the softest continuation stage allows the whole load
ACTIVE_ROUNDS = 8     # times at most a step is solved again with the contacts it closes
# Newton iterations in which the smallest residual must halve, or the search hands over to FIRE:
# a packing that rearranges takes damped steps of a few hundredths of `reach` for as long as it
# is let (most of the closed 10-2000 family ran its 100 direct iterations and then converged
# within a few after FIRE). The family's static time with it 517-576 s in two passes (3-5 of its
# 97 stopped members slower than their dynamic run), with 30 iterations 748 s (4); before it
# and the active-set rounds that stop cycling, 1352 s (9); with FIRE compiled and
# NON_DESCENT_GROWTH, 286-322 s (none)
STALL_WINDOW = 10
# After an accepted step the damping falls (Nielsen's rule) but not below twice the largest at
# which H + lambda D was lately found indefinite, that memory shrinking by this factor an
# iteration: where the packing rearranges, the damping that makes H + lambda D definite moves
# little from one iteration to the next, and falling below it costs two or three refused
# factorisations an iteration (seed 27 of the closed family: 138 of its 248 damped steps; 43
# of 144 with it; the family's static time 19 % less in all, for Newton iterations median 27 -> 43)
INDEFINITE_MEMORY = 0.8
# Where even the model of a refused step does not descend (the step, cut to `reach`, runs deep
# into contacts its active set left open), lambda grows this much more than Nielsen's doubling:
# damping too weak to shorten such a step changes nothing in it (seed 184 of the closed family
# tried the same cut step at lambda 1e-8 to 1e-5, 20 factorisations; with compiled FIRE, the
# family's static time 370 -> 286 s, Newton iterations max 139 -> 75)
NON_DESCENT_GROWTH = 10.0
NULL_STIFFNESS = 1e-10  # a mode stiffer than this part of the largest diagonal stiffness changes an overlap
DENSE_MODES = 4000    # degrees of freedom up to which all modes are found where ARPACK finds too few
SMALL_MATRIX = 300    # and up to which the stiffness is a dense matrix: its modes are found directly
# (ARPACK failed on 45 of seed 113), its damped steps by LAPACK (at 7-26 balls SciPy's sparse
# bookkeeping took most of a solve)
# How far a dynamic run's end lies from the equilibrium, in units of its equilibrium stop's
# tolerance x mean contact force / the slowest held mode's stiffness (stop_position_tolerance):
# with stops at 1e-7, measured up to 89 on 72 generated members of 10-60 balls, up to 152 on
# the 37 of 60 members of 10-300 balls whose runs stopped, and 533 on one of 88 stopped
# members of the closed 10-2000 family (seed 53, stopped in a creep's lull); with the
# generator's stop at 5e-8 twice as many of these units for the same distance, so 800;
# at 5e-8, up to about 350 on the 97 stopped members of that family (seed 160): 2.3 times below
STOP_POSITION_FACTOR = 800.0


class NoEquilibriumError(ScarabError):
    """The case has no static equilibrium, or the search for it failed; names the balls."""


def has_exact_equilibrium(case):
    """Whether a case ends in the static state this solver finds: it has an equilibrium
    stop (after which every moving wall is at rest where it stopped), and no friction or
    bonds (whose statics depend on the loading path); its springs linear or Hertz's."""
    scene = Setup.of(case)
    return case.equilibrium is not None and not scene.rotation and case.bonds is None


class Statics:
    """The conservative part of a case's scene: its springs and final external forces, and
    the pieces of the damped Newton iteration on its potential energy."""

    def __init__(self, case, softening=1.0):
        scene = Setup.of(case)
        if scene.rotation or case.bonds is not None:
            raise ScarabError(
                f"{case.path}: the exact equilibrium covers frictionless, bond-free cases only; this case has "
                "shear springs or bonds, whose static state depends on the loading path"
            )
        self.case, self.scene = case, scene
        self.hertz = scene.hertz
        self.springs_only = not scene.hertz  # forces() are linear springs and external forces: FIRE may run compiled
        self.laws = [dataclasses.replace(law, normal_stiffness=softening * law.normal_stiffness,
                                         young_modulus=softening * law.young_modulus)
                     for law in (case.ball_ball, case.ball_wall)]  # a continuation's softer springs
        self.external = scene.external_forces(math.inf)  # N, (3, n): gravity and loads at full value
        self.wall_points = scene.walls_at(math.inf).points  # m: where moving walls come to rest
        self.reach = 0.5 * float(case.radii.min())  # m, the largest move of a ball in one iteration
        # N/m: the damping metric's floor where no contact is stiffer than the laws' springs
        smallest = float(case.radii.min())
        self.metric_floor = D_FLOOR * max(reference_stiffness(self.laws[0], smallest),
                                          reference_stiffness(self.laws[1], smallest, wall=True))
        self._ordered = (None, None)  # (contacts, the fill-reducing order of their last factorisation)

    def candidates(self, x):
        """Every contact that can touch while no ball moves more than `reach` from x."""
        scene = self.scene
        return build(x, scene.radii, scene.masses, self.wall_points, scene.wall_normals, 2.0 * self.reach, *self.laws)

    def forces(self, x, contacts):
        """(contact state, net force r = -grad P per ball (N, (3, n))) at positions x."""
        state = normal_contacts(x, None, contacts, False, False)
        return state, state.on_balls + self.external

    def energy_change(self, x0, x1, contacts):
        """P(x1) - P(x0) (J), summed from the change of each overlap and of each external
        force's potential, so that it is accurate where P itself has lost its digits;
        `contacts` must hold every pair that touches at x0 or x1."""
        dx = x1 - x0
        l0 = x0.take(contacts.j, 1) - x0.take(contacts.i, 1)
        l1 = x1.take(contacts.j, 1) - x1.take(contacts.i, 1)
        d0, d1 = np.sqrt(row_dot(l0, l0)), np.sqrt(row_dot(l1, l1))
        overlap0 = np.concatenate([contacts.radius_sum - d0, contacts.wall_radius + contacts.wall_offset
                                   - row_dot(x0.take(contacts.wall_ball, 1), contacts.wall_normal)])
        change = np.concatenate([-row_dot(_relative(contacts, dx)[:, :contacts.n_pairs], l0 + l1) / (d0 + d1),
                                 -row_dot(dx.take(contacts.wall_ball, 1), contacts.wall_normal)])
        overlap1 = overlap0 + change
        both = (overlap0 > 0.0) & (overlap1 > 0.0)
        elastic = np.where(both, change * (overlap0 + overlap1),
                           np.maximum(overlap1, 0.0) ** 2 - np.maximum(overlap0, 0.0) ** 2)
        energy = 0.5 * float(elastic @ contacts.stiffness)
        if self.hertz:
            energy += float(np.sum(hertz.energy_change(contacts.hertz_factors[0], overlap0, overlap1, change)))
        return energy - float(np.vdot(self.external, dx))

    def tangent(self, contacts, state):
        """d f_el / d overlap (N/m) of every contact at its overlap: k_n of the linear springs,
        3/2 K sqrt(overlap) of the Hertz ones (0 where they do not overlap)."""
        if not self.hertz:
            return contacts.stiffness
        return contacts.stiffness + hertz.tangent_stiffness(contacts.hertz_factors[0], state.overlap)

    def round_off(self, x, contacts, state):
        """Per ball, the size (N) of the round-off in its net force: eps times what cancels
        in it, each touching contact's k_n times the coordinates' size plus its force, and
        the external force."""
        n = x.shape[1]
        size = float(np.abs(x).max() + self.scene.radii.max())
        scale = np.where(state.overlap > 0.0, self.tangent(contacts, state) * size + state.fn, 0.0)
        m = contacts.n_pairs
        per_ball = (np.bincount(contacts.i, scale[:m], n) + np.bincount(contacts.j, scale[:m], n)
                    + np.bincount(contacts.wall_ball, scale[m:], n))
        return ROUND_OFF_UNITS * EPS * (per_ball + magnitudes(self.external))

    def hessian(self, contacts, state, active, shift=None, dense=False, stiffness=None):
        """Sparse stiffness matrix (3n x 3n, N/m) of the `active` contacts: k e e^T, less
        the geometric term f_el / |l| (I - e e^T) of the ball pairs that overlap (f_el =
        k overlap, or Hertz's); plus the diagonal `shift` ((3n,), N/m) where given (lambda D
        of a damped step). k is each contact's `stiffness` (N/m), by default its tangent
        d f_el / d overlap. An ndarray where `dense`."""
        n, m = len(self.case.radii), contacts.n_pairs
        e = state.direction.T
        dist = contacts.radius_sum - state.overlap[:m]
        geometric = np.zeros(len(e))
        geometric[:m] = state.elastic_fn[:m] / dist
        blocks = projector_blocks(self.tangent(contacts, state) if stiffness is None else stiffness, -geometric, e)
        pairs, walls = active[:m], active[m:]
        i, j = contacts.i[pairs], contacts.j[pairs]
        diagonal = summed_blocks(n, (i, blocks[:m][pairs]), (j, blocks[:m][pairs]),
                                 (contacts.wall_ball[walls], blocks[m:][walls]))
        if shift is not None:
            diagonal += shift.reshape(n, 3)[:, :, None] * np.eye(3)
        return (dense_block_matrix if dense else block_matrix)(diagonal, i, j, -blocks[:m][pairs])

    def damping_metric(self, contacts, state):
        """D of (H + lambda D), N/m per degree of freedom: the diagonal of the springs'
        stiffness k e e^T over the contacts that overlap (without the geometric term, which
        can make H's own diagonal vanish or turn negative), floored so that directions no
        contact holds still have a small metric."""
        n, m = len(self.case.radii), contacts.n_pairs
        weight = np.where(state.overlap > 0.0, self.tangent(contacts, state), 0.0) * state.direction * state.direction
        diagonal = sum_per_body(contacts, weight[:, :m], weight, n).T.ravel()  # degree of freedom 3 ball + axis
        return np.maximum(diagonal, max(self.metric_floor, D_FLOOR * float(diagonal.max(initial=0.0))))

    def damped_step(self, contacts, state, lam, metric):
        """The damped Newton step p (m, (3, n)), the energy decrease (J) that the
        piecewise-quadratic model of P predicts for it, and whether H + lambda D was
        positive definite.

        The springs are piecewise: a contact pushes only while it overlaps. The step is
        solved with the contacts that are closed at its end (a primal-dual active set):
        contacts it opens leave the system, contacts it closes join it as springs from their
        present (negative) overlap, and it is solved again until the set settles, so that a
        ball falling onto another lands on it in one step and a ball rolling off one is not
        held back by a spring that cannot pull; or until a round opens or closes no fewer
        contacts than the one before (the set cycles or cascades: its last step is tried).
        A Hertz contact that overlaps is linearised about its overlap (its tangent
        stiffness); one that closes, which has none yet, joins as the linear spring from
        overlap 0 that gives Hertz's force at the overlap the last round predicted for it
        (its secant K sqrt(overlap)). The step is scaled so that no ball moves more than
        `reach`."""
        overlap, n = state.overlap, len(self.case.radii)
        tangent = self.tangent(contacts, state)
        stiffness, pushing = tangent, np.where(overlap > 0.0, state.elastic_fn, tangent * overlap)
        active = overlap > 0.0
        changed = math.inf  # contacts the last round opened or closed
        dense = 3 * n <= SMALL_MATRIX
        for _ in range(ACTIVE_ROUNDS):
            matrix = self.hessian(contacts, state, active, lam * metric, dense, stiffness)
            if dense:
                factors = DenseFactors(matrix)
            else:
                order = self._ordered[1] if self._ordered[0] is contacts else None
                factors = Factors(matrix, order)
                self._ordered = (contacts, factors.order)
            rhs = self.external + sum_onto_balls(contacts, (pushing * active) * state.direction, n)
            step = factors.solve(rhs)
            lengths = magnitudes(step)
            if not np.all(np.isfinite(lengths)):
                return step, math.nan, factors.definite
            step *= np.minimum(1.0, self.reach / np.maximum(lengths, 1e-300))  # each ball at most `reach`
            if not factors.definite:  # H + lambda D is not positive definite: the step need not descend,
                break  # and solving it again for the contacts it closes cycles; it is tried as it is
            predicted = overlap + self.overlap_change(contacts, state, step)
            closes = predicted > 0.0
            changes = int(np.count_nonzero(closes != active))
            if changes == 0 or changes >= changed:  # settled, or not settling (it cycles)
                break
            active, changed = closes, changes
            if self.hertz:  # the closing Hertz contacts' secants at their predicted overlaps
                force = contacts.hertz_factors[0]
                secant = contacts.stiffness + force * np.sqrt(np.maximum(predicted, 0.0))
                stiffness = np.where(overlap > 0.0, tangent, secant)
                pushing = np.where(overlap > 0.0, state.elastic_fn, stiffness * overlap)
        return step, -self.model_change(contacts, state, step), factors.definite

    def model_change(self, contacts, state, step):
        """P(x + step) - P(x) (J) of the model: every spring's energy (1/2 k max(overlap, 0)^2,
        or Hertz's 2/5 K max(overlap, 0)^(5/2)) with its overlap changed to first order, the
        geometric term of the pairs that overlap now, and the work of the external forces."""
        overlap, m = state.overlap, contacts.n_pairs
        change = self.overlap_change(contacts, state, step)
        after = np.maximum(overlap + change, 0.0)
        elastic = 0.5 * float(contacts.stiffness @ (after * after - np.maximum(overlap, 0.0) ** 2))
        if self.hertz:
            elastic += float(np.sum(hertz.energy_change(contacts.hertz_factors[0], overlap, overlap + change, change)))
        relative = _relative(contacts, step)[:, :m]
        e = state.direction[:, :m]
        across = relative - e * row_dot(relative, e)  # the relative step across each pair's normal
        dist = contacts.radius_sum - overlap[:m]
        bent = (after[:m] > 0.0) & (overlap[:m] > 0.0)
        geometric = 0.5 * float(np.sum((state.elastic_fn[:m] / dist * row_dot(across, across))[bent]))
        return elastic - geometric - float(np.vdot(self.external, step))

    @staticmethod
    def overlap_change(contacts, state, step):
        """Change of each contact's overlap (m) to first order in a displacement `step`."""
        return -row_dot(state.direction, _relative(contacts, step))


def reference_stiffness(law, radius, wall=False):
    """N/m: a contact law's normal stiffness on the scale of balls of `radius` (m): k_n, or a
    Hertz law's secant f / overlap = K sqrt(overlap) at SOFT_STRAIN of the radius (the
    continuation's softest overlap) between two such balls (R* = R / 2), or between a ball
    and a wall (`wall`: R* = R)."""
    if not law.hertz:
        return law.normal_stiffness
    force, _ = hertz.factors(law, radius if wall else 0.5 * radius, 0.0)
    return float(force * math.sqrt(SOFT_STRAIN * radius))


def _relative(contacts, p):
    """Displacement of each contact's second body (ball j, or the ball of a wall contact)
    relative to its first (ball i, or the fixed wall), (3, m)."""
    return np.concatenate([p.take(contacts.j, 1) - p.take(contacts.i, 1), p.take(contacts.wall_ball, 1)], axis=1)


def _ratio(residual, floor):
    """The largest residual in units of its ball's round-off floor (a ball with neither force
    nor contact has both zero: it counts as 0)."""
    return float(np.max(np.divide(residual, floor, out=np.zeros_like(residual), where=residual > 0.0)))


def newton_step(system, residual, lam, metric):
    """The step p of (system + lam D) p = r, D = diag(metric), as (3, n) (m)."""
    return Factors(system + scipy.sparse.diags(lam * metric)).solve(residual)


class Factors:
    """L D L^T factors of a symmetric sparse matrix (SuperLU pivoted on the diagonal only, so
    that U's diagonal is D, whose signs are the matrix's inertia), in a fill-reducing order:
    SuperLU's own (minimum degree on A + A^T), or `order`, one found for a matrix of the same
    contacts (finding it is a third of a factorisation's time at 400-700 balls)."""

    def __init__(self, matrix, order=None):
        matrix = matrix.tocsc()
        self.given = order
        if order is not None:
            matrix = matrix[order][:, order]
        self.lu = scipy.sparse.linalg.splu(matrix, permc_spec="MMD_AT_PLUS_A" if order is None else "NATURAL",
                                           diag_pivot_thresh=0.0, options={"SymmetricMode": True})
        self.order = np.argsort(self.lu.perm_c) if order is None else order

    @functools.cached_property
    def definite(self):
        """Whether the matrix is positive definite as far as its pivots tell: they lie on the
        diagonal (SuperLU pivots off it only where a diagonal entry is 0) and none is negative."""
        return np.array_equal(self.lu.perm_r, self.lu.perm_c) and not np.any(self.lu.U.diagonal() < 0.0)

    def solve(self, residual):
        """The solution x ((3, n)) of A x = r for r = `residual` ((3, n))."""
        r = residual.T.ravel()
        if self.given is None:
            x = self.lu.solve(r)
        else:  # B = A[o][:, o] solves for x[o] from r[o]
            x = np.empty_like(r)
            x[self.given] = self.lu.solve(r[self.given])
        return x.reshape(-1, 3).T


class DenseFactors:
    """Factors of a small symmetric matrix (an ndarray): Cholesky's where it is positive
    definite, else LU's (the step of an indefinite H + lambda D is still tried). Below
    SMALL_MATRIX degrees of freedom SciPy's sparse bookkeeping takes most of a solve's time."""

    def __init__(self, matrix):
        try:
            self.cholesky, self.definite = scipy.linalg.cho_factor(matrix, check_finite=False), True
        except np.linalg.LinAlgError:
            self.lu, self.definite = scipy.linalg.lu_factor(matrix, check_finite=False), False

    def solve(self, residual):
        """The solution x ((3, n)) of A x = r for r = `residual` ((3, n))."""
        r = residual.T.ravel()
        x = (scipy.linalg.cho_solve(self.cholesky, r, check_finite=False) if self.definite
             else scipy.linalg.lu_solve(self.lu, r, check_finite=False))
        return x.reshape(-1, 3).T


def distance_to_equilibrium(case, positions):
    """Per ball (m), the Newton step from `positions` ((n, 3), m) to the static equilibrium:
    how far a state (a dynamic run's end, say) is from it, to first order."""
    statics = Statics(case)
    contacts, state, residual, hessian = _linearised(statics, positions)
    return magnitudes(newton_step(hessian, residual, LAMBDA_MIN, statics.damping_metric(contacts, state)))


def _linearised(statics, positions):
    """(contacts, contact state, net forces (N, (3, n)), Hessian) at `positions` ((n, 3), m)."""
    x = np.array(positions.T, order="C")
    contacts = statics.candidates(x)
    state, residual = statics.forces(x, contacts)
    return contacts, state, residual, statics.hessian(contacts, state, state.overlap > 0.0)


class _Unfinished(Exception):
    """A minimisation that ran out of iterations or stalled; holds its last iterate."""

    def __init__(self, x, message):
        super().__init__(message)
        self.x = x


class Search:
    """The record of one search: iterations, rejected steps and the residual history."""

    def __init__(self):
        self.iterations, self.rejected, self.history, self.stages, self.relaxation_steps = 0, 0, [], [], 0


def minimise(statics, x, start, size, force_tolerance, max_iterations, search, window=None):
    """Damped Newton iterations on the potential energy of `statics` from positions x
    ((3, n), m) until every ball's residual is at round-off (or below force_tolerance, N);
    returns (x, contacts, state, residual, ratio). Raises NoEquilibriumError if a ball moves
    farther than `size` (m) from `start`, _Unfinished if the budget runs out, `window`
    (default STALL_WINDOW) iterations have not halved the residual or no step lowers the
    energy."""
    window = window or STALL_WINDOW
    case = statics.case
    contacts = statics.candidates(x)
    state, residual = statics.forces(x, contacts)
    lam, growth = LAMBDA_START, 2.0
    indefinite_at = 0.0  # the largest damping at which H + lambda D was found indefinite, lately
    ratios = []  # the residual per round-off of each iteration so far
    for iteration in range(max_iterations + 1):
        floor = np.maximum(statics.round_off(x, contacts, state), force_tolerance or 0.0)
        per_ball = magnitudes(residual)
        ratio = _ratio(per_ball, floor)  # residual in units of its round-off
        largest = float(per_ball.max())
        search.history.append(largest)
        if ratio <= 1.0 and ((ratios and ratios[-1] < 2.0 * ratio) or largest == 0.0):
            return x, contacts, state, residual, ratio
        worst = case.ids[np.argsort(-per_ball)[:5]].tolist()
        if iteration == max_iterations:
            raise _Unfinished(x, f"did not converge in {max_iterations} iterations (largest residual force "
                                 f"{largest:.3g} N, on balls {worst}, {ratio:.3g} times its round-off)")
        ratios.append(ratio)
        if len(ratios) > window and min(ratios[-window:]) > 0.5 * min(ratios[:-window]):
            raise _Unfinished(x, f"stalled: {window} iterations did not halve the residual (largest residual force "
                                 f"{largest:.3g} N, on balls {worst}, {ratio:.3g} times its round-off)")
        metric = statics.damping_metric(contacts, state)
        indefinite_at *= INDEFINITE_MEMORY
        while True:
            step, predicted, definite = statics.damped_step(contacts, state, lam, metric)
            if not definite:
                indefinite_at = max(indefinite_at, lam)
            trial = x + step
            moved = np.isfinite(predicted) and bool(np.any(trial != x))
            if moved and predicted > 0.0:
                actual = -statics.energy_change(x, trial, contacts)
                if actual >= ACCEPT * predicted:
                    lam = max(LAMBDA_MIN, lam * max(1.0 / 9.0, 1.0 - (2.0 * actual / predicted - 1.0) ** 3),
                              2.0 * indefinite_at)
                    growth = 2.0
                    break
            search.rejected += 1
            lam *= NON_DESCENT_GROWTH * growth if predicted <= 0.0 else growth  # (a NaN prediction: Nielsen's)
            growth *= 2.0
            if lam > LAMBDA_MAX or (np.isfinite(predicted) and not moved) or ratio <= 1.0:
                trial = None  # no step can lower the energy, or the residual is round-off and its step too
                break
        search.iterations += 1
        if trial is None:
            if ratio <= STALL_LIMIT:  # no step can lower the energy: the residual is round-off
                return x, contacts, state, residual, ratio
            raise _Unfinished(x, f"stalled after {iteration} iterations: no step lowers the energy, yet the "
                                 f"residual force is {largest:.3g} N (balls {worst}), {ratio:.3g} times its round-off")
        x = trial
        contacts = statics.candidates(x)
        state, residual = statics.forces(x, contacts)
        escaped = magnitudes(x - start) > size
        if escaped.any():
            raise NoEquilibriumError(_escape_message(statics, escaped, size))


def relax(statics, x, start, size, search, max_steps=FIRE_STEPS, tolerance=FIRE_TOLERANCE, force_scale=None):
    """Energy minimisation by FIRE (scarab.fire) from positions x ((3, n), m); returns
    positions where the largest residual is below `tolerance` of `force_scale` (N; default
    the largest external force on a ball), or after max_steps. Raises NoEquilibriumError
    where a ball moves farther than `size` (m) from `start`."""
    target = tolerance * (float(magnitudes(statics.external).max()) if force_scale is None else force_scale)
    x, steps, escaped = fire.minimise(statics, x, start, size, max_steps, target)
    search.relaxation_steps += steps
    if escaped is not None:
        raise NoEquilibriumError(_escape_message(statics, escaped, size))
    return x


def _escape_message(statics, escaped, size):
    case = statics.case
    balls = case.ids[escaped].tolist()
    pushes = [np.round(statics.external[:, k], 6).tolist() for k in np.flatnonzero(escaped)[:3]]
    return (f"{case.path}: no static equilibrium can be found: balls {balls} are pushed where no contact or "
            f"wall holds them (external forces {pushes} N); they moved farther than the scene's size "
            f"{size:.3g} m. A static reference needs every loaded direction held")


def softenings(case):
    """Stiffness factors (< 1, ascending by tenfolds) of the continuation: the softest lets
    the whole external load squeeze a contact by SOFT_STRAIN of the smallest radius."""
    total = float(np.sum(magnitudes(Statics(case).external)))
    smallest = float(case.radii.min())
    stiffness = min(reference_stiffness(case.ball_ball, smallest),
                    reference_stiffness(case.ball_wall, smallest, wall=True) if case.walls else math.inf)
    softest = total / (SOFT_STRAIN * smallest * stiffness)
    if not 0.0 < softest < 1.0:
        return []
    return [10.0 ** k for k in range(math.floor(math.log10(softest)), 0)]


def _fall_back(case, statics, x, start, size, force_tolerance, max_iterations, search):
    """Where Newton alone did not get there: the stiffness continuation (each softer stage
    relaxed by FIRE, then Newton-iterated), then on the case's own contacts rounds of FIRE
    from the current iterate and Newton from where it left, until Newton converges or
    `max_iterations` Newton iterations in all are spent; each round lets Newton stall twice
    as long as the last (up to DIRECT_ITERATIONS), so that a case that fails spends its
    budget on Newton, not on FIRE."""
    for softening in softenings(case):
        soft = Statics(case, softening)
        x = relax(soft, x, start, size, search)
        try:
            x = minimise(soft, x, start, size, None, DIRECT_ITERATIONS, search)[0]
        except _Unfinished as still:
            x = still.x  # the next, stiffer stage goes on from here
        search.stages.append(softening)
    window = STALL_WINDOW
    while True:
        x = relax(statics, x, start, size, search)
        budget = min(DIRECT_ITERATIONS, max_iterations - search.iterations)
        try:
            return minimise(statics, x, start, size, force_tolerance, budget, search, window)
        except _Unfinished as unfinished:
            window = min(2 * window, DIRECT_ITERATIONS)
            if search.iterations >= max_iterations:
                raise NoEquilibriumError(f"{case.path}: the equilibrium search {unfinished}; "
                                         f"{search.iterations} Newton iterations and {search.relaxation_steps} "
                                         "energy-minimisation steps in all") from None
            x = unfinished.x


def solve_into(case, folder, overwrite=False):
    """solve_equilibrium(case) written into the run folder `folder` (claimed as runs claim
    theirs); where there is none, run.json says why and the ScarabError is raised."""
    folder = claim(folder, overwrite)
    try:
        result = solve_equilibrium(case)
    except ScarabError as exc:
        write_manifest(folder, {"code": "scarab-equilibrium", "case": case.name}, "failed", str(exc))
        raise
    write_result(result, folder)
    return result


def solve_equilibrium(case, force_tolerance=None, max_iterations=2000):
    """Static equilibrium of `case` under full loads and gravity; returns a RunResult.

    Stops once the net force on every ball is below the round-off of its own terms (see
    the module docstring), or below `force_tolerance` (N) where that is given and larger,
    and the last Newton step no longer halved it. Where Newton does not get there (within
    DIRECT_ITERATIONS, or STALL_WINDOW iterations do not halve the residual: balls that must
    travel far over stiff contacts, such as a loose cloud poured into a box, where a step
    along a curved contact cannot be longer than about sqrt(2 R overlap); or a packing that
    rearranges under its loads), the search falls back on energy minimisation
    (FIRE, `relax`) from the iterate it reached (`_fall_back`). Raises NoEquilibriumError,
    naming the balls, where there is no equilibrium or the search fails within
    `max_iterations` Newton iterations.

    BLAS runs on one thread: its factorisations are small or sparse, and a second thread
    only spins (seed 100 of the closed family: 4.4 s -> 3.1 s; seed 143: 0.55 -> 0.29 s).
    """
    with threadpool_limits(limits=1, user_api="blas"):  # timed inside, as a dynamic run is (scarab.solver.run)
        return _solved(case, force_tolerance, max_iterations, time.perf_counter())


def _solved(case, force_tolerance, max_iterations, started):
    """solve_equilibrium's search, timed from `started` (perf_counter, s)."""
    statics = Statics(case)
    x = np.array(case.positions.T, order="C")
    start = x.copy()
    extent = np.concatenate([case.positions - case.radii[:, None], case.positions + case.radii[:, None]])
    size = float(np.linalg.norm(extent.max(axis=0) - extent.min(axis=0)))  # m, the scene's size
    search = Search()
    try:
        found = minimise(statics, x, start, size, force_tolerance, min(DIRECT_ITERATIONS, max_iterations), search)
    except _Unfinished as unfinished:
        found = _fall_back(case, statics, unfinished.x, start, size, force_tolerance, max_iterations, search)
    x, contacts, state, residual, ratio = found
    hessian = statics.hessian(contacts, state, state.overlap > 0.0)
    correction = newton_step(hessian, residual, LAMBDA_MIN, statics.damping_metric(contacts, state))
    falling, lowest = falling_modes(hessian)
    info = {
        "code": "scarab-equilibrium",
        "version": __version__,
        "case": case.name,
        "case_file": str(case.path),
        "case_sha256": case.sha256,
        "method": "Levenberg-Marquardt-damped Newton on the potential energy, exact Hessian, "
                  "primal-dual active contact set" + (", stiffness continuation" if search.stages else ""),
        "newton_iterations": search.iterations,
        "rejected_steps": search.rejected,
        "continuation_stiffness_factors": search.stages,
        "relaxation_steps": search.relaxation_steps,
        "residual_history_N": search.history,
        "max_residual_force_N": float(magnitudes(residual).max()),
        "residual_per_round_off": ratio,
        "position_error_estimate_m": float(magnitudes(correction).max()),
        "falling_modes": falling,
        "lowest_stiffness_N_per_m": lowest,
        "wall_clock_s": time.perf_counter() - started,
        "equilibrium_reached": True,
        "n_balls": case.n_balls,
    }
    return attach_contact_points(case, RunResult(
        ids=case.ids.copy(), positions=x.T.copy(), velocities=None,
        contacts=contacts_in_touch(case, contacts, state), info=info,
    ))


def agreement(case, exact, dynamic):
    """How the static answer `exact` of `case` agrees with a dynamic run's end `dynamic`
    (RunResults), measured against that run's own error: the distance, in positions and in
    contact forces (over the mean exact force), from the dynamic end to the equilibrium the
    solver finds from it. Returns a dict of the four figures and a verdict:
    - "same": the exact answer is as far from the dynamic end as its own equilibrium
      (within 1.5 times, or round-off);
    - "zero mode": the two equilibria differ in positions, but their contact forces agree
      as closely as the dynamic run's do with its own: a motion of a frictionless packing
      that changes no overlap to first order (a ball sliding along a wall or in its
      pocket) leaves the equilibrium not unique there, and both are it;
    - "different": neither."""
    own = solved_from(case, dynamic)
    scale = float(np.mean(exact.contacts.fn)) if len(exact.contacts.fn) else 1.0
    size = float(np.abs(case.positions).max() + case.radii.max())

    def apart(a, b):
        return _largest_apart(a, b)[0]

    def forces_apart(a, b):
        fa, fb = (dict(zip(r.contacts.keys(), r.contacts.fn.tolist())) for r in (a, b))
        return max((abs(fa.get(k, 0.0) - fb.get(k, 0.0)) for k in set(fa) | set(fb)), default=0.0) / scale

    figures = {"position_m": apart(dynamic, exact), "own_position_m": apart(dynamic, own),
               "force": forces_apart(dynamic, exact), "own_force": forces_apart(dynamic, own)}
    close_x = figures["position_m"] <= 1.5 * figures["own_position_m"] + AGREE_POSITION * size
    close_f = figures["force"] <= 1.5 * figures["own_force"] + AGREE_FORCE
    if close_x and close_f:
        verdict = "same"
    elif close_f and forces_apart(exact, own) <= figures["own_force"] + AGREE_FORCE:
        verdict = "zero mode"
    else:
        verdict = "different"
    return {**figures, "verdict": verdict}


def slowest_mode(case, hessian):
    """(N/m, (3, n) m) the smallest eigenvalue of the stiffness matrix `hessian` (H at an
    equilibrium of `case`, _linearised) among the modes some overlap resists, above
    NULL_STIFFNESS of its largest diagonal entry, and its unit shape (per ball and axis; None
    where no mode is held). The others are motions no contact holds to first order (a
    rattler, a ball sliding along a wall or in its pocket) and, at an unstable equilibrium,
    the directions the contacts' curvature makes fall (a ball balanced on a ball: negative
    stiffness, -f_n / |l| sideways); both are left out. inf where no mode is held."""
    held = np.flatnonzero(hessian.diagonal() > 0.0)
    hessian = hessian[held][:, held]
    floor = NULL_STIFFNESS * float(hessian.diagonal().max(initial=0.0))
    wanted = 16
    while True:
        if wanted >= len(held) - 1 or len(held) <= SMALL_MATRIX:
            values, vectors = np.linalg.eigh(hessian.toarray())
            wanted = len(held)
        else:  # the `wanted` lowest, by shift-invert about -floor (H + floor I is regular)
            try:
                values, vectors = scipy.sparse.linalg.eigsh(hessian, wanted, sigma=-floor, which="LM",
                                                            v0=np.ones(len(held)))  # v0: the same answer every time
            except scipy.sparse.linalg.ArpackNoConvergence as exc:  # all of them, where that is affordable
                if len(held) > DENSE_MODES:
                    raise ScarabError(f"{case.path}: the slowest modes of the stiffness matrix at the exact "
                                      f"equilibrium were not found (ARPACK: {exc})") from None
                wanted = len(held)
                continue
        kept = np.flatnonzero(values > floor)
        if len(kept) or wanted >= len(held) - 1:
            break
        wanted *= 4
    if not len(kept):
        return math.inf, None
    lowest = kept[np.argmin(values[kept])]
    shape = np.zeros(3 * case.n_balls)
    shape[held] = vectors[:, lowest]
    return float(values[lowest]), shape.reshape(-1, 3).T


def falling_modes(hessian):
    """(count, lowest) of the modes in which the potential energy falls at an equilibrium
    whose stiffness matrix is `hessian` (sparse, N/m): eigenvalues below -NULL_STIFFNESS of
    its largest diagonal entry, and the lowest eigenvalue (N/m; None where the matrix is too
    large to find it densely). A count of 0: a minimum of the energy, stable (zero modes,
    sliding balls and rattlers, neither rise nor fall). More: a saddle, an unstable
    equilibrium, such as a ball balanced on a ball with nothing beside them (sideways the
    pair's stiffness is -f_n / |l|); a dynamic run keeps it only by symmetry, and a packing
    may leave it for a stable state nearby. Above SMALL_MATRIX degrees of freedom the count
    is the negative pivots of the L D L^T factors of H + floor I (Sylvester's law of
    inertia); None where SuperLU had to pivot off the diagonal (the count unknown)."""
    floor = NULL_STIFFNESS * float(hessian.diagonal().max(initial=0.0))
    if hessian.shape[0] <= SMALL_MATRIX:
        values = np.linalg.eigvalsh(hessian.toarray())
        return int(np.count_nonzero(values < -floor)), float(values.min(initial=math.inf))
    if floor == 0.0:  # no contact holds anything: nothing can fall
        return 0, None
    try:
        factors = Factors(hessian + floor * scipy.sparse.identity(hessian.shape[0], format="csc"))
    except RuntimeError:  # SuperLU: exactly singular (a mode at -floor): the count is not known
        return None, None
    if not np.array_equal(factors.lu.perm_r, factors.lu.perm_c):
        return None, None
    return int(np.count_nonzero(factors.lu.U.diagonal() < 0.0)), None


def saddle_note(exact):
    """What a report says of the exact equilibrium `exact` (a RunResult) where it is a saddle
    (falling_modes), else None."""
    falling, lowest = exact.info.get("falling_modes"), exact.info.get("lowest_stiffness_N_per_m")
    if falling == 0:
        return None
    if falling is None:
        return "whether it is stable was not determined (its stiffness matrix had to be pivoted off the diagonal)"
    modes = f"{falling} mode{'s' if falling > 1 else ''} in which the energy falls"
    if lowest is not None:
        modes += f", the lowest stiffness {lowest:.3g} N/m"
    return (f"an unstable equilibrium (a saddle: {modes}), which a run keeps only by symmetry: a code that "
            "leaves it for a stable state nearby is not wrong")


def slowest_stiffness(case, exact):
    """N/m: the stiffness of the slowest held mode (slowest_mode) at the equilibrium `exact`
    (a RunResult)."""
    return slowest_mode(case, _linearised(Statics(case), exact.positions)[3])[0]


def stop_position_tolerance(case, exact):
    """m: how far from its equilibrium `exact` a dynamic run of `case` may end when its
    equilibrium stop ends it. The stop bounds the largest net force on a ball by its
    tolerance times the mean contact force; what is left of it lies mostly in the slowest
    modes, so the positions are off by about that force over the slowest mode's stiffness
    (slowest_stiffness), times STOP_POSITION_FACTOR (the net force the stop sees includes
    the dashpots', so this is measured, not a bound)."""
    return stop_tolerances(case, exact)[0]


def stop_tolerances(case, exact):
    """(m, relative to the mean contact force) how far from its equilibrium `exact` a dynamic
    run of `case` may end in positions (stop_position_tolerance) and in contact forces: the
    forces change as the balls move along the slowest mode until the one that moves most has
    moved by that much, the largest change k_n |d overlap| over the contacts that overlap,
    over the mean contact force."""
    mean_force = float(np.mean(exact.contacts.fn)) if len(exact.contacts.fn) else 0.0
    statics = Statics(case)
    contacts, state, _, hessian = _linearised(statics, exact.positions)
    stiffness, shape = slowest_mode(case, hessian)
    position = STOP_POSITION_FACTOR * case.equilibrium.tolerance * mean_force / stiffness
    if shape is None or mean_force == 0.0:
        return position, 0.0
    shape = shape / float(magnitudes(shape).max())  # the ball that moves most moves by 1 m
    change = np.abs(statics.tangent(contacts, state) * statics.overlap_change(contacts, state, shape))[state.overlap > 0.0]
    return position, position * float(change.max(initial=0.0)) / mean_force


def solved_from(case, state):
    """The exact equilibrium of `case` that the solver finds from the positions of `state`
    (a RunResult: a dynamic run's end, say) instead of from the case's start."""
    return solve_equilibrium(dataclasses.replace(case, positions=state.positions, max_initial_overlap=math.inf))


def reached_equilibrium(case, exact, end):
    """The exact equilibrium a dynamic run's `end` (a RunResult) settled into, and a note.

    A frictionless packing can have more than one stable equilibrium under its loads (a ball
    that rolls into the next pocket while the loads ramp in, say), and the one the solver
    reaches from the case's start (`exact`) need not be the one a dynamic run reaches. Where
    `end` is farther than the case's position tolerance from `exact`, the equilibrium is
    solved again from `end`: if `end` lies within the tolerance of that one, the run did
    settle into an exact equilibrium, and that one is returned with a note that says how far
    the other is. Otherwise (the run is not at an equilibrium, or it is at `exact`) `exact`
    is returned, with no note."""
    tolerance = case.tolerances.position
    if _largest_apart(end, exact)[0] <= tolerance:
        return exact, None
    try:
        reached = solved_from(case, end)
    except ScarabError:
        return exact, None
    if _largest_apart(reached, end)[0] > tolerance:
        return exact, None
    distance, k = _largest_apart(reached, exact)
    reached.info["solved_from"] = "the native run's end"
    return reached, (f"the one the native run settled into; the case has more than one under its loads: the "
                     f"one reached from the case's start is another, {distance:.3g} m away at ball {case.ids[k]}")


def _largest_apart(a, b):
    """(the largest distance (m) between the same ball's positions in two results, its ball's index)."""
    distances = np.linalg.norm(a.positions - b.positions, axis=1)
    k = int(np.argmax(distances))
    return float(distances[k]), k
