"""Balls numbered along a space-filling curve for the run (scarab.ordering): the curve's
order, and runs in any numbering giving the case's results in the case's order."""

import numpy as np
import pytest

import scarab.solver as solver
from scarab.case import load_case
from scarab.ordering import morton_order, numbering_for

from conftest import assert_runs_agree, block_case, case_path


def test_morton_order_of_a_cube_of_cells_interleaves_x_y_z():
    """Eight cells of a 2 x 2 x 2 cube: the Z-order curve visits x fastest, then y, then z."""
    x, y, z = np.meshgrid([0.5, 1.5], [0.5, 1.5], [0.5, 1.5], indexing="ij")
    points = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)  # z fastest in this listing
    order = morton_order(points, 1.0)
    assert [tuple(p) for p in points[order]] == [
        (a + 0.5, b + 0.5, c + 0.5) for c in (0, 1) for b in (0, 1) for a in (0, 1)]


def test_small_cases_keep_their_numbering_and_big_ones_get_neighbours_close():
    assert numbering_for(load_case(case_path("paper_50_balls"))) is None
    rng = np.random.default_rng(3)
    points = rng.permutation(np.stack(np.meshgrid(*[np.arange(20.0)] * 3, indexing="ij"), -1).reshape(-1, 3))
    order = morton_order(points, 1.0)
    assert np.array_equal(np.sort(order), np.arange(len(points)))
    where = np.empty_like(order)
    where[order] = np.arange(len(order))
    neighbours = np.linalg.norm(points[:, None] - points[None, :400], axis=2) == 1.0  # unit-spaced lattice
    before = np.abs(np.arange(len(points))[:, None] - np.arange(400)[None, :])[neighbours]
    after = np.abs(where[:, None] - where[None, :400])[neighbours]
    assert np.median(after) < 0.01 * np.median(before)


@pytest.mark.parametrize("name", ["paper_50_balls", "paper_50_balls_friction", "bonded_column"])
def test_a_run_in_another_numbering_gives_the_same_results_in_the_case_order(name, monkeypatch):
    """The case run in a shuffled numbering: the same results, in the case's order, to
    round-off (sums over contacts are taken in another order)."""
    case = load_case(case_path(name))
    plain = solver.run(case)
    shuffled = np.random.default_rng(11).permutation(case.n_balls)
    monkeypatch.setattr(solver, "numbering_for", lambda c: shuffled)
    assert_runs_agree(case, plain, solver.run(case), positions=1e-13, rest=1e-9)
    if "bond_breaks" in plain.info:
        assert plain.info["bonds_broken"] > 0


def test_a_big_case_runs_in_morton_order_and_agrees_with_its_own_numbering(tmp_path, monkeypatch):
    """A 17 x 17 x 17 block (4913 balls, from ORDER_MIN up) is run in Morton order; in the
    case's own numbering it gives the same results to round-off."""
    case = block_case(tmp_path, 17, 17)
    assert numbering_for(case) is not None
    ordered = solver.run(case)
    monkeypatch.setattr(solver, "numbering_for", lambda c: None)
    plain = solver.run(case)
    assert np.abs(plain.positions - case.positions).max() > 1e-7  # it moved
    assert_runs_agree(case, plain, ordered, positions=1e-13, rest=1e-8)
