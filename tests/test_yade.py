"""What is particular to the YADE adapter (the shared physics tests are in test_peer_codes.py)."""

import dataclasses
import math
import shutil

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from scarab.adapters import run_case
from scarab.adapters.yade import render_bare_script, render_script, run_bare_script
from scarab.case import Wall, load_case
from scarab.checks import check_references
from scarab.errors import NotSupportedError
from scarab.solver import run
from scarab.transform import moved

from conftest import case_path

pytestmark = pytest.mark.skipif(shutil.which("yade") is None, reason="yade is not installed (.ci/install installs it)")


def test_pulling_dashpot_is_refused_before_running(tmp_path):
    case = load_case(case_path("head_on_c14"))
    with pytest.raises(NotSupportedError, match="not supported by YADE: damping_may_pull"):
        run_case(case, "yade", tmp_path / "refused")
    assert not (tmp_path / "refused" / "script.py").exists()


def test_script_holds_only_rendered_numbers(paper_case):
    script = render_script(paper_case)
    assert "CASE_NAME = \"paper_50_balls\"" in script
    assert "DT = 1.75e-06" in script
    # every wall name is a quoted JSON string literal
    for name in paper_case.wall_names():
        assert f'("{name}",' in script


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
    case = load_case(case_path("sliding_ball"))
    return run_case(case, "yade", tmp_path_factory.mktemp("yade_sliding")), run(case)


def test_yade_slides_into_rolling_as_the_analytical_answer(sliding):
    """Friction decelerates at mu g until the ball rolls at 5 u0/7, at t = 2 u0/(7 mu g)."""
    result, _ = sliding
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
    result, native = sliding
    assert np.array_equal(result.trace[:, :2], native.trace[:len(result.trace), :2])
    difference = np.abs(result.trace - native.trace[:len(result.trace)])
    assert difference[:, 2:5].max() < 1e-14 and difference[:, 5:8].max() < 1e-13 and difference[:, 8:].max() < 1e-12
    assert np.abs(result.spins - native.spins).max() < 1e-11
    assert result.contacts.keys() == native.contacts.keys() == [(1, "floor")]
    assert np.abs(result.contacts.shear - native.contacts.shear).max() < 1e-13  # the floor's shear force on the ball
    for term in ("kinetic_rotational", "elastic_shear", "dissipated_friction", "balance_error"):
        assert result.energy[term] == pytest.approx(native.energy[term], rel=1e-6, abs=1e-15), term


def test_script_gives_each_contact_type_its_shear_law():
    """With shear springs every wall is a facet, ks goes in series like kn, and each friction
    angle is the double whose tan is the case's mu exactly (the script checks phys values)."""
    case = load_case(case_path("paper_50_balls_friction"))
    script = render_script(case)
    assert "SHEAR = True" in script and "WALLS = [\n]" in script
    assert all(f'("{name}", Vector3(' in script for name in case.wall_names())  # one facet each
    assert "MAT_BALL_KS, MAT_WALL_KS = 230000000.0, 230000000.0" in script
    angle = float(script.split("ANGLE_BB, ANGLE_BW = ")[1].split(",")[0])
    assert math.tan(angle) == 0.5


def test_a_separate_static_friction_is_refused_before_running(tmp_path):
    with pytest.raises(NotSupportedError, match="not supported by YADE: ball-wall static_friction 0.35"):
        run_case(load_case(case_path("incline_static")), "yade", tmp_path / "refused")
    assert not (tmp_path / "refused" / "script.py").exists()


def test_bare_script_is_the_scene_without_the_bookkeeping(tmp_path, paper_case, paper_run):
    """The benchmarks' anchor: the harness's scene, ramps and relaxation resets run for the
    steps the harness took, with no hook, ledger or checks; it ends where the native solver
    does (measured 3e-17 m: the same recurrence)."""
    steps = paper_run.info["steps"]
    script = render_bare_script(paper_case, steps)
    assert "step_hook" not in script and "O.interactions" not in script and "trackEnergy" not in script
    wall, loop = run_bare_script(paper_case, tmp_path, steps)
    assert 0.0 < loop < wall
    final = np.loadtxt(tmp_path / "positions.csv", delimiter=",", skiprows=1)
    assert np.array_equal(final[:, 0], paper_case.ids)
    assert np.abs(final[:, 1:] - paper_run.positions).max() < 1e-15


def test_rotated_box_runs_in_the_frame_of_its_walls(tmp_path, paper_case, paper_run, paper_equilibrium):
    """The paper box turned off every axis: YADE builds it in the frame of its walls, as
    planes (no facet whose bounding box holds every ball), and writes everything back in the
    case's coordinates: the turned native and exact answers (measured 3e-16 m and 5e-13 m)."""
    rotation, shift = Rotation.from_euler("xyz", [0.3, -0.7, 1.1]).as_matrix(), np.array([0.5, -0.2, 0.1])
    case = moved(paper_case, rotation, shift, name="paper_rotated")
    script = render_script(case)
    assert "FACETS = [\n]" in script and "FRAME = Matrix3(" in script
    result = run_case(case, "yade", tmp_path / "rotated")
    assert result.info["equilibrium_reached"] and result.info["steps"] == paper_run.info["steps"]
    assert np.abs(result.positions - (paper_run.positions @ rotation.T + shift)).max() < 1e-14
    assert np.abs(result.positions - (paper_equilibrium.positions @ rotation.T + shift)).max() < 1e-12
    ours = dict(zip(paper_run.contacts.keys(), paper_run.contacts.normal @ rotation.T))
    theirs = dict(zip(result.contacts.keys(), result.contacts.normal))
    assert ours.keys() == theirs.keys() and max(np.abs(theirs[k] - ours[k]).max() for k in ours) < 1e-12
    assert result.contacts.force_of(31, 46) == pytest.approx(paper_run.contacts.force_of(31, 46), rel=1e-9)


def test_walls_at_other_angles_stay_facets(paper_case):
    """A wall neither parallel nor perpendicular to the others: no frame makes every wall
    normal to an axis, so the off-axis wall is one large facet in the case's coordinates."""
    tilted = np.array([math.cos(math.radians(60.0)), 0.0, math.sin(math.radians(60.0))])
    walls = tuple(Wall(w.name, w.point, tilted) if w.name == "x_min" else w for w in paper_case.walls)
    script = render_script(dataclasses.replace(paper_case, walls=walls))
    assert "FRAME = None" in script and '("x_min", Vector3(' in script and '("bottom", 2, 1, 0.0)' in script
