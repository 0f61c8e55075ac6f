"""What the two LAMMPS-family adapters, LIGGGHTS and LAMMPS, share: a rendered deck, errors
only in the program's log, contact dumps read back into pair rows (scarab.adapters.lammps_family)."""

import dataclasses
import importlib
import shutil

import numpy as np
import pytest

from scarab.adapters import CODES, run_case
from scarab.case import load_case
from scarab.adapters.lammps_family import single_block
from scarab.errors import RunError

from conftest import SHIFT, TURN, case_path, rotated

DECK_CODES = [
    pytest.param(code, marks=pytest.mark.skipif(shutil.which(CODES[code].executable) is None,
                                                reason=f"{code} is not installed"))
    for code in ("liggghts", "lammps")
]
ATOM_STYLE = {"liggghts": "granular", "lammps": "sphere"}
OFF_AXIS_WALL = {"liggghts": "all mesh/surface", "lammps": "all wall/gran/region"}  # one a wall
DUMP_FORMAT = {"liggghts": "format", "lammps": "format line"}


def adapter_module(code):
    return importlib.import_module(CODES[code].module)


@pytest.mark.parametrize("code", DECK_CODES)
def test_the_programs_error_is_surfaced_with_its_error_line(tmp_path, code):
    module = adapter_module(code)
    (tmp_path / "deck").write_text(f"units si\natom_style {ATOM_STYLE[code]}\nthis_is_not_a_command 1 2 3\n")
    with pytest.raises(RunError, match=r"ERROR.*this_is_not_a_command") as info:
        module.run_deck(tmp_path, timeout=60)
    assert module.LOG in str(info.value)
    assert (tmp_path / "command.txt").exists() and (tmp_path / module.LOG).exists()


@pytest.mark.parametrize("code", ["liggghts", "lammps"])
def test_deck_holds_only_rendered_numbers_and_wall_ids(paper_case, code):
    deck, data = adapter_module(code).render_deck(paper_case)
    assert "timestep        1.75e-06" in deck
    assert "# wall id mapping: w1=bottom, w2=x_min, w3=x_max, w4=y_min, w5=y_max" in deck
    names = paper_case.wall_names()
    for line in deck.splitlines():
        if line.startswith("#"):
            continue
        # wall names appear only in comments; commands use the ids w1..wN
        assert not any(f" {name} " in f" {line} " for name in names), line
    assert "shell" not in deck and "shell" not in data


@pytest.mark.parametrize("code", DECK_CODES)
def test_a_run_whose_balls_never_touch_reads_back_with_no_contacts(tmp_path, code):
    """Every contact dump block is empty (found: numpy read such a file as one number)."""
    case = load_case(case_path("head_on_undamped"))
    case = dataclasses.replace(case, end_time=2e-5)  # the balls close 1e-4 m at 1 m/s: no contact yet
    result = run_case(case, code, tmp_path)
    assert len(result.contacts.fn) == 0
    expected = case.positions + case.velocities * 2e-5
    assert np.abs(result.positions - expected).max() < 1e-15


@pytest.mark.parametrize("code", DECK_CODES)
def test_the_rotated_paper_case_gives_the_rotated_answer(paper_case, paper_run, tmp_path, code):
    """Five off-axis walls (LIGGGHTS: one mesh triangle each covering the box; LAMMPS: plane
    regions): the native answer turned and shifted, positions to 1e-12 m (measured 4e-16 m),
    the same stop step, contacts and forces."""
    result = run_case(rotated(paper_case), code, tmp_path, ledger=False)
    assert (tmp_path / "deck").read_text().count(OFF_AXIS_WALL[code]) == 5
    assert result.info["equilibrium_reached"] and result.info["steps"] == paper_run.info["steps"]
    assert np.abs(result.positions - (paper_run.positions @ TURN.T + SHIFT)).max() < 1e-12
    ours = dict(zip(paper_run.contacts.keys(), paper_run.contacts.fn))
    theirs = dict(zip(result.contacts.keys(), result.contacts.fn))
    assert set(ours) == set(theirs)
    assert max(abs(theirs[k] - ours[k]) / ours[k] for k in ours) < 1e-6


@pytest.mark.parametrize("code", DECK_CODES)
def test_the_bare_deck_moves_the_balls_as_the_harness_does(sudden, tmp_path, code):
    """The bare deck (the benchmarks' anchor) keeps the model, walls, loads and neighbour
    settings and drops every harness line: with a final position dump added, its balls end
    where the harness run's do, bit for bit."""
    module = adapter_module(code)
    harness = run_case(sudden, code, tmp_path / "harness", ledger=False)
    folder = tmp_path / "bare"
    folder.mkdir()
    module.write_inputs(folder, sudden, module.template_values(sudden, bare_steps=800))
    deck = (folder / "deck").read_text()
    lines = [line.split() for line in deck.splitlines() if line and not line.startswith("#")]
    commands = [line[0] for line in lines]
    # one run of the 800 steps (LIGGGHTS sets the per-atom loads after a `run 0`); the only
    # computes are LAMMPS' reading the per-atom loads for the addforce variables
    assert [line[1] for line in lines if line[0] == "run" and line[1] != "0"] == ["800"]
    assert all(line[3] == "property/atom" for line in lines if line[0] == "compute")
    assert not {"dump", "thermo_style", "if"} & set(commands)
    (folder / "deck").write_text(
        deck + f'write_dump all custom end.dump id x y z modify sort id {DUMP_FORMAT[code]} "%d %.17g %.17g %.17g"\n')
    module.run_deck(folder, timeout=60)
    end = single_block(folder / "end.dump")
    assert np.array_equal(end[:, 0], sudden.ids) and np.array_equal(end[:, 1:], harness.positions)


def _uneven(case, count, steps, ramp=None):
    """`case` with `count` loads of uneven forces (N), each on one ball, cycling through all but
    the last ball (several loads on each) and alternating between two ramp times (`ramp`,
    default the case's, and half of it), as a generated member's top layer has them."""
    from scarab.case import Load

    ramp = case.loads[0].ramp_time if ramp is None else ramp
    loads = tuple(Load(np.array([0.1 * k, 0.0, -1.0 - k]), ramp if k % 2 == 0 else 0.5 * ramp,
                       (int(case.ids[k % (case.n_balls - 1)]),))
                  for k in range(count))
    return dataclasses.replace(case, loads=loads, end_time=steps * case.dt, equilibrium=None)


@pytest.mark.parametrize("code", DECK_CODES)
def test_many_uneven_loads_run_per_atom_and_close_the_ledger(paper_case, tmp_path, code):
    """Loads are per-atom values, one addforce a ramp class on `all`, not an atom group each
    (LAMMPS and LIGGGHTS allow 32): 300 loads, six on most balls, in two ramp classes, run
    and move the balls as the native solver does (measured 3e-17 m), the work of the loads
    is the native ledger's to round-off (measured 2e-12 of it) and the balance closes as on
    the paper case (test_peer_codes' 1e-6 of the loads' work; measured 5.5e-7, the native
    run's 4.9e-8: the dashpots' quadratures differ, see there)."""
    from scarab.adapters import availability
    from scarab.solver import run

    case = _uneven(paper_case, 300, 2000)
    assert availability(code, case) is None
    theirs, ours = run_case(case, code, tmp_path / code, ledger=True), run(case)
    deck = (tmp_path / code / "deck").read_text()
    assert deck.count(" all addforce ") == 2 and "group     gl" not in deck
    assert np.abs(theirs.positions - ours.positions).max() < 1e-15
    e, f = ours.energy, theirs.energy
    scale = e["work_loads"][-1]
    assert np.abs(f["work_loads"] - e["work_loads"]).max() < 1e-9 * scale
    assert np.abs(f["balance_error"]).max() < 1e-6 * scale


@pytest.mark.parametrize("code", ["yade"] + DECK_CODES)
def test_several_loads_on_a_ball_add_up_once_the_ramps_end(paper_case, tmp_path, code):
    """Ramps of 200 and 100 steps that end within a 600-step run, 60 loads on 49 balls (two on
    most), and one load that names a ball twice (it carries it once): once the ramps end each
    ball carries the sum of its loads in every code (YADE's permanent force, setPermF, once
    held only the last load of a ball: 5.4e-8 m off by the end), and the balls move as
    natively, to 1e-13 m."""
    from scarab.case import Load
    from scarab.solver import run

    case = _uneven(paper_case, 60, 600, ramp=200 * paper_case.dt)
    twice = Load(np.array([30.0, -20.0, -500.0]), 200 * paper_case.dt, (int(case.ids[7]), int(case.ids[7])))
    case = dataclasses.replace(case, loads=case.loads + (twice,))
    case = dataclasses.replace(case, gravity=dataclasses.replace(case.gravity, ramp_time=200 * paper_case.dt))
    theirs, ours = run_case(case, code, tmp_path / code, ledger=False), run(case)
    assert np.abs(theirs.positions - ours.positions).max() < 1e-13
