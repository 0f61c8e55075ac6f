"""Bulk measures (scarab.bulk) against exact answers, and the statistical verdict's tests
against their own definitions: each assertion fails on a wrong measure or a wrong rule."""

import math

import numpy as np
import pytest

from scarab.bulk import (
    QUADRATURE_POINTS, contacts_per_ball, distribution_judgement, fabric_anisotropy, false_alarm_rate, measure,
    packing_fraction, scalar_judgement,
)
from scarab.case import Statistics, load_case
from scarab.results import Contacts, RunResult

FOUR_BALLS = """
[case]
name = "four"
[[balls.grid]]
first_id = 1
x = [0.0]
y = [0.0]
z = [0.01, 0.03, 0.05]
radius = 0.01
mass = 0.002
[[balls.list]]
id = 4
position = [0.1, 0.0, 0.01]
radius = 0.01
mass = 0.002
[[walls]]
name = "floor"
points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
[contact.ball_ball]
normal_stiffness = 1e5
[control]
dt = 1e-5
end_time = 1e-3
"""


@pytest.fixture
def four(tmp_path):
    """A column of three balls on a floor and a fourth ball beside it; contacts 1-floor
    (2 N), 1-2 (1.5 N), 2-3 (0.5 N), 3-4 listed with fn = 0 (touching, no force), 4-floor."""
    path = tmp_path / "four.toml"
    path.write_text(FOUR_BALLS)
    case = load_case(path)
    up = [0.0, 0.0, 1.0]
    contacts = Contacts(
        a=np.array([1, 2, 3, 1, 4]), b=np.array(["2", "3", "4", "floor", "floor"], dtype=object),
        fn=np.array([1.5, 0.5, 0.0, 2.0, 0.7]), overlap=np.zeros(5),
        normal=np.array([up, up, [1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 0.0, -1.0]]))
    velocities = np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    result = RunResult(case.ids, case.positions.copy(), velocities, contacts)
    return case, result


def test_packing_fraction_of_one_sphere_and_of_a_lattice():
    """The quadrature against exact fractions: one sphere inside a cube (4/3 pi R^3 / L^3 =
    0.2681) and a simple cubic lattice of touching spheres (pi/6) over 4 x 4 x 4 of its
    cells, spheres cut by the region's faces included; errors within the largest bulk.py
    states (1.2e-3, 1.4e-3; here 6.9e-4 and 5e-5)."""
    one = packing_fraction(np.array([[0.5, 0.5, 0.5]]), np.array([0.4]), [[0.0] * 3, [1.0] * 3])
    assert abs(one - 4.0 / 3.0 * math.pi * 0.4 ** 3) < 1.2e-3
    grid = np.arange(-1, 6) * 0.02
    centres = np.stack(np.meshgrid(grid, grid, grid, indexing="ij"), axis=-1).reshape(-1, 3)
    lattice = packing_fraction(centres, np.full(len(centres), 0.01), [[0.0] * 3, [0.08] * 3])
    assert abs(lattice - math.pi / 6.0) < 1.4e-3
    # the same points every call: another code's packing is measured at the same places
    assert packing_fraction(centres, np.full(len(centres), 0.01), [[0.0] * 3, [0.08] * 3]) == lattice
    assert QUADRATURE_POINTS == 2**15


def test_coordination_counts_loaded_contacts_walls_included_and_rattlers_apart(four):
    """Ball 1: ball 2 and the floor (2); ball 2: balls 1 and 3 (2); ball 3: ball 2 only, its
    contact with 4 carries no force (1); ball 4: the floor (1). Rattlers: 3 and 4."""
    case, result = four
    assert contacts_per_ball(case, result).tolist() == [2, 2, 1, 1]
    chosen = Statistics(("coordination", "force_distribution", "fabric", "wall_force", "kinetic_energy", "speed"))
    bulk = measure(case, result, chosen)
    assert bulk.scalars["coordination"] == 2.0 and bulk.scalars["rattler_fraction"] == 0.5
    assert bulk.distributions["contacts_per_ball"].tolist() == [2, 2, 1, 1]
    assert bulk.distributions["force_over_mean"].tolist() == [1.5, 0.5]  # ball-ball, fn > 0, over their mean 1
    assert bulk.scalars["fabric_anisotropy"] == pytest.approx(1.0, abs=1e-15)  # both normals along z
    assert bulk.scalars["wall_force_floor"] == 2.7
    assert bulk.scalars["kinetic_energy"] == pytest.approx(0.5 * 0.002 * (25.0 + 1.0), rel=1e-15)
    speeds = np.array([0.0, 5.0, 0.0, 1.0])
    assert bulk.scalars["mean_speed"] == 1.5 and bulk.scalars["speed_spread"] == pytest.approx(speeds.std(), rel=1e-15)


def test_fabric_anisotropy_of_isotropic_and_axial_normals():
    """0 for normals along the three axes in equal numbers, 1 along one axis, and sqrt(3/2 D:D)
    = 1/2 for normals half along x and half along y (D = diag(1/6, 1/6, -1/3))."""
    axes = np.vstack([np.eye(3), -np.eye(3)])
    assert fabric_anisotropy(axes) == pytest.approx(0.0, abs=1e-15)
    assert fabric_anisotropy(np.tile([0.0, 0.0, 1.0], (5, 1))) == pytest.approx(1.0, rel=1e-15)
    assert fabric_anisotropy(np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])) == pytest.approx(0.5, rel=1e-15)


def test_paper_floor_carries_the_weight_and_the_loads(paper_case, paper_run):
    """At equilibrium a frictionless packing's floor takes every weight and the vertical loads
    (the side walls, normal to the floor, take none of it): the measure against statics."""
    bulk = measure(paper_case, paper_run, Statistics(("wall_force",)))
    loads = sum(-load.vector[2] * len(load.balls) for load in paper_case.loads)
    weight = -paper_case.gravity.vector[2] * paper_case.masses.sum()
    assert bulk.scalars["wall_force_bottom"] == pytest.approx(weight + loads, rel=1e-6)


def test_a_scalar_passes_inside_the_band_only():
    ensemble = [1.0, 2.0, 3.0]  # mean 2, std 1
    inside, outside = scalar_judgement("x", "m", 4.9, ensemble, 3.0), scalar_judgement("x", "m", 5.1, ensemble, 3.0)
    assert inside.passed and inside.statistic == pytest.approx(2.9) and not outside.passed
    assert not scalar_judgement("x", "m", math.nan, ensemble, 3.0).passed  # not measured: fails
    assert scalar_judgement("x", "m", 2.0, [2.0] * 3, 3.0).passed and not scalar_judgement("x", "m", 2.1, [2.0] * 3, 3.0).passed


def test_the_false_alarm_rate_of_the_z_score_is_students():
    """Draws of one normal distribution, an ensemble of N and one peer, 5e4 times: the share
    of peers beyond mean +- z std is what false_alarm_rate says (within 4 binomial sigmas;
    the normal z's 2.7e-3 and 6.3e-5 would be 5-20 sigmas off)."""
    rng = np.random.default_rng(5)
    for members, z in ((6, 3.0), (6, 4.0), (8, 4.0)):
        draws = rng.standard_normal((50_000, members + 1))
        ensemble, peer = draws[:, :members], draws[:, members]
        beyond = np.abs(peer - ensemble.mean(axis=1)) > z * ensemble.std(axis=1, ddof=1)
        rate = false_alarm_rate(members, z)
        assert abs(beyond.mean() - rate) < 4.0 * math.sqrt(rate * (1 - rate) / len(beyond)), (members, z)


def test_the_two_sample_test_tells_a_shifted_distribution_from_the_same():
    """500 peer samples against 3000 pooled: the same normal passes at 0.01 and the p-value
    is at least the significance; shifted by 0.4 sigma it fails, D past the limit."""
    rng = np.random.default_rng(1)
    pooled = rng.standard_normal(3000)
    same = distribution_judgement("x", "f", rng.standard_normal(500), pooled, 0.01)
    shifted = distribution_judgement("x", "f", rng.standard_normal(500) + 0.4, pooled, 0.01)
    assert same.passed and same.statistic < same.limit and same.p_value >= 0.01
    assert not shifted.passed and shifted.statistic > shifted.limit and shifted.p_value < 1e-4
    assert not distribution_judgement("x", "f", np.zeros(0), pooled, 0.01).passed  # nothing measured
