"""Hertz's normal contact law, with the dashpot of LIGGGHTS' `model hertz`.

A contact kind's [contact.*] table with model = "hertz" gives the material of both bodies:
Young's modulus E (Pa) and Poisson's ratio nu, so that (LIGGGHTS' combination, 1/E* =
(1 - nu_1^2)/E_1 + (1 - nu_2^2)/E_2, with one material)

    E* = E / (2 (1 - nu^2)),   R* = R_i R_j / (R_i + R_j),   m* = m_i m_j / (m_i + m_j)

(a wall: R* = R_i, m* = m_i, the wall rigid in motion but of the table's material). With
the overlap delta > 0 and the approach speed v (positive while the bodies close in):

    f_el = 4/3 E* sqrt(R*) delta^(3/2)                              (Hertz 1882)
    fn = f_el + c(delta) v,   c(delta) = 2 sqrt(5/6) beta sqrt(S_n m*),   S_n = 2 E* sqrt(R* delta)
    beta = -ln e / sqrt(ln^2 e + pi^2)                              (e: restitution)

as LIGGGHTS-PUBLIC 3.8's src/normal_model_hertz.h (gamman = -2 sqrtFiveOverSix betaeff
sqrt(Sn meff), betaeff = ln e / sqrt(ln^2 e + pi^2)); fn is clamped at 0 unless the case
lets dashpots pull. So f_el = K delta^(3/2) and c = D delta^(1/4) with, per contact,

    K = 4/3 E* sqrt(R*)  (N/m^1.5),   D = 2 sqrt(5/6) beta sqrt(2 E* m*) R*^(1/4)  (N s/m^1.25).

The spring's energy is 8/15 E* sqrt(R*) delta^(5/2) = 2/5 f_el delta, and its tangent
stiffness d f_el / d delta = 3/2 K sqrt(delta) = S_n (N/m). This dashpot's restitution is
not e itself (its damping grows with the overlap, the formula for beta is the linear
spring's): tests/test_hertz.py holds a bounce to the restitution of the same equation of
motion integrated by SciPy.

With `friction` mu > 0 a Hertz contact has Mindlin's tangential stiffness, as LIGGGHTS-PUBLIC
3.8's `model hertz tangential history` (src/normal_model_hertz.h: St = 8 Geff sqrt(reff
deltan), kt = St; src/tangential_model_history.h: shear += vtr dt, projected on the tangent
plane, Ft = -kt shear, rescaled to xmu |Fn| where it exceeds it):

    k_t = 8 G* sqrt(R* delta)  (N/m),   1/G* = 2 (2 - nu_1)(1 + nu_1)/E_1 + 2 (2 - nu_2)(1 + nu_2)/E_2

(LIGGGHTS' Geff, so G* = E / (4 (2 - nu)(1 + nu)) for one material), at the current
overlap, on the stored incremental shear displacement exactly as the linear law's constant
k_t (scarab.tangential). Per contact k_t = S d^(1/2) with S = 8 G* sqrt(R*) (N/m^1.5).
LIGGGHTS' `tangential_damping` (a dashpot from the same beta while the link sticks) is off,
as in the frictionless decks. The spring's energy 1/2 k_t |xi|^2 changes where k_t changes
at a fixed xi, which no force's work accounts for (the incremental law is not
conservative): the ledger books that as its own term, shear_stiffening (scarab.tangential).
"""

import math

import numpy as np

SQRT_FIVE_SIXTHS = math.sqrt(5.0 / 6.0)
ELASTIC_SHARE = 0.4  # the spring's energy over f_el delta (2/5; a linear spring's is 1/2)


def effective_modulus(law):
    """E* (Pa) of two bodies of the law's material."""
    return law.young_modulus / (2.0 * (1.0 - law.poisson_ratio**2))


def shear_modulus(law):
    """G* (Pa) of two bodies of the law's material (LIGGGHTS' Geff)."""
    return law.young_modulus / (4.0 * (2.0 - law.poisson_ratio) * (1.0 + law.poisson_ratio))


def shear_factors(law, reduced_radius):
    """S = 8 G* sqrt(R*) (N/m^1.5) of contacts of `law` with the given R* (m), arrays or
    numbers, so that k_t = S sqrt(delta); zeros where the law has no Mindlin springs."""
    if not law.mindlin:
        return np.zeros_like(reduced_radius)
    return 8.0 * shear_modulus(law) * np.sqrt(reduced_radius)


# Thornton, Cummins & Cleary (2013), Powder Technol. 233, 30-46: the fit of ln(gamma / e-terms) in e
# for a Hertz spring-dashpot without attraction, as YADE 2023.02a's Ip2_FrictMat_FrictMat_MindlinPhys
# takes its `en` (and its examples of Chung & Ooi's benchmarks write it out)
THORNTON_FIT = (-6.918798, -16.41105, 146.8049, -796.4559, 2928.711, -7206.864, 11494.29, -11342.18, 6276.757,
                -1489.915)
DAMPING_FITS = {
    "liggghts": "LIGGGHTS' `model hertz`: betan = sqrt(5/6) beta(e), a linear spring's beta (restitutes above e)",
    "thornton": "Thornton et al. (2013), YADE's Ip2 `en`: betan from their fit, so that a bounce restitutes e",
}


def dashpot_ratio(law):
    """betan (-) of a Hertz law's dashpot c = 2 betan sqrt(m* S_n), S_n = 2 E* sqrt(R* delta)
    (YADE's MindlinPhys form; LIGGGHTS' 2 sqrt(5/6) beta sqrt(S_n m*) is betan = sqrt(5/6) beta),
    from its restitution e by its `damping_fit` (DAMPING_FITS); 0 for e = 1."""
    e = law.restitution
    if e == 1.0:
        return 0.0
    if law.damping_fit == "liggghts":
        return SQRT_FIVE_SIXTHS * damping_ratio(e)
    alpha = 0.0
    for h in reversed(THORNTON_FIT):  # alpha = e (h1 + e (h2 + ... + e h10))
        alpha = h + e * alpha
    alpha *= e
    return math.sqrt(1.0 / (1.0 - (1.0 + e) ** 2 * math.exp(alpha)) - 1.0)


def damping_ratio(restitution):
    """beta = -ln e / sqrt(ln^2 e + pi^2) (>= 0; 0 for e = 1)."""
    log = math.log(restitution)
    return -log / math.sqrt(log * log + math.pi**2)


def factors(law, reduced_radius, reduced_mass):
    """(K, D) of contacts of `law` with the given R* (m) and m* (kg), arrays or numbers;
    zeros for a linear law."""
    if not law.hertz:
        zero = np.zeros_like(reduced_radius)
        return zero, zero
    modulus = effective_modulus(law)
    force = 4.0 / 3.0 * modulus * np.sqrt(reduced_radius)
    damping = (2.0 * dashpot_ratio(law) * np.sqrt(2.0 * modulus * reduced_mass)
               * np.sqrt(np.sqrt(reduced_radius)))
    return force, damping


def spring_and_dashpot(force, damping, overlap):
    """(f_el = K d^(3/2) (N), c = D d^(1/4) (N s/m)) at d = max(overlap, 0), given K and D."""
    pressed = np.maximum(overlap, 0.0)
    root = np.sqrt(pressed)
    return force * pressed * root, damping * np.sqrt(root)


def impact_overlap(law, reduced_radius, reduced_mass, speed):
    """Largest overlap (m) of an undamped head-on impact at `speed` (m/s): the kinetic
    energy 1/2 m* v^2 stored as 2/5 K delta^(5/2)."""
    force, _ = factors(law, reduced_radius, reduced_mass)
    return (1.25 * reduced_mass * speed * speed / force) ** 0.4


def tangent_stiffness(force, overlap):
    """d f_el / d overlap = 3/2 K sqrt(d) (N/m) at d = max(overlap, 0), given K."""
    return 1.5 * force * np.sqrt(np.maximum(overlap, 0.0))


def energy_change(force, before, after, change):
    """2/5 K (d1^(5/2) - d0^(5/2)) (J) per contact, d0, d1 = max(overlap, 0) of the overlaps
    `before` and `after` (m), whose difference `change` (m) is given as computed from the
    step itself: where both overlap, d1^(5/2) - d0^(5/2) = (d1 - d0) (s^4 + s^3 t + s^2 t^2
    + s t^3 + t^4) / (s + t) with s, t their roots, which keeps its digits where the two
    differ little (their difference has lost them)."""
    d0, d1 = np.maximum(before, 0.0), np.maximum(after, 0.0)
    t, s = np.sqrt(d0), np.sqrt(d1)
    both = (before > 0.0) & (after > 0.0)
    summed = d1 * d1 + s * t * (d1 + d0) + d1 * d0 + d0 * d0
    factored = np.divide(change * summed, s + t, out=np.zeros_like(change), where=both)
    return ELASTIC_SHARE * force * np.where(both, factored, d1 * d1 * s - d0 * d0 * t)
