"""A case with more than one stable equilibrium (reference_cases/multiple/two_pockets.toml):
a ball hops from one hollow of two rows of three balls into the other. The solver started from
the case's positions finds the first pocket; every code settles in the second, the first's
mirror image. `scarab compare` judges the codes against the exact equilibrium they settled
into, and says so; a run that did not settle is still judged against the solver's."""

import dataclasses
import json

import numpy as np
import pytest
from markupsafe import escape

from scarab.api import compare
from scarab.case import load_case
from scarab.equilibrium import reached_equilibrium, solve_equilibrium
from scarab.solver import run

from conftest import CASES, SHIFT, TURN, rotated

CASE = CASES / "multiple" / "two_pockets.toml"
CODES = ("scarab", "yade", "liggghts", "lammps")


@pytest.fixture(scope="module")
def case():
    return load_case(CASE)


def _mirrored(case, result):
    """Positions of `result` mirrored in the plane x = 30 mm, balls 1, 2 and 5, 6 exchanged (m)."""
    positions = result.positions.copy()
    positions[:, 0] = 0.06 - positions[:, 0]
    order = np.searchsorted(case.ids, [5, 6, 3, 4, 1, 2, 7])
    return positions[order]


def test_every_code_is_judged_against_the_equilibrium_it_settled_into(case, tmp_path):
    comparison, code = compare(case, CODES, tmp_path, progress=lambda message: None)
    failed = [(c.code, c.name, c.measured, c.tolerance) for c in comparison.checks if c.status == "fail"]
    assert code == 0 and not failed
    assert [run.status for run in comparison.runs] == ["ran"] * len(CODES)
    assert "more than one" in comparison.reference_note and "0.02 m away at ball 7" in comparison.reference_note
    assert json.loads((tmp_path / "report.json").read_text())["reference_note"] == comparison.reference_note
    assert str(escape(comparison.reference_note)) in (tmp_path / "report.html").read_text()
    # both equilibria are written, and the one the codes reached is the other's mirror image
    start = comparison.extras["equilibrium"]
    assert (tmp_path / "equilibrium" / "positions.csv").exists() and (tmp_path / "equilibrium_reached" / "run.json").exists()
    from_start = solve_equilibrium(case)
    assert np.abs(start.positions - _mirrored(case, from_start)).max() < 1e-12
    assert np.abs(start.positions - from_start.positions).max() > 0.019  # the hopping ball, two radii along


def test_a_run_that_did_not_settle_is_judged_against_the_solver_from_the_start(case):
    """Stopped in mid-flight, the native run is at no equilibrium: the reference stays the
    solver's from the case's start, with no note, and the run fails against it."""
    exact = solve_equilibrium(case)
    flying = run(dataclasses.replace(case, end_time=0.05, equilibrium=None))
    reference, note = reached_equilibrium(case, exact, flying)
    assert reference is exact and note is None
    settled = run(case)
    reference, note = reached_equilibrium(case, exact, settled)
    assert reference is not exact and "more than one" in note
    assert np.abs(reference.positions - settled.positions).max() <= case.tolerances.position


def test_the_turned_and_moved_case_settles_into_the_turned_equilibrium(case, tmp_path):
    """The same claim off the axes: the case turned about all three axes and shifted (gravity,
    walls, velocities with it) is judged against the turned image of the equilibrium the
    native run settled into, to 1e-12 m, with the same note."""
    plain, _ = compare(case, ("scarab",), tmp_path / "plain", progress=lambda message: None)
    turned, code = compare(rotated(case), ("scarab",), tmp_path / "turned", progress=lambda message: None)
    assert code == 0 and "more than one" in turned.reference_note
    expected = plain.extras["equilibrium"].positions @ TURN.T + SHIFT
    assert np.abs(turned.extras["equilibrium"].positions - expected).max() < 1e-12
