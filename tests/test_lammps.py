"""What is particular to the LAMMPS adapter (the shared physics tests are in test_peer_codes.py)."""

import dataclasses
import shutil

import numpy as np
import pytest

from scarab.adapters import availability, run_case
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
