"""ParaView output (scarab.paraview): the files hold a run's own numbers exactly, one frame
every vtk_every steps and the last, listed with their times in the .pvd series."""

import json
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

from conftest import case_path
from scarab.adapters import run_case
from scarab.api import compare
from scarab.case import load_case
from scarab.cli import main
from scarab.errors import CaseError
from scarab.results import read_result

EVERY = 500


def _case(tmp_path, base="paper_50_balls_friction", output="vtk_every = 500"):
    path = tmp_path / "case.toml"
    path.write_text(f'[case]\nname = "vtk_case"\nextends = "{case_path(base)}"\n\n[output]\n{output}\n')
    return path


def _series(path):
    """(time, file) of every data set of a .pvd file."""
    return [(float(d.get("timestep")), d.get("file")) for d in ET.parse(path).getroot().iter("DataSet")]


def _by_id(mesh, ids):
    """Rows of a balls file in the order of `ids` (whatever order the file holds them in)."""
    order = np.argsort(mesh.point_data["id"])
    return order[np.searchsorted(mesh.point_data["id"], ids, sorter=order)]


def test_frames_hold_the_run_exactly(tmp_path):
    """Positions, radii, ids, velocities, spins and contact forces of the last frame are the
    run's own, bit for bit; a frame every vtk_every steps, at t = n dt, and run.json lists them."""
    case = load_case(_case(tmp_path))
    out = tmp_path / "run"
    result = run_case(case, "scarab", out)
    steps = result.info["steps"]
    expected = sorted(set(range(0, steps + 1, EVERY)) | {steps})
    for kind in ("balls", "contacts"):
        series = _series(out / f"{kind}.pvd")
        assert [name for _, name in series] == [f"vtk/{kind}_{n:06d}.vtu" for n in expected]
        assert [t for t, _ in series] == [n * case.dt for n in expected]
    files = json.loads((out / "run.json").read_text())["files"]
    assert {"balls.pvd", "contacts.pvd"} | {f"vtk/{k}_{n:06d}.vtu" for k in ("balls", "contacts") for n in expected} \
        <= set(files)

    balls = meshio.read(out / f"vtk/balls_{steps:06d}.vtu")
    rows = _by_id(balls, result.ids)
    assert np.array_equal(balls.point_data["id"][rows], result.ids)
    assert np.array_equal(balls.points[rows], result.positions)
    assert np.array_equal(balls.point_data["radius"][rows], case.radii[case.index_of(result.ids)])
    assert np.array_equal(balls.point_data["velocity"][rows], result.velocities)
    assert np.array_equal(balls.point_data["spin"][rows], result.spins)

    lines = meshio.read(out / f"vtk/contacts_{steps:06d}.vtu")
    c = result.contacts
    assert np.array_equal(lines.cell_data["a"][0], c.a)
    assert np.array_equal(lines.cell_data["fn"][0], c.fn)
    assert np.array_equal(lines.cell_data["overlap"][0], c.overlap)
    assert np.array_equal(lines.cell_data["ft"][0], np.linalg.norm(c.shear, axis=1))
    start, end = lines.points[lines.cells_dict["line"]].transpose(1, 0, 2)
    assert np.array_equal(start, result.positions[np.searchsorted(result.ids, c.a)])
    wall = np.isin(c.b, case.wall_names())
    assert wall.any() and (~wall).any()
    assert np.array_equal(end[wall], c.point[wall])
    assert np.array_equal(end[~wall], result.positions[np.searchsorted(result.ids, c.b[~wall].astype(int))])
    # the geometry, independently of how the code found it: a pair's line is as long as the
    # radii less the overlap; a wall's starts R_a - overlap from the wall's plane and ends
    # overlap/2 behind it, along the wall's normal
    radius = case.radii[case.index_of(c.a)]
    other = case.radii[case.index_of(c.b[~wall].astype(int))]
    length = np.linalg.norm(end[~wall] - start[~wall], axis=1)
    assert np.abs(length - (radius[~wall] + other - c.overlap[~wall])).max() < 1e-15
    walls = {w.name: w for w in case.walls}
    normal = np.array([walls[name].normal for name in c.b[wall]])
    plane = np.array([walls[name].point for name in c.b[wall]])
    height = np.einsum("ij,ij->i", start[wall] - plane, normal)
    assert np.abs(height - (radius[wall] - c.overlap[wall])).max() < 1e-15
    assert np.abs(np.einsum("ij,ij->i", end[wall] - plane, normal) + 0.5 * c.overlap[wall]).max() < 1e-15
    assert np.abs(np.cross(end[wall] - start[wall], normal)).max() < 1e-15


def test_frames_inside_the_run_match_the_trace(tmp_path):
    """A frame inside the run holds the traced balls where trace.csv has them at that step."""
    case = load_case(_case(tmp_path))
    result = run_case(case, "scarab", tmp_path / "run")
    balls = meshio.read(tmp_path / "run" / f"vtk/balls_{EVERY:06d}.vtu")
    trace = result.trace[np.isclose(result.trace[:, 0], EVERY * case.dt, rtol=0.0, atol=0.1 * case.dt)]
    assert len(trace) == len(case.trace_balls)
    rows = _by_id(balls, trace[:, 1].astype(int))
    assert np.array_equal(balls.points[rows], trace[:, 2:5])
    assert np.array_equal(balls.point_data["velocity"][rows], trace[:, 5:8])


def test_no_vtk_no_files(tmp_path, paper_case):
    """Without --vtk or vtk_every a run writes no ParaView file."""
    run_case(paper_case, "scarab", tmp_path)
    files = json.loads((tmp_path / "run.json").read_text())["files"]
    assert not [f for f in files if f.endswith((".vtu", ".pvd"))]


def test_cli_vtk_and_default_interval(tmp_path):
    """`scarab run --vtk` on a case without vtk_every: a frame every hundredth of the run."""
    out = tmp_path / "run"
    assert main(["run", str(case_path("paper_50_balls")), "--out", str(out), "--vtk"]) == 0
    steps = read_result(out).info["steps"]
    every = max(1, load_case(case_path("paper_50_balls")).n_steps // 100)
    assert len(_series(out / "balls.pvd")) == len(set(range(0, steps + 1, every)) | {steps})


@pytest.mark.parametrize("value, problem", [
    ("0", "must be >= 1"), ("-3", "must be >= 1"), ("2.5", "must be an integer"), ('"10"', "must be an integer"),
    ("true", "must be an integer"), ("[10]", "must be an integer"), ("18014398509481984", "at most 2**53"),
])
def test_bad_vtk_every(tmp_path, value, problem):
    path = _case(tmp_path, output=f"vtk_every = {value}")
    with pytest.raises(CaseError) as caught:
        load_case(path)
    message = str(caught.value)
    assert str(path) in message and "output.vtk_every" in message and problem in message


def test_compare_writes_every_final_state(tmp_path, paper_case):
    """`compare` leaves each code's final state and the exact equilibrium as VTU files, the
    numbers of their run folders exactly."""
    compare(paper_case, codes=("scarab",), out=tmp_path, sweep=False, progress=lambda *a: None)
    for name in ("scarab", "equilibrium"):
        result = read_result(tmp_path / name)
        balls = meshio.read(tmp_path / "vtk" / f"{name}_balls.vtu")
        rows = _by_id(balls, result.ids)
        assert np.array_equal(balls.points[rows], result.positions)
        assert ("velocity" in balls.point_data) == (result.velocities is not None)
        lines = meshio.read(tmp_path / "vtk" / f"{name}_contacts.vtu")
        assert np.array_equal(lines.cell_data["fn"][0], result.contacts.fn)


def test_frames_of_a_renumbered_run_are_in_the_case_numbering(tmp_path, monkeypatch):
    """A big case runs numbered along a Morton curve (scarab.ordering); its frames still hold
    each ball under its own id, with the final positions, velocities and forces exactly."""
    import scarab.ordering

    monkeypatch.setattr(scarab.ordering, "ORDER_MIN", 1)
    case = load_case(_case(tmp_path))
    order = scarab.ordering.numbering_for(case)
    assert order is not None and not np.array_equal(order, np.arange(case.n_balls))
    result = run_case(case, "scarab", tmp_path / "run")
    steps = result.info["steps"]
    balls = meshio.read(tmp_path / "run" / f"vtk/balls_{steps:06d}.vtu")
    rows = _by_id(balls, result.ids)
    assert np.array_equal(balls.points[rows], result.positions)
    assert np.array_equal(balls.point_data["spin"][rows], result.spins)
    lines = meshio.read(tmp_path / "run" / f"vtk/contacts_{steps:06d}.vtu")
    assert np.array_equal(lines.cell_data["fn"][0], result.contacts.fn)
    start = lines.points[lines.cells_dict["line"][:, 0]]
    assert np.array_equal(start, result.positions[np.searchsorted(result.ids, result.contacts.a)])
