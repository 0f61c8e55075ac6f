"""What is particular to the LAMMPS adapter (the shared physics tests are in test_peer_codes.py)."""

import dataclasses
import math
import shutil

import numpy as np
import pytest

from scarab import hertz
from scarab.adapters import availability, lammps, run_case
from scarab.adapters.context import case_context
from scarab.adapters.lammps import render_deck, template_values
from scarab.case import EquilibriumStop, load_case
from scarab.errors import NotSupportedError

from conftest import case_path

pytestmark = pytest.mark.skipif(shutil.which("lmp") is None, reason="lammps (lmp) is not installed")


def test_pulling_dashpot_drops_limit_damping(paper_case):
    deck, _ = render_deck(load_case(case_path("head_on_c14")))
    assert "limit_damping" not in deck
    deck, _ = render_deck(paper_case)
    assert deck.count("damping velocity limit_damping") == 6  # the pair and five walls


@pytest.mark.parametrize("name, reason", [
    ("rolling_resistance", "rolling_friction"),
    ("incline_static", "static_friction"),
    ("bonded_pair", "bonds are not exported"),
    ("paper_50_balls_hertz", "an equilibrium stop with Hertz ball-ball contacts"),
])
def test_what_lammps_cannot_express_is_refused_before_running(name, reason):
    why = availability("lammps", load_case(case_path(name)))
    assert why is not None and reason in why and why.startswith("not supported by LAMMPS")


def test_a_tangential_dashpot_and_other_inertias_are_refused():
    case = load_case(case_path("sliding_ball"))
    law = dataclasses.replace(case.ball_wall, tangential_damping=10.0)
    with pytest.raises(NotSupportedError, match="tangential_damping.*also acts while a link slips"):
        template_values(dataclasses.replace(case, ball_wall=law))
    with pytest.raises(NotSupportedError, match="moments of inertia"):
        template_values(dataclasses.replace(case, inertias=case.inertias * 1.5))


def test_hertz_with_shear_springs_or_friction_is_refused():
    """Mindlin's tangential law is not native yet: a case with Hertz contacts and shear springs
    or friction anywhere is refused, saying why."""
    case = load_case(case_path("hertz_head_on"))
    template_values(case)
    for law in (load_case(case_path("sliding_ball")).ball_wall,
                dataclasses.replace(load_case(case_path("resting_ball")).ball_wall, friction=0.5)):
        with pytest.raises(NotSupportedError, match="Hertz contacts in a case with shear springs or friction"):
            template_values(dataclasses.replace(case, ball_wall=law))


@pytest.mark.parametrize("restitution", [0.01, 0.06, 0.3, 0.5, 0.9, 0.999])
def test_tsuji_damping_is_the_native_hertz_dashpot(restitution):
    """LAMMPS' tsuji dashpot alpha sqrt(m* kh sqrt(R* delta)), with the coefficient the deck
    gives, is the native c = D delta^(1/4) (scarab.hertz) to round-off, and both moduli the deck
    gives make LAMMPS' kh (pair granular's and fix wall/gran's rule) the native 4/3 E*."""
    case = load_case(case_path("hertz_wall_restitution_e050"))
    law = dataclasses.replace(case.ball_ball, restitution=restitution)
    values = case_context(dataclasses.replace(case, ball_ball=law, ball_wall=law))["ball_ball"]
    alpha = lammps.tsuji_alpha(lammps.tsuji_coefficient(restitution))
    assert alpha == pytest.approx(math.sqrt(5.0) * hertz.damping_ratio(restitution), rel=1e-15)
    radius, mass, overlap = 0.004, 0.003, 2e-6
    kh, damping = hertz.factors(law, radius, mass)
    assert kh == pytest.approx(values["kh"] * math.sqrt(radius), rel=1e-15)
    native = hertz.spring_and_dashpot(kh, damping, overlap)[1]
    assert alpha * math.sqrt(mass * values["kh"] * math.sqrt(radius * overlap)) == pytest.approx(native, rel=1e-14)
    pair, wall = lammps.hertz_moduli(values)
    nu = law.poisson_ratio
    assert 4.0 / 3.0 * (1.0 / ((1.0 - nu * nu) / pair + (1.0 - nu * nu) / pair)) == values["kh"]
    assert wall / (2.0 * (1.0 - nu)) * (4.0 / 3.0) == values["kh"]
    assert wall == pytest.approx(law.young_modulus / (1.0 + nu), rel=1e-15)


def test_an_undamped_hertz_contact_has_no_dashpot_and_a_damped_one_tsuji():
    for name, damping in (("hertz_wall_impact", "damping velocity"), ("hertz_wall_restitution_e050", "damping tsuji")):
        deck, _ = render_deck(load_case(case_path(name)))
        assert deck.count("linear_nohistory 0.0 0.0 " + damping + " limit_damping") == 2, name  # the pair, the floor


@pytest.fixture(scope="module")
def sudden_run(sudden, tmp_path_factory):
    return run_case(sudden, "lammps", tmp_path_factory.mktemp("sudden"))


def test_equilibrium_checks_do_not_change_the_run(sudden, sudden_run, tmp_path):
    """The checks are fix halt's inside one run (a continued `run N pre no` would recompute
    the forces with the whole-step velocity): 40 checks that never pass leave every number
    of the run bit for bit, ledger too."""
    checked = dataclasses.replace(sudden, equilibrium=EquilibriumStop(tolerance=1e-300, check_every=20))
    result = run_case(checked, "lammps", tmp_path)
    assert "fix  halt all halt 20" in (tmp_path / "deck").read_text()
    assert result.info["steps"] == sudden_run.info["steps"] == 800 and not result.info["equilibrium_reached"]
    assert np.array_equal(result.positions, sudden_run.positions)
    assert np.array_equal(result.velocities, sudden_run.velocities)
    assert np.array_equal(result.trace, sudden_run.trace)
    for term, values in sudden_run.energy.items():
        assert np.array_equal(result.energy[term], values, equal_nan=True), term


def test_two_mpi_processes_give_the_same_answer(paper_case, paper_run, tmp_path):
    """--procs 2 runs lmp under mpirun: the same stop step and positions to round-off."""
    if shutil.which("mpirun") is None:
        pytest.skip("mpirun is not installed")
    result = run_case(paper_case, "lammps", tmp_path, ledger=False, procs=2)
    assert "mpirun" in (tmp_path / "command.txt").read_text() and result.info["procs"] == 2
    assert result.info["steps"] == paper_run.info["steps"]
    assert np.abs(result.positions - paper_run.positions).max() < 1e-12
