"""Property-based tests (hypothesis): random small scenes keep the invariants of the physics.
Derandomized, so CI gates on the same examples every run."""

import dataclasses

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from scarab.case import load_case
from scarab.casefile import open_box_walls
from scarab.solver import run
from scarab.case import StabilityLimits

from conftest import case_path

BASE = load_case(case_path("head_on_undamped"))  # two balls, no walls, no gravity, no loads


@st.composite
def free_scenes(draw):
    """3-8 balls in free space, some overlapping a little, with random velocities and spins,
    and optionally shear springs with friction and a dashpot."""
    n = draw(st.integers(3, 8))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    radii = rng.uniform(0.005, 0.01, n)
    positions = np.cumsum(np.column_stack([1.7 * radii, rng.uniform(-0.003, 0.003, (n, 2))]), axis=0)
    velocities = rng.uniform(-0.5, 0.5, (n, 3))
    spins = rng.uniform(-20.0, 20.0, (n, 3)) if draw(st.booleans()) else np.zeros((n, 3))
    masses = rng.uniform(0.01, 0.03, n)
    law = dataclasses.replace(
        BASE.ball_ball,
        normal_damping=draw(st.sampled_from([0.0, 5.0])),
        shear_stiffness=draw(st.sampled_from([0.0, 3e5])),
    )
    law = dataclasses.replace(law, friction=0.4 if law.shear_stiffness else 0.0)
    return dataclasses.replace(
        BASE, ids=np.arange(1, n + 1), positions=positions, velocities=velocities, radii=radii, masses=masses,
        inertias=0.4 * masses * radii**2, angular_velocities=spins, ball_ball=law, ball_wall=law,
        dt=2e-6, end_time=2e-3, trace_balls=(), max_initial_overlap=1.0,
        # the scenes explode from overlaps of a third of a radius: let overlaps reach a radius
        stability=StabilityLimits(overlap_fraction=1.0),
    )


@settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(free_scenes())
def test_random_free_scenes_keep_their_invariants(case):
    result = run(case, unsafe_dt=True)
    assert np.all(np.isfinite(result.positions)) and np.all(np.isfinite(result.velocities))
    # no walls, no gravity, no loads: contact forces are pairs, so momentum is conserved
    before = case.masses @ case.velocities
    after = case.masses @ result.velocities
    scale = np.abs(case.masses[:, None] * case.velocities).sum()
    assert np.abs(after - before).max() < 1e-12 * scale
    # the ledger stays closed: scenes start with overlaps up to a third of a radius and
    # explode at ~10 m/s, so its O(dt^2) error is larger than in gentle cases (measured 1.3e-4)
    e = result.energy
    assert np.abs(e["balance_error"]).max() < 1e-3 * (e["kinetic"][0] + e.get("kinetic_rotational", [0.0])[0]
                                                       + e["elastic_ball_ball"][0])


PACKING = """
[case]
name = "random_packing"

[[balls.random]]
count = {count}
box = [[0.0, 0.0, 0.0], [0.06, 0.06, 0.08]]
radius = [0.004, 0.006]
density = 2500.0
seed = {seed}

{walls}
[contact.ball_ball]
normal_stiffness = 1e5
normal_damping = {damping}
{shear}

[gravity]
acceleration = [0.0, 0.0, -9.80665]

[[loads]]
balls = [1, 2]
force = {load}
ramp_time = 0.05

[control]
dt = {dt}
end_time = 0.06
"""


def _packing(tmp_path, dt_fraction, **values):
    from scarab.timestep import critical_time_step

    path = tmp_path / "packing.toml"
    shear = values.pop("shear")
    values["shear"] = f"shear_stiffness = {shear!r}\nfriction = 0.5" if shear else ""
    path.write_text(PACKING.format(dt=1e-6, walls=open_box_walls(0.06), **values))
    case = load_case(path)
    return dataclasses.replace(case, dt=dt_fraction * critical_time_step(case))


@settings(max_examples=20, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(count=st.integers(5, 40), seed=st.integers(0, 2**31), damping=st.sampled_from([0.0, 2.0]),
       shear=st.sampled_from([0.0, 5e4]), load=st.sampled_from(["[0.0, 0.0, -0.05]", "[0.03, -0.02, 0.0]"]))
def test_random_packings_under_loads_keep_their_balls_and_close_their_ledger(tmp_path, count, seed, damping,
                                                                             shear, load):
    """Random loose packings poured into a box under gravity and ramped loads, at a quarter
    of the estimated critical step: no NaN, every ball kept once and inside the box, and
    the ledger closed within its O(dt^2) bound. (Its order itself is measured where the
    motion is not chaotic: tests/test_energy_balance.py, test_tangential.py, test_bonds.py.)"""
    from scarab.accuracy import energy_input

    case = _packing(tmp_path, 0.25, count=count, seed=seed, damping=damping, shear=shear, load=load)
    result = run(case)
    assert np.array_equal(result.ids, case.ids) and len(set(result.ids.tolist())) == count
    assert np.all(np.isfinite(result.positions)) and np.all(np.isfinite(result.velocities))
    assert np.all(result.positions[:, 2] > 0.0)
    assert np.all((result.positions[:, :2] > 0.0) & (result.positions[:, :2] < 0.06))
    # leapfrog's energy wobbles by about (w dt)^2 / 8 of what a contact stores, and w dt is
    # about 2 dt / dt_critical: the bound (dt / dt_critical)^2 / 2 of the energy given
    error = np.abs(result.energy["balance_error"]).max() / energy_input(result.energy)
    assert error < 0.5 * 0.25 ** 2


@settings(max_examples=40, derandomize=True, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_load_classes_sum_every_load_once_per_ball_and_ramp_time(seed):
    """What every code applies (Case.load_classes): per ramp time, each ball's total is the
    sum of the loads of that ramp naming it, a load counted once however often it names the
    ball; together the classes carry every load's full force once per distinct ball."""
    from scarab.case import Load

    rng = np.random.default_rng(seed)
    ids = np.arange(1, 9) * 3
    loads = tuple(Load(rng.normal(size=3), float(rng.choice([0.0, 0.01, 0.02])),
                       tuple(int(b) for b in rng.choice(ids, rng.integers(1, 6))))
                  for _ in range(rng.integers(1, 12)))
    case = dataclasses.replace(BASE, ids=ids, positions=np.zeros((8, 3)), loads=loads)
    classes = case.load_classes
    assert len({c.ramp_time for c in classes}) == len(classes) == len({load.ramp_time for load in loads})
    for c in classes:
        for ball, total in zip(c.balls, c.vector):
            expected = sum(load.vector for load in loads if load.ramp_time == c.ramp_time and ball in load.balls)
            assert np.allclose(total, expected, rtol=1e-14, atol=1e-14)
    carried = sum(c.vector.sum(axis=0) for c in classes)
    assert np.allclose(carried, sum(len(set(load.balls)) * load.vector for load in loads), rtol=1e-12, atol=1e-12)
