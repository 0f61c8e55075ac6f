"""The exact static equilibrium with Hertz's normal contacts (scarab.equilibrium, issue 18):
a column of balls against its closed-form overlaps, the Hessian against the forces'
derivative, the energy change against exact arithmetic, the paper's box and generated
packings against the native dynamic run, and the invariances."""

import dataclasses
import math
from fractions import Fraction

import numpy as np
import pytest

from scarab import hertz
from scarab.case import load_case
from scarab.case.model import ContactLaw
from scarab.casefile import write_case
from scarab.equilibrium import Statics, _linearised, agreement, has_exact_equilibrium, solve_equilibrium
from scarab.generate import Family, generated_case
from scarab.solver import run
from scarab.timestep import critical_time_step
from scarab.transform import moved, relabelled, rescaled

from conftest import SHIFT, TURN, case_path

E, NU = 2.3e10, 0.25  # Pa, -: the paper's rock


def _column_file(folder, radii, masses, load, floor_stiffness=None, gap=0.0):
    """A case file of balls stacked on a floor along z (radii m, masses kg), gravity and a
    load `load` (N, downwards) on the top ball; Hertz contacts between balls and, unless a
    linear `floor_stiffness` (N/m) is given, with the floor. The balls start `gap` (m) apart."""
    z = np.cumsum(np.concatenate([[radii[0]], radii[:-1] + radii[1:]])) + gap * np.arange(1, len(radii) + 1)
    balls = "\n".join(f"[[balls.list]]\nid = {k + 1}\nposition = [0.0, 0.0, {float(z[k])!r}]\nradius = {float(radii[k])!r}\n"
                      f"mass = {float(masses[k])!r}" for k in range(len(radii)))
    wall = (f"[contact.ball_wall]\nnormal_stiffness = {floor_stiffness!r}\n" if floor_stiffness else "")
    text = f"""[case]
name = "hertz_column"
{balls}
[[walls]]
name = "floor"
points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
[contact.ball_ball]
model = "hertz"
young_modulus = {E!r}
poisson_ratio = {NU!r}
restitution = 0.3
{wall}[gravity]
acceleration = [0.0, 0.0, -9.80665]
[[loads]]
balls = [{len(radii)}]
force = [0.0, 0.0, {-load!r}]
[control]
dt = 1e-7
end_time = 1e-6
[equilibrium]
tolerance = 1e-8
"""
    path = folder / "hertz_column.toml"
    path.write_text(text)
    return path


def _column_heights(radii, masses, load, floor_stiffness=None):
    """The column's centre heights (m) from Hertz's overlaps delta = (W / K)^(2/3), W the
    weight and load each contact carries, K = 4/3 E* sqrt(R*) (a linear floor: W / k)."""
    modulus = E / (2.0 * (1.0 - NU**2))
    carried = np.cumsum((masses * 9.80665)[::-1])[::-1] + load  # N, on the contact below each ball
    floor = (carried[0] / floor_stiffness if floor_stiffness
             else (carried[0] / (4.0 / 3.0 * modulus * math.sqrt(radii[0]))) ** (2.0 / 3.0))
    reduced = radii[:-1] * radii[1:] / (radii[:-1] + radii[1:])
    pairs = (carried[1:] / (4.0 / 3.0 * modulus * np.sqrt(reduced))) ** (2.0 / 3.0)
    return np.cumsum(np.concatenate([[radii[0] - floor], radii[:-1] + radii[1:] - pairs]))


@pytest.mark.parametrize("seed", range(6))
def test_a_hertz_column_stands_on_hertz_overlaps(tmp_path, seed):
    """Drawn columns (2-6 balls, radii over a decade, masses over two, loads from none to 1e4
    times the weight; a linear floor on odd seeds; starting touching or apart): every centre
    at its closed-form height to round-off of the overlaps (1e-12 of them), and every
    contact force the weight it carries."""
    rng = np.random.default_rng(seed)
    count = int(rng.integers(2, 7))
    radii = 10.0 ** rng.uniform(-3.0, -2.0, count)
    masses = 10.0 ** rng.uniform(-4.0, -2.0, count)
    load = float(masses.sum() * 9.80665 * 10.0 ** rng.uniform(-3.0, 4.0))
    floor = 2.3e8 if seed % 2 else None
    path = _column_file(tmp_path, radii, masses, load, floor, gap=(seed % 3) * 1e-3 * radii.min())
    case = load_case(path)
    assert has_exact_equilibrium(case)
    exact = solve_equilibrium(case)
    heights = _column_heights(radii, masses, load, floor)
    overlap = float(radii[0] - heights[0])  # m, the floor's
    assert np.abs(exact.positions[:, :2]).max() == 0.0  # nothing pushes it sideways
    assert np.abs(exact.positions[:, 2] - heights).max() < 1e-12 * overlap + 8 * count * np.finfo(float).eps * heights.max()
    carried = np.cumsum((masses * 9.80665)[::-1])[::-1] + load
    assert np.sort(exact.contacts.fn) == pytest.approx(np.sort(carried), rel=1e-9)


def _hertz_member(seed, family=Family(balls=(10, 40))):
    """A generated packing with Hertz's contacts for its linear springs: K chosen so that
    Hertz's secant stiffness K sqrt(overlap) at the linear solve's mean overlap is k_n (the
    same overlaps, roughly), E from it at the mean R*; the step 0.9 of the critical one."""
    case = generated_case(seed, family)
    mean_overlap = float(np.mean(solve_equilibrium(case).contacts.overlap))
    radius = 0.5 * float(np.mean(case.radii))
    force = case.ball_ball.normal_stiffness / math.sqrt(mean_overlap)  # K, N/m^1.5
    modulus = 0.75 * force / math.sqrt(radius)  # E*
    law = ContactLaw(0.0, 0.0, model="hertz", young_modulus=2.0 * (1.0 - NU**2) * modulus, poisson_ratio=NU,
                     restitution=0.3)
    hertzian = dataclasses.replace(case, ball_ball=law, ball_wall=law)
    dt = 0.9 * critical_time_step(hertzian)
    return dataclasses.replace(hertzian, dt=dt, end_time=case.end_time * max(1.0, dt / case.dt))


def test_the_hessian_is_the_derivative_of_the_hertz_forces():
    """At a generated Hertz packing's equilibrium, moved off it: the exact Hessian times a
    small displacement is minus the change of the net forces (the central difference's
    error falls at least twofold with the displacement's halving: fourfold in exact arithmetic), and the energy
    change of a step is minus the work of the mean force along it."""
    case = _hertz_member(3)
    statics = Statics(case)
    x = solve_equilibrium(case).positions.T.copy()
    x += np.random.default_rng(1).normal(0.0, 1e-3 * float(case.radii.min()), x.shape)
    contacts, state, _, matrix = _linearised(statics, x.T)
    direction = np.random.default_rng(2).normal(size=x.shape)
    errors = []
    for h in (1e-9, 5e-10):
        plus = statics.forces(x + h * direction, contacts)[1]
        minus = statics.forces(x - h * direction, contacts)[1]
        derivative = (plus - minus) / (2.0 * h)
        predicted = -(matrix @ direction.T.ravel()).reshape(-1, 3).T
        errors.append(float(np.abs(derivative - predicted).max() / np.abs(predicted).max()))
    assert errors[0] < 1e-4 and errors[1] < 0.5 * errors[0]
    step = 1e-8 * direction
    middle = statics.forces(x + 0.5 * step, contacts)[1]
    change = statics.energy_change(x, x + step, contacts)
    assert change == pytest.approx(-float(np.vdot(middle, step)), rel=1e-6)


def test_the_hertz_energy_change_keeps_its_digits():
    """2/5 K (d1^(5/2) - d0^(5/2)) from the factored form against exact rational arithmetic
    (square roots of the rounded overlaps), where the overlaps differ by 1e-14 to 1 of
    themselves, and where one of them is open: within a few eps of the change itself (the
    difference of the two powers loses all of them at 1e-14)."""
    rng = np.random.default_rng(0)
    before = 10.0 ** rng.uniform(-8.0, -3.0, 200)
    relative = 10.0 ** rng.uniform(-14.0, 0.0, 200) * rng.choice([-1.0, 1.0], 200)
    change = before * relative
    after = before + change
    change = after - before  # exact in floating point (Sterbenz), as the solver's is exact of its step
    force = np.full(200, 1.3e9)
    got = hertz.energy_change(force, before, after, change)

    def power(d):  # d^(5/2), exactly enough: the root's rational square is d to 1e-40
        root = Fraction(math.sqrt(d))
        for _ in range(3):
            root = (root + Fraction(d) / root) / 2
        return Fraction(d) ** 2 * root

    for k in range(200):
        exact = Fraction(2, 5) * Fraction(float(force[k])) * (power(float(after[k])) - power(float(before[k])))
        assert abs(float(exact) - got[k]) <= 8 * np.finfo(float).eps * abs(float(exact)), k
    opened = hertz.energy_change(force[:3], before[:3], -before[:3], -2.0 * before[:3])
    assert opened == pytest.approx(-0.4 * force[:3] * before[:3] ** 2.5, rel=1e-15)


def test_the_paper_box_with_hertz_contacts_settles_where_the_exact_solve_puts_it():
    """reference_cases/paper_50_balls_hertz.toml: the exact Hertz equilibrium (Newton to
    round-off) and the native run's stop are the same state (2.7e-11 m apart, measured, as
    far as the run is from its own equilibrium); its loaded contacts carry the load's share."""
    case = load_case(case_path("paper_50_balls_hertz"))
    exact = solve_equilibrium(case)
    assert exact.info["residual_per_round_off"] <= 1.0
    dynamic = run(case)
    found = agreement(case, exact, dynamic)
    assert found["verdict"] == "same", found
    assert found["position_m"] < 1e-10
    # the overlaps are Hertz's: each contact's force is K delta^(3/2) of its own overlap
    row = exact.contacts.row_of(31, 46)
    fn, overlap = exact.contacts.fn[row], exact.contacts.overlap[row]
    force, _ = hertz.factors(case.ball_ball, 0.005, 0.01)
    assert fn == pytest.approx(force * overlap**1.5, rel=1e-12)
    assert overlap > 1e-5  # Hertz's, some 20 times the linear springs' 5.5e-6 m


@pytest.mark.parametrize("seed", [0, 1, 3, 6, 7, 8])
def test_a_generated_hertz_packing_converges_and_agrees_with_the_dynamic_run(seed):
    """Generated packings (10-40 balls) with Hertz contacts: the exact answer is at round-off
    and the native run ends in it (or in a zero mode of it), as the linear members do. (Seeds
    2, 4, 5 and 9 agree too, measured, but their runs settle in 0.9-3.3 million steps, 9-28 s.)"""
    case = _hertz_member(seed)
    exact = solve_equilibrium(case)
    dynamic = run(case)
    assert exact.info["residual_per_round_off"] <= 1e3
    assert dynamic.info["equilibrium_reached"]
    found = agreement(case, exact, dynamic)
    assert found["verdict"] in ("same", "zero mode"), found


def test_a_turned_renumbered_or_rescaled_hertz_packing_gives_the_moved_answer(tmp_path):
    """The exact Hertz answer of a generated packing, the scene turned and moved, its balls
    renumbered, or its units changed (mm, g, cs): the moved, renumbered or scaled answer to
    round-off."""
    case = _hertz_member(3)
    base = load_case(write_case(case, tmp_path / "base.toml"))
    exact = solve_equilibrium(base)
    size = float(np.abs(exact.positions).max())
    turned = solve_equilibrium(load_case(write_case(moved(base, TURN, SHIFT), tmp_path / "turned.toml")))
    assert np.abs(turned.positions - (exact.positions @ TURN.T + SHIFT)).max() < 1e-12 * (1.0 + size)
    new_ids = np.random.default_rng(5).permutation(case.n_balls) * 7 + 1000
    order = np.argsort(new_ids)
    again = solve_equilibrium(load_case(write_case(relabelled(base, new_ids), tmp_path / "renumbered.toml")))
    assert np.abs(again.positions - exact.positions[order]).max() < 1e-13 * size
    length, mass, time = 1e3, 1e-3, 1e-2
    scaled = solve_equilibrium(load_case(write_case(rescaled(base, length, mass, time), tmp_path / "mm.toml")))
    assert np.abs(scaled.positions / length - exact.positions).max() < 1e-12 * size
    force_unit = mass * length / time**2
    assert scaled.contacts.fn / force_unit == pytest.approx(exact.contacts.fn, rel=1e-8, abs=1e-9 * exact.contacts.fn.max())
