"""Glued bonds: they carry tension up to their strength, then break for good."""

import numpy as np
import pytest

from scarab.adapters import get_adapter
from scarab.case import load_case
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
    assert e["released_by_bonds"][-1] == pytest.approx(released, rel=1e-12)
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
