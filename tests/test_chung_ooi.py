"""Chung & Ooi's (2011) benchmarks of DEM codes at the particle-impact level (Granular Matter
13, 643-656), tests 1 and 2, from the paper's own materials written out here (not read from
the case files, whose numbers they check): the elastic impact of two glass spheres and of an
aluminium-alloy sphere on a rigid plane, against Hertz's peak overlap and contact duration."""

import math

import pytest
from scipy.special import beta

from scarab.case import load_case
from scarab.measure import contact_duration, max_overlap, restitution
from scarab.solver import run

from conftest import case_path

# name: (E Pa, nu, rho kg/m^3, R m, approach speed m/s, the other body: "sphere" or "rigid plane", pair)
TESTS = {
    "chung_ooi_1_glass": (4.8e10, 0.20, 2800.0, 0.010, 20.0, "sphere", (1, 2)),
    "chung_ooi_2_aluminium": (7.0e10, 0.30, 2699.0, 0.10, 0.2, "rigid plane", (1, "plane")),
}


@pytest.mark.parametrize("name", TESTS)
def test_the_impact_presses_and_lasts_as_hertz_says_for_the_papers_materials(name):
    """m = 4/3 pi R^3 rho; two equal spheres: E* = E / (2 (1 - nu^2)), R* = R / 2, m* = m / 2;
    a sphere on a rigid plane: E* = E / (1 - nu^2), R* = R, m* = m. Peak overlap (15 m* v^2 /
    (16 E* sqrt(R*)))^(2/5) to 1e-6 and duration 4/5 B(2/5, 1/2) delta / v to 2e-5 at 3300
    steps a contact (measured 3e-8 and 5e-8), restitution 1 to 1e-8."""
    modulus, poisson, density, radius, speed, other, pair = TESTS[name]
    case = load_case(case_path(name))
    mass = 4.0 / 3.0 * math.pi * radius**3 * density
    assert case.masses == pytest.approx(mass, rel=1e-15) and case.radii == pytest.approx(radius, rel=1e-15)
    if other == "sphere":
        star, reduced_radius, reduced_mass = modulus / (2.0 * (1.0 - poisson**2)), radius / 2.0, mass / 2.0
    else:
        star, reduced_radius, reduced_mass = modulus / (1.0 - poisson**2), radius, mass
    peak = (15.0 * reduced_mass * speed**2 / (16.0 * star * math.sqrt(reduced_radius))) ** 0.4
    result = run(case)
    assert max_overlap(case, result, pair) == pytest.approx(peak, rel=1e-6)
    assert contact_duration(case, result, pair) == pytest.approx(0.8 * beta(0.4, 0.5) * peak / speed, rel=2e-5)
    assert restitution(case, result, pair) == pytest.approx(1.0, abs=1e-8)
