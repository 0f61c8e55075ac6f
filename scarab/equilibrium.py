"""Exact static equilibrium of a case under its final loads, without time integration.

The equilibrium minimises the total potential energy

    P(x) = sum_contacts 1/2 k_n overlap^2 - sum_balls (F_i + m_i g) . x_i

(only conservative forces: dashpots do no work at rest). It is found by Newton's
method on the force residual F_net(x) = -grad P with the exact sparse Hessian

    pair:  k e e^T - (k overlap / |l|) (I - e e^T)   (blocks +H on i,i and j,j, -H on i,j)
    wall:  k n n^T

and a backtracking line search on P. The contact set is re-read at each iterate,
so contacts may open or close on the way (semi-smooth Newton). This is the
reference the dynamic codes are judged against.
"""

import time

import numpy as np
import scipy.sparse
import scipy.sparse.linalg

from . import __version__
from .errors import ScarabError
from .forces import normal_contacts, row_dot
from .results import RunResult, attach_contact_points
from .solver import Scene, contacts_in_touch

TOUCH = 1e-9  # contacts closer than this fraction of R count as touching in the Hessian
REGULARISATION = 1e-15  # times the largest stiffness, added on the diagonal


def has_exact_equilibrium(case):
    """Whether a case ends in the static state this solver finds: it has an equilibrium
    stop, and no friction or bonds (whose statics depend on the loading path)."""
    return case.equilibrium is not None and not Scene.of(case).rotation and case.bonds is None


def _hessian(x, contacts, case):
    """Sparse stiffness matrix (3n x 3n, N/m) of the contacts at positions x ((3, n))."""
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


def solve_equilibrium(case, force_tolerance=None, max_iterations=100):
    """Static equilibrium of `case` under full loads and gravity; returns a RunResult.

    Stops when the largest residual force on a ball is below force_tolerance (N), by
    default 1e-7 N or, where stiff springs make round-off larger, 16 round-off units of
    the stiffest spring's force at the scene's size (k eps |x|).
    """
    started = time.perf_counter()
    if force_tolerance is None:
        stiffest = max(case.ball_ball.normal_stiffness, case.ball_wall.normal_stiffness if case.walls else 0.0)
        size = float(np.abs(case.positions).max() + case.radii.max())
        force_tolerance = max(1e-7, 16.0 * np.finfo(float).eps * stiffest * size)
    scene = Scene.of(case)
    if scene.rotation or case.bonds is not None:
        raise ScarabError(
            f"{case.path}: the exact equilibrium covers frictionless, bond-free cases only; this case has "
            "shear springs or bonds, whose static state depends on the loading path"
        )
    external = scene.external_forces(np.inf)
    x = np.array(case.positions.T, order="C")
    rest = np.zeros_like(x)
    contacts = scene.contacts_at(x)

    def evaluate(x):
        nonlocal contacts
        contacts = scene.refresh(contacts, x)
        state = normal_contacts(x, rest, contacts, False, False)
        energy = sum(state.elastic_energy()) - float(np.sum(external * x))
        return state, state.on_balls + external, energy

    state, residual, energy = evaluate(x)
    history = []
    for iteration in range(max_iterations):
        worst = float(np.abs(residual).max())
        history.append(worst)
        if worst < force_tolerance:
            break
        hessian = _hessian(x, contacts, case)
        # Directions no contact holds (a ball on a floor can slide) have zero stiffness;
        # a tiny regularisation keeps them where they are while nothing pushes along them.
        # If something does, the step along them is huge: then there is no equilibrium.
        regular = REGULARISATION * float(np.abs(hessian.diagonal()).max())
        step = scipy.sparse.linalg.spsolve(hessian + regular * scipy.sparse.identity(hessian.shape[0]),
                                           residual.T.ravel()).reshape(-1, 3).T
        reach = np.linalg.norm(step, axis=0)
        if not np.all(np.isfinite(reach)) or reach.max() > case.radii.max():
            loose = case.ids[np.argsort(-np.nan_to_num(reach, nan=np.inf))[:5]].tolist()
            raise ScarabError(
                f"{case.path}: no static equilibrium can be found: balls {loose} are pushed where no "
                "contact or wall holds them; a static reference needs every loaded direction held"
            )
        alpha = 1.0
        while True:
            trial = x + alpha * step
            t_state, t_residual, t_energy = evaluate(trial)
            if t_energy <= energy or alpha < 1e-8:
                break
            alpha *= 0.5
        x, state, residual, energy = trial, t_state, t_residual, t_energy
    else:
        raise ScarabError(
            f"{case.path}: the equilibrium search did not converge in {max_iterations} Newton "
            f"iterations (largest residual force {history[-1]:.3g} N)"
        )
    info = {
        "code": "scarab-equilibrium",
        "version": __version__,
        "case": case.name,
        "case_file": str(case.path),
        "case_sha256": case.sha256,
        "method": "Newton on the force residual, exact sparse Hessian, line search on potential energy",
        "newton_iterations": iteration,
        "residual_history_N": history,
        "max_residual_force_N": float(np.abs(residual).max()),
        "wall_clock_s": time.perf_counter() - started,
        "equilibrium_reached": True,
        "n_balls": case.n_balls,
    }
    return attach_contact_points(case, RunResult(
        ids=case.ids.copy(), positions=x.T.copy(), velocities=None,
        contacts=contacts_in_touch(case, contacts, state), info=info,
    ))
