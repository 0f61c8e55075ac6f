"""An exact equilibrium that is not a minimum of the energy (scarab.equilibrium.falling_modes):
a ball balanced on a ball is a saddle, and the report says so, instead of offering an unstable
state as the reference every code must reach."""

import dataclasses

import numpy as np
import pytest

from scarab.api import compare
from scarab.case import load_case
from scarab.case.model import Wall
from scarab.equilibrium import _linearised, Statics, falling_modes, saddle_note, solve_equilibrium

from conftest import SHIFT, TURN, case_path, rotated

K, G = 2.0e5, 9.80665  # N/m, m/s^2


def _stacks_file(folder, count, equilibrium=False):
    """`count` stacks of two balls (R 5 mm, 1 g and 2 g, the lighter on top) on a frictionless
    floor under gravity, 0.05 m apart in x: nothing beside them holds them up."""
    balls = []
    for k in range(count):
        for level, (z, mass) in enumerate(((0.005, 0.001), (0.015, 0.002))):
            balls.append(f"[[balls.list]]\nid = {2 * k + level + 1}\nposition = [{0.05 * k!r}, 0.0, {z!r}]\n"
                         f"radius = 0.005\nmass = {mass!r}")
    stop = "[equilibrium]\ntolerance = 1e-8\n" if equilibrium else ""
    text = "\n".join(balls) + f"""
[case]
name = "stacks"
[[walls]]
name = "floor"
points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
[contact.ball_ball]
normal_stiffness = {K!r}
normal_damping = 0.5
[gravity]
acceleration = [0.0, 0.0, {-G!r}]
ramp_time = 0.05
[control]
dt = 2e-5
end_time = 1.0
{stop}"""
    path = folder / "stacks.toml"
    path.write_text(text)
    return path


def test_a_ball_balanced_on_a_ball_is_a_saddle_of_the_lowest_stiffness_the_geometry_gives(tmp_path):
    """Two balls stacked on a floor: sideways the pair's stiffness is -f / |l| on each ball and
    +f / |l| between them, so the pair's relative sideways motion has the stiffness -2 f / |l|,
    in x and in y: two falling modes, that lowest eigenvalue to round-off. Only symmetry holds
    it: the same stack turned lands on the floor beside, a minimum. The paper's box
    (walls beside every ball) is a minimum."""
    case = load_case(_stacks_file(tmp_path, 1))
    exact = solve_equilibrium(case)
    row = exact.contacts.row_of(1, 2)
    force = exact.contacts.fn[row]
    distance = float(np.linalg.norm(exact.positions[1] - exact.positions[0]))
    assert force == pytest.approx(0.002 * G, rel=1e-12)
    assert exact.info["falling_modes"] == 2
    assert exact.info["lowest_stiffness_N_per_m"] == pytest.approx(-2.0 * force / distance, rel=1e-9)
    assert "saddle: 2 modes" in saddle_note(exact)
    # turned off every axis, round-off is no longer symmetric about the stack: the search falls
    # off the saddle (measured: 19 Newton iterations, 342 FIRE steps) into the stable state with
    # both balls on the floor, and reports a minimum
    turned = solve_equilibrium(rotated(case))
    heights = (turned.positions - SHIFT) @ TURN @ np.array([0.0, 0.0, 1.0])
    assert turned.info["falling_modes"] == 0 and np.abs(heights - 0.005).max() < 1e-6
    paper = solve_equilibrium(load_case(case_path("paper_50_balls")))
    assert paper.info["falling_modes"] == 0 and paper.info["lowest_stiffness_N_per_m"] > 0.0
    assert saddle_note(paper) is None


def test_the_sparse_count_of_falling_modes_is_the_dense_one(tmp_path):
    """60 stacks (360 degrees of freedom, above the dense limit): the L D L^T inertia counts
    the 120 falling modes that the dense eigenvalues count (2 a stack)."""
    case = load_case(_stacks_file(tmp_path, 60))
    exact = solve_equilibrium(case)
    hessian = _linearised(Statics(case), exact.positions)[3]
    assert hessian.shape[0] > 300
    falling, lowest = falling_modes(hessian)
    values = np.linalg.eigvalsh(hessian.toarray())
    floor = 1e-10 * hessian.diagonal().max()
    assert falling == int(np.count_nonzero(values < -floor)) == 120 and lowest is None
    assert exact.info["falling_modes"] == 120
    assert falling_modes(0.0 * hessian) == (0, None)  # no contact holds anything: nothing falls


def test_compare_says_its_reference_is_a_saddle(tmp_path):
    """A stack that the native run keeps by symmetry: the comparison passes against the exact
    equilibrium, and its verdict and report say that this equilibrium is unstable."""
    case = load_case(_stacks_file(tmp_path, 1, equilibrium=True))
    said = []
    comparison, code = compare(case, ("scarab",), tmp_path / "out", progress=said.append)
    assert code == 0 and comparison.reference_name == "exact equilibrium"
    assert "unstable equilibrium (a saddle: 2 modes" in comparison.reference_note
    assert any("saddle" in line for line in said)
    assert "unstable equilibrium (a saddle" in (tmp_path / "out" / "report.html").read_text()


@pytest.mark.parametrize("press, falling", [(1e-5, 0), (8e-5, 1)])
def test_the_paper_box_under_a_flat_frictionless_lid_is_a_saddle_once_pressed(press, falling):
    """The paper's box with a flat lid `press` (m) below its unloaded top (0.0624 m): at 1e-5
    the loaded packing does not reach it, a minimum; at 8e-5 the symmetric state the solver
    finds has a mode in which the energy falls (measured: from 4e-5 on), the state that
    dynamic runs pressed by a moving lid left for states with two more contacts."""
    case = load_case(case_path("paper_50_balls"))
    height = 0.062426406871192851 - press
    lid = Wall("lid", np.array([0.0, 0.0, height]), np.array([0.0, 0.0, -1.0]))
    pressed = dataclasses.replace(case, walls=case.walls + (lid,), relaxation=None)
    exact = solve_equilibrium(pressed)
    assert exact.info["falling_modes"] == falling
    assert (exact.contacts.row_of(46, "lid") is not None) == (falling > 0)
