"""Hertz's normal contact law (scarab/hertz.py) in the native solver: analytical impacts, a
damped bounce against the same equation of motion integrated by SciPy, the ledger, the
time-step estimate, invariances, and what refuses Hertz contacts, with its reason."""

import dataclasses
import math
import shutil

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.special import beta
from scipy.spatial.transform import Rotation

from scarab import hertz
from scarab.case import load_case
from scarab.case.variants import with_damping, with_time_step
from scarab.checks import check_references
from scarab.errors import CaseError, NotSupportedError
from scarab.measure import contact_duration, max_overlap, restitution
from scarab.solver import run
from scarab.stepping import LIBRARY
from scarab.timestep import critical_time_step
from scarab.transform import moved, rescaled

from conftest import SHIFT, TURN, assert_runs_agree, block_case, case_path, needs_full, rotated

IMPACTS = {"hertz_wall_impact": (1, "floor"), "hertz_head_on": (1, 2)}


def _reduced(case, pair):
    """(R*, m*, approach speed) of the case's pair at the start."""
    a = case.index_of([pair[0]])[0]
    if isinstance(pair[1], str):
        wall = next(w for w in case.walls if w.name == pair[1])
        return case.radii[a], case.masses[a], -float(case.velocities[a] @ wall.normal)
    b = case.index_of([pair[1]])[0]
    e = (case.positions[b] - case.positions[a]) / np.linalg.norm(case.positions[b] - case.positions[a])
    radius = case.radii[a] * case.radii[b] / (case.radii[a] + case.radii[b])
    mass = case.masses[a] * case.masses[b] / (case.masses[a] + case.masses[b])
    return radius, mass, -float((case.velocities[b] - case.velocities[a]) @ e)


def _failed(case, result):
    checks = check_references(case, result)
    assert checks, "the case file carries no references"
    return [(c.name, c.measured, c.expected, c.deviation) for c in checks if not c.passed]


@pytest.mark.parametrize("name", IMPACTS)
def test_undamped_impact_lasts_and_presses_as_hertz_says(name):
    """Hertz's impact, from the case's own numbers: E* = E / (2 (1 - nu^2)), peak overlap
    (15 m* v^2 / (16 E* sqrt(R*)))^(2/5), duration 4/5 B(2/5, 1/2) delta / v = 2.9432 delta / v
    (the integral of the rebound), 2.87 (m*^2 / (R* E*^2 v))^(1/5) as usually quoted,
    restitution 1."""
    case = load_case(case_path(name))
    pair = IMPACTS[name]
    result = run(case)
    assert not _failed(case, result)
    radius, mass, speed = _reduced(case, pair)
    law = case.ball_ball
    modulus = law.young_modulus / (2.0 * (1.0 - law.poisson_ratio**2))
    peak = (15.0 * mass * speed**2 / (16.0 * modulus * math.sqrt(radius))) ** 0.4
    assert math.isclose(max_overlap(case, result, pair), peak, rel_tol=1e-6)
    assert math.isclose(contact_duration(case, result, pair), 0.8 * beta(0.4, 0.5) * peak / speed, rel_tol=2e-5)
    assert math.isclose(contact_duration(case, result, pair),
                        2.868 * (mass**2 / (radius * modulus**2 * speed)) ** 0.2, rel_tol=2e-4)
    assert math.isclose(restitution(case, result, pair), 1.0, abs_tol=1e-7)


def test_damped_bounce_follows_its_equation_of_motion():
    """LIGGGHTS' hertz dashpot for e = 0.5 against m* delta'' = -max(K delta^1.5 + D delta^0.25
    delta', 0) integrated by SciPy (K, D from the case's material, written out here): the
    same restitution and contact duration, to the leapfrog's error (the dashpot sees the
    half-step velocity: first order in dt where the clamp engages)."""
    case = load_case(case_path("hertz_wall_restitution_e050"))
    law, (radius, mass, speed) = case.ball_ball, _reduced(case, (1, "floor"))
    modulus = law.young_modulus / (2.0 * (1.0 - law.poisson_ratio**2))
    log = math.log(law.restitution)
    ratio = -log / math.sqrt(log**2 + math.pi**2)
    stiff = 4.0 / 3.0 * modulus * math.sqrt(radius)
    damp = 2.0 * math.sqrt(5.0 / 6.0) * ratio * math.sqrt(2.0 * modulus * mass) * radius**0.25

    def motion(t, y):
        pressed = max(y[0], 0.0)
        return [y[1], -max(stiff * pressed**1.5 + damp * pressed**0.25 * y[1], 0.0) / mass]

    def parted(t, y):
        return y[0] if t > 0.0 else 1.0

    parted.terminal, parted.direction = True, -1
    exact = solve_ivp(motion, (0.0, 1e-3), [0.0, speed], method="DOP853", rtol=1e-12, atol=1e-18, events=parted)
    duration, rebound = exact.t_events[0][0], -exact.y_events[0][0][1] / speed
    assert 0.5 < rebound < 0.6  # not the e it was set for: this dashpot grows with the overlap
    result = run(case)
    assert not _failed(case, result)
    assert math.isclose(restitution(case, result, (1, "floor")), rebound, rel_tol=1e-4)
    assert math.isclose(contact_duration(case, result, (1, "floor")), duration, rel_tol=5e-4)


def test_ledger_closes_at_second_order_with_hertz_springs():
    """The damped bounce's energy balance error falls four times with each halving of dt:
    the elastic term is Hertz's potential 8/15 E* sqrt(R*) delta^(5/2) = 2/5 f_el delta."""
    case = load_case(case_path("hertz_wall_restitution_e050"))
    errors = []
    for dt in (8e-8, 4e-8, 2e-8):
        result = run(dataclasses.replace(with_time_step(case, dt), energy_every=1))
        errors.append(np.abs(result.energy["balance_error"]).max() / result.energy["kinetic"][0])
    assert errors[-1] < 1e-6
    orders = [math.log2(errors[0] / errors[1]), math.log2(errors[1] / errors[2])]
    assert all(1.7 < order < 2.3 for order in orders), orders


def test_elastic_energy_is_the_hertz_potential():
    """At the peak of the undamped impact the kinetic energy is all in the spring: the
    ledger's ball-wall term there is 1/2 m v^2, and 8/15 E* sqrt(R*) delta^(5/2)."""
    case = load_case(case_path("hertz_wall_impact"))
    result = run(case)
    energy = result.energy
    peak = int(np.argmax(energy["elastic_ball_wall"]))
    assert math.isclose(energy["elastic_ball_wall"][peak], 0.5 * case.masses[0] * 1.0**2, rel_tol=1e-4)
    modulus = hertz.effective_modulus(case.ball_ball)
    delta = max_overlap(case, result, (1, "floor"))
    assert math.isclose(energy["elastic_ball_wall"][peak], 8.0 / 15.0 * modulus * math.sqrt(0.01) * delta**2.5,
                        rel_tol=1e-4)


@pytest.mark.parametrize("name", IMPACTS)
def test_critical_step_is_the_tangent_stiffness_at_the_impact_overlap(name):
    """Before any contact the estimate is the leapfrog limit 2 / w of a single contact of
    the kind (with the lightest ball, or a wall) at the overlap of an impact at the case's
    speed: w^2 = S_n / m* with S_n = 2 E* sqrt(R* delta) the tangent stiffness."""
    case = load_case(case_path(name))
    radius, mass, speed = _reduced(case, IMPACTS[name])
    law = case.ball_ball
    modulus = hertz.effective_modulus(law)
    delta = (15.0 * mass * speed**2 / (16.0 * modulus * math.sqrt(radius))) ** 0.4
    # the lightest pair, or ball and wall: w^2 = S_n (1 / m_i + 1 / m_j)
    inverse_mass = 1.0 / mass if name == "hertz_head_on" else 1.0 / case.masses.min()
    expected = 2.0 / math.sqrt(2.0 * modulus * math.sqrt(radius * delta) * inverse_mass)
    assert math.isclose(critical_time_step(case), expected, rel_tol=1e-9)


def test_critical_step_counts_the_fall_onto_a_distant_wall(tmp_path):
    """A ball released 1 m above the floor hits it at sqrt(2 g h): the estimate is no longer
    than the leapfrog limit 2 / w of a contact at that impact's overlap (w^2 = S_n / m)."""
    text = case_path("hertz_wall_impact").read_text().split("[[references]]")[0]
    text = text.replace("position = [0.0, 0.0, 0.010005]\nvelocity = [0.0, 0.0, -1.0]", "position = [0.0, 0.0, 1.01]")
    text = text.replace("[control]", "[gravity]\nacceleration = [0.0, 0.0, -9.80665]\n\n[control]")
    path = tmp_path / "drop.toml"
    path.write_text(text)
    case = load_case(path)
    law, mass, radius = case.ball_ball, case.masses[0], case.radii[0]
    modulus = hertz.effective_modulus(law)
    speed = math.sqrt(2.0 * 9.80665 * 1.0)
    delta = (15.0 * mass * speed**2 / (16.0 * modulus * math.sqrt(radius))) ** 0.4
    assert critical_time_step(case) <= 2.0 / math.sqrt(2.0 * modulus * math.sqrt(radius * delta) / mass)


def test_turned_and_rescaled_impacts_are_the_same_impact():
    """The wall impact turned about an arbitrary axis, and in other units (E in M/(L T^2)):
    the same duration, peak overlap and restitution, scaled."""
    case = load_case(case_path("hertz_wall_impact"))
    base = run(case)
    pair = (1, "floor")
    turn = Rotation.from_rotvec([0.3, -1.1, 0.7]).as_matrix()
    turned = moved(case, turn, [0.2, -0.1, 0.05])
    length, mass, time = 1e-3, 1e3, 1e-2
    scaled = rescaled(case, length, mass, time)
    for other, lscale, tscale in ((turned, 1.0, 1.0), (scaled, length, time)):
        result = run(other)
        assert not _failed(other, result)
        assert math.isclose(max_overlap(other, result, pair), lscale * max_overlap(case, base, pair), rel_tol=1e-9)
        assert math.isclose(contact_duration(other, result, pair), tscale * contact_duration(case, base, pair),
                            rel_tol=1e-9)
        assert math.isclose(restitution(other, result, pair), restitution(case, base, pair), rel_tol=1e-9)


HERTZ = 'model = "hertz"\nyoung_modulus = 7e10\npoisson_ratio = 0.3\n'


@pytest.mark.parametrize("table, key, words", [
    ('model = "hertzian"\n', "contact.ball_ball.model", "use one of linear, hertz"),
    (HERTZ + "normal_stiffness = 1e6\n", "contact.ball_ball.normal_stiffness", "is a linear law's"),
    (HERTZ + "shear_stiffness = 1e6\nfriction = 0.5\n", "contact.ball_ball.shear_stiffness",
     "Mindlin's shear stiffness 8 G* sqrt(R* overlap) comes from young_modulus"),
    (HERTZ + "friction = 0.5\ntangential_damping = 1.0\n", "contact.ball_ball.tangential_damping",
     "no tangential dashpot"),
    (HERTZ + "friction = 0.5\nrolling_friction = 0.1\n", "contact.ball_ball.rolling_friction", "not implemented"),
    (HERTZ + "normal_damping = 1.0\n", "contact.ball_ball.normal_damping", "comes from restitution"),
    (HERTZ + "friction = -0.5\n", "contact.ball_ball.friction", "must be >= 0.0"),
    (HERTZ + "friction = 0.5\nstatic_friction = 0.4\n", "contact.ball_ball.static_friction", "is below the sliding"),
    (HERTZ + "static_friction = 0.4\n", "contact.ball_ball.static_friction", "needs friction > 0"),
    (HERTZ.replace("0.3", "0.5"), "contact.ball_ball.poisson_ratio", "must lie in (-1, 0.5)"),
    (HERTZ.replace("young_modulus = 7e10\n", ""), "contact.ball_ball.young_modulus", "is required"),
    (HERTZ.replace("7e10", "-7e10"), "contact.ball_ball.young_modulus", "must be > 0"),
    (HERTZ + "restitution = 1.5\n", "contact.ball_ball.restitution", "must lie in (0, 1]"),
    (HERTZ + "restitution = 0.0\n", "contact.ball_ball.restitution", "must be > 0"),
])
def test_hertz_tables_are_validated(tmp_path, table, key, words):
    text = case_path("hertz_wall_impact").read_text()
    text = text.replace(HERTZ, table)
    path = tmp_path / "case.toml"
    path.write_text(text)
    with pytest.raises(CaseError) as info:
        load_case(path)
    assert info.value.key == key and words in info.value.problem
    assert str(path) in str(info.value)


HERTZ_LAW = 'model = "hertz"\nyoung_modulus = 2.3e10\npoisson_ratio = 0.25\nrestitution = 0.3\n'


def hertz_box(folder):
    """The paper's box of 50 balls under its loads and gravity, both contact kinds Hertz's
    (E = 23 GPa, nu = 0.25, e = 0.3), without its references and sweep."""
    text = case_path("paper_50_balls").read_text().split("[sweep]")[0]
    assert text.count("normal_stiffness = 2.3e8\nnormal_damping = 600.0\n") == 2
    path = folder / "hertz_box.toml"
    path.write_text(text.replace("normal_stiffness = 2.3e8\nnormal_damping = 600.0\n", HERTZ_LAW))
    return load_case(path)


@pytest.mark.skipif(LIBRARY is None, reason="the compiled kernel is not built")
@pytest.mark.parametrize("name", ["hertz_wall_impact", "hertz_head_on", "hertz_wall_restitution_e050", "box"])
def test_compiled_kernel_runs_hertz_as_the_numpy_one(tmp_path, name):
    """The compiled kernel's Hertz spring and dashpot (R*, m* from the balls, one pass in
    every build) against the NumPy reference: the impacts, and the paper's box with Hertz
    contacts (9143 steps under loads and gravity), to round-off."""
    case = hertz_box(tmp_path) if name == "box" else load_case(case_path(name))
    ref, fast = run(case, kernel="numpy"), run(case)
    assert (ref.info["kernel"], fast.info["kernel"]) == ("numpy", "compiled")
    assert_runs_agree(case, ref, fast)


@pytest.mark.skipif(LIBRARY is None, reason="the compiled kernel is not built")
@pytest.mark.parametrize("friction", ["", "friction = 0.5\n"], ids=["frictionless", "mindlin"])
def test_kernel_threads_run_hertz_as_one_thread(tmp_path, friction):
    """A 17 x 17 x 16 block of touching Hertz balls on a floor (4624 balls: the kernel splits
    its loops between two threads) pushed at a corner, frictionless or with Mindlin's springs:
    two threads follow one to round-off, the Mindlin springs' stiffening (summed over the
    contacts in thread order) too."""
    block = block_case(tmp_path, 17, 16)
    text = block.path.read_text()
    law = "normal_stiffness = 1e6\nnormal_damping = 2.0\nshear_stiffness = 5e5\nfriction = 0.5\n"
    assert law in text
    block.path.write_text(text.replace(law, HERTZ_LAW.replace("2.3e10", "1e8") + friction))
    case = load_case(block.path)
    serial, parallel = run(case), run(case, threads=2)
    assert parallel.info["threads"] == 2 and parallel.info["kernel"] == "compiled"
    moved = np.abs(serial.positions - case.positions).max()
    assert moved > 1e-7
    assert np.abs(parallel.positions - serial.positions).max() < 1e-12 * moved / 1e-7
    assert ("shear_stiffening" in serial.energy) == bool(friction)
    if friction:
        stiffening = serial.energy["shear_stiffening"]
        assert np.abs(stiffening).max() > 0.0
        assert np.abs(parallel.energy["shear_stiffening"] - stiffening).max() < 1e-10 * np.abs(stiffening).max()


def test_every_peer_takes_frictionless_hertz_and_a_damping_sweep_refuses_it():
    """Every peer runs frictionless Hertz contacts (tests/test_yade.py, tests/test_lammps.py); a
    damping sweep, which sets c_n, refuses them."""
    from scarab.adapters.registry import get_adapter

    case = load_case(case_path("hertz_wall_impact"))
    for code in ("yade", "liggghts", "lammps"):
        get_adapter(code).check_supported(case)
    with pytest.raises(CaseError, match="Hertz contacts"):
        with_damping(case, 1.0)


@settings(max_examples=12, deadline=None, derandomize=True)
@given(radius=st.floats(1e-3, 0.1), density=st.floats(1e3, 8e3), modulus=st.floats(1e6, 1e11),
       poisson=st.floats(0.0, 0.49), speed=st.floats(0.01, 10.0))
def test_any_undamped_wall_impact_is_hertz_impact(tmp_path_factory, radius, density, modulus, poisson, speed):
    """Drawn materials, sizes and speeds (moduli over five decades): the native run's peak
    overlap and contact duration are Hertz's, at 2000 steps a contact."""
    mass = 4.0 / 3.0 * math.pi * radius**3 * density
    star = modulus / (2.0 * (1.0 - poisson**2))
    peak = (15.0 * mass * speed**2 / (16.0 * star * math.sqrt(radius))) ** 0.4
    duration = 0.8 * float(beta(0.4, 0.5)) * peak / speed
    gap = 0.1 * peak
    text = case_path("hertz_wall_impact").read_text().split("[[references]]")[0]
    for old, new in (("position = [0.0, 0.0, 0.010005]", f"position = [0.0, 0.0, {radius + gap!r}]"),
                     ("velocity = [0.0, 0.0, -1.0]", f"velocity = [0.0, 0.0, {-speed!r}]"),
                     ("radius = 0.01\nmass = 0.01", f"radius = {radius!r}\nmass = {mass!r}"),
                     ("young_modulus = 7e10", f"young_modulus = {modulus!r}"),
                     ("poisson_ratio = 0.3", f"poisson_ratio = {poisson!r}"),
                     ("dt = 2e-8", f"dt = {duration / 2000.0!r}"),
                     ("end_time = 1e-4", f"end_time = {1.3 * duration + gap / speed!r}")):
        assert old in text
        text = text.replace(old, new)
    path = tmp_path_factory.mktemp("impact") / "case.toml"
    path.write_text(text)
    case = load_case(path)
    result = run(case)
    assert math.isclose(max_overlap(case, result, (1, "floor")), peak, rel_tol=1e-5)
    assert math.isclose(contact_duration(case, result, (1, "floor")), duration, rel_tol=1e-4)
    assert math.isclose(restitution(case, result, (1, "floor")), 1.0, abs_tol=1e-6)


LIGGGHTS = pytest.mark.skipif(shutil.which("liggghts") is None, reason="liggghts is not installed")
LAMMPS = pytest.mark.skipif(shutil.which("lmp") is None, reason="lammps (lmp) is not installed")
PEERS = [pytest.param("liggghts", marks=LIGGGHTS), pytest.param("lammps", marks=LAMMPS)]


@pytest.mark.parametrize("code", PEERS)
@pytest.mark.parametrize("name", ["hertz_wall_impact", "hertz_head_on", "hertz_wall_restitution_e050"])
def test_liggghts_model_hertz_follows_the_native_trajectory(tmp_path, name, code):
    """LIGGGHTS' `model hertz`, and LAMMPS' `hertz/material` with `damping tsuji` (its
    coefficient and the walls' modulus as scarab.adapters.lammps sets them), are the native law
    (the same E*, R*, m*, dashpot and clamp) in the same leapfrog: the trace is the native one
    to round-off (positions to the bit, velocities 6e-15 m/s measured in both), it meets the
    case's references, and the peer's own ledger measures Hertz's potential as the native one
    does (from its overlaps) and closes within the case's peer tolerance (the wall dashpot's
    work is summed to first order in dt: 3.1e-4 of the kinetic energy on the damped bounce in
    both)."""
    from scarab.adapters import run_case

    case = load_case(case_path(name))
    native, peer = run(case), run_case(case, code, tmp_path / code)
    assert not _failed(case, peer)
    assert np.array_equal(peer.trace[:, :2], native.trace[:, :2])
    assert np.abs(peer.trace[:, 2:5] - native.trace[:, 2:5]).max() < 1e-15
    assert np.abs(peer.trace[:, 5:8] - native.trace[:, 5:8]).max() < 1e-11
    kinetic = native.energy["kinetic"][0]
    assert np.abs(peer.energy["balance_error"]).max() < case.tolerances.peer_energy_balance_relative * kinetic
    for term in ("kinetic", "elastic_ball_ball", "elastic_ball_wall"):
        assert np.abs(peer.energy[term] - native.energy[term]).max() < 1e-10 * kinetic, term
    if not case.ball_ball.dashpot:
        assert np.abs(peer.energy["balance_error"]).max() < 1e-6 * kinetic


MIXED = """
[case]
name = "mixed"
description = "Two balls on a frictional linear floor, meeting in a Hertz contact"
[[balls.list]]
id = 1
position = [0.0, 0.0, 0.00999]
velocity = [0.5, 0.0, 0.0]
radius = 0.01
mass = 0.01
[[balls.list]]
id = 2
position = [0.01999, 0.0, 0.00999]
velocity = [-0.5, 0.0, 0.1]
radius = 0.01
mass = 0.01
[[walls]]
name = "floor"
points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
[gravity]
acceleration = [0.0, 0.0, -9.81]
[contact.ball_ball]
model = "hertz"
young_modulus = 1e9
poisson_ratio = 0.3
restitution = 0.6
[contact.ball_wall]
normal_stiffness = 1e5
normal_damping = 1.0
shear_stiffness = 5e4
friction = 0.4
[control]
dt = 2e-7
end_time = 2e-3
max_initial_overlap = 2e-5
[output]
trace_balls = [1, 2]
trace_every = 10
"""


@LIGGGHTS
def test_liggghts_mixes_hertz_pairs_with_frictional_linear_walls(tmp_path):
    """Hertz between the balls, a linear frictional floor (LIGGGHTS: pair model hertz and
    wall model hooke/stiffness, both with tangential history; the Hertz pair's friction 0
    keeps it frictionless): both kernels and LIGGGHTS move the balls alike, spins too."""
    from scarab.adapters import run_case

    path = tmp_path / "mixed.toml"
    path.write_text(MIXED)
    case = load_case(path)
    native = run(case)
    assert native.info["kernel"] == "compiled"
    assert_runs_agree(case, run(case, kernel="numpy"), native)
    peer = run_case(case, "liggghts", tmp_path / "liggghts")
    moved = np.abs(native.positions - case.positions).max()
    assert moved > 1e-4
    assert np.abs(peer.positions - native.positions).max() < 1e-12 * moved
    assert np.abs(peer.velocities - native.velocities).max() < 1e-10 * np.abs(native.velocities).max()
    assert np.abs(native.spins).max() > 0.1  # rad/s: the floor's friction turned them
    assert np.abs(peer.spins - native.spins).max() < 1e-10 * np.abs(native.spins).max()


@LIGGGHTS
def test_liggghts_refuses_the_hertz_cases_its_deck_cannot_hold():
    """Two Hertz kinds of different materials (an atom type has one), and an equilibrium stop
    with Hertz ball pairs (the deck cannot sum their forces)."""
    from scarab.adapters.registry import get_adapter
    from scarab.case import EquilibriumStop

    case = load_case(case_path("hertz_head_on"))
    liggghts = get_adapter("liggghts")
    liggghts.check_supported(case)
    other = dataclasses.replace(case.ball_ball, young_modulus=2e11)
    walled = dataclasses.replace(load_case(case_path("hertz_wall_impact")), ball_wall=other)
    with pytest.raises(NotSupportedError, match="different materials"):
        liggghts.check_supported(walled)
    with pytest.raises(NotSupportedError, match="equilibrium stop with Hertz ball-ball contacts"):
        liggghts.check_supported(dataclasses.replace(case, equilibrium=EquilibriumStop(1e-3, 10)))
    for change, words in (({"poisson_ratio": -0.2}, "negative Poisson's ratio"), ({"restitution": 0.05}, "0.05 <")):
        law = dataclasses.replace(case.ball_ball, **change)
        with pytest.raises(NotSupportedError, match=words):
            liggghts.check_supported(dataclasses.replace(case, ball_ball=law, ball_wall=law))


@LIGGGHTS
def test_liggghts_takes_soft_hertz_materials(tmp_path):
    """Below 5e6 Pa LIGGGHTS 3.8.0 wants soft_particles: the deck says it, and the bounce of
    a 1 MPa ball is the native one."""
    from scarab.adapters import run_case

    text = case_path("hertz_wall_restitution_e050").read_text().split("[[references]]")[0]
    for old, new in (("young_modulus = 7e10", "young_modulus = 1e6"), ("dt = 2e-8", "dt = 2e-6"),
                     ("end_time = 1e-4", "end_time = 1e-2")):
        text = text.replace(old, new)
    path = tmp_path / "soft.toml"
    path.write_text(text)
    case = load_case(path)
    peer = run_case(case, "liggghts", tmp_path / "liggghts")
    assert "soft_particles yes" in (tmp_path / "liggghts" / "deck").read_text()
    assert math.isclose(restitution(case, peer, (1, "floor")), restitution(case, run(case), (1, "floor")),
                        rel_tol=1e-12)


def test_a_hertz_law_no_contact_can_use_is_not_refused():
    """One ball against a floor: a Hertz ball_ball law meets no pair, and YADE runs the case's
    linear wall contacts."""
    from scarab.adapters.registry import get_adapter

    case = load_case(case_path("resting_ball"))
    law = dataclasses.replace(case.ball_ball, normal_stiffness=0.0, normal_damping=0.0, model="hertz",
                              young_modulus=7e10, poisson_ratio=0.3)
    case = dataclasses.replace(case, ball_ball=law)
    assert not case.hertz
    get_adapter("yade").check_supported(case)


@LIGGGHTS
def test_liggghts_runs_the_turned_hertz_box_as_the_native_solver(tmp_path):
    """The paper's 50-ball box with Hertz contacts, turned and shifted so that every wall is
    a LIGGGHTS mesh wall, through its 9143 steps: LIGGGHTS' positions are the native ones to
    round-off (2e-16 m measured) and its ledger measures the same Hertz energies."""
    from scarab.adapters import run_case

    case = rotated(dataclasses.replace(hertz_box(tmp_path), equilibrium=None, relaxation=None))
    native, peer = run(case), run_case(case, "liggghts", tmp_path / "liggghts")
    moved = np.abs(native.positions - case.positions).max()
    assert moved > 1e-4
    assert np.abs(peer.positions - native.positions).max() < 1e-12 * moved
    given = max(abs(native.energy["work_loads"][-1]) + abs(native.energy["work_gravity"][-1]), 1e-300)
    for term in ("elastic_ball_ball", "elastic_ball_wall"):
        assert np.abs(peer.energy[term] - native.energy[term]).max() < 1e-9 * given, term


@LAMMPS
def test_lammps_runs_the_turned_hertz_box_with_its_resets_as_the_native_solver(tmp_path, request):
    """The paper's 50-ball box with Hertz contacts, turned and shifted so that every wall is a
    LAMMPS region wall, with its two relaxation resets (no equilibrium stop: LAMMPS refuses one
    with Hertz pairs): its positions are the turned native ones to round-off (1.7e-16 m
    measured) and its ledger measures the same Hertz energies and relaxation losses. Fix
    wall/gran turns its `damping tsuji` coefficient into Tsuji's alpha at every init, so the
    deck defines the walls again before each reset's `run 0` (without that a bounce after a
    second init ended 2.9e-6 m off)."""
    from scarab.adapters import run_case

    needs_full(request, "the turned box in LAMMPS: 11-30 s (test_compare runs every Hertz case in it)")
    case = rotated(dataclasses.replace(hertz_box(tmp_path), equilibrium=None))
    assert len(case.relaxation.reset_at) == 2 and all(w.axis is None for w in case.walls)
    native, peer = run(case), run_case(case, "lammps", tmp_path / "lammps")
    assert (tmp_path / "lammps" / "deck").read_text().count("wall/gran/region granular hertz/material") == 5 * 3
    moved = np.abs(native.positions - case.positions).max()
    assert moved > 1e-4
    assert np.abs(peer.positions - native.positions).max() < 1e-12 * moved
    given = abs(native.energy["work_loads"][-1]) + abs(native.energy["work_gravity"][-1])
    assert native.energy["removed_by_relaxation"][-1] > 1e-7 * given
    for term in ("elastic_ball_ball", "elastic_ball_wall", "removed_by_relaxation"):
        assert np.abs(peer.energy[term] - native.energy[term]).max() < 1e-11 * given, term


@LAMMPS
def test_lammps_moves_a_lid_onto_hertz_contacts_as_the_native_solver(tmp_path):
    """DEM-03's stack pressed by its moving lid (stacked_lid_press), every contact Hertz's (E
    = 20 MPa, nu = 0.3, e = 0.5): LAMMPS' moving region wall with hertz/material follows the
    native run (5e-20 m of 2.6e-5 m measured) and its ledger books the lid's work alike."""
    from scarab.adapters import run_case

    text = case_path("stacked_lid_press").read_text().split("[[references]]")[0]
    linear = text[text.index("[contact.ball_ball]"):text.index("[gravity]")]
    path = tmp_path / "hertz_lid_press.toml"
    path.write_text(text.replace(linear, '[contact.ball_ball]\nmodel = "hertz"\nyoung_modulus = 2e7\n'
                                         'poisson_ratio = 0.3\nrestitution = 0.5\n\n'))
    case = load_case(path)
    assert case.moving_walls and case.ball_wall.hertz
    native, peer = run(case), run_case(case, "lammps", tmp_path / "lammps")
    moved = np.abs(native.positions - case.positions).max()
    assert moved > 1e-5
    assert np.abs(peer.positions - native.positions).max() < 1e-12 * moved
    work = native.energy["work_walls"][-1]
    assert abs(peer.energy["work_walls"][-1] - work) < 1e-9 * work


@pytest.mark.skipif(shutil.which("yade") is None, reason="yade is not installed")
def test_yade_stops_the_turned_hertz_box_where_the_native_solver_does(tmp_path):
    """The paper's box with Hertz contacts (paper_50_balls_hertz, to its equilibrium stop),
    turned and shifted off every axis (YADE builds its walls as planes in their frame): YADE
    stops at the native step (4200) with the native positions turned, to round-off (3.3e-16 m
    measured), and the native contact forces (its ledger, without the per-step sums that would
    double its time here, is held to the native one unturned in tests/test_yade.py and
    tests/test_compare.py)."""
    from scarab.adapters import run_case

    case = load_case(case_path("paper_50_balls_hertz"))
    native, peer = run(case), run_case(rotated(case), "yade", tmp_path / "yade", ledger=False)
    assert peer.info["equilibrium_reached"] and peer.info["steps"] == native.info["steps"]
    assert np.abs(peer.positions - (native.positions @ TURN.T + SHIFT)).max() < 1e-14
    ours, theirs = dict(zip(native.contacts.keys(), native.contacts.fn)), dict(zip(peer.contacts.keys(), peer.contacts.fn))
    assert ours.keys() == theirs.keys()
    assert max(abs(theirs[k] - ours[k]) for k in ours) < 1e-9 * max(ours.values())
    for term in ("elastic_ball_ball", "elastic_ball_wall", "kinetic"):
        assert np.abs(peer.energy[term] - native.energy[term]).max() < 1e-10 * native.energy["work_loads"][-1], term
