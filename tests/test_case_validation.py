"""Bad case files: each rule gives a specific message naming file and key."""

import numpy as np
import pytest
from conftest import case_path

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


PAIR_REFERENCE = '\n[[references]]\nquantity = "contact_force"\npair = {pair}\nvalue = 1.0\ntolerance = 0.1\n'
BOND_PAIRS = "\n[bonds]\npairs = [{pair}]\nnormal_stiffness = 1e6\ntensile_strength = 1.0\n"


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
        # bad or extreme values of issue 14
        ("normal_stiffness = 1e6", "normal_stiffness = 1" + "0" * 400, "contact.ball_ball.normal_stiffness",
         "must be a finite float64"),
        ("normal_stiffness = 1e6", "normal_stiffness = 1e308", "contact.ball_ball", "above the 1e+150"),
        ("mass = 0.02", "mass = 1e-300", "contact.ball_ball", "above the 1e+150"),
        ("id = 1", "id = 99999999999999999999", "balls.list[0].id", "at most 2**53"),
        ("balls = [1]", "balls = [9007199254740993]", "loads[0].balls[0]", "at most 2**53"),
        ("dt = 1e-5", "dt = 1e-300", "control.end_time", "more than the 2**53 a run can count"),
        ("end_time = 1e-3", "end_time = 1e308", "control.end_time", "inf steps"),
        ("dt = 1e-5\nend_time = 1e-3", "dt = 1e-9\nend_time = 100.0", "output.energy_every",
         "1e+10 ledger rows"),
        ("position = [0.0, 0.0, 0.01]", "position = [0.0, 0.0, 0.01]\nvelocity = [1e308, 0.0, 0.0]",
         "balls.list[0]", "kinetic energy 1/2 m |v|^2 (J) of ball 1 is inf"),
        ("radius = 0.01\nmass = 0.02", "radius = 1e-100\nmass = 1e-200", "balls.list[0]",
         "moment of inertia (kg m^2) of ball 1 is 0.0"),
        ('name = "one_ball"', 'name = "one_ball\\n"', "case.name", "is not valid"),
        ('name = "floor"', 'name = "floor\\n"', "walls[0].name", "is not valid"),
        ('name = "one_ball"', 'name = "one_ball"\nextends = "a\\u0000b"', "case.extends", "without NUL characters"),
        ('name = "one_ball"', 'name = "one_ball"\nextends = "/dev/zero"', "case.extends", "is not a regular file"),
        ("[control]", PAIR_REFERENCE.format(pair="[1, [2]]") + "[control]", "references[0].pair",
         "must be [ball id, ball id or wall name], got [1, [2]]"),
        ("[control]", PAIR_REFERENCE.format(pair="[1, {a = 2}]") + "[control]", "references[0].pair", "got [1, {'a': 2}]"),
        ("[control]", PAIR_REFERENCE.format(pair="[1, true]") + "[control]", "references[0].pair", "got [1, True]"),
        ("[control]", BOND_PAIRS.format(pair='[1, ["floor"]]') + "[control]", "bonds.pairs[0].pair", "got [1, ['floor']]"),
        ("[control]", BOND_PAIRS.format(pair="[1, {a = 2}]") + "[control]", "bonds.pairs[0].pair", "got [1, {'a': 2}]"),
        ("end_time = 1e-3", "end_time = 1e-3\nfoo = [[[1]]]", "control.foo", "unknown key"),
        ("end_time = 1e-3", 'end_time = 1e-3\n"bad\\nkey" = 1', "control.bad\nkey", "unknown key"),
    ],
)
def test_rule(tmp_path, old, new, key, words):
    assert old in MINIMAL
    error = error_of(tmp_path, MINIMAL.replace(old, new, 1))
    assert error.key == key
    assert words in error.problem
    assert "\n" not in str(error)  # one line, whatever the key or value holds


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
    error = error_of(tmp_path, text.replace("[tolerances.yade]", "[tolerances.abaqus]"))  # no code registers it
    assert error.key == "tolerances.abaqus" and "liggghts" in error.problem and "yade" in error.problem
    assert error_of(tmp_path, text.replace("[tolerances.yade]", "[tolerances.scarab]")).key == "tolerances.scarab"


def test_not_toml_and_missing_file(tmp_path):
    assert "not valid TOML" in error_of(tmp_path, "[case\nname=").problem
    with pytest.raises(CaseError, match="cannot read the case file"):
        load_case(tmp_path / "absent.toml")


def test_cli_reports_bad_case_without_traceback(tmp_path, capsys):
    path = write(tmp_path, MINIMAL.replace("radius = 0.01", "radius = -1"))
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "balls.list[0].radius" in err and "must be > 0" in err and "Traceback" not in err


def test_huge_generated_clouds_are_refused_before_they_are_made(tmp_path, monkeypatch):
    """1e8 balls of a 3 kB grid, 1e7 of a random cloud: refused from their counts alone."""
    lattice = ", ".join(repr(0.02 * k) for k in range(500))
    grid = f"[[balls.grid]]\nx = [{lattice}]\ny = [{lattice}]\nz = [{lattice[:len(lattice) * 4 // 5]}]\n" \
           "radius = 0.01\nmass = 0.02\n\n[[balls.list]]"
    cloud = "[[balls.random]]\ncount = 10000000\nbox = [[1.0, 1.0, 1.0], [100.0, 100.0, 100.0]]\nradius = 0.01\n" \
            "density = 1000.0\nseed = 1\n\n[[balls.list]]"
    monkeypatch.setattr("scarab.limits.available_memory", lambda: 8e9)
    for text, key in ((grid, "balls.grid[0].x"), (cloud, "balls.random[0].count")):
        error = error_of(tmp_path, MINIMAL.replace("[[balls.list]]", text, 1))
        assert error.key == key and "balls would need an estimated" in error.problem and "4 GB a case may use" in error.problem


def test_a_random_box_of_too_many_cells(tmp_path):
    cloud = "[[balls.random]]\ncount = 1\nbox = [[1.0, 1.0, 1.0], [1e300, 1e300, 1e300]]\nradius = 0.01\n" \
            "density = 1000.0\nseed = 1\n\n[[balls.list]]"
    error = error_of(tmp_path, MINIMAL.replace("[[balls.list]]", cloud, 1))
    assert error.key == "balls.random[0].box" and "more than 2**53 cells" in error.problem


def test_balls_spread_beyond_the_neighbour_grid(tmp_path):
    text = MINIMAL + "\n[[balls.list]]\nid = 2\nposition = [1e7, 1e7, 1e7]\nradius = 0.001\nmass = 0.02\n"
    error = error_of(tmp_path, text)
    assert error.key == "balls" and "more than 2**62" in error.problem


def test_huge_wall_points_define_a_plane(tmp_path):
    """Points 1e200 m apart: the normal comes from the points scaled by a power of two, with
    no overflow (and so no warning) and no false 'collinear'."""
    import warnings

    text = MINIMAL.replace("[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]",
                           "[[0.0, 0.0, 0.0], [1e200, 0.0, 0.0], [0.0, 1e200, 0.0]]")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        wall = load_case(write(tmp_path, text)).walls[0]
    assert wall.normal.tolist() == [0.0, 0.0, 1.0]
    tiny = [[0.0, 0.0, 0.0], [1e-300, 0.0, 0.0], [0.0, 1e-300, 1e-303]]  # products of the points underflow
    text = MINIMAL.replace("[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]", str(tiny))
    normal = load_case(write(tmp_path, text.replace("[0.0, 0.0, 0.01]", "[0.0, 0.0, 0.02]"))).walls[0].normal
    assert normal == pytest.approx([0.0, -1e-3, 1.0], rel=1e-6)
    far = MINIMAL.replace("[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]",
                          "[[-1e308, 0.0, 0.0], [1e308, 0.0, 0.0], [0.0, 1.0, 0.0]]")
    assert "further apart than a float64" in error_of(tmp_path, far).problem


def test_case_file_size_is_limited(tmp_path):
    from scarab.limits import MAX_CASE_BYTES

    path = write(tmp_path, MINIMAL)
    with open(path, "ab") as handle:
        handle.truncate(MAX_CASE_BYTES + 1)  # sparse: nothing is written
    with pytest.raises(CaseError, match="more than the 67108864 a case file may have"):
        load_case(path)


def write_chain(tmp_path, length):
    """case0.toml the minimal case, case{k}.toml extending case{k-1}.toml; the last one's path."""
    (tmp_path / "case0.toml").write_text(MINIMAL)
    for k in range(1, length + 1):
        (tmp_path / f"case{k}.toml").write_text(f'[case]\nextends = "case{k - 1}.toml"\n')
    return tmp_path / f"case{length}.toml"


def test_extends_chains(tmp_path):
    """16 files of extends are fine; a 17th is refused as too deep, not as a cycle, by the
    file that points at it; a real cycle is called one."""
    assert load_case(write_chain(tmp_path, 16)).n_balls == 1
    with pytest.raises(CaseError) as info:
        load_case(write_chain(tmp_path, 17))
    assert info.value.path == str(tmp_path / "case1.toml") and info.value.key == "case.extends"
    assert "longer than 16 files" in info.value.problem and "cycle" not in info.value.problem
    (tmp_path / "case0.toml").write_text('[case]\nextends = "case2.toml"\n')
    with pytest.raises(CaseError, match="closes a cycle of case files"):
        load_case(tmp_path / "case2.toml")


def test_extends_errors_name_the_right_file(tmp_path):
    """A missing base: the file and key that point at it; a bad value in a base: the base."""
    child = tmp_path / "child.toml"
    child.write_text('[case]\nname = "child"\nextends = "base.toml"\n[control]\ndt = 2e-5\n')
    with pytest.raises(CaseError) as info:
        load_case(child)
    assert (info.value.path, info.value.key) == (str(child), "case.extends")
    assert "'" + str(tmp_path / "base.toml") + "' cannot be read: No such file" in info.value.problem
    base = tmp_path / "base.toml"
    base.write_text(MINIMAL.replace("radius = 0.01", "radius = -0.01").replace("end_time = 1e-3", "end_time = 1e-3\nx = 1"))
    with pytest.raises(CaseError) as info:
        load_case(child)
    assert (info.value.path, info.value.key) == (str(base), "balls.list[0].radius")
    base.write_text(MINIMAL.replace("end_time = 1e-3", "end_time = 1e-3\nx = 1"))
    with pytest.raises(CaseError) as info:
        load_case(child)
    assert (info.value.path, info.value.key) == (str(base), "control.x")
    child.write_text(child.read_text().replace("dt = 2e-5", "dt = -2e-5"))
    with pytest.raises(CaseError) as info:
        load_case(child)
    assert (info.value.path, info.value.key) == (str(child), "control.dt")


def test_a_billion_steps_fit_with_a_sparse_ledger(tmp_path):
    text = MINIMAL.replace("dt = 1e-5\nend_time = 1e-3", "dt = 1e-9\nend_time = 1.0") + "\n[output]\nenergy_every = 1000000\n"
    assert load_case(write(tmp_path, text)).n_steps == 10**9


def test_the_time_step_estimate_refuses_a_network_that_will_not_fit(tmp_path, monkeypatch):
    from scarab.timestep import critical_time_step

    case = load_case(write(tmp_path, MINIMAL.replace("position = [0.0, 0.0, 0.01]", "position = [0.0, 0.0, 0.0100001]")))
    monkeypatch.setattr("scarab.limits.available_memory", lambda: 4000.0)
    with pytest.raises(CaseError) as info:
        critical_time_step(case)
    assert info.value.key == "balls"
    assert "the time-step estimate would need an estimated 3e-06 GB of memory" in info.value.problem


def test_available_memory_honours_an_address_space_limit():
    """Under RLIMIT_AS the estimate's budget is what the limit leaves, not the machine's memory."""
    import subprocess
    import sys

    code = ("import resource; resource.setrlimit(resource.RLIMIT_AS, (2**31, 2**31)); "
            "from scarab.limits import available_memory; print(available_memory())")
    left = float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)
    assert 0 < left < 2**31


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
def test_a_non_finite_run_fails_as_unstable(tmp_path, capsys):
    """Gravity 1e308 without walls: finite positions and velocities at first, an infinite
    kinetic energy soon; the ledger check stops the run (exit 1), results are kept."""
    text = MINIMAL.replace("[[walls]]\nname = \"floor\"\npoints = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]\n", "")
    path = write(tmp_path, text + "\n[gravity]\nacceleration = [0.0, 0.0, -1e308]\n")
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert "became unstable at step 100" in err and "the energy ledger's kinetic is inf" in err
    assert "Traceback" not in err and (tmp_path / "o" / "energy.csv").exists()


# Bounded memory for long runs: the ledger's and the traces' rows beyond a buffer go to a file.

def test_row_table_spills_beyond_its_buffer():
    from scarab.limits import RowTable

    rows = np.arange(3 * 23, dtype=float).reshape(23, 3)
    table = RowTable(3, buffer_rows=4)
    table.append(rows[0])
    table.append(rows[1:11])  # a block longer than the buffer
    for row in rows[11:]:
        table.append(row)
    assert len(table) == 23 and table.spilled == 20
    assert table.first.tolist() == rows[0].tolist() and table.last.tolist() == rows[-1].tolist()
    stored = table.array()
    assert isinstance(stored, np.memmap) and np.array_equal(stored, rows)
    kept = RowTable(3, buffer_rows=100)
    kept.append(rows)
    assert not isinstance(kept.array(), np.memmap) and np.array_equal(kept.array(), rows)


@pytest.mark.parametrize("name", ["head_on_undamped", "bonded_pair"])
def test_a_spilled_ledger_and_trace_are_the_same_bits(name, monkeypatch, tmp_path):
    """A run whose rows leave memory gives the very same ledger, trace and files."""
    from scarab.results import write_result
    from scarab.solver import run

    case = load_case(case_path(name))
    kept = run(case)
    monkeypatch.setattr("scarab.limits.ROW_BUFFER_BYTES", 8 * 11 * 5)  # five trace rows, three ledger rows
    spilled = run(case)
    assert isinstance(spilled.trace, np.memmap) and isinstance(spilled.energy["kinetic"], np.memmap)
    assert spilled.trace.tobytes() == kept.trace.tobytes()
    assert list(spilled.energy) == list(kept.energy)
    for term, values in kept.energy.items():
        assert np.asarray(spilled.energy[term]).tobytes() == values.tobytes(), term
    for folder, result in (("kept", kept), ("spilled", spilled)):
        write_result(result, tmp_path / folder)
    for file in ("energy.csv", "trace.csv"):
        assert (tmp_path / "kept" / file).read_bytes() == (tmp_path / "spilled" / file).read_bytes()


def test_a_bond_error_in_a_base_file_names_the_base(tmp_path):
    """A ball bonded to itself in the file another extends: the error is the base's."""
    base = tmp_path / "base.toml"
    base.write_text(case_path("bonded_pair").read_text().replace('glue = "touching"', "pairs = [[1, 1]]"))
    child = tmp_path / "child.toml"
    child.write_text('[case]\nextends = "base.toml"\nname = "child"\n')
    with pytest.raises(CaseError) as info:
        load_case(child)
    assert info.value.path == str(base) and info.value.key == "bonds.pairs" and "bonded to itself" in info.value.problem


STATISTICS = '\n[statistics]\nregion = [[-0.1, -0.1, 0.0], [0.1, 0.1, 0.05]]\n'


@pytest.mark.parametrize("extra, key, words", [
    ('measures = ["packing", "coordination"]', "statistics.measures[0]", "'packing' is not a measure; valid: packing_fraction"),
    ('measures = ["coordination", "coordination"]', "statistics.measures[1]", "is listed twice"),
    ('measures = ["coordination"]', "statistics.region", "give it exactly when measures include packing_fraction"),
    ("measures = []", "statistics.measures", "must be a string or a non-empty list of strings"),
    ('measures = ["coordination", "fabric"]', "statistics.measures[1]", "fabric measures ball-ball contacts, and "
     "the case has one ball"),
    ("ensemble = 2", "statistics.ensemble", "must be >= 3"),
    ("ensemble = 5000", "statistics.ensemble", "at most 1000"),
    ('perturbation = "shuffle"', "statistics.perturbation", "'positions': each ball's initial position"),
    ("z = 0.0", "statistics.z", "must be > 0"),
    ("significance = 1.0", "statistics.significance", "must lie in (0, 1)"),
    ("time = 0.5", "statistics.time", "unknown key; valid keys here: ensemble, measures"),
])
def test_statistics_rules(tmp_path, extra, key, words):
    """Every key of [statistics] is checked, naming the key, what is wrong and what is valid."""
    error = error_of(tmp_path, MINIMAL + STATISTICS + extra + "\n")
    assert error.key == key and words in error.problem, (error.key, error.problem)


def test_statistics_region_must_be_a_box(tmp_path):
    error = error_of(tmp_path, MINIMAL + STATISTICS.replace("0.05]", "-0.05]"))
    assert error.key == "statistics.region" and "z0 < z1" in error.problem
    case = load_case(write(tmp_path, MINIMAL + STATISTICS))
    assert case.statistics.measures[0] == "packing_fraction" and case.statistics.z == 3.0
    assert case.statistics.ensemble == 6 and case.statistics.significance == 0.01
    from scarab.casefile import write_case

    write_case(case, tmp_path / "again.toml")
    again = load_case(tmp_path / "again.toml").statistics
    assert again.measures == case.statistics.measures and np.array_equal(again.region, case.statistics.region)


def test_a_static_coefficient_needs_a_shear_spring(tmp_path):
    """static_friction on a linear table without shear_stiffness would be ignored: refused."""
    text = MINIMAL.replace("normal_stiffness = 1e6\n", "normal_stiffness = 1e6\nstatic_friction = 0.5\n")
    error = error_of(tmp_path, text)
    assert error.key == "contact.ball_ball.static_friction" and "needs shear_stiffness" in error.problem


def test_turning_and_rescaling_carry_the_statistics_region(tmp_path):
    """The packing fraction's box turns with the scene (a quarter turn about z maps the axes
    onto the axes) and scales with its lengths; a turn off the axes cannot carry a box."""
    from scarab.transform import moved, rescaled

    case = load_case(write(tmp_path, MINIMAL + STATISTICS))
    quarter = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    turned = moved(case, quarter, np.array([1.0, 2.0, 3.0]))
    assert np.allclose(turned.statistics.region, [[0.9, 1.9, 3.0], [1.1, 2.1, 3.05]], rtol=0, atol=1e-15)
    assert np.array_equal(rescaled(case, length=1e3).statistics.region, case.statistics.region * 1e3)
    with pytest.raises(ValueError, match="axis-aligned box"):
        moved(case, np.array([[0.6, -0.8, 0.0], [0.8, 0.6, 0.0], [0.0, 0.0, 1.0]]), np.zeros(3))


def test_a_hertz_damping_fit_is_one_that_exists(tmp_path):
    text = MINIMAL.replace("normal_stiffness = 1e6\n", 'model = "hertz"\nyoung_modulus = 1e9\npoisson_ratio = 0.3\n'
                           'restitution = 0.5\ndamping_fit = "tsuji"\n')
    error = error_of(tmp_path, text)
    assert error.key == "contact.ball_ball.damping_fit" and "'thornton': Thornton et al. (2013)" in error.problem
