"""Property-based tests (hypothesis): random small scenes keep the invariants of the physics."""

import dataclasses

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from scarab.case import load_case
from scarab.solver import run
from scarab.stability import StabilityLimits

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


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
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
