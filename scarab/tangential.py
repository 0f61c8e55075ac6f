"""Incremental shear springs with Coulomb friction, and the moments they make
(paper eq. 5-11; a wall is a body of infinite mass that neither moves nor turns).

For contact k between a first body a (ball i, or a wall) and a second body b, with unit
normal u from a to b and overlap d, the material contact points sit at lever arms
l = R - d/2 from the centres (the paper's contact point r_K = r_i + e R_i + d_ji/2) and move
with v_K(b) = v_b + w_b x (-u l_b), v_K(a) = v_a + w_a x (u l_a). Their relative
displacement accumulates while the contact lasts,

    xi += (v_K(b) - v_K(a)) dt,   then   xi -= (xi . u) u   (eq. 10: onto the tangent plane),

so the stored displacement turns with the contact; it is dropped when the contact opens.
The shear force on b is -k_t xi (+k_t xi on a, eq. 11). A sticking link breaks when
|k_t xi| > mu_s fn (static coefficient; the paper: molecular bonding and static friction
differ only in this limit) and then slips at the sliding coefficient: xi is scaled back so
that |k_t xi| = mu fn, and the friction force (mean over the step) times that slip
|xi_trial - xi| is the energy friction dissipates in the step. The
moments are M = (r_K - r_centre) x F: -l_b u x F_b on b and -l_a u x F_b on a.

Mindlin's springs (Hertz contacts with friction, scarab.hertz) have k_t = S sqrt(d) at the
current overlap (S = 8 G* sqrt(R*)), used exactly as a constant k_t; the friction force at
the step's start, which the slip loss takes, is k_t(d_old) |xi_old|. Where k_t changes at a
fixed stretch the spring's energy changes by 1/2 |xi|^2 dk_t, which no force's work
accounts for; the ledger books it as `shear_stiffening`, per step

    1/2 (k_t(d_new) - k_t(d_old)) xi_old . xi_new

(xi_new after the slip): with the balls' work on the spring taken by the trapezoidal rule,
(k_old xi_old + k_new xi_new)/2 . (xi_trial - xi_old), this closes the step's balance exactly
for a link in a fixed tangent plane that sticks or slides along a fixed direction (the
trapezoid of 1/2 |xi|^2 dk_t differs from it by 1/4 dk_t |dxi|^2 a step), so the ledger's
error stays the leapfrog's, second order in dt (tests/test_mindlin.py).

An optional tangential dashpot adds -c_t v_t on b (v_t the tangential part of the
contact points' relative velocity) while the link sticks; a slipping link carries exactly
mu fn (as LIGGGHTS' `tangential history` and YADE's ViscEl law do).
"""

from dataclasses import dataclass

import numpy as np

from .forces import row_dot, sum_per_body


@dataclass(frozen=True)
class ShearState:
    """Shear springs of all candidate contacts at one step."""

    history: np.ndarray      # xi, the stored tangential displacement, (3, m), m
    sliding: np.ndarray      # which links slip (they stick again below the sliding limit), (m,)
    per_contact: np.ndarray  # shear force on each contact's second body, (3, m), N
    forces: np.ndarray       # shear forces summed on balls, (3, n), N
    moments: np.ndarray      # their moments on balls, (3, n), N m
    damping_forces: np.ndarray   # the tangential dashpots' part of forces, (3, n), N; None without
    damping_moments: np.ndarray  # and of moments, (3, n), N m; None without
    energy: float            # 1/2 sum k_t |xi|^2, J
    slip_loss: float         # energy removed by slip in this update, J
    stiffening: float = 0.0  # energy the Mindlin springs' stiffening put in in this update, J


def carry(old_contacts, new_contacts, *old_values):
    """Per-contact values (arrays whose last axis runs over the contacts of old_contacts)
    moved to new_contacts: those of the contacts present in both lists, zeros (or False)
    for new ones. Both lists' keys are ascending (neighbours.build), so one binary search
    finds each new contact in the old list."""
    old_keys, new_keys = old_contacts.keys, new_contacts.keys
    at = np.minimum(np.searchsorted(old_keys, new_keys), max(len(old_keys) - 1, 0))
    kept = np.flatnonzero(old_keys[at] == new_keys) if len(old_keys) else np.zeros(0, dtype=np.int64)
    moved = []
    for values in old_values:
        fresh = np.zeros(values.shape[:-1] + (len(new_keys),), dtype=values.dtype)
        fresh[..., kept] = values[..., at[kept]]
        moved.append(fresh)
    return moved


def cross(a, b):
    """Cross products of matching columns of two (3, m) arrays."""
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def levers(radii, links, overlap):
    """Lever arms l = R - overlap/2 (m) of the first bodies (ball pairs only, (m_pairs,))
    and of the second bodies ((m,)) of links (contacts or bonds: i, j, wall_ball, n_pairs)."""
    mp = links.n_pairs
    second = np.concatenate([links.j, links.wall_ball])
    return radii[links.i] - 0.5 * overlap[:mp], radii[second] - 0.5 * overlap


def point_velocity(velocities, spins, links, u, lever_a, lever_b, wall_velocity=None):
    """Velocity (m/s, (3, m)) of the second body's material contact point relative to the
    first body's, v_b + w_b x (-u l_b) - v_a - w_a x (u l_a) (a wall moves without turning,
    at `wall_velocity` ((3, m_walls)) of each ball-wall link; None: walls stand still)."""
    mp = links.n_pairs
    second = np.concatenate([links.j, links.wall_ball])
    relative = velocities.take(second, 1) + cross(spins.take(second, 1), -u * lever_b)
    relative[:, :mp] -= velocities.take(links.i, 1) + cross(spins.take(links.i, 1), u[:, :mp] * lever_a)
    if wall_velocity is not None:
        relative[:, mp:] -= wall_velocity
    return relative


def sum_with_moments(links, force, u, lever_a, lever_b, n, couple=None):
    """(forces, moments) on balls ((3, n) each) of forces `force` ((3, m), N, on each link's
    second body, minus that on the first) acting at the contact points, and of pure
    moments `couple` ((3, m), N m, on the second body, minus on the first; None: none)."""
    mp = links.n_pairs
    turning = cross(u, force)
    on_a, on_b = -lever_a * turning[:, :mp], -lever_b * turning
    if couple is not None:
        on_a, on_b = on_a - couple[:, :mp], on_b + couple
    summed = sum_per_body(links, np.concatenate([-force[:, :mp], on_a]), np.concatenate([force, on_b]), n)
    return summed[:3], summed[3:]


def shear_stiffness(contacts, overlap):
    """k_t (N/m) of every contact at the overlaps `overlap` (m): the linear laws' constant,
    Mindlin's S sqrt(max(overlap, 0)) (0 on open contacts)."""
    if not contacts.mindlin:
        return contacts.shear_stiffness
    return contacts.shear_stiffness + contacts.mindlin_factors * np.sqrt(np.maximum(overlap, 0.0))


def shear_springs(velocities, spins, radii, contacts, normal, history, sliding, dt, advance, overlap_before=None):
    """Shear forces and moments from the stored displacements `history`.

    velocities, spins: v and w the contacts see ((3, n), half-step n-1/2 in the leapfrog).
    With `advance`, the displacement of the step (velocities x dt) is added first; without,
    the stored one is only turned, capped and used (a start or a reset: no time passes).
    A sticking link (not `sliding`) holds up to the static coefficient, a sliding one slips
    at the sliding coefficient and sticks again once its force falls below that limit.
    overlap_before: each contact's overlap (m) at the step's start, which Mindlin's k_t of
    the slip loss and the stiffening take (None: the scene has no Mindlin springs). A start
    books no stiffening: a relaxation reset books the change of every stored energy whole.
    """
    n = velocities.shape[1]
    u, overlap = normal.direction, normal.overlap
    lever_a, lever_b = levers(radii, contacts, overlap)
    damped = bool(np.any(contacts.tangential_damping > 0.0))
    xi = history.copy()
    mindlin = overlap_before is not None
    stiffness = shear_stiffness(contacts, overlap) if mindlin else contacts.shear_stiffness
    stiffness_before = shear_stiffness(contacts, overlap_before) if mindlin else stiffness
    before = stiffness_before * np.sqrt(row_dot(history, history))  # |F_t| at the step's start
    if advance or damped:
        relative = point_velocity(velocities, spins, contacts, u, lever_a, lever_b, contacts.wall_velocity)
    if advance:
        xi += relative * dt
    touching = overlap > 0.0
    xi -= row_dot(xi, u) * u
    xi *= touching
    force = -stiffness * xi
    size = np.sqrt(row_dot(force, force))
    fn = np.maximum(normal.fn, 0.0)
    limit = contacts.friction * fn  # the sliding limit
    slipping = size > np.where(sliding, limit, contacts.static_friction * fn)
    scale = np.where(slipping, limit / np.where(size > 0.0, size, 1.0), 1.0)
    slip = np.sqrt(row_dot(xi, xi)) * (1.0 - scale)  # |xi_trial - xi|, the slip of the step, m
    xi *= scale
    force *= scale
    damping_forces = damping_moments = None
    if damped:  # the dashpot of a sticking link
        tangential = relative - row_dot(relative, u) * u
        dashpot = -contacts.tangential_damping * (touching & ~slipping) * tangential
        damping_forces, damping_moments = sum_with_moments(contacts, dashpot, u, lever_a, lever_b, n)
        force = force + dashpot
    forces, moments = sum_with_moments(contacts, force, u, lever_a, lever_b, n)
    stiffening = 0.0
    if mindlin and advance:
        stiffening = 0.5 * float(np.dot(stiffness - stiffness_before, row_dot(history, xi)))
    return ShearState(
        history=xi,
        sliding=slipping,
        per_contact=force,
        forces=forces,
        moments=moments,
        damping_forces=damping_forces,
        damping_moments=damping_moments,
        energy=0.5 * float(np.dot(stiffness, row_dot(xi, xi))),
        slip_loss=float(np.dot(0.5 * (before + limit), slip)),
        stiffening=stiffening,
    )
