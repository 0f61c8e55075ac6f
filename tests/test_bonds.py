"""Glued bonds: they carry tension up to their strength, then break for good."""

import dataclasses

import numpy as np
import pytest

from scarab.adapters import get_adapter
from scarab.case import load_case
from scarab.checks import check_references
from scarab.errors import CaseError, NotSupportedError
from scarab.solver import run

from conftest import case_path

STRENGTH, RAMP, FULL_LOAD = 10.0, 0.1, 20.0  # N, s, N (from the case file)


@pytest.fixture(scope="module")
def pulled():
    case = load_case(case_path("bonded_pair"))
    return case, run(case)


def test_a_pulled_bond_breaks_at_its_tensile_strength(pulled):
    case, result = pulled
    info = result.info
    assert info["bonds"] == 1 and info["bonds_broken"] == 1 and "bonds" in info["active_effects"]
    t_break, a, b, tension, shear = info["bond_breaks"][0]
    assert (a, b) == (1, 2)
    assert STRENGTH <= tension <= STRENGTH * (1 + 1e-3)  # the tension it broke at
    # quasi-static loading: the load then equals the tension (up to the pair's small ringing)
    assert FULL_LOAD * t_break / RAMP == pytest.approx(STRENGTH, rel=3e-3)


def test_after_breaking_the_balls_separate(pulled):
    case, result = pulled
    gap = result.positions[1, 0] - result.positions[0, 0] - 0.02
    assert gap > 1e-4 and result.velocities[1, 0] > 0.0 > result.velocities[0, 0]
    assert not any(result.contacts.keys())


def test_bond_energy_is_booked_and_the_ledger_closes(pulled):
    case, result = pulled
    e = result.energy
    tension = result.info["bond_breaks"][0][3]
    released = 0.5 * tension ** 2 / case.bonds.normal_stiffness  # 1/2 k stretch^2 at the break
    # plus half the bond's work over the last step, which the leapfrog kick then misses
    assert e["released_by_bonds"][-1] == pytest.approx(released, rel=1e-3)
    assert e["elastic_bonds"][-1] == 0.0
    assert np.abs(e["balance_error"]).max() < 1e-6 * e["work_loads"][-1]


def test_glue_rules(tmp_path):
    text = case_path("bonded_pair").read_text()
    listed = tmp_path / "listed.toml"
    listed.write_text(text.replace('glue = "touching"', "pairs = [[1, 2]]"))
    assert load_case(listed).bonds.pairs.tolist() == [[0, 1]]
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('glue = "touching"', "pairs = [[1, 9]]"))
    with pytest.raises(CaseError, match=r"bonds.pairs.*\[9\] do not exist"):
        load_case(bad)
    bad.write_text(text.replace('glue = "touching"', 'pairs = [[1, "roof"]]'))
    with pytest.raises(CaseError, match=r"wall 'roof' does not exist"):
        load_case(bad)
    bad.write_text(text + "[[bonds.strength]]\npair = [2, 1]\ntensile_strength = 5.0\n")
    assert load_case(bad).bonds.tensile_strength.tolist() == [5.0]  # either order names the bond
    bad.write_text(text.replace("[[bonds.strength]]", "") + "[[bonds.strength]]\npair = [1, 1]\ntensile_strength = 5.0\n")
    with pytest.raises(CaseError, match=r"bonds.strength\[0\].*\[1, 1\] is not bonded; bonded: \[\[1, 2\]\]"):
        load_case(bad)


def _reference_deviations(case, result):
    checks = check_references(case, result)
    assert checks, "the case file carries no references"
    return [(c.name, c.measured, c.expected) for c in checks if not c.passed]


def test_a_hanging_column_breaks_at_its_weak_bond():
    """Three ball-ball bonds and a ceiling bond: the weak 2-3 bond goes first, at its
    strength (the case file's reference), and no other bond breaks by then."""
    case = load_case(case_path("bonded_column"))
    result = run(case)
    assert result.info["bonds"] == 4 and len(case.bonds.walls) == 1
    assert not _reference_deviations(case, result)
    (t, a, b, tension, shear), = result.info["bond_breaks"]
    assert (a, b) == (2, 3) and tension == pytest.approx(6.0, rel=1e-3) and shear == 0.0
    e = result.energy
    assert e["released_by_bonds"][-1] == pytest.approx(0.5 * tension ** 2 / case.bonds.normal_stiffness, rel=1e-3)
    assert np.abs(e["balance_error"]).max() < 1e-5 * e["work_loads"][-1]


def test_a_ball_glued_to_a_floor_breaks_in_shear():
    case = load_case(case_path("bonded_shear"))
    result = run(case)
    assert not _reference_deviations(case, result)
    (t, a, b, tension, shear), = result.info["bond_breaks"]
    assert (a, b) == (1, "floor") and shear == pytest.approx(4.0, rel=1e-3) and tension < 0.0  # pressed down
    assert {"bonds", "rotation"} <= set(result.info["active_effects"])
    assert result.velocities[0, 0] > 0.0  # then the push drives it off across the frictionless floor
    e = result.energy
    assert np.abs(e["balance_error"]).max() < 1e-5 * e["work_loads"][-1]


def test_twisting_and_bending_springs_exchange_spin_and_conserve_energy():
    """The spins swap after an odd number of half periods (the case's references); the
    ledger (rotational kinetic plus bond energy) closes to second order in dt."""
    case = load_case(case_path("bonded_spin"))
    result = run(case)
    assert not _reference_deviations(case, result)
    assert result.energy["elastic_bonds"].max() > 0.4 * result.energy["kinetic_rotational"][0]
    errors = [np.abs(run(dataclasses.replace(case, dt=dt)).energy["balance_error"]).max() for dt in (4e-5, 2e-5)]
    assert 3.5 < errors[0] / errors[1] < 4.5, errors


@pytest.mark.parametrize("code", ["yade", "liggghts"])
def test_peers_refuse_bonds(code):
    with pytest.raises(NotSupportedError, match="bonds"):
        get_adapter(code).check_supported(load_case(case_path("bonded_pair")))


def test_no_exact_equilibrium_is_claimed_for_bonded_or_frictional_cases():
    from scarab.equilibrium import solve_equilibrium
    from scarab.errors import ScarabError

    for name in ("bonded_pair", "paper_50_balls_friction"):
        with pytest.raises(ScarabError, match="frictionless, bond-free cases only"):
            solve_equilibrium(load_case(case_path(name)))
