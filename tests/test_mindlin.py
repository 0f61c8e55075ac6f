"""Mindlin's tangential law on Hertz contacts (scarab/hertz.py, scarab/tangential.py):
k_t = 8 G* sqrt(R* delta) on the incremental shear stretch, as LIGGGHTS' `model hertz
tangential history`. Against independent references (Maw, Barber & Fawcett's gross sliding,
the law's own force ratio of a sticking link), the ledger's stiffening term and its closure
at second order, the time-step estimate, invariances on drawn scenes, both kernels and
threads, LIGGGHTS."""

import dataclasses
import math
import shutil

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from scarab import hertz
from scarab.case import load_case
from scarab.case.variants import with_time_step
from scarab.casefile import write_case
from scarab.checks import check_references
from scarab.errors import NotSupportedError
from scarab import solver
from scarab.solver import run
from scarab.stepping import LIBRARY
from scarab.timestep import critical_time_step
from scarab.transform import moved, rescaled

from conftest import assert_runs_agree, case_path

COMPILED = pytest.mark.skipif(LIBRARY is None, reason="the compiled kernel is not built")
LIGGGHTS = pytest.mark.skipif(shutil.which("liggghts") is None, reason="liggghts is not installed")


def _with(case, **law):
    """`case` with both contact kinds' law changed by `law`."""
    return dataclasses.replace(case, ball_ball=dataclasses.replace(case.ball_ball, **law),
                               ball_wall=dataclasses.replace(case.ball_wall, **law))


def _oblique(vt, friction, restitution=1.0, dt=None):
    """The reference impact on a floor (hertz_oblique_impact) at v_t = vt (m/s), v_n = 1 m/s,
    the law's friction and restitution, traced every step, at step dt (s, None: the case's)."""
    case = load_case(case_path("hertz_oblique_impact"))
    case = dataclasses.replace(_with(case, friction=friction, restitution=restitution),
                               velocities=np.array([[vt, 0.0, -1.0]]), trace_every=1, energy_every=1)
    return case if dt is None else with_time_step(case, dt)


def test_shear_modulus_is_liggghts_geff():
    """G* of one material, 1/G* = 2 (2 - nu)(1 + nu)/E + the same (LIGGGHTS' Geff), and k_t =
    8 G* sqrt(R* delta); for nu = 0.3, G*/E* = (1 - nu) / (2 (2 - nu)) = 0.2059."""
    law = load_case(case_path("hertz_oblique_impact")).ball_ball
    young, nu = law.young_modulus, law.poisson_ratio
    geff = 1.0 / (2.0 * (2.0 - nu) * (1.0 + nu) / young + 2.0 * (2.0 - nu) * (1.0 + nu) / young)
    assert math.isclose(hertz.shear_modulus(law), geff, rel_tol=1e-15)
    assert math.isclose(hertz.shear_modulus(law) / hertz.effective_modulus(law), 0.7 / 3.4, rel_tol=1e-15)
    assert math.isclose(float(hertz.shear_factors(law, 0.004)) * math.sqrt(1e-6), 8.0 * geff * math.sqrt(4e-9),
                        rel_tol=1e-14)
    assert float(hertz.shear_factors(dataclasses.replace(law, friction=0.0), 0.004)) == 0.0


@pytest.mark.parametrize("kernel", ["numpy", "compiled"])
def test_gross_sliding_impact_meets_maw_barber_fawcett(kernel):
    """At v_t / v_n = 3 and mu = 0.1 the contact slides throughout (the case file says why):
    the tangential impulse is mu times the normal one to round-off (measured 6e-14), the
    rebound Hertz's elastic one, and the case's references hold."""
    if kernel == "compiled" and LIBRARY is None:
        pytest.skip("the compiled kernel is not built")
    case = load_case(case_path("hertz_oblique_impact"))
    result = run(case, kernel=kernel)
    assert result.info["kernel"] == kernel
    checks = check_references(case, result)
    assert checks and all(c.passed for c in checks), [(c.name, c.measured, c.expected) for c in checks]
    (vx, vy, vz), v0 = result.velocities[0], case.velocities[0]
    assert abs((v0[0] - vx) / (vz - v0[2]) - 0.1) < 1e-12
    assert abs(vz - 1.0) < 1e-9 and vy == 0.0
    # the spin is short of 5/2 mu (2 v_n) / R by the lever R - overlap/2: less than the
    # peak overlap over 2 R (1.1e-3), more than nothing
    assert 0.0 < 1.0 - result.spins[0][1] / 50.0 < 2.26e-5 / 0.02


def test_a_sticking_link_carries_what_mindlin_stiffness_gives():
    """A shallow impact (v_t / v_n = 0.1, mu = 1) sticks from its first touch: its stretch is
    v_t t and its overlap v_n t, so F_t / F_n = 8 G* sqrt(R* delta) v_t t / (4/3 E* sqrt(R*)
    delta^1.5) = 6 G*/E* v_t / v_n, whatever the overlap: the ball's net force over its first
    contact steps. It drifts as the force slows and turns the ball (2e-4 by the 50th step);
    measured 4.4e-6 at the 10th."""
    case = _oblique(0.1, 1.0)
    trace = run(case).trace
    fx, fz = trace[:, 8], trace[:, 10]
    touching = np.flatnonzero(fz > 0.0)
    law = case.ball_ball
    expected = -6.0 * hertz.shear_modulus(law) / hertz.effective_modulus(law) * 0.1
    ratios = fx[touching[5:11]] / fz[touching[5:11]]
    assert np.abs(ratios / expected - 1.0).max() < 2e-5
    # with k_t fixed at its first-step value the ratio would fall as delta^(-1/2): 100 times off here
    assert fz[touching[10]] > 10.0 * fz[touching[0]]


def _balance(case):
    """(max |balance error|, max |shear_stiffening|) over the run, relative to the energy put in."""
    energy = run(case).energy
    given = energy["kinetic"][0]
    return np.abs(energy["balance_error"]).max() / given, np.abs(energy["shear_stiffening"]).max() / given


@pytest.mark.parametrize("vt, restitution", [(0.3, 1.0), (0.3, 0.5), (3.0, 0.5)])
def test_ledger_closes_at_second_order_with_mindlin_springs(vt, restitution):
    """An oblique impact that sticks and then slips (v_t / v_n = 0.3, mu = 0.3: the sticking
    ratio 6 G*/E* v_t / v_n = 0.37 exceeds mu from the start only at the third case's angle),
    undamped and damped: the balance error falls four times a halving of dt from 2e-7 s
    (measured undamped 1.11e-5, 2.82e-6, 7.10e-7 of the energy given). The stiffening term is
    what keeps it closed: it reaches 1.1e-2 of that energy, a thousand times the error."""
    errors, stiffening = zip(*[_balance(_oblique(vt, 0.3, restitution, dt)) for dt in (2e-7, 1e-7, 5e-8)])
    orders = [math.log2(errors[0] / errors[1]), math.log2(errors[1] / errors[2])]
    assert all(1.8 < order < 2.2 for order in orders), (orders, errors)
    assert errors[-1] < 1e-6
    assert min(stiffening) > 30.0 * errors[0], (stiffening, errors)


def test_without_friction_the_ledger_has_no_stiffening_column():
    """The term is only where a scene has Mindlin springs: a frictionless Hertz impact and a
    linear frictional one keep the ledgers they had."""
    frictionless = run(load_case(case_path("hertz_wall_impact"))).energy
    linear = run(load_case(case_path("oblique_impact"))).energy
    assert "shear_stiffening" not in frictionless and "elastic_shear" not in frictionless
    assert "shear_stiffening" not in linear and "elastic_shear" in linear
    result = run(load_case(case_path("hertz_oblique_impact")))
    assert "mindlin" in result.info["active_effects"] and "shear_stiffening" in result.energy
    # one ball on a linear frictional floor: its frictional Hertz ball_ball law meets no pair
    case = load_case(case_path("oblique_impact"))
    case = dataclasses.replace(case, ball_ball=dataclasses.replace(case.ball_ball, normal_stiffness=0.0, model="hertz",
                                                                   young_modulus=7e10, poisson_ratio=0.3, friction=0.2))
    assert case.ball_ball.mindlin and not case.mindlin
    result = run(case)
    assert "mindlin" not in result.info["active_effects"] and "shear_stiffening" not in result.energy
    assert np.array_equal(result.positions, run(load_case(case_path("oblique_impact"))).positions)


def test_critical_step_counts_mindlin_stiffness():
    """Before the impact the estimate is the leapfrog limit of one contact at the impact's
    overlap delta, now with the shear spring beside the normal one: w^2 = (2 E* + (1 + m R^2 /
    I) 8 G*) sqrt(R delta) / m (the linear law's k_t enters the same way)."""
    case = load_case(case_path("hertz_oblique_impact"))
    law, mass, radius = case.ball_ball, case.masses[0], case.radii[0]
    modulus, shear = hertz.effective_modulus(law), hertz.shear_modulus(law)
    speed = float(np.linalg.norm(case.velocities[0]))
    delta = (15.0 * mass * speed**2 / (16.0 * modulus * math.sqrt(radius))) ** 0.4
    turning = 1.0 + mass * radius**2 / case.inertias[0]
    expected = 2.0 / math.sqrt((2.0 * modulus + turning * 8.0 * shear) * math.sqrt(radius * delta) / mass)
    assert math.isclose(critical_time_step(case), expected, rel_tol=1e-9)
    frictionless = critical_time_step(_with(case, friction=0.0))
    assert math.isclose(frictionless / expected, math.sqrt(1.0 + turning * 4.0 * shear / modulus), rel_tol=1e-9)


SCENE = """
[case]
name = "mindlin_scene"
[[balls.random]]
count = {count}
box = [[0.0, 0.0, 0.0], [0.03, 0.03, 0.05]]
radius = [0.004, 0.006]
density = 2500.0
seed = {seed}
[[walls]]
name = "floor"
points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
[[walls]]
name = "side"
points = [[{px}, {py}, 0.0], [{px}, {py}, 1.0], [{qx}, {qy}, 0.0]]
[contact.ball_ball]
{law}friction = {friction}
[contact.ball_wall]
{law}friction = {wall_friction}
[gravity]
acceleration = [{gx}, {gy}, -9.80665]
[control]
dt = 1e-5
end_time = 0.05
[output]
trace_balls = [1, 2]
trace_every = 100
"""


def mindlin_scene(seed, folder):
    """A seeded frictional Hertz scene: 5-12 balls dropped into the corner of a floor and a
    side wall (drawn normal), under gravity tilted towards the side (0.3 g), with drawn materials
    (E 1e6-1e7 Pa, nu 0-0.45), restitution, and friction (the walls' may be 0: Hertz pairs
    on a frictionless floor)."""
    rng = np.random.default_rng(seed)
    angle = rng.uniform(0.0, 2.0 * np.pi)
    law = (f'model = "hertz"\nyoung_modulus = {rng.uniform(1e6, 1e7)!r}\npoisson_ratio = {rng.uniform(0.0, 0.45)!r}\n'
           f'restitution = {rng.uniform(0.3, 1.0)!r}\n')
    values = dict(count=int(rng.integers(5, 13)), seed=seed, law=law,
                  friction=float(rng.uniform(0.1, 0.8)), wall_friction=float(rng.choice([0.0, 0.5])),
                  gx=-3.0 * math.cos(angle), gy=-3.0 * math.sin(angle))
    # the side wall's inward normal (cos, sin, 0), 3 cm from the box's axis
    px, py = 0.015 - 0.03 * math.cos(angle), 0.015 - 0.03 * math.sin(angle)
    values.update(px=px, py=py, qx=px + math.sin(angle), qy=py - math.cos(angle))
    path = folder / f"scene_{seed}.toml"
    path.write_text(SCENE.format(**values))
    return load_case(path)


@pytest.mark.parametrize("seed", range(4))
def test_drawn_mindlin_scenes_turn_renumber_and_rescale_as_they_should(tmp_path, seed, monkeypatch):
    """Each drawn scene, turned rigidly (and shifted), run in another numbering of its balls,
    and in other units (powers of four: L 16, M 4, T 1/4, which keep the scale of every square
    root, the compiled kernel's sqrt(2 E*) sqrt(m*) among them, exact): the turned run ends at
    the turned positions to round-off (measured 9e-16 to 4.9e-15 m), the renumbered one at the
    same ones, the rescaled one bit for bit scaled; the ledger closes (measured 5.8e-6 to
    2.8e-5 of the energy put in, at dt = 1e-5 s through impacts)."""
    case = load_case(write_case(mindlin_scene(seed, tmp_path), tmp_path / "base.toml"))
    base = run(case)
    assert "mindlin" in base.info["active_effects"]
    moved_most = np.abs(base.positions - case.positions).max()
    assert moved_most > 5e-3  # m: the balls fell, met and rolled
    energy = base.energy
    put_in = energy["work_gravity"][-1] + energy["kinetic"][0]
    assert np.abs(energy["balance_error"]).max() < 1e-3 * put_in
    turn, shift = Rotation.from_rotvec([0.4, -0.9, 1.3]).as_matrix(), np.array([0.3, -0.2, 0.1])
    turned = run(load_case(write_case(moved(case, turn, shift), tmp_path / "turned.toml")))
    assert np.abs(turned.positions - (base.positions @ turn.T + shift)).max() < 1e-10
    shuffled = np.random.default_rng(seed).permutation(case.n_balls)
    monkeypatch.setattr(solver, "numbering_for", lambda c: shuffled)
    assert_runs_agree(case, base, solver.run(case), positions=1e-13, rest=1e-9)
    monkeypatch.undo()
    scaled = run(load_case(write_case(rescaled(case, 16.0, 4.0, 0.25), tmp_path / "scaled.toml")))
    assert np.array_equal(scaled.positions, base.positions * 16.0)
    assert np.array_equal(scaled.energy["shear_stiffening"], energy["shear_stiffening"] * 4.0 * 16.0**2 / 0.25**2)


@COMPILED
@pytest.mark.parametrize("seed", range(2))
def test_compiled_kernel_runs_mindlin_as_the_numpy_one(tmp_path, seed):
    """The compiled kernel's Mindlin springs (k_t = 8 G* sqrt(R*) sqrt(delta) per contact, the
    previous overlap from the last evaluation, carried over rebuilds) against the NumPy
    reference on drawn scenes and the reference impact: to round-off, the ledger's terms too."""
    for case in (mindlin_scene(seed, tmp_path), load_case(case_path("hertz_oblique_impact"))):
        ref, fast = run(case, kernel="numpy"), run(case)
        assert (ref.info["kernel"], fast.info["kernel"]) == ("numpy", "compiled")
        assert ref.info["neighbour_rebuilds"] > 0 or case.n_balls == 1
        assert_runs_agree(case, ref, fast)


@LIGGGHTS
@pytest.mark.parametrize("name", ["impact", "scene"])
def test_liggghts_model_hertz_tangential_history_follows_the_native_run(tmp_path, name):
    """LIGGGHTS' `model hertz tangential history` (tangential_damping off) is the native law:
    the reference impact to round-off (measured: positions 9e-19 m, velocities 7e-15 m/s,
    spins 9e-14 rad/s) and its references; a drawn scene of Hertz pairs and walls with friction
    (measured: positions 3.5e-16 m, velocities 7.6e-14 m/s, spins 1.1e-11 of 26 rad/s: the
    order of the sums and LIGGGHTS' sqrt(R* delta) for the native sqrt(R*) sqrt(delta), grown
    over 5000 steps of impacts). Its ledger's shear terms, the stiffening among them, are NaN
    (the deck dumps no shear stretch), so is its balance."""
    from scarab.adapters import run_case

    case = load_case(case_path("hertz_oblique_impact")) if name == "impact" else mindlin_scene(1, tmp_path)
    native, peer = run(case), run_case(case, "liggghts", tmp_path / "liggghts")
    size = np.abs(native.positions).max()
    assert np.abs(peer.positions - native.positions).max() < 1e-13 * size
    assert np.abs(peer.velocities - native.velocities).max() < 1e-10 * np.abs(native.velocities).max()
    assert np.abs(peer.spins - native.spins).max() < 1e-10 * np.abs(native.spins).max()
    assert np.abs(peer.trace[:, 2:5] - native.trace[:, 2:5]).max() < 1e-13 * size
    assert list(peer.energy) == list(native.energy)
    for term in ("shear_stiffening", "elastic_shear", "dissipated_friction", "balance_error"):
        assert np.all(np.isnan(peer.energy[term])), term
    if name == "impact":
        checks = check_references(case, peer)
        assert checks and all(c.passed for c in checks)


def test_liggghts_refuses_a_static_coefficient_on_hertz():
    """LIGGGHTS' tangential history has one Coulomb coefficient: a Hertz law with
    static_friction != friction is refused, saying so; YADE and LAMMPS refuse frictional Hertz,
    each saying why."""
    from scarab.adapters.registry import get_adapter

    case = load_case(case_path("hertz_oblique_impact"))
    with pytest.raises(NotSupportedError, match="static_friction 0.2 different from friction 0.1"):
        get_adapter("liggghts").check_supported(_with(case, static_friction=0.2))
    get_adapter("liggghts").check_supported(_with(case, static_friction=0.1))
    with pytest.raises(NotSupportedError, match="model hertz tangential history has one Coulomb coefficient"):
        get_adapter("liggghts").check_supported(_with(case, static_friction=0.2))
    for peer, reason in (("yade", "Hertz ball-wall contacts with friction"), ("lammps", "shear springs or friction")):
        for variant in (case, _with(case, static_friction=0.2)):  # refused for the tangential law, not mu_s
            with pytest.raises(NotSupportedError, match=reason):
                get_adapter(peer).check_supported(variant)
