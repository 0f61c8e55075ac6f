"""Shared fixtures: reference cases and runs computed once per test session."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from scarab.case import Ramp, load_case
from scarab.equilibrium import solve_equilibrium
from scarab.solver import run
from scarab.transform import moved

CASES = Path(__file__).resolve().parent.parent / "reference_cases"


TURN = Rotation.from_euler("xyz", [0.3, -0.7, 1.1]).as_matrix()
SHIFT = np.array([0.5, -0.2, 0.1])  # m


def case_path(name):
    return CASES / f"{name}.toml"


def rotated(case):
    """`case` turned about all three axes and shifted: no wall is normal to an axis."""
    return moved(case, TURN, SHIFT, name=f"{case.name}_rotated")


@pytest.fixture(scope="session")
def sudden(paper_case):
    """The rotated paper box, loaded without ramps, for 800 steps in one run."""
    turned = rotated(paper_case)
    return dataclasses.replace(
        turned, end_time=800 * paper_case.dt, relaxation=None, equilibrium=None,
        gravity=Ramp(turned.gravity.vector, 0.0),
        loads=tuple(dataclasses.replace(load, ramp_time=0.0) for load in turned.loads))


@pytest.fixture(scope="session")
def paper_case():
    return load_case(case_path("paper_50_balls"))


@pytest.fixture(scope="session")
def paper_run(paper_case):
    return run(paper_case)


@pytest.fixture(scope="session")
def paper_equilibrium(paper_case):
    return solve_equilibrium(paper_case)


def needs_full(request, cost):
    """Skip unless pytest runs with --full; `cost` says what the test takes (the suite keeps
    under 10 minutes on 2 cores, and these are its longest checks of what others cover too)."""
    if not request.config.getoption("--full"):
        pytest.skip(f"{cost}: run with --full")


def pytest_addoption(parser):
    parser.addoption("--full", action="store_true",
                     help="also run the large hard cases, and the long ones in the peer codes")


def assert_runs_agree(case, ref, other, positions=1e-14, rest=1e-10):
    """Two native runs of `case` that differ only in round-off (another kernel, another
    numbering of the balls): the same steps and contacts, positions within `positions`
    of the case's size, everything else within `rest` of its own scale. At rest the
    velocities and net forces are round-off themselves: they are scaled by one step's
    kick of the largest contact force and by that force."""
    assert ref.info["steps"] == other.info["steps"]
    assert np.array_equal(ref.ids, other.ids)
    size = np.abs(case.positions).max() + case.radii.max()
    force = max(ref.contacts.fn.max(initial=0.0), 1e-300)
    kick = case.dt * force / case.masses.min()
    assert np.abs(ref.positions - other.positions).max() < positions * size
    assert np.abs(ref.velocities - other.velocities).max() < rest * max(np.abs(ref.velocities).max(), kick)
    if ref.spins is not None:
        assert np.abs(ref.spins - other.spins).max() < rest * max(np.abs(ref.spins).max(), 1.0)
    assert ref.contacts.keys() == other.contacts.keys()
    for column in ("fn", "overlap", "normal", "shear", "point"):
        mine, theirs = getattr(other.contacts, column), getattr(ref.contacts, column)
        assert (mine is None) == (theirs is None), column
        if mine is not None and mine.size:
            assert np.abs(mine - theirs).max() <= rest * max(np.abs(theirs).max(), 1e-300) + 1e-9 * (column == "shear"), column
    work = max(abs(ref.energy["work_loads"][-1]) + abs(ref.energy["work_gravity"][-1]), ref.energy["kinetic"][0], 1e-12)
    for term, values in ref.energy.items():
        assert np.abs(values - other.energy[term]).max() < rest * work, term
    if len(ref.trace):  # t, id; x, y, z; v; F
        assert np.array_equal(other.trace[:, :2], ref.trace[:, :2])
        assert np.abs(other.trace[:, 2:5] - ref.trace[:, 2:5]).max() < positions * size
        assert np.abs(other.trace[:, 5:8] - ref.trace[:, 5:8]).max() < rest * max(np.abs(ref.trace[:, 5:8]).max(), kick)
        assert np.abs(other.trace[:, 8:] - ref.trace[:, 8:]).max() < rest * max(np.abs(ref.trace[:, 8:]).max(), force)
    if "bond_breaks" in ref.info:  # the same bonds (by ball ids), at the same times and loads
        assert len(other.info["bond_breaks"]) == len(ref.info["bond_breaks"])
        for mine, theirs in zip(other.info["bond_breaks"], ref.info["bond_breaks"]):
            assert mine == pytest.approx(theirs, rel=rest, abs=1e-12)


BLOCK = """
[case]
name = "block"
[[balls.grid]]
x = [{xs}]
y = [{xs}]
z = [{zs}]
radius = 0.01
mass = 0.02
[[walls]]
name = "floor"
points = [[0.0, 0.0, -0.01], [1.0, 0.0, -0.01], [0.0, 1.0, -0.01]]
[contact.ball_ball]
normal_stiffness = 1e6
normal_damping = 2.0
shear_stiffness = 5e5
friction = 0.5
[gravity]
acceleration = [0.0, 0.0, -9.80665]
[[loads]]
balls = [1]
force = [5.0, 3.0, 0.0]
[control]
dt = 2e-5
end_time = 0.004
"""


def block_case(folder, side, layers):
    """A side x side x layers block of touching frictional balls (radius 1 cm) on a floor,
    under gravity and pushed at a corner, for 200 steps: a case with many contacts."""
    path = folder / "block.toml"
    path.write_text(BLOCK.format(xs=", ".join(repr(0.02 * k) for k in range(side)),
                                 zs=", ".join(repr(0.02 * k) for k in range(layers))))
    return load_case(path)
