"""What is particular to the LIGGGHTS adapter (the shared physics tests are in test_peer_codes.py)."""

import dataclasses
import shutil

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from scarab.adapters import run_case
from scarab.adapters.lammps_family import single_block
from scarab.adapters.liggghts import render_deck, run_deck, template_values, write_inputs
from scarab.case import EquilibriumStop, Ramp, load_case
from scarab.errors import RunError
from scarab.transform import moved

from conftest import case_path

pytestmark = pytest.mark.skipif(shutil.which("liggghts") is None, reason="liggghts is not installed")


def test_pulling_dashpot_switches_the_clamp_off(paper_case):
    deck, _ = render_deck(load_case(case_path("head_on_c14")))
    assert "limitForce off" in deck and "limitForce on" not in deck
    deck, _ = render_deck(paper_case)
    assert "limitForce on" in deck and "limitForce off" not in deck


def test_liggghts_error_is_surfaced_with_its_error_line(tmp_path):
    (tmp_path / "deck").write_text("units si\natom_style granular\nthis_is_not_a_command 1 2 3\n")
    with pytest.raises(RunError, match=r"ERROR.*this_is_not_a_command") as info:
        run_deck(tmp_path, timeout=60)
    assert "log.liggghts" in str(info.value)
    assert (tmp_path / "command.txt").exists() and (tmp_path / "log.liggghts").exists()


def test_deck_holds_only_rendered_numbers_and_wall_ids(paper_case):
    deck, data = render_deck(paper_case)
    assert "timestep        1.75e-06" in deck
    assert "# wall id mapping: w1=bottom, w2=x_min, w3=x_max, w4=y_min, w5=y_max" in deck
    names = paper_case.wall_names()
    for line in deck.splitlines():
        if line.startswith("#"):
            continue
        # wall names appear only in comments; commands use the ids w1..wN
        assert not any(f" {name} " in f" {line} " for name in names), line
    assert "shell" not in deck and "shell" not in data


def test_a_run_whose_balls_never_touch_reads_back_with_no_contacts(tmp_path):
    """Every contact dump block is empty (found: numpy read such a file as one number)."""
    case = load_case(case_path("head_on_undamped"))
    case = dataclasses.replace(case, end_time=2e-5)  # the balls close 1e-4 m at 1 m/s: no contact yet
    result = run_case(case, "liggghts", tmp_path)
    assert len(result.contacts.fn) == 0
    expected = case.positions + case.velocities * 2e-5
    assert np.abs(result.positions - expected).max() < 1e-15


TURN = Rotation.from_euler("xyz", [0.3, -0.7, 1.1]).as_matrix()
SHIFT = np.array([0.5, -0.2, 0.1])  # m


def _rotated(case):
    """`case` turned about all three axes and shifted: every wall becomes a mesh wall."""
    return moved(case, TURN, SHIFT, name=f"{case.name}_rotated")


def test_the_rotated_paper_case_gives_the_rotated_answer(paper_case, paper_run, tmp_path):
    """Five mesh walls, each one triangle covering the box: the native answer turned and
    shifted, positions to 1e-12 m (measured 4e-16 m), the same contacts and forces."""
    result = run_case(_rotated(paper_case), "liggghts", tmp_path, ledger=False)
    assert result.info["equilibrium_reached"] and result.info["steps"] == paper_run.info["steps"]
    assert np.abs(result.positions - (paper_run.positions @ TURN.T + SHIFT)).max() < 1e-12
    ours = dict(zip(paper_run.contacts.keys(), paper_run.contacts.fn))
    theirs = dict(zip(result.contacts.keys(), result.contacts.fn))
    assert set(ours) == set(theirs)
    assert max(abs(theirs[k] - ours[k]) / ours[k] for k in ours) < 1e-6


@pytest.fixture(scope="module")
def sudden(paper_case):
    """The rotated (mesh-walled) paper box, loaded without ramps, for 800 steps in one run."""
    turned = _rotated(paper_case)
    return dataclasses.replace(
        turned, end_time=800 * paper_case.dt, relaxation=None, equilibrium=None,
        gravity=Ramp(turned.gravity.vector, 0.0),
        loads=tuple(dataclasses.replace(load, ramp_time=0.0) for load in turned.loads))


@pytest.fixture(scope="module")
def sudden_run(sudden, tmp_path_factory):
    return run_case(sudden, "liggghts", tmp_path_factory.mktemp("sudden"))


def test_a_run_in_chunks_gives_the_uninterrupted_run_bit_for_bit(sudden, sudden_run, tmp_path):
    """Equilibrium checks cut the run into chunks, each continued with `run N pre no`,
    which recomputes no forces: 40 chunks give the numbers of one run, ledger too."""
    chunked = dataclasses.replace(sudden, equilibrium=EquilibriumStop(tolerance=1e-300, check_every=20))
    parts = run_case(chunked, "liggghts", tmp_path)
    assert (tmp_path / "deck").read_text().count("pre no") >= 1
    assert parts.info["steps"] == sudden_run.info["steps"] == 800
    assert np.array_equal(parts.positions, sudden_run.positions)
    assert np.array_equal(parts.velocities, sudden_run.velocities)
    assert np.array_equal(parts.trace, sudden_run.trace)
    for term, values in sudden_run.energy.items():
        assert np.array_equal(parts.energy[term], values, equal_nan=True), term


def test_the_bare_deck_moves_the_balls_as_the_harness_does(sudden, sudden_run, tmp_path):
    """The bare deck (the benchmarks' anchor) keeps the model, walls, loads and neighbour
    settings and drops every harness line: with a final position dump added, its balls end
    where the harness run's do, bit for bit."""
    write_inputs(tmp_path, sudden, template_values(sudden, bare_steps=800))
    deck = (tmp_path / "deck").read_text()
    commands = [line.split()[0] for line in deck.splitlines() if line and not line.startswith("#")]
    assert commands.count("run") == 1 and not {"compute", "dump", "thermo_style", "if"} & set(commands)
    (tmp_path / "deck").write_text(deck + 'write_dump all custom end.dump id x y z modify sort id format "%d %.17g %.17g %.17g"\n')
    run_deck(tmp_path, timeout=60)
    end = single_block(tmp_path / "end.dump")
    assert np.array_equal(end[:, 0], sudden.ids) and np.array_equal(end[:, 1:], sudden_run.positions)


def test_a_ball_that_leaves_the_box_of_mesh_walls_stops_the_run(tmp_path):
    """Mesh-wall triangles end just beyond LIGGGHTS' (then fixed) box: a ball rolling out
    along the V-groove is lost there, an error, instead of falling off the triangles' edges."""
    case = load_case(case_path("v_groove"))
    along = dataclasses.replace(case, velocities=np.array([[0.0, 3.0, 0.0]]), equilibrium=None)
    with pytest.raises(RunError, match="a ball left LIGGGHTS' simulation box"):
        run_case(along, "liggghts", tmp_path)
