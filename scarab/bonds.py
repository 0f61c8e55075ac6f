"""Glued bonds (the paper's non-releasing links) between ball pairs and balls and walls.

A bond joins a first body a (ball i, or a wall) and a second body b (ball j, or the ball
on the wall) beside their ordinary contact, along the unit vector u from a to b (the
wall's normal for a wall). Glued at the start, it holds, on b (minus on a):

- a normal spring and dashpot about the glued distance d_0: -(k_n s + c_n ds/dt) u with
  the stretch s = d - d_0 (so it resists tension and compression alike);
- a shear spring -k_s xi, xi the relative displacement of the contact points accumulated
  since gluing and kept in the tangent plane, as for contacts (see tangential.py) but
  with no friction limit; it acts at the contact points, so it turns the balls;
- bending and twisting springs, moments -k_b theta_b - k_tw theta_t u from the relative
  rotation w_b - w_a accumulated since gluing, split into its part about u (twist,
  theta_t) and across u (bending, theta_b, kept in the tangent plane).

A bond breaks for good, and its elastic energy is booked as released, in the step its
tension k_n s exceeds its tensile strength or its shear force k_s |xi| its shear
strength; the pair then meets only through its ordinary contact. Its force at that
step is not applied, so the leapfrog's kick misses half of its last work: the stepper
books the released energy as U + F . dx / 2 (dx the bodies' last displacement), which
keeps the balance second order through breaks. Elastic energy:
1/2 (k_n s^2 + k_s |xi|^2 + k_b |theta_b|^2 + k_tw theta_t^2).
"""

from dataclasses import dataclass, replace

import numpy as np

from .forces import row_dot, sum_per_body
from .neighbours import summing_index
from .tangential import levers, point_velocity, sum_with_moments


@dataclass(frozen=True)
class BondLinks:
    """Which bodies each bond joins (ball pairs first, then ball-wall) and how far apart
    they were glued."""

    i: np.ndarray            # first ball of each ball-pair bond
    j: np.ndarray            # second ball of each ball-pair bond
    wall_ball: np.ndarray    # ball of each ball-wall bond
    wall_normal: np.ndarray  # inward unit normal of its wall, (3, kw)
    wall_offset: np.ndarray  # p . n of its wall, m
    sum_index: np.ndarray    # bincount bins (neighbours.summing_index)
    rest: np.ndarray         # glued distance d_0 per bond, m

    @property
    def n_pairs(self):
        return len(self.i)


@dataclass(frozen=True)
class BondState:
    """What the bonds remember: their accumulated shear and rotation, and which hold."""

    shear: np.ndarray    # xi, (3, k), m
    bending: np.ndarray  # theta_b, (3, k), rad
    twist: np.ndarray    # theta_t, (k,), rad
    intact: np.ndarray   # (k,) bool


@dataclass(frozen=True)
class BondForces:
    """The bonds' action at one step."""

    state: BondState
    forces: np.ndarray           # on balls, (3, n), N
    moments: np.ndarray          # on balls, (3, n), N m; None if the bonds exert none
    damping_forces: np.ndarray   # the dashpots' part of forces, (3, n), N; None without
    energy: float                # elastic energy of the intact bonds, J
    released: float             # elastic energy of the bonds that broke in this step, J
    breaking: np.ndarray         # which bonds broke in this step, (k,) bool
    tension: np.ndarray          # k_n s per bond, N
    shear_force: np.ndarray      # k_s |xi| per bond, N
    breaking_forces: np.ndarray = None   # what the breaking bonds' springs exerted here, (3, n), N
    breaking_moments: np.ndarray = None  # and their moments, (3, n), N m


def _geometry(links, x):
    """(u (3, k), distance d (k,)) of every bond at positions x ((3, n), m)."""
    l = x.take(links.j, 1) - x.take(links.i, 1)
    dist = np.sqrt(row_dot(l, l))
    u = np.concatenate([l / dist, links.wall_normal], axis=1)
    distance = np.concatenate([dist, row_dot(x.take(links.wall_ball, 1), links.wall_normal) - links.wall_offset])
    return u, distance


def glue(bonds, walls, x):
    """The links and the fresh state of `bonds` (a case's Bonds) for balls at x ((3, n))."""
    n = x.shape[1]
    i, j = bonds.pairs[:, 0], bonds.pairs[:, 1]
    wall_ball = bonds.walls[:, 0]
    normals = np.array([walls[w].normal for w in bonds.walls[:, 1]]).reshape(-1, 3)
    offsets = np.array([float(walls[w].point @ walls[w].normal) for w in bonds.walls[:, 1]])
    links = BondLinks(
        i=i, j=j, wall_ball=wall_ball, wall_normal=np.ascontiguousarray(normals.T), wall_offset=offsets,
        sum_index=summing_index(i, j, wall_ball, n), rest=np.zeros(bonds.count),
    )
    _, distance = _geometry(links, x)
    k = bonds.count
    state = BondState(np.zeros((3, k)), np.zeros((3, k)), np.zeros(k), np.ones(k, dtype=bool))
    return replace(links, rest=distance), state


def _radius_sum(links, radii):
    """R_a + R_b for ball pairs, R for ball-wall bonds (m): the distance at which the
    bodies' surfaces touch."""
    return np.concatenate([radii[links.i] + radii[links.j], radii[links.wall_ball]])


def bond_forces(bonds, links, state, radii, x, v, w, dt, advance):
    """Forces and moments of the intact bonds at positions x, with the velocities v and
    spins w ((3, n); w None when the bonds exert no moments) the bonds see. With
    `advance`, the step's shear and rotation increments are added and overloaded bonds
    break; without, the state is only used (a start or a reset)."""
    n = x.shape[1]
    u, distance = _geometry(links, x)
    stretch = distance - links.rest
    second = np.concatenate([links.j, links.wall_ball])
    relative = v.take(second, 1)
    relative[:, : links.n_pairs] -= v.take(links.i, 1)
    shear, bending, twist = state.shear.copy(), state.bending.copy(), state.twist.copy()
    turning = w is not None
    if turning:
        overlap = _radius_sum(links, radii) - distance
        lever_a, lever_b = levers(radii, links, overlap)
        if advance:
            shear += point_velocity(v, w, links, u, lever_a, lever_b) * dt
            spin = w.take(second, 1)
            spin[:, : links.n_pairs] -= w.take(links.i, 1)
            turn = spin * dt
            twist += row_dot(turn, u)
            bending += turn
        shear -= row_dot(shear, u) * u
        bending -= row_dot(bending, u) * u
    tension = bonds.normal_stiffness * stretch
    shear_force = bonds.shear_stiffness * np.sqrt(row_dot(shear, shear))
    intact = state.intact.copy()
    breaking = np.zeros_like(intact)
    if advance:
        breaking = intact & ((tension > bonds.tensile_strength) | (shear_force > bonds.shear_strength))
        intact &= ~breaking
    stored = 0.5 * (bonds.normal_stiffness * stretch * stretch + bonds.shear_stiffness * row_dot(shear, shear)
                    + bonds.bending_stiffness * row_dot(bending, bending) + bonds.twisting_stiffness * twist * twist)
    mp = links.n_pairs

    def action(selected, dashpot=None):
        """(forces, moments or None) on the balls of the elastic springs of the selected
        bonds, plus `dashpot` forces ((3, k) on the second bodies)."""
        on_b = -(tension * selected) * u
        if dashpot is not None:
            on_b = on_b + dashpot
        if not turning:
            return sum_per_body(links, -on_b[:, :mp], on_b, n), None
        tangential = -bonds.shear_stiffness * selected * shear
        moment_b = -(bonds.bending_stiffness * bending + bonds.twisting_stiffness * twist * u) * selected
        # the normal part adds no moment: it acts along u, through the centres
        return sum_with_moments(links, on_b + tangential, u, lever_a, lever_b, n, couple=moment_b)

    damping = dashpot = None
    if bonds.normal_damping > 0.0:
        dashpot = -(bonds.normal_damping * row_dot(relative, u) * intact) * u
        damping = sum_per_body(links, -dashpot[:, :mp], dashpot, n)
    forces, moments = action(intact, dashpot)
    lost = action(breaking) if breaking.any() else (None, None)
    new_state = BondState(shear * intact, bending * intact, twist * intact, intact)
    return BondForces(
        state=new_state, forces=forces, moments=moments, damping_forces=damping,
        energy=float(np.dot(stored, intact)), released=float(np.dot(stored, breaking)),
        breaking=breaking, tension=tension, shear_force=shear_force,
        breaking_forces=lost[0], breaking_moments=lost[1],
    )
