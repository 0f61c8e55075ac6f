"""Chung & Ooi's (2011) benchmarks of DEM codes at the particle-impact level (Granular Matter
13, 643-656), tests 1, 2 and 3 (its restitution sweep), from the paper's own materials written out here (not read from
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


@pytest.mark.parametrize("restitution", [0.2, 0.4, 0.6, 0.8, 1.0])
def test_thorntons_dashpot_restitutes_the_restitution_it_is_given(restitution, tmp_path):
    """Test 3's sweep (alumina on a rigid plane at 3.9 m/s) with damping_fit = "thornton":
    the bounce restitutes e to 2e-3 (measured 1.2e-3 at e = 0.2, 5.6e-5 at 0.5: the fit's own
    error and the step's), where LIGGGHTS' dashpot (the default fit) restitutes more than e
    (0.808 at 0.8, 0.55 at 0.5)."""
    path = tmp_path / "sweep.toml"
    text = case_path("chung_ooi_3_alumina").read_text()
    path.write_text(text.replace("restitution = 0.5", f"restitution = {restitution!r}")
                    .replace("value = 0.5\n", f"value = {restitution!r}\n"))
    case = load_case(path)
    result = run(case)
    assert restitution_of(case, result) == pytest.approx(restitution, rel=2e-3)
    if restitution < 1.0:
        path.write_text(path.read_text().replace('damping_fit = "thornton"\n', ""))
        default = load_case(path)
        assert restitution_of(default, run(default)) > restitution * 1.005


def test_only_yade_among_the_peers_takes_thorntons_dashpot():
    """The damping fit is refused where a peer's Hertz dashpot is LIGGGHTS' only, saying so."""
    from scarab.adapters.registry import get_adapter
    from scarab.errors import NotSupportedError

    case = load_case(case_path("chung_ooi_3_alumina"))
    get_adapter("yade").check_supported(case)
    for code in ("liggghts", "lammps"):
        with pytest.raises(NotSupportedError, match="ball-ball damping_fit 'thornton' \\(its Hertz dashpot is "
                                                    "scarab.hertz's 'liggghts'\\)"):
            get_adapter(code).check_supported(case)


def restitution_of(case, result):
    return restitution(case, result, (1, "plane"))
