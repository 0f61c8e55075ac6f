"""Balls numbered along a space-filling curve for the run (scarab.ordering): the curve's
order, and runs in any numbering giving the case's results in the case's order."""

import numpy as np
import pytest

import scarab.solver as solver
from scarab.case import load_case
from scarab.ordering import morton_order, numbering_for

from conftest import case_path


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
    other = solver.run(case)
    assert np.array_equal(other.ids, plain.ids)
    assert other.info["steps"] == plain.info["steps"]
    size = np.abs(case.positions).max() + case.radii.max()
    assert np.abs(other.positions - plain.positions).max() < 1e-13 * size
    kick = case.dt * max(plain.contacts.fn.max(initial=0.0), 1e-300) / case.masses.min()
    assert np.abs(other.velocities - plain.velocities).max() < 1e-9 * max(np.abs(plain.velocities).max(), kick)
    assert other.contacts.keys() == plain.contacts.keys()
    for column in ("fn", "overlap", "normal", "shear", "point"):
        mine, theirs = getattr(other.contacts, column), getattr(plain.contacts, column)
        assert (mine is None) == (theirs is None)
        if mine is not None:
            assert np.allclose(mine, theirs, rtol=1e-9, atol=1e-9 * max(np.abs(theirs).max(), 1e-300)), column
    work = max(np.abs(plain.energy["work_loads"]).max() + np.abs(plain.energy["work_gravity"]).max(), 1e-12)
    for term, values in plain.energy.items():
        assert np.abs(other.energy[term] - values).max() < 1e-9 * work, term
    if len(plain.trace):  # t, id; x, y, z; v; F (at rest the net forces are round-off of the contact forces)
        assert np.array_equal(other.trace[:, :2], plain.trace[:, :2])
        assert np.abs(other.trace[:, 2:5] - plain.trace[:, 2:5]).max() < 1e-13 * size
        assert np.abs(other.trace[:, 5:8] - plain.trace[:, 5:8]).max() < 1e-9 * max(np.abs(plain.trace[:, 5:8]).max(), kick)
        force = max(np.abs(plain.trace[:, 8:]).max(), plain.contacts.fn.max(initial=0.0))
        assert np.abs(other.trace[:, 8:] - plain.trace[:, 8:]).max() < 1e-9 * force
    if "bond_breaks" in plain.info:  # the same bonds (by ball ids), at the same times and loads
        assert len(other.info["bond_breaks"]) == len(plain.info["bond_breaks"])
        for mine, theirs in zip(other.info["bond_breaks"], plain.info["bond_breaks"]):
            assert mine == pytest.approx(theirs, rel=1e-9, abs=1e-12)
        assert plain.info["bonds_broken"] > 0
