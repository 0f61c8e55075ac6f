"""Rolling resistance: the constant directional torque (CDT) model of Ai et al. (2011),
as LIGGGHTS' `rolling_friction cdt` defines it.

A touching contact with rolling friction coefficient mu_r resists the relative spin
w_r = w_b - w_a of its second body b on its first a (a wall does not turn) with the torque

    M_b = -mu_r (k_n overlap) l_r (e - (e . u) u),   e = w_r / |w_r|,   M_a = -M_b,

of constant size (the elastic normal force times the rolling lever), turned against the
spin; its component about the normal u (torsion) is removed. The lever l_r is the
effective radius R* = R_i R_j / (R_i + R_j) of a ball pair and R for a ball on a wall
(measured: LIGGGHTS 3.8.0 uses R there, not the contact radius R - overlap/2; traces then
agree to round-off). The torque does work -M . w dt, booked in the ledger as
`dissipated_rolling`.
"""

import numpy as np

from .forces import row_dot, sum_per_body


def rolling_lever(radii, contacts):
    """l_r per contact (m): R_i R_j / (R_i + R_j) for pairs, R on walls."""
    ri, rj = radii[contacts.i], radii[contacts.j]
    return np.concatenate([ri * rj / (ri + rj), radii[contacts.wall_ball]])


def rolling_torques(spins, radii, contacts, normal):
    """Moments (N m, (3, n)) of the rolling resistance of every contact on the balls,
    for spins w ((3, n), rad/s, the half-step values the contacts see)."""
    n, mp = spins.shape[1], contacts.n_pairs
    u, overlap = normal.direction, normal.overlap
    relative = spins.take(np.concatenate([contacts.j, contacts.wall_ball]), 1)
    relative[:, :mp] -= spins.take(contacts.i, 1)
    size = np.sqrt(row_dot(relative, relative))
    size_or_one = np.where(size > 0.0, size, 1.0)
    magnitude = contacts.rolling_friction * contacts.stiffness * np.maximum(overlap, 0.0)
    magnitude *= rolling_lever(radii, contacts) / size_or_one
    torque = -magnitude * relative  # on b, then the torsion part removed
    torque -= row_dot(torque, u) * u
    return sum_per_body(contacts, -torque[:, :mp], torque, n)
