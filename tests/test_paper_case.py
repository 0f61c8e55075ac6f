"""The seed paper's 50-ball problem: dynamic run, exact equilibrium, published table."""

import json
import math

import numpy as np

from scarab.checks import check_references
from scarab.cli import main
from scarab.results import read_result

from conftest import case_path


def test_exact_equilibrium_has_negligible_residual(paper_equilibrium):
    assert paper_equilibrium.info["max_residual_force_N"] < 1e-6


def test_dynamic_run_reaches_the_exact_equilibrium(paper_run, paper_equilibrium):
    assert paper_run.info["equilibrium_reached"]
    assert np.abs(paper_run.positions - paper_equilibrium.positions).max() < 1e-10


def test_published_table_and_force(paper_case, paper_run, paper_equilibrium):
    for result in (paper_run, paper_equilibrium):
        checks = check_references(paper_case, result)
        assert len(checks) == 4
        failed = [(c.name, c.measured, c.expected) for c in checks if not c.passed]
        assert not failed
        assert abs(result.contacts.force_of(31, 46) - 1259.01) < 0.01


def test_published_digits(paper_run):
    """Balls 1, 31, 46 round to the paper's printed digits."""
    assert [round(v, 7) for v in paper_run.position_of(1)] == [0.0099966, 0.0099966, 0.0099953]
    assert round(paper_run.position_of(31)[2], 6) == 0.038256
    assert round(paper_run.position_of(46)[2], 6) == 0.052391
    distance = np.linalg.norm(paper_run.position_of(46) - paper_run.position_of(31))
    assert round(distance, 7) == 0.0199945


def test_ball_46_stays_on_the_axis_of_symmetry(paper_run, paper_equilibrium):
    for result in (paper_run, paper_equilibrium):
        assert np.abs(result.position_of(46)[:2] - 0.04).max() < 1e-12


def test_static_force_balance_of_the_whole_packing(paper_case, paper_equilibrium):
    """Walls carry the full load: bottom wall = 9 x 3560 N + total weight."""
    c = paper_equilibrium.contacts
    bottom = c.fn[c.b == "bottom"].sum()
    expected = 9 * 3560.0 + paper_case.masses.sum() * 9.80665
    assert math.isclose(bottom, expected, rel_tol=1e-9)


def test_energy_ledger_closes(paper_run):
    e = paper_run.energy
    input_work = e["work_gravity"][-1] + e["work_loads"][-1]
    assert input_work > 0.7
    assert np.abs(e["balance_error"]).max() < 1e-6 * input_work
    assert e["dissipated_damping"][-1] > 0.0
    assert np.all(np.diff(e["dissipated_damping"]) >= -1e-15)


def test_cli_run_writes_the_run_folder(tmp_path, paper_run):
    out = tmp_path / "run"
    assert main(["run", str(case_path("paper_50_balls")), "--out", str(out)]) == 0
    for name in ("positions.csv", "contacts.csv", "energy.csv", "trace.csv", "run.json"):
        assert (out / name).exists()
    back = read_result(out)
    assert np.array_equal(back.positions, paper_run.positions)  # 17 digits round-trip exactly
    info = json.loads((out / "run.json").read_text())
    assert info["code"] == "scarab" and info["equilibrium_reached"]
    assert set(back.contacts.keys()) == set(paper_run.contacts.keys())


def test_cli_equilibrium_writes_positions_and_contacts(tmp_path):
    out = tmp_path / "eq"
    assert main(["equilibrium", str(case_path("paper_50_balls")), "--out", str(out)]) == 0
    back = read_result(out)
    assert back.velocities is None
    assert abs(back.contacts.force_of(31, 46) - 1259.01) < 0.01
