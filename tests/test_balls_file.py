"""Packings from files: `[[balls.file]]` (CSV, NPY, Parquet, LIGGGHTS dump, YADE text) and
the settle-then-test workflow of `scarab run --save-state`."""

import shutil
import statistics
import subprocess
import time

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import scarab.case.ballfiles
from scarab.case import load_case
from scarab.case.ballfiles import write_packing
from scarab.cli import main
from scarab.errors import CaseError

SCENE = """
[contact.ball_ball]
normal_stiffness = 1e4
normal_damping = 0.05
shear_stiffness = 1e4
friction = 0.5

[[walls]]
name = "floor"
points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]

[gravity]
acceleration = [0.0, 0.0, -9.81]

[control]
dt = 1e-5
end_time = {end_time}
max_initial_overlap = 1e-3  # a settled packing overlaps a little
"""


def _case(folder, balls, end_time=2e-3, name="packed"):
    path = folder / f"{name}.toml"
    path.write_text(f'[case]\nname = "{name}"\n{balls}\n' + SCENE.format(end_time=end_time))
    return path


def _file_case(folder, data, extra="", name="from_file"):
    return _case(folder, f'[[balls.file]]\npath = "{data}"\n{extra}', name=name)


SETTLING = """
[[balls.random]]
count = 40
box = [[0.0, 0.0, 0.0], [0.1, 0.1, 0.2]]
radius = [0.004, 0.006]
density = 2500.0
seed = 3
velocity = [0.3, -0.2, 0.0]
"""


@pytest.mark.parametrize("suffix", ["csv", "npy", "parquet"])
def test_save_state_round_trips_bit_for_bit(tmp_path, suffix):
    """A packing settled by one run and saved with --save-state starts a later case with
    the same positions, velocities, spins, radii and masses, bit for bit."""
    state = tmp_path / f"settled.{suffix}"
    assert main(["run", str(_case(tmp_path, SETTLING, end_time=0.02)), "--out", str(tmp_path / "settle"),
                 "--save-state", str(state)]) == 0
    final = pd.read_csv(tmp_path / "settle" / "positions.csv")
    assert np.abs(final[["wx", "wy", "wz"]].to_numpy()).max() > 0.0  # the balls turned: spins are saved too
    case = load_case(_file_case(tmp_path, state.name))
    settled = load_case(tmp_path / "packed.toml")
    assert case.ids.tolist() == final["id"].tolist()
    for ours, columns in (("positions", "xyz"), ("velocities", ["vx", "vy", "vz"]),
                          ("angular_velocities", ["wx", "wy", "wz"])):
        assert np.array_equal(getattr(case, ours), final[list(columns)].to_numpy()), ours
    assert np.array_equal(case.radii, settled.radii) and np.array_equal(case.masses, settled.masses)
    assert np.array_equal(case.inertias, settled.inertias)


@pytest.mark.parametrize("suffix", ["csv", "npy", "parquet"])
def test_save_state_keeps_a_given_moment_of_inertia(tmp_path, suffix):
    """A ball whose inertia the case gives (a hollow one: 2/3 m R^2, not 2/5) keeps it through
    --save-state and [[balls.file]], and spins the same: its spin under the same torque
    follows from I, so a default 2/5 m R^2 on reloading would turn it faster."""
    listed = ("[[balls.list]]\nid = 1\nposition = [0.0, 0.0, 0.0099]\nradius = 0.01\nmass = 0.02\n"
              "inertia = 1.3333333333333333e-6\nangular_velocity = [0.0, 30.0, 0.0]\nvelocity = [0.2, 0.0, 0.0]")
    state = tmp_path / f"rolled.{suffix}"
    assert main(["run", str(_case(tmp_path, listed, end_time=0.01)), "--out", str(tmp_path / "roll"),
                 "--save-state", str(state)]) == 0
    again = load_case(_file_case(tmp_path, state.name))
    assert again.inertias.tolist() == [1.3333333333333333e-6]
    assert again.inertias[0] != 0.4 * again.masses[0] * again.radii[0] ** 2


def test_a_yade_export_with_many_comment_lines_loads_in_linear_time(tmp_path):
    """Comment lines are skipped in one pass (each once): 1e5 of them before two spheres."""
    (tmp_path / "noted.txt").write_bytes(b"#format x_y_z_r\n" + b"# a note\n" * 100_000 + b"0.1 0.1 0.1 0.01\n"
                                         b"0.15 0.1 0.1 0.02\n")
    started = time.perf_counter()
    case = load_case(_file_case(tmp_path, "noted.txt", "density = 2000.0"))
    assert case.radii.tolist() == [0.01, 0.02] and time.perf_counter() - started < 5.0


def _lattice(count, radius=0.001):
    """`count` balls of `radius` on a cubic lattice of spacing 2.2 R, random velocities."""
    side = int(np.ceil(count ** (1.0 / 3.0)))
    cells = np.stack(np.unravel_index(np.arange(count), (side, side, side)), axis=1)
    rng = np.random.default_rng(7)
    return dict(ids=np.arange(1, count + 1) * 3, positions=(cells + 0.5) * 2.2 * radius + rng.uniform(0, 1e-5, (count, 3)),
                velocities=rng.standard_normal((count, 3)), radii=np.full(count, radius),
                masses=rng.uniform(1e-5, 2e-5, count), spins=rng.standard_normal((count, 3)))


@pytest.mark.parametrize("suffix", ["csv", "npy", "parquet"])
def test_a_1e5_ball_packing_loads_in_under_a_second(tmp_path, suffix):
    """A 1e5-ball packing written by write_packing loads through [[balls.file]] bit for bit,
    in under 1 s (the median of 3 loads; benchmarks/balls_file.py times it closely)."""
    balls = _lattice(100_000)
    write_packing(tmp_path / f"big.{suffix}", **balls)
    path = _file_case(tmp_path, f"big.{suffix}")
    times = []
    for _ in range(3):
        start = time.perf_counter()
        case = load_case(path)
        times.append(time.perf_counter() - start)
    assert statistics.median(times) < 1.0, times
    assert np.array_equal(case.ids, balls["ids"]) and np.array_equal(case.positions, balls["positions"])
    assert np.array_equal(case.velocities, balls["velocities"])
    assert np.array_equal(case.angular_velocities, balls["spins"])
    assert np.array_equal(case.masses, balls["masses"])


LIGGGHTS_DECK = """atom_style granular
atom_modify map array
boundary f f f
newton off
communicate single vel yes
units si
region box block -1 1 -1 1 -1 1 units box
create_box 1 box
neighbor 0.002 bin
neigh_modify delay 0
fix m1 all property/global youngsModulus peratomtype 5e6
fix m2 all property/global poissonsRatio peratomtype 0.45
fix m3 all property/global coefficientRestitution peratomtypepair 1 0.3
fix m4 all property/global coefficientFriction peratomtypepair 1 0.5
pair_style gran model hertz tangential history
pair_coeff * *
timestep 1e-5
create_atoms 1 single 0.5 0.5 0.5 units box
create_atoms 1 single 0.6 0.5 0.5 units box
set atom * diameter 0.02 density 2500
velocity all set 0.5 0 0 units box
fix integr all nve/sphere
dump d all custom 1 packing.dump id type x y z vx vy vz omegax omegay omegaz radius mass
run 2
"""


@pytest.mark.skipif(shutil.which("liggghts") is None, reason="liggghts is not on PATH")
def test_a_liggghts_dump_made_by_liggghts(tmp_path):
    """The last of the dump's three timesteps: its positions, velocities, radii and masses."""
    (tmp_path / "in.deck").write_text(LIGGGHTS_DECK)
    subprocess.run(["liggghts", "-in", "in.deck", "-log", "none"], cwd=tmp_path, check=True, capture_output=True,
                   timeout=120)
    case = load_case(_file_case(tmp_path, "packing.dump"))
    assert case.ids.tolist() == [1, 2]
    assert case.positions[:, 0].tolist() == [0.50001, 0.60001]  # two steps of 1e-5 s at 0.5 m/s, %g digits
    assert case.velocities[:, 0].tolist() == [0.5, 0.5]
    assert case.radii.tolist() == [0.01, 0.01] and case.masses.tolist() == [0.010472, 0.010472]


YADE_SCRIPT = """from yade import export
O.bodies.append([sphere((0.1, 0.1, 0.1), 0.01), sphere((0.15, 0.1, 0.1), 0.02)])
export.text("packing.txt")
export.textExt("ids.txt", format="id_x_y_z_r_matId", comment="two balls")
"""


@pytest.mark.skipif(shutil.which("yade") is None, reason="yade is not on PATH")
def test_yade_text_exports_made_by_yade(tmp_path):
    """export.text (x y z r) and textExt's id_x_y_z_r_matId, with the table's density; YADE's
    body ids (from 0) are not ball ids, which run from first_id."""
    (tmp_path / "export.py").write_text(YADE_SCRIPT)
    subprocess.run(["yade", "-x", "export.py"], cwd=tmp_path, check=True, capture_output=True, timeout=300)
    for name in ("packing.txt", "ids.txt"):
        case = load_case(_file_case(tmp_path, name, "density = 2000.0\nfirst_id = 5\nformat = \"yade_text\"",
                                    name=name.split(".")[0]))
        assert case.ids.tolist() == [5, 6]
        assert case.positions.tolist() == [[0.1, 0.1, 0.1], [0.15, 0.1, 0.1]]
        assert case.radii.tolist() == [0.01, 0.02]
        assert case.masses.tolist() == [4.0 * np.pi / 3.0 * r * r * r * 2000.0 for r in (0.01, 0.02)]


def test_balls_from_several_tables_combine(tmp_path):
    """A file's balls join the listed ones; ids without an id column follow the last one."""
    (tmp_path / "more.csv").write_text("x,y,z\n0.1,0.1,0.1\n0.2,0.1,0.1\n")
    listed = "[[balls.list]]\nid = 7\nposition = [0.3, 0.1, 0.1]\nradius = 0.01\nmass = 0.01\n"
    case = _case(tmp_path, listed + '[[balls.file]]\npath = "more.csv"\nradius = 0.02\nmass = 0.5\n')
    loaded = load_case(case)
    assert loaded.ids.tolist() == [7, 8, 9] and loaded.radii.tolist() == [0.01, 0.02, 0.02]


GOOD = "id,x,y,z,radius,mass\n1,0.1,0.1,0.1,0.01,0.02\n2,0.2,0.1,0.1,0.01,0.02\n"
MALFORMED = [  # (file name, contents, table keys, key at fault, words the message holds)
    ("p.csv", "id,x,y,radius,mass\n1,0.1,0.1,0.01,0.02\n", "", "path", ["p.csv", "no column 'z'"]),
    ("p.csv", GOOD.replace("0.2,", "nan,"), "", "path", ["row 2, line 3, column 'x'", "nan"]),
    ("p.csv", GOOD.replace("0.2,", "abc,"), "", "path", ["row 2, line 3, column 'x'", "'abc'"]),
    ("p.csv", GOOD.replace("0.01,0.02\n2", "-0.01,0.02\n2"), "", "path", ["row 1, line 2, column 'radius'", "> 0"]),
    ("p.csv", GOOD.replace(",0.02\n2", ",0\n2"), "", "path", ["row 1, line 2, column 'mass'", "> 0"]),
    ("p.csv", GOOD.replace("\n2,", "\n1,"), "", "path", ["duplicate ball id 1", "row 2", "row 1"]),
    ("p.csv", GOOD.replace("\n2,", "\n2.5,"), "", "path", ["row 2, line 3, column 'id'", "2.5"]),
    ("p.csv", GOOD.replace("\n2,", "\n0,"), "", "path", ["row 2", "not a ball id"]),
    ("p.csv", GOOD + "3,0.3,0.1\n", "", "path", ["row 3, line 4, column 'z'", "missing"]),
    ("p.csv", GOOD + "3,0.3,0.1,0.1,0.01,0.02,9\n", "", "path", ["not a readable CSV table"]),
    ("p.csv", "", "", "path", ["not a readable CSV table"]),
    ("p.csv", "id,x,y,z,radius,mass\n", "", "path", ["no rows"]),
    ("p.csv", "\xff\xfe", "", "path", ["not a readable CSV"]),
    ("p.csv", GOOD, "radius = 0.01", "radius", ["has a radius column"]),
    ("p.csv", GOOD.replace(",mass", "").replace(",0.02", ""), "", "path", ["no mass or density column"]),
    ("p.csv", GOOD, 'columns = {radius = "r"}', "columns.radius", ["no column 'r'"]),
    ("p.csv", GOOD, 'columns = {size = "r"}', "columns.size", ["unknown key"]),
    ("p.csv", GOOD, 'format = "xlsx"', "format", ["'xlsx' is not known"]),
    ("p.xyz", GOOD, "", "format", ["is needed"]),
    ("p.npy", GOOD, "", "path", ["not a readable .npy array"]),
    ("p.parquet", GOOD, "", "path", ["not a readable Parquet table"]),
    ("p.dump", GOOD, "", "path", ["no 'ITEM: TIMESTEP'"]),
    ("p.dump", "ITEM: TIMESTEP\n5\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\n"
               "ITEM: ATOMS id type x y z radius mass\n1 1 0.1 0.1 0.1 0.01 0.02\n", "", "path",
     ["lists 1 atoms, not the 2"]),
    ("p.txt", "#format x_y_z_r\n0.1\t0.1\t0.1\t-0.01\n", "mass = 0.1", "path", ["row 1, line 2, column 'r'"]),
    ("p.txt", "#format polyhedra\n0.1\t0.1\t0.1\t0.01\n", "mass = 0.1", "path", ["#format polyhedra"]),
]


@pytest.mark.parametrize("name, contents, extra, key, words", MALFORMED)
def test_a_malformed_file_is_a_case_error(tmp_path, capsys, name, contents, extra, key, words):
    """Each problem names the case file, the key, the data file and the row and column at
    fault; the command line prints it on one line and exits 2."""
    (tmp_path / name).write_bytes(contents.encode("latin-1"))
    case = _file_case(tmp_path, name, extra)
    with pytest.raises(CaseError) as error:
        load_case(case)
    assert error.value.path == str(case) and error.value.key == f"balls.file[0].{key}"
    for word in words:
        assert word in error.value.problem, error.value.problem
    assert main(["check", str(case)]) == 2
    assert "Traceback" not in capsys.readouterr().err


def test_a_missing_file_a_folder_and_a_huge_file(tmp_path, monkeypatch):
    case = _file_case(tmp_path, "p.csv")
    with pytest.raises(CaseError, match=r"balls.file\[0\].path\]: .*p.csv: cannot be read: No such file"):
        load_case(case)
    (tmp_path / "p.csv").mkdir()
    with pytest.raises(CaseError, match="p.csv: is not a regular file"):
        load_case(case)
    (tmp_path / "p.csv").rmdir()
    (tmp_path / "p.csv").write_text(GOOD)
    monkeypatch.setattr(scarab.case.ballfiles, "MAX_BALL_FILE_BYTES", 20)
    with pytest.raises(CaseError, match="bytes, more than the 20 a ball file may have"):
        load_case(case)


def test_ids_unique_across_tables(tmp_path):
    (tmp_path / "p.csv").write_text(GOOD)
    listed = "[[balls.list]]\nid = 2\nposition = [0.3, 0.1, 0.1]\nradius = 0.01\nmass = 0.01\n"
    with pytest.raises(CaseError, match=r"\[balls.file\[0\].path\]: duplicate ball id 2 \(.*p.csv row 2, line 3\) "
                                        r"\(also at balls.list\[0\].id\)"):
        load_case(_case(tmp_path, listed + '[[balls.file]]\npath = "p.csv"\n'))


def test_save_state_refuses_unsafe_targets(tmp_path, capsys):
    case = str(_case(tmp_path, SETTLING))
    out = tmp_path / "run"
    for target, words in ((tmp_path, "is a folder"), (tmp_path / "state.toml", "give a file ending in"),
                          (out / "state.csv", "lies in the run folder"),
                          (tmp_path / "case.toml" / "state.csv", "is a file")):
        (tmp_path / "case.toml").write_text("")
        assert main(["run", case, "--out", str(out), "--save-state", str(target)]) == 2
        assert words in capsys.readouterr().err
    assert not out.exists()  # refused before anything ran


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=200), st.sampled_from(["csv", "dump", "txt", "npy", "parquet"]))
def test_any_bytes_load_or_are_a_case_error(tmp_path, contents, suffix):
    """Whatever a data file holds, loading it gives a case or a CaseError, never another error."""
    (tmp_path / f"p.{suffix}").write_bytes(GOOD.encode() + contents if suffix == "csv" else contents)
    try:
        load_case(_file_case(tmp_path, f"p.{suffix}", "radius = 0.01\nmass = 0.02" if suffix == "txt" else ""))
    except CaseError:
        pass
