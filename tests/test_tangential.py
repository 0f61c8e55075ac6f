"""Shear springs, Coulomb friction and rotation against analytical mechanics."""

import dataclasses
import math

import numpy as np
import pytest

from scarab.adapters import get_adapter
from scarab.case import ContactLaw, load_case
from scarab.checks import check_references
from scarab.errors import NotSupportedError
from scarab.solver import run

from conftest import case_path

MU, G, U0 = 0.3, 9.80665, 1.0  # the sliding ball's friction, gravity and initial speed


@pytest.fixture(scope="module")
def sliding():
    case = load_case(case_path("sliding_ball"))
    return case, run(case)


def test_a_sliding_ball_decelerates_at_mu_g_then_rolls_at_five_sevenths(sliding):
    case, result = sliding
    tr = result.trace_of(1)
    t, vx = tr["t"], tr["vx"]
    sliding_phase = (t > 0.02) & (t < 0.08)
    slope, intercept = np.polyfit(t[sliding_phase], vx[sliding_phase], 1)
    assert slope == pytest.approx(-MU * G, rel=1e-9)
    rolling_speed = vx[t > 0.12].mean()
    assert rolling_speed == pytest.approx(5.0 * U0 / 7.0, rel=1e-4)
    slip_end = (rolling_speed - intercept) / slope
    assert slip_end == pytest.approx(2.0 * U0 / (7.0 * MU * G), rel=1e-3)
    # rolling without slipping: w_y = v / R
    assert result.spins[0, 1] == pytest.approx(result.velocities[0, 0] / 0.01, rel=2e-3)
    assert result.info["neighbour_rebuilds"] > 10  # the shear history survived every rebuild
    assert {"shear_spring", "friction", "rotation"} <= set(result.info["active_effects"])


def test_friction_dissipates_two_sevenths_of_the_kinetic_energy(sliding):
    _, result = sliding
    e = result.energy
    initial = 0.5 * 0.02 * U0 ** 2
    assert e["dissipated_friction"][-1] == pytest.approx(2.0 / 7.0 * initial, rel=1e-4)
    # rolling at v = 5 u0 / 7: 1/2 I w^2 = 1/2 (2/5 m R^2)(v / R)^2 = m v^2 / 5
    assert e["kinetic_rotational"][-1] == pytest.approx(0.02 * (5.0 * U0 / 7.0) ** 2 / 5.0, rel=5e-3)


def test_balance_with_friction_is_second_order_in_dt(sliding):
    case, _ = sliding
    errors = [np.abs(run(dataclasses.replace(case, dt=dt)).energy["balance_error"]).max() for dt in (4e-5, 2e-5, 1e-5)]
    orders = [math.log2(errors[0] / errors[1]), math.log2(errors[1] / errors[2])]
    assert all(1.8 < p < 2.3 for p in orders), (errors, orders)
    assert errors[1] < 1e-8 * 0.01


def test_an_inert_shear_spring_changes_nothing():
    """Head-on along x: no tangential motion, so switching shear springs and friction on
    must give the minimal pipeline's answer to 1e-12 (and no spin)."""
    case = load_case(case_path("head_on_c43"))
    law = case.ball_ball
    inert = dataclasses.replace(case, ball_ball=ContactLaw(law.normal_stiffness, law.normal_damping, 3e5, 0.5))
    minimal, full = run(case), run(inert)
    assert "rotation" not in minimal.info["active_effects"] and "rotation" in full.info["active_effects"]
    assert np.abs(minimal.positions - full.positions).max() < 1e-12
    assert np.abs(minimal.velocities - full.velocities).max() < 1e-12
    assert np.abs(full.spins).max() == 0.0


def test_what_the_peers_cannot_run_is_refused_before_running():
    """YADE and LIGGGHTS run shear springs with one friction coefficient only."""
    for code in ("yade", "liggghts"):
        get_adapter(code).check_supported(load_case(case_path("sliding_ball")))
    with pytest.raises(NotSupportedError, match="not supported by YADE: ball-wall static_friction"):
        get_adapter("yade").check_supported(load_case(case_path("incline_static")))
    with pytest.raises(NotSupportedError, match="not supported by LIGGGHTS: ball-wall static_friction"):
        get_adapter("liggghts").check_supported(load_case(case_path("incline_static")))


@pytest.mark.parametrize("name, degrees, mu, mu_static", [
    ("incline_rolling", 20.0, 0.5, 0.5), ("incline_sliding", 30.0, 0.1, 0.1), ("incline_static", 30.0, 0.05, 0.35)])
def test_a_ball_on_an_incline(name, degrees, mu, mu_static):
    """Rolling without slipping where static friction holds the contact point
    (tan t <= 3.5 mu_s): a = 5/7 g sin t; else sliding at g (sin t - mu cos t)."""
    theta = math.radians(degrees)
    rolls = math.tan(theta) <= 3.5 * mu_static
    expected = 5.0 / 7.0 * G * math.sin(theta) if rolls else G * (math.sin(theta) - mu * math.cos(theta))
    case = load_case(case_path(name))
    result = run(case)
    tr = result.trace_of(1)
    down = np.array([-math.cos(theta), 0.0, -math.sin(theta)])
    speed = np.stack([tr["vx"], tr["vy"], tr["vz"]], axis=1) @ down
    late = tr["t"] > 0.02
    acceleration = np.polyfit(tr["t"][late], speed[late], 1)[0]
    assert acceleration == pytest.approx(expected, rel=1e-4)
    assert np.abs(result.energy["balance_error"]).max() < 1e-7 * result.energy["work_gravity"][-1]
    slip = result.energy["dissipated_friction"][-1]
    assert (slip < 1e-6 * result.energy["work_gravity"][-1]) if rolls else (slip > 0.0)


def test_oblique_impact_in_gross_sliding():
    case = load_case(case_path("oblique_impact"))
    result = run(case)
    v0, v1, w1 = case.velocities[0], result.velocities[0], result.spins[0]
    assert not any(result.contacts.keys())  # the ball has left the floor
    e = -v1[2] / v0[2]  # the normal restitution this dashpot gives
    assert 0.5 < e < 1.0
    mu, radius, vn = 0.1, 0.01, -v0[2]
    assert v1[0] == pytest.approx(v0[0] - mu * (1.0 + e) * vn, rel=1e-4)
    assert w1[1] == pytest.approx(2.5 * mu * (1.0 + e) * vn / radius, rel=2e-3)
    assert result.energy["dissipated_friction"][-1] > 0.0
    assert np.abs(result.energy["balance_error"]).max() < 1e-6 * result.energy["kinetic"][0]


def test_contacts_file_holds_the_shear_force(tmp_path):
    """On a rolling incline the floor's shear force on the ball lies in the tangent plane,
    points up the slope and stays within mu fn (without a tangential dashpot the suddenly
    loaded shear spring swings about the rolling value 2/7 m g sin t, between 0 and twice
    it); the file round-trips it."""
    from scarab.adapters import run_case
    from scarab.results import read_result

    case = load_case(case_path("incline_rolling"))
    result = run_case(case, "scarab", tmp_path / "run", kernel="numpy")
    back = read_result(tmp_path / "run")
    assert np.array_equal(back.contacts.shear, result.contacts.shear)
    theta = math.radians(20.0)
    up_slope = np.array([math.cos(theta), 0.0, math.sin(theta)])
    ft, normal, fn = result.contacts.shear[0], result.contacts.normal[0], result.contacts.fn[0]
    rolling_value = 2.0 / 7.0 * 0.02 * G * math.sin(theta)
    assert abs(ft @ normal) < 1e-12 * np.linalg.norm(ft)
    assert 0.0 < ft @ up_slope <= 2.0 * rolling_value * (1 + 1e-6)
    assert np.linalg.norm(ft) <= 0.5 * fn * (1 + 1e-12)
    # the contact point sits mid-way through the overlap, half of it below the plane
    wall = case.walls[0]
    point, overlap = back.contacts.point[0], back.contacts.overlap[0]
    assert abs((point - wall.point) @ wall.normal + 0.5 * overlap) < 1e-15
    assert np.array_equal(point, result.contacts.point[0])


def test_rolling_resistance_takes_out_the_kinetic_energy_the_ball_loses():
    """Rolling without slip, the constant torque does all the dissipating: the ledger's
    rolling loss equals the kinetic energy lost (translation and rotation), and the ball
    slows at the case's analytical rate (its reference)."""
    case = load_case(case_path("rolling_resistance"))
    result = run(case)
    assert all(c.passed for c in check_references(case, result))
    e = result.energy
    lost = (e["kinetic"][0] + e["kinetic_rotational"][0]) - (e["kinetic"][-1] + e["kinetic_rotational"][-1])
    assert e["dissipated_rolling"][-1] == pytest.approx(lost, rel=1e-4)
    assert e["dissipated_friction"][-1] == 0.0  # the contact point never slips
    assert {"rolling_resistance", "tangential_damping"} <= set(result.info["active_effects"])
    assert result.info["kernel"] == "numpy"  # the compiled kernel has neither yet
    assert np.abs(e["balance_error"]).max() < 1e-9 * lost


def test_oblique_impact_in_the_sticking_regime():
    """Small angle: the link never slips (no friction loss), the impact is elastic, and
    the rebound matches v_t' = 3/7 v_t, w' = 10/7 v_t / R (the case's references)."""
    case = load_case(case_path("oblique_sticking"))
    result = run(case)
    assert all(c.passed for c in check_references(case, result))
    e = result.energy
    assert e["dissipated_friction"][-1] == 0.0
    assert e["kinetic"][-1] + e["kinetic_rotational"][-1] == pytest.approx(e["kinetic"][0], rel=1e-5)
