"""The rates of a case's contacts the time-step estimate works with: per contact kind, the
stiffness (N/m) and damping (N s/m) coefficients, and w^2 (1/s^2) and the damping rate
(1/s) of a single contact with the lightest ball. Here, in the case model, because a case
is refused on reading where they cannot be held (`scarab.case.checks.check_rates`)."""

import numpy as np

MAX_RATE = 1e150  # the largest w^2 (1/s^2) and damping rate (1/s) of a contact: the eigensolvers
#                   square sums of them, which must stay finite


def contact_coefficients(case):
    """Per contact kind (ball pair, ball-wall): (normal, tangential) stiffness (N/m) and
    damping (N s/m) coefficients, the tangential ones with the turning factor
    1 + m R^2 / I that folds the rotation they cause into the translation."""
    coupling = 1.0 + float(np.max(case.masses * case.radii * case.radii / case.inertias))
    kinds = []
    for law in (case.ball_ball, case.ball_wall):
        k = [law.normal_stiffness, coupling * law.shear_stiffness]
        c = [law.normal_damping, coupling * law.tangential_damping]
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
