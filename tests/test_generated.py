"""The exact equilibrium on cases nobody wrote (issue 13): a seeded family of packings
(scarab.generate) and the invariances every answer must keep.

CI runs a sample of small members; `python benchmarks/equilibrium_family.py` runs 200 of
10-2000 balls. A member is made again from its seed (`scarab.generate.generated_case`), so a
seed that fails is its own reproducer.
"""

import dataclasses
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from scarab.case import load_case
from scarab.casefile import write_case
from scarab.equilibrium import Statics, agreement, solve_equilibrium, stop_position_tolerance, stop_tolerances
from scarab.generate import Family, generated_case
from scarab.solver import run
from scarab.transform import moved, relabelled, rescaled

from conftest import CASES, SHIFT, TURN


SMALL = Family(balls=(10, 40))
SEEDS = range(8)
SMALL_CLOSED = Family(balls=(10, 40), closed=True)  # boxes closed by a lid that squeezes the balls
CLOSED_SEEDS = range(4)


def _family_case(seed):
    return generated_case(seed, SMALL)


@pytest.mark.parametrize("family, seed", [(SMALL, seed) for seed in SEEDS]
                         + [(SMALL_CLOSED, seed) for seed in CLOSED_SEEDS],
                         ids=lambda v: ("closed" if v.closed else "open") if isinstance(v, Family) else str(v))
def test_a_generated_case_converges_and_agrees_with_the_dynamic_run(family, seed):
    """The exact answer is an equilibrium at round-off, and the native dynamic run ends as far
    from it as from the equilibrium nearest its own end: they are the same state, or differ
    by a zero mode in which no contact force changes. The run ends within the member's
    position tolerance (what its stop delivers) of that equilibrium, and the tolerance is a
    part of the overlaps (a quarter at most; the generator tightens a stop that would
    deliver more than a fifth), which a position check must resolve; its contact forces
    within the force tolerance its stop delivers, a hundredth of the mean contact force at
    most."""
    case = generated_case(seed, family)
    exact = solve_equilibrium(case)
    dynamic = run(case)
    found = agreement(case, exact, dynamic)
    assert exact.info["residual_per_round_off"] <= 1e3
    assert dynamic.info["equilibrium_reached"]
    assert found["verdict"] in ("same", "zero mode"), found
    assert found["own_position_m"] <= case.tolerances.position < 0.25 * float(np.mean(exact.contacts.overlap))
    assert found["own_force"] <= case.tolerances.equilibrium_force_relative < 1e-2
    assert case.tolerances.force_relative == 1e-6  # against the native run: the codes agree to round-off


@pytest.mark.parametrize("family, seed, pressed", [(SMALL_CLOSED, seed, False) for seed in CLOSED_SEEDS]
                         + [(Family(closed=True), 35, False), (SMALL_CLOSED, 1, True), (SMALL_CLOSED, 2, True)],
                         ids=["small-0", "small-1", "small-2", "small-3", "nearest", "pressed-1", "pressed-2"])
def test_a_closed_box_starts_squeezed_by_its_lid_at_rest(family, seed, pressed, monkeypatch):
    """A closed member starts at an equilibrium under its lid alone (gravity and loads ramp in
    from zero): the net force on every ball is a millionth of the mean contact force, the
    balls overlap by about SQUEEZE_STRAIN of the smallest radius on average, and the lid
    presses on them. Also on seed 35 of the whole range (60 balls), whose lid search finds
    no height within 1.3 of the target squeeze and takes the nearest (SQUEEZE_SPREAD), and
    on small members made to fall back on the lid pressed by a force (no height tried)."""
    import scarab.generate
    from scarab.generate import SQUEEZE_STRAIN

    if pressed:
        monkeypatch.setattr(scarab.generate, "SQUEEZE_ROUNDS", 0)
        monkeypatch.setattr(scarab.generate, "SQUEEZE_SPREAD", 1.0)
    case = generated_case(seed, family)
    unloaded = dataclasses.replace(case, gravity=dataclasses.replace(case.gravity, vector=np.zeros(3)), loads=())
    statics = Statics(unloaded)
    x = np.array(case.positions.T, order="C")
    state, residual = statics.forces(x, statics.candidates(x))
    touching = state.fn > 0.0
    assert np.sqrt((residual**2).sum(0)).max() <= 1e-6 * state.fn[touching].mean()
    assert SQUEEZE_STRAIN / 3.0 <= state.overlap[touching].mean() / case.radii.min() <= 3.0 * SQUEEZE_STRAIN
    start = solve_equilibrium(unloaded)
    assert max(fn for (a, b), fn in zip(start.contacts.keys(), start.contacts.fn) if b == "lid") > 0.0


def test_a_lid_pressed_by_a_force_balances_it_on_a_stack_of_two_balls(tmp_path):
    """The pressed lid (the closed boxes' fall-back where no lid height squeezes as asked) is
    a degree of freedom that carries its force F down: on two balls stacked on the floor,
    with no gravity, every contact then carries F, so the lid stops at 2 R_1 + 2 R_2 -
    2 F / k_wall - F / k_ball, and the balls at their series springs' overlaps."""
    from scarab.case import ContactLaw, Wall
    from scarab.equilibrium import Search, relax
    from scarab.generate import _box_walls, _PressedLid, _template

    radii, k_ball, k_wall, force, side = np.array([0.3, 0.2]), 2.0e6, 5.0e5, 40.0, 4.0
    below = np.array([[side / 2, side / 2, radii[0]], [side / 2, side / 2, 2 * radii[0] + radii[1]]])
    case = dataclasses.replace(
        _template(tmp_path / "stack.toml", 0, Family(closed=True), np.arange(1, 3), _box_walls(side)),
        positions=below, radii=radii, masses=np.ones(2), ball_ball=ContactLaw(k_ball, 0.0),
        ball_wall=ContactLaw(k_wall, 0.0), max_initial_overlap=math.inf)

    def statics_at(height):
        lid = Wall("lid", np.array([0.0, 0.0, height]), np.array([0.0, 0.0, -1.0]))
        return Statics(dataclasses.replace(case, walls=case.walls + (lid,)))

    lid = _PressedLid(statics_at, force)
    start = lid.joined(np.array(below.T, order="C"), float(below[1, 2] + radii[1]))
    x = relax(lid, start, start.copy(), math.inf, Search(), max_steps=20000, tolerance=1e-10, force_scale=force)
    wall_overlap, ball_overlap = force / k_wall, force / k_ball
    expected = [radii[0] - wall_overlap, 2 * radii[0] + radii[1] - wall_overlap - ball_overlap,
                2 * radii.sum() - 2 * wall_overlap - ball_overlap]
    assert x[2] == pytest.approx(expected, abs=1e-8 * wall_overlap)
    assert np.array_equal(x[:2, :2], start[:2, :2])  # nothing pushes them sideways


def test_scarab_generate_writes_a_valid_case_and_refuses_a_bad_range(tmp_path, capsys):
    """`scarab generate SEED --out F` writes the member a later `scarab check` reads, the same
    one the library draws; a ball range that is not MIN:MAX is refused in one line."""
    from scarab.cli import main

    assert main(["generate", "3", "--balls", "10:40", "--closed", "--out", str(tmp_path)]) == 0
    written = load_case(tmp_path / "generated_3_closed.toml")
    assert np.array_equal(written.positions, generated_case(3, SMALL_CLOSED).positions)
    assert main(["check", str(tmp_path / "generated_3_closed.toml")]) == 0
    with pytest.raises(SystemExit) as refused:
        main(["generate", "3", "--balls", "40:10", "--out", str(tmp_path)])
    assert refused.value.code == 2 and "need 2 <= MIN <= MAX" in capsys.readouterr().err


def _box_case(folder, name, side, balls, contacts):
    """A case of `balls` and `contacts` (TOML tables) in an open-topped box of `side` (m)
    under gravity, with an equilibrium stop, written to folder and read back."""
    from scarab.casefile import open_box_walls

    path = folder / f"{name}.toml"
    path.write_text(f"""[case]
name = "{name}"
{balls}
{open_box_walls(side)}
{contacts}
[gravity]
acceleration = [0.0, 0.0, -9.80665]
[control]
dt = 1e-6
end_time = 1e-3
[equilibrium]
tolerance = 1e-8
""")
    return load_case(path)


def test_a_loose_cloud_falls_into_an_equilibrium_through_the_energy_minimisation(tmp_path):
    """Balls dropped from a loose lattice onto a floor over stiff contacts: Newton alone cannot
    follow them (a step along a curved contact is at most about sqrt(2 R overlap) long), so
    the search goes on by FIRE along a stiffness continuation. What it finds is a minimum
    of the potential: every residual at round-off and no direction of negative curvature."""
    case = _box_case(tmp_path, "cloud", 0.05, """[[balls.random]]
count = 20
box = [[0.0, 0.0, 0.0], [0.05, 0.05, 0.1]]
radius = [0.004, 0.008]
density = 2500.0
seed = 3""", """[contact.ball_ball]
normal_stiffness = 1e8""")
    exact = solve_equilibrium(case)
    assert exact.info["relaxation_steps"] > 0 and exact.info["continuation_stiffness_factors"]
    assert exact.info["residual_per_round_off"] <= 1e3
    statics = Statics(case)
    x = np.array(exact.positions.T, order="C")
    contacts = statics.candidates(x)
    state, _ = statics.forces(x, contacts)
    hessian = statics.hessian(contacts, state, state.overlap > 0.0).toarray()
    scale = np.abs(hessian).max()
    assert np.linalg.eigvalsh(hessian).min() > -1e-9 * scale
    assert np.all(exact.positions[:, 2] > 0.0)  # all in the box, none fell through the floor


def test_the_slowest_held_mode_of_a_column_of_two_balls_is_the_spring_chains(tmp_path):
    """Two balls stacked on a floor: the held modes are the vertical ones of the chain floor -
    k_w - ball - k - ball, whose stiffness matrix [[k_w + k, -k], [-k, k]] has the lower
    eigenvalue (k_w + 2k - sqrt(k_w^2 + 4k^2)) / 2; sideways the bottom ball slides freely on
    the frictionless floor and the top one, balanced on it, falls (negative stiffness): no
    overlap holds either."""
    from scarab.equilibrium import slowest_stiffness

    k, k_wall = 3e6, 7e6  # N/m
    ball = "[[balls.list]]\nid = {}\nposition = [0.05, 0.05, {}]\nradius = 0.01\nmass = {}"
    case = _box_case(tmp_path, "column", 0.1, ball.format(1, 0.01, 0.2) + "\n" + ball.format(2, 0.03, 0.1),
                     f"[contact.ball_ball]\nnormal_stiffness = {k}\n[contact.ball_wall]\nnormal_stiffness = {k_wall}")
    expected = (k_wall + 2 * k - math.sqrt(k_wall**2 + 4 * k**2)) / 2
    assert slowest_stiffness(case, solve_equilibrium(case)) == pytest.approx(expected, rel=1e-9)


def test_the_slowest_held_mode_by_shift_invert_is_the_dense_solves():
    """On a member of 93 degrees of freedom with two zero modes (seed 5 of the small family,
    31 balls) the sparse shift-invert search returns the smallest eigenvalue of the whole
    stiffness matrix above the zero modes' cut-off, as a dense solve finds it."""
    from scarab.equilibrium import NULL_STIFFNESS, Statics, _linearised, slowest_stiffness

    case = _family_case(5)
    exact = solve_equilibrium(case)
    hessian = _linearised(Statics(case), exact.positions)[3].toarray()
    values = np.linalg.eigvalsh(hessian)
    held = values[values > NULL_STIFFNESS * hessian.diagonal().max()]
    assert len(values) - len(held) >= 1 and len(values) > 64  # zero modes to pass over; eigsh, not the dense path
    assert slowest_stiffness(case, exact) == pytest.approx(held.min(), rel=1e-6)  # ARPACK: 1.3e-8 here


def _chosen():
    """A small generated case whose static and dynamic answers are the same state (no zero
    mode), for the invariances: seed 3 of the small family, 12 balls."""
    return _family_case(3)


@pytest.fixture(scope="module")
def chosen():
    case = _chosen()
    return case, solve_equilibrium(case), run(case)


def _turn():
    return Rotation.from_euler("zyx", [0.9, -0.4, 2.1]).as_matrix(), np.array([0.3, -1.2, 0.7])


def test_turning_and_moving_a_generated_case_turns_and_moves_its_answers(chosen, tmp_path):
    """A rigid rotation plus translation of the whole scene (balls, walls, gravity, loads),
    written and read back as a file: both answers are the moved ones to round-off of the
    scene's coordinates (1e-12 m), and the position and force tolerances its stop delivers
    are the same."""
    case, exact, dynamic = chosen
    rotation, shift = _turn()
    turned = load_case(write_case(moved(case, rotation, shift), tmp_path / "turned.toml"))
    turned_exact = solve_equilibrium(turned)
    for original, again in ((exact, turned_exact), (dynamic, run(turned))):
        expected = original.positions @ rotation.T + shift
        assert np.abs(again.positions - expected).max() < 1e-12
    assert stop_tolerances(turned, turned_exact) == pytest.approx(stop_tolerances(case, exact), rel=1e-6)


def test_new_ball_ids_give_the_same_answers_relabelled(chosen, tmp_path):
    case, exact, dynamic = chosen
    new_ids = np.random.default_rng(5).permutation(case.n_balls) * 7 + 1000
    relabel = load_case(write_case(relabelled(case, new_ids), tmp_path / "relabelled.toml"))
    order = np.argsort(new_ids)  # ball k of the relabelled case is ball order[k] of the case
    for original, again in ((exact, solve_equilibrium(relabel)), (dynamic, run(relabel))):
        assert np.array_equal(again.ids, new_ids[order])
        assert np.abs(again.positions - original.positions[order]).max() < 1e-12


@pytest.mark.parametrize("length, mass, time", [(1e3, 1e-3, 1e-2), (0.25, 8.0, 2.0)],
                         ids=["mm-g-cs", "powers-of-two"])
def test_consistent_new_units_give_the_scaled_answers(chosen, tmp_path, length, mass, time):
    """Lengths x L, masses x M, times x T, every derived quantity with them: positions come
    out times L and forces times M L / T^2 to round-off (k x 2e-12 m for the forces), the
    position tolerance the stop delivers times L, as the case file's own; by powers of two the
    dynamic run is the same bit for bit, to the same step."""
    case = chosen[0]
    # the base is written as the scaled case is (each wall's points from the same normal), so
    # that by powers of two the two files differ by exactly the scale
    base = load_case(write_case(case, tmp_path / "base.toml"))
    exact, dynamic = solve_equilibrium(base), run(base)
    scaled = load_case(write_case(rescaled(case, length, mass, time), tmp_path / "scaled.toml"))
    force_unit = mass * length / time**2
    for original, again in ((exact, solve_equilibrium(scaled)), (dynamic, run(scaled))):
        assert np.abs(again.positions / length - original.positions).max() < 1e-12
        assert again.contacts.keys() == original.contacts.keys()
        stiffest = max(base.ball_ball.normal_stiffness, base.ball_wall.normal_stiffness)  # N/m
        assert np.abs(again.contacts.fn / force_unit - original.contacts.fn).max() <= stiffest * 2e-12
    position, force = stop_tolerances(scaled, solve_equilibrium(scaled))  # m, and relative to the mean force
    assert (position, force) == pytest.approx((length * stop_position_tolerance(base, exact),
                                               stop_tolerances(base, exact)[1]), rel=1e-6)
    assert scaled.tolerances.position == pytest.approx(length * base.tolerances.position, rel=1e-12)
    if all(math.frexp(v)[0] == 0.5 for v in (length, mass, time)):  # powers of two: exact arithmetic
        again = run(scaled)
        assert again.info["steps"] == dynamic.info["steps"]
        assert np.array_equal(again.positions, dynamic.positions * length)


def test_the_generator_is_reproducible_and_draws_valid_cases(tmp_path):
    """The same seed gives the same case, bit for bit; the written file is a valid case that
    reads back as the same one, and its walls are all off the axes."""
    first, second = _family_case(2), _family_case(2)
    assert np.array_equal(first.positions, second.positions) and first.dt == second.dt
    again = load_case(write_case(first, tmp_path / "g.toml"))
    assert np.array_equal(again.positions, first.positions) and np.array_equal(again.masses, first.masses)
    assert all(wall.axis is None for wall in again.walls)
    assert again.equilibrium is not None and again.name == first.name


PEERS = ("yade", "liggghts", "lammps")


@pytest.fixture(scope="module")
def peer_runs(chosen, tmp_path_factory):
    """The chosen member through each peer, from its file."""
    from scarab.adapters import run_case

    case = chosen[0]
    folder = tmp_path_factory.mktemp("generated_peers")
    return {code: run_case(case, code, folder / code) for code in PEERS}


@pytest.mark.parametrize("family", [SMALL, SMALL_CLOSED], ids=["open", "closed"])
def test_a_generated_case_passes_the_comparison_in_every_code(family, tmp_path):
    """Seed 3, open (12 balls) and closed by its lid (11 balls in six off-axis walls), as a
    user would bring it, through the exact solver, the native solver, YADE, LIGGGHTS and
    LAMMPS: every check of `scarab compare` passes at the case's tolerances."""
    from scarab.api import compare

    case = generated_case(3, family)
    comparison, code = compare(case, ("scarab",) + PEERS, tmp_path / "out", progress=lambda message: None)
    failed = [(c.code, c.name, c.measured, c.tolerance) for c in comparison.checks if c.status == "fail"]
    assert code == 0 and not failed
    assert [run.status for run in comparison.runs] == ["ran"] * (1 + len(PEERS))


KEPT = sorted(p.stem for p in (CASES / "generated").glob("*.toml"))
# 92 balls: 3 minutes through four codes, 42 balls 40 s, 11 balls 33 s: the suite's 10 minutes on 2 cores
# do not hold them; test_a_generated_case_passes_the_comparison_in_every_code runs the family's path
KEPT_FULL_ONLY = {"generated_78_closed", "generated_168_closed", "generated_53_closed"}


@pytest.mark.parametrize("name", KEPT)
def test_a_kept_member_passes_the_comparison_in_every_code(name, tmp_path, request):
    """reference_cases/generated/: members that once broke the generator, a check or a peer
    (each file's header says how), kept as files, whatever the generator makes of their
    seeds now: every check of `scarab compare` passes in the exact solver, the native solver and every peer that can express
    the member (YADE cannot make a ball-wall stiffness above twice the ball-ball one)."""
    from scarab.api import compare

    if name in KEPT_FULL_ONLY and not request.config.getoption("--full"):
        pytest.skip("slow kept member: run with --full")
    case = load_case(CASES / "generated" / f"{name}.toml")
    comparison, code = compare(case, ("scarab",) + PEERS, tmp_path / "out", progress=lambda message: None)
    failed = [(c.code, c.name, c.measured, c.tolerance) for c in comparison.checks if c.status == "fail"]
    assert code == 0 and not failed
    skipped = [run for run in comparison.runs if run.status != "ran"]
    assert all(run.code == "yade" and "not supported by YADE" in run.reason for run in skipped), skipped
    assert {"scarab", "liggghts", "lammps"} <= {run.code for run in comparison.runs if run.status == "ran"}


def test_mesh_walls_of_opposite_normals_share_their_force_by_the_contact_law():
    """LIGGGHTS sums the force of every mesh wall on a ball in one fix; a ball between the
    floor and a lid (opposite normals) cannot be split from that sum by least squares, so
    each wall's share is its contact law's, k_n overlap + c_n approach speed at the half-step
    velocity, and it must add up to the sum LIGGGHTS gave, or the output is refused."""
    from types import SimpleNamespace

    from scarab.adapters.lammps_family import dependent_split
    from scarab.case import ContactLaw

    case = SimpleNamespace(ball_wall=ContactLaw(2.0e6, 30.0), dt=1e-5, damping_may_pull=False)
    up = np.array([0.6, 0.0, 0.8])
    normals = np.array([up, -up]).T  # the floor's and the lid's, into the ball
    overlaps = np.array([3e-6, 1e-6])
    mass, force, velocity_whole = 0.2, 0.5 * up, 1e-3 * up
    half_step = velocity_whole - force * case.dt / (2.0 * mass)
    expected = 2.0e6 * overlaps - 30.0 * (half_step @ normals)
    ball = np.concatenate([[7, mass], np.zeros(3), velocity_whole, force])
    summed = normals @ expected
    assert dependent_split(normals, overlaps, summed, ball, case) == pytest.approx(expected, rel=1e-12)
    with pytest.raises(ValueError, match="not what their contact law gives"):
        dependent_split(normals, overlaps, 1.01 * summed, ball, case)


@pytest.mark.parametrize("peer", PEERS)
@pytest.mark.parametrize("change", ["turned", "relabelled", "rescaled"])
def test_every_peer_keeps_the_invariances(chosen, peer_runs, tmp_path, peer, change):
    """The same transformations through YADE, LIGGGHTS and LAMMPS: the transformed answer to 1e-12 m
    (in the original units)."""
    from scarab.adapters import run_case

    case, original = chosen[0], peer_runs[peer]
    if change == "turned":
        rotation, shift = _turn()
        other, expected, scale = moved(case, rotation, shift), original.positions @ rotation.T + shift, 1.0
    elif change == "relabelled":
        new_ids = np.random.default_rng(5).permutation(case.n_balls) * 7 + 1000
        order = np.argsort(new_ids)
        other, expected, scale = relabelled(case, new_ids), original.positions[order], 1.0
    else:
        other, expected, scale = rescaled(case, 1e3, 1e-3, 1e-2), original.positions * 1e3, 1e3
    again = run_case(load_case(write_case(other, tmp_path / f"{change}.toml")), peer, tmp_path / "run")
    assert np.abs(again.positions - expected).max() / scale < 1e-12
    assert again.info["steps"] == original.info["steps"]  # the same stop, in any frame, numbering or units


@pytest.mark.parametrize("peer", PEERS)
def test_every_peer_stops_at_the_native_step(chosen, peer_runs, peer):
    """The one schedule and criterion on a case nobody wrote: the peer stops where the native
    solver does, with the same unbalanced ratio up to round-off."""
    native, theirs = chosen[2], peer_runs[peer]
    assert native.info["equilibrium_reached"] and theirs.info["equilibrium_reached"]
    assert theirs.info["steps"] == native.info["steps"]
    assert theirs.info["unbalanced_ratio"] == pytest.approx(native.info["unbalanced_ratio"], rel=1e-3)


def test_a_stalled_newton_search_hands_over_to_fire_and_lands_on_the_equilibrium(monkeypatch):
    """Forced to stall at once (a window of one iteration), the search goes through FIRE and
    back to Newton (its window doubling each round) and still ends at an equilibrium that
    the native dynamic run agrees with, to that run's own accuracy."""
    import scarab.equilibrium as equilibrium

    case = generated_case(0, SMALL_CLOSED)
    monkeypatch.setattr(equilibrium, "STALL_WINDOW", 1)
    exact = solve_equilibrium(case)
    assert exact.info["relaxation_steps"] > 0
    assert exact.info["residual_per_round_off"] <= 1e3
    found = agreement(case, exact, run(case))
    assert found["verdict"] in ("same", "zero mode"), found


@pytest.mark.parametrize("variant", ["paper", "generated", "turned", "rescaled"])
def test_dense_and_sparse_damped_steps_reach_the_same_equilibrium(variant, monkeypatch):
    """Below SMALL_MATRIX degrees of freedom the damped steps are dense LAPACK solves;
    forced onto SuperLU's sparse factors the search lands on the same equilibrium, within
    the two answers' own position error estimates (the paper's case, and a closed member
    that goes through FIRE, as drawn, turned and in other units)."""
    import scarab.equilibrium as equilibrium

    case = load_case(CASES / "paper_50_balls.toml") if variant == "paper" else generated_case(0, SMALL_CLOSED)
    if variant == "turned":
        case = moved(case, TURN, SHIFT)
    elif variant == "rescaled":
        case = rescaled(case, 2.0**3, 2.0**-2, 2.0**5)
    dense_steps, original = [], equilibrium.DenseFactors
    monkeypatch.setattr(equilibrium, "DenseFactors", lambda matrix: dense_steps.append(1) or original(matrix))
    dense = equilibrium.solve_equilibrium(case)
    assert dense_steps
    monkeypatch.setattr(equilibrium, "SMALL_MATRIX", 0)
    dense_steps.clear()
    sparse = equilibrium.solve_equilibrium(case)
    assert not dense_steps
    own = dense.info["position_error_estimate_m"] + sparse.info["position_error_estimate_m"]
    size = float(np.abs(case.positions).max() + case.radii.max())
    assert own < 1e-10 * size
    assert np.abs(sparse.positions - dense.positions).max() <= own + 1e-15 * size
