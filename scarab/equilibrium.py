"""Exact static equilibrium of a case under its final loads, without time integration.

The equilibrium minimises the total potential energy

    P(x) = sum_contacts 1/2 k_n overlap^2 - sum_balls (F_i + m_i g) . x_i

(only conservative forces: dashpots do no work at rest). Its gradient is minus the net
force on each ball, r(x) = -grad P, and its exact sparse Hessian is

    pair:  k e e^T - (k overlap / |l|) (I - e e^T)   (blocks +H on i,i and j,j, -H on i,j)
    wall:  k n n^T

The method is a Levenberg-Marquardt-damped Newton iteration on P: each iteration solves
(H + lambda D) p = r, D the diagonal of H, scales the step so that no ball moves more than
half the smallest radius, and accepts it only where P falls by at least a small part of
what the quadratic model promised. After a good step lambda shrinks, so close to the
solution the steps are Newton's (quadratic convergence); after a bad one it grows, and the
step turns into steepest descent on the energy from the current iterate. The contact set
is re-read at every iterate, so contacts may open or close on the way.

Two details keep this working where a plain Newton iteration stalls:
- the energy change of a trial step is summed from the change of each overlap, computed
  from the step itself (|l1| - |l0| = dl . (l0 + l1) / (|l0| + |l1|)), not as a
  difference of two energies: P itself has lost all its digits long before the residual
  reaches round-off (on the paper's case, a residual of 1e-3 N changes P by 1e-14 of it);
- convergence is judged on each ball against the round-off of its own residual, eps times
  the forces that cancel in it (every contact's k_n times the coordinates' size, plus its
  force, plus the external force): a light ball among heavy ones, or a scene of forces of
  a few newtons, is judged on its own scale. The iteration stops once every ball is below
  that floor and Newton's last step no longer halved the residual (it is round-off).

Free directions (a frictionless ball on a floor can slide) have no stiffness: with the
damping floor they take no step while nothing pushes along them. Balls that carry no load
and touch nothing (rattlers) stay where they are. If something does push a ball where no
contact or wall holds it, its energy falls without bound: once a ball has moved farther
than the scene's size, the solver stops and names the balls that have no equilibrium.
"""

import math
import time

import numpy as np
import scipy.sparse
import scipy.sparse.linalg

from . import __version__
from .errors import ScarabError
from .forces import normal_contacts, row_dot
from .neighbours import build
from .results import RunResult, attach_contact_points
from .solver import Scene, contacts_in_touch

TOUCH = 1e-9  # contacts closer than this fraction of R count as touching in the Hessian
EPS = np.finfo(float).eps
LAMBDA_START = 1e-8   # initial damping, relative to the Hessian's diagonal: a Newton step
LAMBDA_MIN = 1e-12    # the least damping (keeps H + lambda D regular in free directions)
LAMBDA_MAX = 1e20     # beyond this no step lowers the energy: the iterate is at round-off
D_FLOOR = 1e-9        # the damping metric's floor, relative to the largest diagonal stiffness
ACCEPT = 1e-4         # a step must realise this fraction of the predicted energy decrease


class NoEquilibriumError(ScarabError):
    """The case has no static equilibrium, or the search for it failed; names the balls."""


def has_exact_equilibrium(case):
    """Whether a case ends in the static state this solver finds: it has an equilibrium
    stop, and no friction or bonds (whose statics depend on the loading path)."""
    return case.equilibrium is not None and not Scene.of(case).rotation and case.bonds is None


class Statics:
    """The conservative part of a case's scene: its springs and final external forces."""

    def __init__(self, case):
        scene = Scene.of(case)
        if scene.rotation or case.bonds is not None:
            raise ScarabError(
                f"{case.path}: the exact equilibrium covers frictionless, bond-free cases only; this case has "
                "shear springs or bonds, whose static state depends on the loading path"
            )
        self.case, self.scene = case, scene
        self.external = scene.external_forces(math.inf)  # N, (3, n): gravity and loads at full value
        self.contacts = None

    def forces(self, x):
        """(contact state, net force r = -grad P per ball (N, (3, n))) at positions x."""
        self.contacts = self.scene.contacts_at(x) if self.contacts is None else self.scene.refresh(self.contacts, x)
        state = normal_contacts(x, None, self.contacts, False, False)
        return state, state.on_balls + self.external

    def energy_change(self, x0, x1):
        """P(x1) - P(x0) (J), summed from the change of each overlap and of each external
        force's potential, so that it is accurate where P itself has lost its digits."""
        dx = x1 - x0
        moved = float(np.sqrt(np.max(np.add.reduce(dx * dx, 0))))
        scene, case = self.scene, self.case
        # every pair that touches at x0 or x1 is within 2 * moved of touching at x0
        pairs = build(x0, scene.radii, scene.wall_points, scene.wall_normals, 2.0 * moved * (1.0 + 1e-9) + 1e-300,
                      case.ball_ball, case.ball_wall)
        l0 = x0.take(pairs.j, 1) - x0.take(pairs.i, 1)
        l1 = x1.take(pairs.j, 1) - x1.take(pairs.i, 1)
        dl = dx.take(pairs.j, 1) - dx.take(pairs.i, 1)
        d0, d1 = np.sqrt(row_dot(l0, l0)), np.sqrt(row_dot(l1, l1))
        overlap0 = np.concatenate([pairs.radius_sum - d0, pairs.wall_radius + pairs.wall_offset
                                   - row_dot(x0.take(pairs.wall_ball, 1), pairs.wall_normal)])
        change = np.concatenate([-row_dot(dl, l0 + l1) / (d0 + d1),  # overlap change of each contact
                                 -row_dot(dx.take(pairs.wall_ball, 1), pairs.wall_normal)])
        overlap1 = overlap0 + change
        both = (overlap0 > 0.0) & (overlap1 > 0.0)
        elastic = np.where(both, change * (overlap0 + overlap1),
                           np.maximum(overlap1, 0.0) ** 2 - np.maximum(overlap0, 0.0) ** 2)
        return 0.5 * float(elastic @ pairs.stiffness) - float(np.vdot(self.external, dx))

    def round_off(self, x, state):
        """Per ball, the size (N) of the round-off in its net force: eps times what cancels
        in it, each touching contact's k_n times the coordinates' size plus its force, and
        the external force."""
        c, n = self.contacts, x.shape[1]
        size = float(np.abs(x).max() + self.scene.radii.max())
        touching = state.overlap > 0.0
        scale = np.where(touching, c.stiffness * size + state.fn, 0.0)
        m = c.n_pairs
        per_ball = (np.bincount(c.i, scale[:m], n) + np.bincount(c.j, scale[:m], n)
                    + np.bincount(c.wall_ball, scale[m:], n))
        return EPS * (per_ball + np.sqrt(np.add.reduce(self.external * self.external, 0)))

    def hessian(self, x):
        """Sparse stiffness matrix (3n x 3n, N/m) of the contacts at positions x ((3, n))."""
        contacts, case = self.contacts, self.case
        n = x.shape[1]
        kb, kw = case.ball_ball.normal_stiffness, case.ball_wall.normal_stiffness
        i, j = contacts.i, contacts.j
        l = (x.take(j, 1) - x.take(i, 1)).T
        dist = np.linalg.norm(l, axis=1)
        e = l / dist[:, None]
        overlap = contacts.radius_sum - dist
        touch = overlap > -TOUCH * contacts.radius_sum
        eye = np.eye(3)
        outer = e[:, :, None] * e[:, None, :]
        geometric = (kb * np.maximum(overlap, 0.0) / dist)[:, None, None] * (eye - outer)
        blocks = (kb * outer - geometric)[touch]
        i, j = i[touch], j[touch]

        gap = row_dot(x.take(contacts.wall_ball, 1), contacts.wall_normal) - contacts.wall_offset
        wall_touch = contacts.wall_radius - gap > -TOUCH * contacts.wall_radius
        wb = contacts.wall_ball[wall_touch]
        nw = contacts.wall_normal[:, wall_touch].T
        wall_blocks = kw * nw[:, :, None] * nw[:, None, :]

        rows, cols, values = [], [], []
        a3, b3 = np.meshgrid(np.arange(3), np.arange(3), indexing="ij")
        for p, q, sign, blk in ((i, i, 1, blocks), (j, j, 1, blocks), (i, j, -1, blocks),
                                (j, i, -1, blocks), (wb, wb, 1, wall_blocks)):
            rows.append((3 * p[:, None, None] + a3).ravel())
            cols.append((3 * q[:, None, None] + b3).ravel())
            values.append(sign * blk.ravel())
        return scipy.sparse.csc_matrix(
            (np.concatenate(values), (np.concatenate(rows), np.concatenate(cols))), shape=(3 * n, 3 * n)
        )

    def damping_metric(self, hessian):
        """D of (H + lambda D): the Hessian's diagonal, floored so that directions no contact
        holds still have a (small) metric, N/m per degree of freedom."""
        diagonal = hessian.diagonal()
        stiffest = max(float(diagonal.max(initial=0.0)), self.case.ball_ball.normal_stiffness,
                       self.case.ball_wall.normal_stiffness if self.case.walls else 0.0)
        return np.maximum(diagonal, D_FLOOR * stiffest)


def _by_ball(vectors):
    """|v| per ball of a (3, n) array."""
    return np.sqrt(np.add.reduce(vectors * vectors, 0))


def newton_step(hessian, residual, lam, metric):
    """The damped Newton step p of (H + lam D) p = r, as (3, n) (m)."""
    system = hessian + scipy.sparse.diags(lam * metric)
    step = scipy.sparse.linalg.spsolve(system.tocsc(), residual.T.ravel())
    return step.reshape(-1, 3).T


def distance_to_equilibrium(case, positions):
    """Per ball (m), the Newton step from `positions` ((n, 3), m) to the static equilibrium:
    how far a state (a dynamic run's end, say) is from it, to first order."""
    statics = Statics(case)
    x = np.array(positions.T, order="C")
    _, residual = statics.forces(x)
    hessian = statics.hessian(x)
    return _by_ball(newton_step(hessian, residual, LAMBDA_MIN, statics.damping_metric(hessian)))


def solve_equilibrium(case, force_tolerance=None, max_iterations=500):
    """Static equilibrium of `case` under full loads and gravity; returns a RunResult.

    Stops once the net force on every ball is below the round-off of its own terms (see
    the module docstring), or below `force_tolerance` (N) where that is given and larger,
    and the last Newton step no longer halved it. Raises NoEquilibriumError, naming the
    balls, where there is no equilibrium or the search fails.
    """
    started = time.perf_counter()
    statics = Statics(case)
    x = np.array(case.positions.T, order="C")
    start = x.copy()
    extent = np.concatenate([case.positions - case.radii[:, None], case.positions + case.radii[:, None]])
    size = float(np.linalg.norm(extent.max(axis=0) - extent.min(axis=0)))  # m, the scene's size
    reach = 0.5 * float(case.radii.min())  # m, the largest move of a ball in one iteration

    state, residual = statics.forces(x)
    lam, growth = LAMBDA_START, 2.0
    history, rejected, previous, stalled = [], 0, math.inf, False
    for iteration in range(max_iterations + 1):
        floor = np.maximum(statics.round_off(x, state), force_tolerance or 0.0)
        ratio = float(np.max(_by_ball(residual) / floor))  # residual in units of its round-off
        history.append(float(_by_ball(residual).max()))
        if ratio <= 1.0 and (previous < 2.0 * ratio or stalled or history[-1] == 0.0):
            break
        if iteration == max_iterations:
            worst = case.ids[np.argsort(-_by_ball(residual))[:5]].tolist()
            raise NoEquilibriumError(
                f"{case.path}: the equilibrium search did not converge in {max_iterations} iterations "
                f"(largest residual force {history[-1]:.3g} N, on balls {worst}, {ratio:.3g} times its round-off)"
            )
        previous = ratio
        hessian = statics.hessian(x)
        metric = statics.damping_metric(hessian)
        while True:
            step = newton_step(hessian, residual, lam, metric)
            longest = float(_by_ball(step).max())
            if not math.isfinite(longest):
                lam *= growth
                growth *= 2.0
                continue
            if longest > reach:
                step *= reach / longest
            predicted = float(np.vdot(residual, step)) - 0.5 * float(step.T.ravel() @ (hessian @ step.T.ravel()))
            trial = x + step
            actual = -statics.energy_change(x, trial)
            if predicted > 0.0 and actual >= ACCEPT * predicted:
                gain = actual / predicted
                lam = max(LAMBDA_MIN, lam * max(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3))
                growth = 2.0
                break
            rejected += 1
            lam *= growth
            growth *= 2.0
            if lam > LAMBDA_MAX:  # no step lowers the energy any more: round-off
                trial = None
                break
        if trial is None:
            if ratio <= 1.0:
                stalled = True
                continue
            worst = case.ids[np.argsort(-_by_ball(residual))[:5]].tolist()
            raise NoEquilibriumError(
                f"{case.path}: the equilibrium search stalled after {iteration} iterations: no step lowers the "
                f"energy, yet the residual force is {history[-1]:.3g} N (balls {worst}), "
                f"{ratio:.3g} times its round-off"
            )
        x = trial
        state, residual = statics.forces(x)
        escaped = _by_ball(x - start) > size
        if escaped.any():
            balls = case.ids[escaped].tolist()
            pushes = [np.round(statics.external[:, k], 6).tolist() for k in np.flatnonzero(escaped)[:3]]
            raise NoEquilibriumError(
                f"{case.path}: no static equilibrium can be found: balls {balls} are pushed where no contact or "
                f"wall holds them (external forces {pushes} N); they moved farther than the scene's size "
                f"{size:.3g} m. A static reference needs every loaded direction held"
            )
    hessian = statics.hessian(x)
    correction = newton_step(hessian, residual, LAMBDA_MIN, statics.damping_metric(hessian))
    info = {
        "code": "scarab-equilibrium",
        "version": __version__,
        "case": case.name,
        "case_file": str(case.path),
        "case_sha256": case.sha256,
        "method": "Levenberg-Marquardt-damped Newton on the potential energy, exact sparse Hessian",
        "newton_iterations": iteration,
        "rejected_steps": rejected,
        "residual_history_N": history,
        "max_residual_force_N": float(_by_ball(residual).max()),
        "residual_per_round_off": ratio,
        "position_error_estimate_m": float(_by_ball(correction).max()),
        "wall_clock_s": time.perf_counter() - started,
        "equilibrium_reached": True,
        "n_balls": case.n_balls,
    }
    return attach_contact_points(case, RunResult(
        ids=case.ids.copy(), positions=x.T.copy(), velocities=None,
        contacts=contacts_in_touch(case, statics.contacts, state), info=info,
    ))
