"""Bad case files: each rule gives a specific message naming file and key."""

import pytest

from scarab.case import load_case
from scarab.cli import main
from scarab.errors import CaseError

MINIMAL = """
[case]
name = "one_ball"

[[balls.list]]
id = 1
position = [0.0, 0.0, 0.01]
radius = 0.01
mass = 0.02

[[walls]]
name = "floor"
points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]

[contact.ball_ball]
normal_stiffness = 1e6

[[loads]]
balls = [1]
force = [0.0, 0.0, -1.0]

[control]
dt = 1e-5
end_time = 1e-3
"""


def write(tmp_path, text):
    path = tmp_path / "case.toml"
    path.write_text(text)
    return path


def error_of(tmp_path, text):
    path = write(tmp_path, text)
    with pytest.raises(CaseError) as info:
        load_case(path)
    assert str(path) in str(info.value)
    return info.value


def test_minimal_case_is_valid(tmp_path):
    assert load_case(write(tmp_path, MINIMAL)).n_balls == 1


@pytest.mark.parametrize(
    "old, new, key, words",
    [
        ("end_time = 1e-3", "end_time = 1e-3\nend_tme = 2", "control.end_tme", "unknown key; valid keys here: dt, end_time"),
        ("radius = 0.01", "radius = -0.01", "balls.list[0].radius", "must be > 0"),
        ("mass = 0.02", "mass = -1.0", "balls.list[0].mass", "must be > 0"),
        ("mass = 0.02", 'mass = "heavy"', "balls.list[0].mass", "must be a number, got str"),
        ("[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]", "[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]",
         "walls[0].points", "collinear"),
        ("position = [0.0, 0.0, 0.01]", "position = [0.0, 0.0, -0.5]", "walls", "overlaps wall 'floor'"),
        ("position = [0.0, 0.0, 0.01]", "position = [0.0, 0.0, 0.009]", "walls", "the allowed initial overlap"),
        ("balls = [1]", "balls = [7]", "loads[0].balls", "ball id(s) [7] do not exist"),
        ("dt = 1e-5", "dt = 0.0", "control.dt", "must be > 0"),
        ('name = "one_ball"', 'name = "x\\"); import os; os.system(\\"rm -rf /"', "case.name", "is not valid"),
        ('name = "floor"', 'name = "../../etc"', "walls[0].name", "is not valid"),
        ("[control]", "[contrl]\n[control]", "contrl", "unknown key"),
        ("normal_stiffness = 1e6", "normal_stiffness = 1e6\nnormal_damping = -3.0", "contact.ball_ball.normal_damping", "must be >= 0"),
        ("normal_stiffness = 1e6", "", "contact.ball_ball.normal_stiffness", "is required but missing"),
        ("normal_stiffness = 1e6", "normal_stiffness = 1e6\nshear_stiffness = 1e5", "contact.ball_ball.friction",
         "is required with shear_stiffness"),
        ("normal_stiffness = 1e6", "normal_stiffness = 1e6\nshear_stiffness = 1e5\nfriction = 0.5\nstatic_friction = 0.2",
         "contact.ball_ball.static_friction", "is below the sliding coefficient"),
    ],
)
def test_rule(tmp_path, old, new, key, words):
    assert old in MINIMAL
    error = error_of(tmp_path, MINIMAL.replace(old, new, 1))
    assert error.key == key
    assert words in error.problem


def test_duplicate_ids(tmp_path):
    text = MINIMAL + "\n[[balls.list]]\nid = 1\nposition = [0.5, 0.0, 0.01]\nradius = 0.01\nmass = 0.02\n"
    error = error_of(tmp_path, text.replace("[control]", "[control]", 1))
    assert "duplicate ball id 1" in error.problem


def test_overlapping_balls(tmp_path):
    text = MINIMAL.replace("[[walls]]", "[[balls.list]]\nid = 2\nposition = [0.015, 0.0, 0.01]\nradius = 0.01\nmass = 0.02\n\n[[walls]]")
    error = error_of(tmp_path, text)
    assert "balls 1 and 2 overlap by 0.005 m" in error.problem


def test_reset_schedule_out_of_order(tmp_path):
    text = MINIMAL + "\n[relaxation]\naverage_from = 5e-4\nreset_at = [4e-4]\n"
    error = error_of(tmp_path, text)
    assert error.key == "relaxation.reset_at[0]" and "at least one step after" in error.problem


def test_unknown_reference_quantity(tmp_path):
    text = MINIMAL + '\n[[references]]\nquantity = "speed"\nball = 1\nvalue = 1.0\ntolerance = 0.1\n'
    error = error_of(tmp_path, text)
    assert error.key == "references[0].quantity" and "valid: position" in error.problem


def test_a_peer_can_have_tolerances_of_its_own(tmp_path):
    text = MINIMAL + "\n[tolerances]\ntrace = 1e-12\nforce_relative = 1e-7\n[tolerances.yade]\ntrace = 1e-11\n"
    tolerances = load_case(write(tmp_path, text)).tolerances
    assert tolerances.of("yade").trace == 1e-11 and tolerances.of("yade").force_relative == 1e-7
    assert tolerances.of("liggghts").trace == 1e-12 and tolerances.of("scarab").trace == 1e-12
    error = error_of(tmp_path, text + "tracee = 1.0\n")
    assert error.key == "tolerances.yade.tracee" and "unknown key" in error.problem
    assert error_of(tmp_path, text.replace("[tolerances.yade]", "[tolerances.lammps]")).key == "tolerances.lammps"


def test_not_toml_and_missing_file(tmp_path):
    assert "not valid TOML" in error_of(tmp_path, "[case\nname=").problem
    with pytest.raises(CaseError, match="cannot read the case file"):
        load_case(tmp_path / "absent.toml")


def test_cli_reports_bad_case_without_traceback(tmp_path, capsys):
    path = write(tmp_path, MINIMAL.replace("radius = 0.01", "radius = -1"))
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "balls.list[0].radius" in err and "must be > 0" in err and "Traceback" not in err
