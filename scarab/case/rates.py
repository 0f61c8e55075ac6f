"""The rates of a case's contacts the time-step estimate works with: per contact kind, the
stiffness (N/m) and damping (N s/m) coefficients, and w^2 (1/s^2) and the damping rate
(1/s) of a single contact with the lightest ball. Here, in the case model, because a case
is refused on reading where they cannot be held (`scarab.case.checks.check_rates`)."""

import math

import numpy as np

from .. import hertz

MAX_RATE = 1e150  # the largest w^2 (1/s^2) and damping rate (1/s) of a contact: the eigensolvers
#                   square sums of them, which must stay finite


def expected_speed(case):
    """A speed (m/s) no ball is expected to exceed relative to what it meets: the fastest at
    the start plus the fastest moving wall (they may close in at the sum), plus what the
    strongest acceleration (gravity's and the loads' per mass) gives it over the longest way
    it can go before it meets something: the balls' spread, or a ball's distance from a
    wall's plane."""
    walls = [float(np.max(np.linalg.norm(w.motion.velocities, axis=1))) for w in case.moving_walls]
    start = float(np.sqrt(np.max(np.sum(case.velocities**2, axis=1)))) + max(walls, default=0.0)
    loads = [float(np.max(np.linalg.norm(c.vector, axis=1) / case.masses[case.index_of(c.balls)]))
             for c in case.load_classes]
    acceleration = float(np.linalg.norm(case.gravity.vector)) + max(loads, default=0.0)
    way = float(np.linalg.norm(np.ptp(case.positions, axis=0))) + 2.0 * float(case.radii.max())
    for wall in case.walls:
        way = max(way, float(np.max((case.positions - wall.point) @ wall.normal)))
    return start + math.sqrt(2.0 * acceleration * way)


def hertz_coefficients(case, law, wall):
    """(normal stiffness (N/m), normal damping (N s/m), shear stiffness (N/m)) of a Hertz
    contact kind (`wall`: the ball-wall kind) at its reference overlap, for the time-step
    estimate: the tangent stiffness 2 E* sqrt(R* d), the dashpot D d^(1/4) and, with friction,
    Mindlin's k_t = 8 G* sqrt(R* d) (scarab.hertz; 0 without) with the kind's
    largest R* and m*, d the largest of the case's allowed initial overlap, the overlap of an
    impact at expected_speed (twice that between two balls) and the static overlap of one
    contact carrying all the external force, each with the smallest R* and the largest m*."""
    radii, masses = case.radii, case.masses
    share = 1.0 if wall else 0.5  # R* and m* of two equal balls; a wall's are the ball's own
    radius, mass, smallest = share * float(radii.max()), share * float(masses.max()), share * float(radii.min())
    force = sum(float(np.sum(np.linalg.norm(c.vector, axis=1))) for c in case.load_classes)
    force += float(np.linalg.norm(case.gravity.vector)) * float(masses.sum())
    factor = hertz.factors(law, smallest, mass)[0]
    speed = expected_speed(case) * (1.0 if wall else 2.0)  # two balls may each close in at that speed
    overlap = max(case.max_initial_overlap, float(hertz.impact_overlap(law, smallest, mass, speed)),
                  float((force / factor) ** (2.0 / 3.0)))
    damping = hertz.factors(law, radius, mass)[1]
    root = math.sqrt(radius * overlap)
    shear = 8.0 * hertz.shear_modulus(law) * root if law.mindlin else 0.0
    return 2.0 * hertz.effective_modulus(law) * root, float(damping) * overlap**0.25, shear


def contact_coefficients(case):
    """Per contact kind (ball pair, ball-wall): (normal, tangential) stiffness (N/m) and
    damping (N s/m) coefficients, the tangential ones with the turning factor
    1 + m R^2 / I that folds the rotation they cause into the translation; a Hertz kind's
    at its reference overlap (hertz_coefficients: Mindlin's k_t where it has friction)."""
    coupling = 1.0 + float(np.max(case.masses * case.radii * case.radii / case.inertias))
    kinds = []
    for wall, law in enumerate((case.ball_ball, case.ball_wall)):
        kn, cn, kt = (hertz_coefficients(case, law, wall) if law.hertz
                      else (law.normal_stiffness, law.normal_damping, law.shear_stiffness))
        k = [kn, coupling * kt]
        c = [cn, coupling * law.tangential_damping]
        bonds = case.bonds
        if bonds is not None:  # a bond acts beside the contact of its pair
            rotational = float(np.max(case.masses / case.inertias)) * (bonds.bending_stiffness + bonds.twisting_stiffness)
            k = [k[0] + bonds.normal_stiffness + rotational, k[1] + coupling * bonds.shear_stiffness + rotational]
            c = [c[0] + bonds.normal_damping, c[1]]
        kinds.append((k, c))
    return kinds


def single_contact_rates(case):
    """Contact kind ("ball_ball", "ball_wall", where the case can have one) -> (w^2 (1/s^2),
    g (1/s)) of a single contact between a ball and the lightest ball or a wall:
    w^2 = k (1/m_i + 1/m_j), g = c (1/m_i + 1/m_j) / 2, k and c the normal plus the
    tangential coefficients (with bonds and turning)."""
    m = case.masses
    (pair_k, pair_c), (wall_k, wall_c) = contact_coefficients(case)
    kinds = {}
    if case.n_balls > 1:
        kinds["ball_ball"] = (pair_k, pair_c, float(np.max(1.0 / m + 1.0 / m.min())))
    if case.walls:
        kinds["ball_wall"] = (wall_k, wall_c, float(1.0 / m.min()))
    return {kind: ((k[0] + k[1]) * inverse_mass, 0.5 * (c[0] + c[1]) * inverse_mass)
            for kind, (k, c, inverse_mass) in kinds.items()}
