"""What is particular to the YADE adapter and its driver (the shared physics tests are in
test_peer_codes.py). The driver's pure helpers are tested without YADE, with stand-ins for
its Vector3 and Matrix3; the rest needs yade on PATH."""

import dataclasses
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import scarab.adapters.yade_driver as driver
from scarab.adapters import run_case
from scarab import hertz
from scarab.adapters.yade import (CASE_FILE, SCRIPT, WALL_RADIUS_SHARE, YadeAdapter, measured_columns, render_bare_script,
                                  render_script, run_bare_script)
from scarab.case import ContactLaw, Ramp, Wall, load_case
from scarab.checks import check_references
from scarab.columns import ledger_columns
from scarab.errors import NotSupportedError
from scarab.schedule import schedule_of, unbalanced_ratio
from scarab.solver import run
from scarab.tomlschema import NAME_PATTERN
from scarab.transform import moved

from conftest import case_path

needs_yade = pytest.mark.skipif(shutil.which("yade") is None, reason="yade is not installed (.ci/install installs it)")


# ----------------------------------------------------------------------------- the driver, without YADE
class Vector3:
    """A stand-in for YADE's Vector3: the arithmetic the driver's pure helpers use."""

    def __init__(self, *xyz):
        self.v = np.array(xyz[0].v if len(xyz) == 1 else xyz, dtype=float)

    def __add__(self, other):
        return Vector3(*(self.v + other.v))

    def __sub__(self, other):
        return Vector3(*(self.v - other.v))

    def __mul__(self, k):
        return Vector3(*(self.v * k))

    __rmul__ = __mul__

    def __truediv__(self, k):
        return Vector3(*(self.v / k))

    def __getitem__(self, i):
        return float(self.v[i])

    def dot(self, other):
        return float(self.v @ other.v)

    def squaredNorm(self):
        return self.dot(self)


class Matrix3:
    """A stand-in for YADE's Matrix3: nine numbers row by row, times a Vector3."""

    def __init__(self, *rows):
        self.m = np.array(rows, dtype=float).reshape(3, 3)

    def __mul__(self, vector):
        return Vector3(*(self.m @ vector.v))


def test_the_driver_imports_and_compiles_without_yade():
    """A plain module: importing it imports no YADE, and Debian's Python, which runs it
    inside yade, compiles it."""
    assert "yade" not in sys.modules and callable(driver.main)
    source = Path(driver.__file__)
    compile(source.read_text(), str(source), "exec")
    debian = shutil.which("python3.11", path="/usr/bin")
    if debian is not None:
        done = subprocess.run([debian, "-c", "import ast, sys; ast.parse(open(sys.argv[1]).read())", str(source)])
        assert done.returncode == 0


def test_the_drivers_ramp_is_the_cases():
    """The driver's ramp factor equals scarab.case.Ramp.factor bit for bit, at whole steps
    and at the times between them, for ramps that end on a step and between steps."""
    for ramp_time in (0.0, 0.01, 0.0100000001, 3e-5):
        ramp = Ramp(np.zeros(3), ramp_time)
        for t in np.concatenate([np.arange(0, 12000) * 1e-6, np.arange(0, 12000) * 1.75e-6]):
            assert driver.ramp(float(t), ramp_time) == ramp.factor(float(t))


def test_numbers_are_written_with_every_digit():
    assert driver.full_precision(0.1) == "0.1" and driver.full_precision(1 / 3) == repr(1 / 3)
    assert driver.full_precision(7) == "7" and float(driver.full_precision(np.float64(2) ** 0.5)) == 2 ** 0.5
    assert driver.csv_text(["a", "b"], [(1, 0.5), ("floor", -0.0)]) == "a,b\n1,0.5\nfloor,-0.0\n"


def test_the_frame_turns_back_into_the_cases_coordinates():
    """turned(frame, v) is frame * v, the frame's rows (case_data's `frame`) row by row."""
    rotation = Rotation.from_euler("xyz", [0.3, -0.7, 1.1]).as_matrix()
    frame = Matrix3(*rotation.T.ravel())
    v = Vector3(0.1, -0.2, 0.3)
    assert np.allclose(driver.turned(frame, v).v, rotation.T @ v.v, rtol=0, atol=1e-16)
    assert driver.turned(None, v) is v


def test_the_equilibrium_criterion_is_the_schedules():
    """equilibrium_ratio is scarab.schedule.unbalanced_ratio: largest net force over the mean
    elastic force of the contacts that overlap (inf without any)."""
    rng = np.random.default_rng(5)
    forces, elastic = rng.normal(size=(3, 20)), rng.uniform(1.0, 2.0, 30)
    overlap = np.where(rng.uniform(size=30) > 0.3, 1e-6, -1e-6)
    largest = max(float(np.linalg.norm(forces[:, b])) for b in range(20))
    ours = driver.equilibrium_ratio(largest, list(elastic[overlap > 0]))
    assert ours == pytest.approx(unbalanced_ratio(forces, elastic, overlap), rel=1e-15)
    assert driver.equilibrium_ratio(1.0, []) == math.inf == unbalanced_ratio(forces, elastic, -np.abs(overlap))


def test_ledger_sums_that_need_no_engine():
    masses, vs = [2.0, 0.5], [Vector3(1.0, 0.0, 0.0), Vector3(0.0, 2.0, 2.0)]
    assert driver.kinetic(masses, vs) == 1.0 + 2.0 and driver.rotational([4.0], [Vector3(0.0, 0.0, 0.5)]) == 0.5
    # a load of 10 N ramped over 2 s, on a ball moving at 1 m/s along it, over the step 0.5 s -> 1 s
    loaded = [(SimpleNamespace(vel=Vector3(1.0, 0.0, 0.0)), Vector3(10.0, 0.0, 0.0))]
    assert driver.load_work([(2.0, loaded)], 0.5, 1.0, 0.5) == pytest.approx(10 * 0.375 * 0.5)
    # the gravity ramp's Abel sum: (dt / T) sum m g . (x - x_0)
    g, x, x0 = Vector3(0.0, 0.0, -10.0), [Vector3(0.0, 0.0, -0.5)], [Vector3(0.0, 0.0, 0.0)]
    assert driver.gravity_ramp_correction(1e-3, 0.1, g, [2.0], x, x0) == pytest.approx(0.01 * 2.0 * 5.0)


def _contact(Fn, Fv, cn):
    return SimpleNamespace(phys=SimpleNamespace(Fn=Fn, Fv=Fv, cn=cn))


@pytest.mark.parametrize("cn_walls", [3.0, 5.0], ids=["one-cn", "two-cn"])
def test_dashpot_work_books_the_clamp(cn_walls):
    """Fv^2/cn dt per contact (midpoint rule), -Fn Fv/cn dt where the clamp acts (Fn + Fv < 0),
    in both branches (one cn for all contacts, or each contact's own)."""
    contacts = [_contact(4.0, 2.0, 3.0), _contact(1.0, -3.0, 3.0), _contact(4.0, -1.0, 3.0)]
    expected = (4.0 + 3.0 + 1.0) / 3.0 * 1e-3
    assert driver.dashpot_work(contacts, 1e-3, 3.0, cn_walls) == pytest.approx(expected, rel=1e-15)
    assert driver.dashpot_work(contacts, 1e-3, 0.0, 0.0) == 0.0


def test_contacts_are_ordered_as_the_native_solvers():
    rows = [(2, "floor"), (1, "wall"), (2, 3), (1, 7), (1, "floor"), (1, 2)]
    assert sorted(rows, key=driver.contact_order) == [(1, 2), (1, 7), (1, "floor"), (1, "wall"), (2, 3), (2, "floor")]


def test_the_hook_wakes_at_its_next_work():
    assert driver.next_call(10, True, 100, [50, 7], None) == 11
    assert driver.next_call(10, False, 100, [50, 7], None) == 14
    assert driver.next_call(10, False, 100, [50, 7], 12) == 12
    assert driver.next_call(98, False, 100, [50, 70], None) == 100


def test_relaxation_windows_reset_at_the_schedules_steps(paper_case):
    """Driven with the schedule's windows, the driver resets at the schedule's resets, each to
    the mean of the positions over its window (previous reset or average_from, reset]."""
    schedule = schedule_of(paper_case)
    relaxation = driver.Relaxation(schedule.windows(), Vector3)
    ball = SimpleNamespace(pos=None)
    resets, means = [], []
    for n in range(schedule.end + 1):
        ball.pos = Vector3(float(n), 0.0, 0.0)
        if relaxation.average(n, [ball]):
            resets.append(n)
            means.append(relaxation.take_mean()[0][0])
    assert tuple(resets) == schedule.resets and relaxation.done() and relaxation.next_start() is None
    starts = [schedule.average_from] + list(schedule.resets[:-1])
    assert means == [np.mean(np.arange(a + 1, r + 1)) for a, r in zip(starts, schedule.resets)]


def test_the_command_line_and_the_case_file(tmp_path):
    assert driver.arguments(["out", "case.json", "--no-energy"]) == ("out", "case.json", False)
    assert driver.arguments(["out", "case.json"]) == ("out", "case.json", True)
    with pytest.raises(SystemExit):
        driver.arguments(["case.json"])
    (tmp_path / "other.json").write_text('{"format": "something else"}')
    with pytest.raises(ValueError, match="scarab-yade-case"):
        driver.read_case(tmp_path / "other.json")


# ----------------------------------------------------------------------------- the case file
def _leaves(value):
    if isinstance(value, dict):
        for key, item in value.items():
            yield key
            yield from _leaves(item)
    elif isinstance(value, list):
        for item in value:
            yield from _leaves(item)
    else:
        yield value


def test_case_file_holds_only_validated_numbers_and_names(paper_case):
    """The case file is JSON data: finite numbers, booleans, null and names (safe identifiers
    or the fixed format and mode words); the schedule's steps as scarab.schedule gives them."""
    data = json.loads(render_script(paper_case))
    assert data["name"] == "paper_50_balls" and data["dt"] == 1.75e-06 and data["mode"] == "harness"
    for leaf in _leaves(data):
        assert leaf is None or isinstance(leaf, (bool, int)) or (isinstance(leaf, float) and math.isfinite(leaf)) \
            or leaf == driver.CASE_FORMAT or NAME_PATTERN.match(leaf), leaf
    assert [w["name"] for w in data["planes"]] == paper_case.wall_names() and data["facets"] == []
    schedule = schedule_of(paper_case)
    assert data["steps"] == {"end": schedule.end, "ramps_end": schedule.ramps_end,
                             "windows": [list(w) for w in schedule.windows()],
                             "checks": {"first": schedule.checks().start, "every": schedule.checks().step}}
    assert data["ledger_columns"] == measured_columns(False) == ledger_columns()[:-1]


def test_a_hostile_name_cannot_reach_the_case_file(paper_case):
    hostile = dataclasses.replace(paper_case, name='x"); import os; os.system("touch /tmp/pwned") #')
    with pytest.raises(NotSupportedError, match="not a safe identifier"):
        render_script(hostile)


def test_case_file_gives_each_contact_type_its_shear_law():
    """With shear springs every wall is a facet, ks goes in series like kn, and each friction
    angle is the double whose tan is the case's mu exactly (the driver checks phys values)."""
    case = load_case(case_path("paper_50_balls_friction"))
    data = json.loads(render_script(case))
    assert data["shear"] and data["planes"] == [] and [f["name"] for f in data["facets"]] == case.wall_names()
    assert data["materials"]["ball"]["ks"] == data["materials"]["wall"]["ks"] == 230000000.0
    assert math.tan(data["friction_angle"]["ball_ball"]) == 0.5
    assert data["ledger_columns"] == measured_columns(True) == [c for c in ledger_columns(rotation=True)
                                                                 if c != "balance_error"]


def test_walls_at_other_angles_stay_facets(paper_case):
    """A wall neither parallel nor perpendicular to the others: no frame makes every wall
    normal to an axis, so the off-axis wall is one large facet in the case's coordinates."""
    tilted = np.array([math.cos(math.radians(60.0)), 0.0, math.sin(math.radians(60.0))])
    walls = tuple(Wall(w.name, w.point, tilted) if w.name == "x_min" else w for w in paper_case.walls)
    data = json.loads(render_script(dataclasses.replace(paper_case, walls=walls)))
    assert data["frame"] is None and [f["name"] for f in data["facets"]] == ["x_min"]
    assert {"name": "bottom", "axis": 2, "sense": 1, "position": 0.0, "motion": None} in data["planes"]


# ----------------------------------------------------------------------------- runs in YADE
@needs_yade
def test_pulling_dashpot_is_refused_before_running(tmp_path):
    case = load_case(case_path("head_on_c14"))
    with pytest.raises(NotSupportedError, match="not supported by YADE: damping_may_pull"):
        run_case(case, "yade", tmp_path / "refused")
    assert not (tmp_path / "refused" / SCRIPT).exists()


@needs_yade
@pytest.mark.skipif(shutil.which("yade-longdouble") is None, reason="yade-longdouble is not installed")
def test_long_double_run_keeps_its_digits(tmp_path):
    """yade-longdouble follows the parabola too; its own files keep more than 17 digits."""
    case = load_case(case_path("free_fall"))
    result = run_case(case, "yade", tmp_path / "ld", precision="longdouble")
    assert result.info["precision"] == "longdouble" and result.info["executable"].endswith("yade-longdouble")
    assert all(c.passed for c in check_references(case, result))
    raw = (tmp_path / "ld" / "yade_output" / "trace.csv").read_text().splitlines()[2]
    assert max(len(v) for v in raw.split(",")) > 19  # 0.00050000000000000001: long double digits


MU, G, U0, R = 0.3, 9.80665, 1.0, 0.01  # the sliding ball's friction, gravity, initial speed, radius


@pytest.fixture(scope="module")
def sliding(tmp_path_factory):
    """The sliding ball in YADE and natively."""
    if shutil.which("yade") is None:
        pytest.skip("yade is not installed (.ci/install installs it)")
    case = load_case(case_path("sliding_ball"))
    folder = tmp_path_factory.mktemp("yade_sliding")
    return run_case(case, "yade", folder), run(case), folder


def test_yade_slides_into_rolling_as_the_analytical_answer(sliding):
    """Friction decelerates at mu g until the ball rolls at 5 u0/7, at t = 2 u0/(7 mu g)."""
    result, _, _ = sliding
    tr = result.trace_of(1)
    t, vx = tr["t"], tr["vx"]
    slope, intercept = np.polyfit(t[(t > 0.02) & (t < 0.08)], vx[(t > 0.02) & (t < 0.08)], 1)
    assert slope == pytest.approx(-MU * G, rel=1e-9)
    rolling_speed = vx[t > 0.12].mean()
    assert rolling_speed == pytest.approx(5.0 * U0 / 7.0, rel=1e-4)
    assert (rolling_speed - intercept) / slope == pytest.approx(2.0 * U0 / (7.0 * MU * G), rel=1e-3)
    assert result.spins[0, 1] == pytest.approx(result.velocities[0, 0] / R, rel=2e-3)  # w_y = v / R
    assert result.energy["dissipated_friction"][-1] == pytest.approx(2.0 / 7.0 * 0.5 * 0.02 * U0 ** 2, rel=1e-4)


def test_yade_follows_the_native_shear_springs_to_round_off(sliding):
    """Facet walls (lever R - overlap/2) and no shear increment at the start make YADE's
    recurrence the native one on a plane: traces, spins, shear forces and the ledger agree
    to round-off (measured: positions 0, velocities 1e-15 m/s, forces 3e-14 N)."""
    result, native, _ = sliding
    assert np.array_equal(result.trace[:, :2], native.trace[:len(result.trace), :2])
    difference = np.abs(result.trace - native.trace[:len(result.trace)])
    assert difference[:, 2:5].max() < 1e-14 and difference[:, 5:8].max() < 1e-13 and difference[:, 8:].max() < 1e-12
    assert np.abs(result.spins - native.spins).max() < 1e-11
    assert result.contacts.keys() == native.contacts.keys() == [(1, "floor")]
    assert np.abs(result.contacts.shear - native.contacts.shear).max() < 1e-13  # the floor's shear force on the ball
    for term in ("kinetic_rotational", "elastic_shear", "dissipated_friction", "balance_error"):
        assert result.energy[term] == pytest.approx(native.energy[term], rel=1e-6, abs=1e-15), term


def test_the_ledger_is_written_raw_and_balanced_by_the_adapter(sliding):
    """The driver writes the measured terms only (shear springs: the rotational ones too);
    the adapter adds balance_error with scarab.energy.with_balance, in the column order of
    every code's ledger, and the run folder holds the driver and the case file it ran."""
    result, _, folder = sliding
    raw = (folder / "yade_output" / "energy.csv").read_text().splitlines()[0].split(",")
    assert raw == measured_columns(True) and list(result.energy) == ledger_columns(rotation=True)
    assert (folder / SCRIPT).read_text() == Path(driver.__file__).read_text()
    case = load_case(case_path("sliding_ball"))
    assert json.loads((folder / CASE_FILE).read_text()) == json.loads(render_script(case))
    e = result.energy
    stored = e["kinetic"] + e["elastic_ball_ball"] + e["elastic_ball_wall"] + e["kinetic_rotational"] + e["elastic_shear"]
    lost = e["dissipated_damping"] + e["dissipated_friction"] + e["removed_by_relaxation"]
    assert np.allclose(e["balance_error"], stored + lost - e["work_gravity"] - e["work_loads"] - stored[0],
                       rtol=0, atol=1e-15 * stored.max())


@needs_yade
def test_a_separate_static_friction_is_refused_before_running(tmp_path):
    with pytest.raises(NotSupportedError, match="not supported by YADE: ball-wall static_friction 0.35"):
        run_case(load_case(case_path("incline_static")), "yade", tmp_path / "refused")
    assert not (tmp_path / "refused" / SCRIPT).exists()


@needs_yade
def test_bare_run_is_the_scene_without_the_bookkeeping(tmp_path, paper_case, paper_run):
    """The benchmarks' anchor: the harness's scene, ramps and relaxation resets run for the
    steps the harness took, with no hook, ledger or checks; it ends where the native solver
    does (the same recurrence)."""
    steps = paper_run.info["steps"]
    data = json.loads(render_bare_script(paper_case, steps))
    assert data["mode"] == "bare" and data["bare_steps"] == steps
    wall, loop = run_bare_script(paper_case, tmp_path, steps)
    assert 0.0 < loop < wall
    assert (tmp_path / SCRIPT).read_text() == Path(driver.__file__).read_text()
    final = np.loadtxt(tmp_path / "positions.csv", delimiter=",", skiprows=1)
    assert np.array_equal(final[:, 0], paper_case.ids)
    assert np.abs(final[:, 1:] - paper_run.positions).max() < 1e-15


@needs_yade
def test_rotated_box_runs_in_the_frame_of_its_walls(tmp_path, paper_case, paper_run, paper_equilibrium):
    """The paper box turned off every axis: YADE builds it in the frame of its walls, as
    planes (no facet whose bounding box holds every ball), and writes everything back in the
    case's coordinates: the turned native and exact answers, and the walls' force histories
    (walls.csv) the turned native ones."""
    rotation, shift = Rotation.from_euler("xyz", [0.3, -0.7, 1.1]).as_matrix(), np.array([0.5, -0.2, 0.1])
    case = moved(paper_case, rotation, shift, name="paper_rotated")
    data = json.loads(render_script(case))
    assert data["facets"] == [] and len(data["planes"]) == len(case.walls) and data["frame"] is not None
    result = run_case(case, "yade", tmp_path / "rotated")
    assert result.info["equilibrium_reached"] and result.info["steps"] == paper_run.info["steps"]
    assert np.abs(result.positions - (paper_run.positions @ rotation.T + shift)).max() < 1e-14
    assert np.abs(result.positions - (paper_equilibrium.positions @ rotation.T + shift)).max() < 1e-12
    ours = dict(zip(paper_run.contacts.keys(), paper_run.contacts.normal @ rotation.T))
    theirs = dict(zip(result.contacts.keys(), result.contacts.normal))
    assert ours.keys() == theirs.keys() and max(np.abs(theirs[k] - ours[k]).max() for k in ours) < 1e-12
    assert result.contacts.force_of(31, 46) == pytest.approx(paper_run.contacts.force_of(31, 46), rel=1e-9)
    # walls.csv: each wall's force (O.forces.f, turned back) at every ledger row, the native turned
    native, walls = paper_run.walls, result.walls
    assert list(walls["wall"]) == list(native["wall"]) and np.array_equal(walls["t"], native["t"])
    turned_native = np.stack([native[c] for c in ("fx", "fy", "fz")], axis=1) @ rotation.T
    ours = np.stack([walls[c] for c in ("fx", "fy", "fz")], axis=1)
    assert np.abs(ours - turned_native).max() < 1e-9 * np.abs(turned_native).max()


# ----------------------------------------------------------------------------- Hertz contacts
def hertz_law(young=7e10, poisson=0.3, restitution=0.5):
    return ContactLaw(0.0, 0.0, model="hertz", young_modulus=young, poisson_ratio=poisson, restitution=restitution)


def test_hertz_materials_give_the_native_factors():
    """With the materials the case file gives, Ip2_FrictMat_FrictMat_MindlinPhys's kno = 4/3 E
    sqrt(R) (its E = Ea Eb / ((1 - Va^2) Eb + (1 - Vb^2) Ea), its R at a wall the share s R of
    the ball's R) is the native K = 4/3 E* sqrt(R*) at a plane, a facet and between balls, also
    for a wall material other than the balls'; betan is sqrt(5/6) beta(e) per kind."""
    case = dataclasses.replace(load_case(case_path("hertz_wall_impact")), ball_wall=hertz_law(9e10, 0.25, 0.8))
    data = json.loads(render_script(case))["hertz"]
    ball = data["materials"]["ball"]
    assert ball == {"young": 7e10, "poisson": 0.3}

    def kno(a, b, radius):
        modulus = a["young"] * b["young"] / ((1 - a["poisson"] ** 2) * b["young"] + (1 - b["poisson"] ** 2) * a["young"])
        return 4.0 / 3.0 * modulus * math.sqrt(radius)

    radius = 0.01
    assert kno(ball, ball, radius / 2) == pytest.approx(data["kh"]["ball_ball"] * math.sqrt(radius / 2), rel=1e-15)
    for kind, share in WALL_RADIUS_SHARE.items():
        native = 4.0 / 3.0 * hertz.effective_modulus(case.ball_wall) * math.sqrt(radius)
        assert kno(ball, data["materials"][kind], share * radius) == pytest.approx(native, rel=1e-15), kind
    assert data["betan"] == {"ball_ball": 0.0, "ball_wall": hertz.SQRT_FIVE_SIXTHS * hertz.damping_ratio(0.8)}


def test_hertz_dashpots_work_is_the_native_trapezoid():
    """trapezoid_work: minus 1/2 (f0 + f1) . (v_b - v_a) dt per contact (a, b), f the dashpot's
    force on b, a contact absent at one end counting 0 there."""
    before = {(0, 1): Vector3(1.0, 0.0, 2.0), (0, 3): Vector3(0.0, -3.0, 0.0)}
    after = {(0, 1): Vector3(3.0, 0.0, 0.0), (2, 3): Vector3(0.0, 0.0, 4.0)}
    velocities = [Vector3(0.0, 0.5, 0.0), Vector3(0.1, 0.0, 0.2), Vector3(0.0, 0.0, -0.25), Vector3(0.0, 0.0, 0.0)]
    expected = -0.5 * 1e-3 * ((4.0 * 0.1 + 2.0 * 0.2) + 3.0 * 0.5 + 4.0 * 0.25)
    assert driver.trapezoid_work(before, after, velocities, 1e-3) == pytest.approx(expected, rel=1e-15)


def test_yade_refuses_the_hertz_cases_it_cannot_run():
    """Hertz with linear contacts in use (a ball's one material picks one law), Hertz with
    friction (Mindlin's tangential law is not verified yet), a pulling Hertz dashpot (the law
    clamps) and a wall material YADE's series combination cannot give, each with its reason;
    the Hertz cases themselves pass."""
    yade = YadeAdapter()
    box = load_case(case_path("paper_50_balls_hertz"))
    impact, head_on = load_case(case_path("hertz_wall_restitution_e050")), load_case(case_path("hertz_head_on"))
    for case in (box, impact, head_on):
        yade.check_supported(case)
    for case, words in (
            (dataclasses.replace(box, ball_wall=ContactLaw(1e6, 0.0)), "linear ball-wall contacts with Hertz ones"),
            (dataclasses.replace(head_on, ball_ball=dataclasses.replace(head_on.ball_ball, friction=0.5)),
             "Hertz ball-ball contacts with friction"),
            (dataclasses.replace(impact, damping_may_pull=True), "damping_may_pull = true .Law2_ScGeom_MindlinPhys_Mindlin"),
            (dataclasses.replace(impact, ball_wall=hertz_law(2e11)), "cannot give it at YADE's wall R.")):
        with pytest.raises(NotSupportedError, match="^not supported by YADE: .*" + words):
            yade.check_supported(case)


def assert_ledgers_agree(case, native, peer, relative):
    """Every ledger term of `peer` within `relative` of the energy the native run was given."""
    given = max(native.energy["kinetic"][0], abs(native.energy["work_loads"][-1]) + abs(native.energy["work_gravity"][-1]),
                np.abs(native.energy.get("work_walls", [0.0])).max())
    for term in native.energy:
        assert np.abs(peer.energy[term] - native.energy[term]).max() < relative * given, term


@needs_yade
def test_yade_runs_the_damped_hertz_bounce_as_the_native_solver(tmp_path):
    """Law2_ScGeom_MindlinPhys_Mindlin with the adapter's betan and wall material is the native
    law in the same leapfrog: the trace to the bit (measured: positions 0, velocities 1.1e-16
    m/s), the case's references (restitution 0.5503, where Ip2's own `en` gives 0.49999), and
    the ledger's every term to round-off (measured 3.5e-16 of the energy given; the dashpot's
    work by the native trapezoid: YADE's own midpoint sum, normDampDissip, is 3.1e-4 off).
    The undamped impacts run through `scarab compare` (tests/test_compare.py)."""
    case = load_case(case_path("hertz_wall_restitution_e050"))
    native, peer = run(case), run_case(case, "yade", tmp_path / "yade")
    assert not [c.name for c in check_references(case, peer) if not c.passed]
    assert np.array_equal(peer.trace[:, :2], native.trace[:, :2])
    assert np.abs(peer.trace[:, 2:5] - native.trace[:, 2:5]).max() < 1e-16
    assert np.abs(peer.trace[:, 5:8] - native.trace[:, 5:8]).max() < 1e-15
    assert_ledgers_agree(case, native, peer, 1e-14)


@needs_yade
def test_yade_runs_hertz_facets_and_moving_walls_of_other_materials(tmp_path):
    """Facets (a groove of two walls 75 degrees apart, neither normal to an axis) and a moving
    lid, each with a ball-wall material other than the balls', damped: YADE follows the native
    solver to round-off (measured: positions 2e-16 and 4e-17 m, ledger terms 7e-14 and 5e-12
    of the energy given)."""
    groove = load_case(case_path("v_groove"))
    right = Wall("right", np.zeros(3), np.array([-0.5, 0.0, math.sqrt(0.75)]))
    groove = dataclasses.replace(groove, walls=(groove.walls[0], right), ball_ball=hertz_law(1e9),
                                 ball_wall=hertz_law(1.2e9, 0.2, 0.7), equilibrium=None, end_time=4e-3, references=())
    lid = load_case(case_path("stacked_lid_press"))
    lid = dataclasses.replace(lid, ball_ball=hertz_law(1e7), ball_wall=hertz_law(8e6, 0.25, 0.6), end_time=3e-4,
                              references=())
    for case, kind, relative in ((groove, "facets", 1e-12), (lid, "planes", 1e-10)):
        data = json.loads(render_script(case))
        assert len(data[kind]) == len(case.walls)
        native, peer = run(case), run_case(case, "yade", tmp_path / case.name)
        moved_by = np.abs(native.positions - case.positions).max()
        assert moved_by > 1e-5 and np.abs(peer.positions - native.positions).max() < 1e-15
        assert_ledgers_agree(case, native, peer, relative)
