"""YADE, LIGGGHTS and LAMMPS through their adapters, held to the same physics as the native solver.

Each test runs for every peer code that is installed (CI installs all three)."""

import dataclasses
import shutil

import numpy as np
import pytest

import scarab.adapters.base as base
from scarab.adapters import CODES, availability, run_case
from scarab.adapters import lammps
from scarab.adapters.liggghts import render_deck
from scarab.adapters.yade import render_script
from scarab.case import Ramp, load_case
from scarab.checks import check_references
from scarab.errors import NotSupportedError, RunError
from scarab.solver import run

from conftest import CASES, case_path

PEERS = [
    pytest.param(code, marks=pytest.mark.skipif(shutil.which(CODES[code].executable) is None,
                                                reason=f"{code} is not installed"))
    for code in ("yade", "liggghts", "lammps")
]

# Both codes apply the force of step n, computed from x_n and the dashpot on v(n-1/2), as the
# native leapfrog does: the same recurrence. YADE kicks once (v + F dt/m) like the native
# solver, LIGGGHTS' velocity Verlet in two halves, so only round-off separates the traces
# (measured 3e-17 m for both on ball 46 over the whole run). LAMMPS' nve/sphere is LIGGGHTS'
# (2.8e-17 m measured).
TRACE_TOLERANCE = {"yade": 1e-15, "liggghts": 1e-14, "lammps": 1e-14}  # m

ANALYTICAL = ["resting_ball", "free_fall", "head_on_undamped", "head_on_clamped_c14", "head_on_clamped_c43"]
PULLING = ["head_on_c14", "head_on_c43"]  # a dashpot that may pull: not YADE (LIGGGHTS limitForce off, LAMMPS
# without limit_damping)

RENDER = {"yade": render_script, "liggghts": lambda case: render_deck(case)[0],
          "lammps": lambda case: lammps.render_deck(case)[0]}


@pytest.fixture(scope="module", params=PEERS)
def peer_paper(request, tmp_path_factory, paper_case):
    code = request.param
    return code, run_case(paper_case, code, tmp_path_factory.mktemp(f"{code}_paper"))


def test_paper_case_matches_the_exact_equilibrium(peer_paper, paper_equilibrium):
    _, result = peer_paper
    assert result.info["equilibrium_reached"]
    assert np.abs(result.positions - paper_equilibrium.positions).max() < 1e-10
    assert abs(result.contacts.force_of(31, 46) - 1259.01) < 0.01


def test_paper_case_contact_forces_match_scarab(peer_paper, paper_run):
    _, result = peer_paper
    ours = dict(zip(paper_run.contacts.keys(), paper_run.contacts.fn))
    theirs = dict(zip(result.contacts.keys(), result.contacts.fn))
    assert set(ours) == set(theirs)
    assert max(abs(theirs[k] - ours[k]) / ours[k] for k in ours) < 1e-6


def test_loading_phase_and_ledger_agree_with_scarab(peer_paper, paper_run):
    code, result = peer_paper
    ours, theirs = paper_run.trace_of(46), result.trace_of(46)
    assert np.array_equal(ours["t"], theirs["t"])
    assert np.abs(ours["z"] - theirs["z"]).max() < TRACE_TOLERANCE[code]
    e, f = paper_run.energy, result.energy
    assert np.array_equal(e["t"], f["t"])
    scale = e["work_loads"][-1]
    # the same trajectory: state terms and external work differ by round-off only
    for term in ("kinetic", "elastic_ball_ball", "elastic_ball_wall", "work_gravity", "work_loads",
                 "removed_by_relaxation"):
        assert np.abs(e[term] - f[term]).max() < 1e-9 * scale, term
    # dashpot dissipation is summed by another quadrature in each code (trapezoid in time
    # natively, midpoint in YADE, trapezoid in the overlap in LIGGGHTS): they differ at O(dt)
    assert np.abs(e["dissipated_damping"] - f["dissipated_damping"]).max() < 1e-6 * scale
    # the balance measures the integration error (contacts made or broken inside a step)
    assert np.abs(f["balance_error"]).max() < 1e-6 * scale


INPUT_FILE = {"yade": "script.py", "liggghts": "deck", "lammps": "deck"}  # the generated input in a run folder
INCLINED_WALL_MARKER = {"yade": "utils.facet", "liggghts": "mesh/surface", "lammps": "wall/gran/region"}


@pytest.mark.parametrize("code", PEERS)
def test_inclined_walls(tmp_path, code):
    """Walls not normal to an axis: YADE gets a large facet each, LIGGGHTS a mesh wall of
    one large triangle (STL); the V-groove's two walls touch the ball at once."""
    case = load_case(case_path("v_groove"))
    result = run_case(case, code, tmp_path / "v_groove")
    checks = check_references(case, result)
    assert len(checks) == 2 and all(c.passed for c in checks), [(c.name, c.deviation) for c in checks]
    assert INCLINED_WALL_MARKER[code] in (tmp_path / "v_groove" / INPUT_FILE[code]).read_text()


@pytest.mark.parametrize("code", PEERS)
@pytest.mark.parametrize("name", ANALYTICAL)
def test_analytical_cases(tmp_path, code, name):
    case = load_case(case_path(name))
    result = run_case(case, code, tmp_path / name)
    checks = check_references(case, result)
    assert checks and all(c.passed for c in checks), [(c.name, c.measured, c.expected) for c in checks]


@pytest.mark.parametrize("code", ["liggghts", "lammps"])
@pytest.mark.parametrize("name", PULLING)
def test_pulling_dashpot_cases(tmp_path, code, name):
    if shutil.which(CODES[code].executable) is None:
        pytest.skip(f"{code} is not installed")
    case = load_case(case_path(name))
    checks = check_references(case, run_case(case, code, tmp_path / name))
    assert checks and all(c.passed for c in checks)


@pytest.mark.parametrize("code", ["yade", "liggghts", "lammps"])
def test_a_name_that_bypassed_the_case_loader_cannot_reach_the_input(code, paper_case):
    """Names are validated when a case is loaded; the renderers check them again."""
    hostile = dataclasses.replace(paper_case, name='x"); import os; os.system("touch /tmp/pwned") #')
    with pytest.raises(NotSupportedError, match="not a safe identifier"):
        RENDER[code](hostile)


def test_without_the_ledger_the_motion_is_the_same(peer_paper, paper_case, tmp_path):
    """--no-ledger drops only the per-step energy sums: same trajectory, exact state
    energies, and NaN (never a made-up number) where a sum is missing."""
    code, full = peer_paper
    bare = run_case(paper_case, code, tmp_path / "bare", ledger=False)
    assert np.array_equal(bare.positions, full.positions)
    for term in ("kinetic", "elastic_ball_ball", "elastic_ball_wall"):
        assert np.allclose(bare.energy[term], full.energy[term], rtol=1e-12, atol=1e-15), term
    assert np.all(np.isnan(bare.energy["dissipated_damping"])) and np.all(np.isnan(bare.energy["balance_error"]))


@pytest.mark.parametrize("code", ["yade", "liggghts", "lammps"])
def test_missing_program_is_a_clear_error(code, paper_case, tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    with pytest.raises(RunError, match="not installed"):
        run_case(paper_case, code, tmp_path / "run")


@pytest.mark.parametrize("code", PEERS)
def test_a_run_past_its_timeout_is_stopped_and_its_files_kept(code, paper_case, tmp_path):
    folder = tmp_path / "slow"
    with pytest.raises(RunError, match="did not finish within 0.3 s") as info:
        run_case(paper_case, code, folder, timeout=0.3)
    assert "stderr.log" in str(info.value)
    assert all((folder / name).exists() for name in ("command.txt", "stdout.log", "stderr.log"))
    assert (folder / INPUT_FILE[code]).exists()  # the generated input stays


def _garbage(argv, folder, timeout, **kwargs):
    """Stands in for a program that exits 0 but writes garbage."""
    for name in ("stdout.log", "stderr.log", "log.liggghts", "log.lammps", "positions.dump", "walls.dump",
                 "contacts.dump"):
        (folder / name).write_text("ITEM: TIMESTEP\n\x00\x07 garbled ###\n")
    (folder / "command.txt").write_text(" ".join(map(str, argv)) + "\n")
    return 0.0


@pytest.mark.parametrize("code", ["yade", "liggghts", "lammps"])
def test_garbled_output_is_a_clear_error_and_kept(code, paper_case, tmp_path, monkeypatch):
    monkeypatch.setattr(base, "execute", _garbage)
    monkeypatch.setattr(f"scarab.adapters.{code}.execute", _garbage, raising=False)
    monkeypatch.setattr(shutil, "which", lambda name: f"/usr/bin/{name}")
    monkeypatch.setattr(base.Profile, "version", lambda self, timeout: "fake 0.0")
    folder = tmp_path / "garbled"
    with pytest.raises(RunError, match=r"(unreadable|summary line|did not write)") as info:
        run_case(paper_case, code, folder)
    assert str(folder) in str(info.value)
    assert (folder / "stdout.log").read_text().startswith("ITEM")  # nothing the run produced is lost


def _equilibrium_cases():
    """The reference cases (hard ones too) that stop at an equilibrium and settle."""
    names = []
    for path in sorted(CASES.glob("*.toml")) + sorted((CASES / "hard").glob("*.toml")):
        case = load_case(path)
        if case.equilibrium is not None and case.stability.expect != "unstable":
            names.append(str(path.relative_to(CASES).with_suffix("")))
    return names


@pytest.mark.parametrize("code", PEERS)
@pytest.mark.parametrize("name", _equilibrium_cases())
def test_peers_stop_at_the_native_step(tmp_path, code, name):
    """One schedule and one criterion: each peer checks the equilibrium at the schedule's
    steps with scarab.schedule's criterion, so it stops at the very step the native solver
    does, with the same unbalanced ratio up to round-off."""
    case = load_case(CASES / f"{name}.toml")
    if availability(code, case) is not None:
        pytest.skip(availability(code, case))
    result = run_case(case, code, tmp_path / code, ledger=False)
    native = run(case)
    assert native.info["equilibrium_reached"] and result.info["equilibrium_reached"]
    assert result.info["steps"] == native.info["steps"]
    assert result.info["unbalanced_ratio"] == pytest.approx(native.info["unbalanced_ratio"], rel=1e-3)


@pytest.mark.parametrize("code", PEERS)
@pytest.mark.parametrize("name", ["free_fall", "sliding_ball"])
def test_without_an_equilibrium_stop_no_code_reports_a_ratio(tmp_path, code, name):
    """The unbalanced ratio is the equilibrium stop's: a case without one reports none, in
    every code as natively (free fall: no contact either; the sliding ball: one)."""
    case = load_case(case_path(name))
    assert case.equilibrium is None and run(case).info["unbalanced_ratio"] is None
    assert run_case(case, code, tmp_path / code, ledger=False).info["unbalanced_ratio"] is None


@pytest.mark.parametrize("code", PEERS)
@pytest.mark.parametrize("steps", [40.0, 40.5], ids=["whole-steps", "half-step"])
def test_gravity_work_over_a_ramp_is_the_trapezoid_rule(tmp_path, code, steps):
    """Free fall under gravity ramped over `steps` steps: each code's work of gravity is the
    native trapezoid sum to round-off, also where the ramp ends between two steps (YADE's
    correction of its own sum once assumed a rise of dt / T at every step of the ramp)."""
    case = load_case(case_path("free_fall"))
    case = dataclasses.replace(case, gravity=Ramp(case.gravity.vector, steps * case.dt))
    native, theirs = run(case).energy["work_gravity"], run_case(case, code, tmp_path / code).energy["work_gravity"]
    assert np.abs(theirs - native).max() < 1e-13 * np.abs(native).max()


@pytest.mark.parametrize("code", PEERS)
def test_a_run_that_ends_before_its_relaxation_resets_ends_where_it_should(paper_case, tmp_path, code):
    """The paper case cut at step 200, before its resets (steps 6857 and 8000): every peer
    stops at step 200 with the native positions (the LAMMPS family once ran on to the last
    reset, 4.6e-5 m away; scarab.schedule drops resets after the end)."""
    case = dataclasses.replace(paper_case, end_time=200 * paper_case.dt)
    native = run(case)
    theirs = run_case(case, code, tmp_path / code, ledger=False)
    assert theirs.info["steps"] == native.info["steps"] == 200
    assert np.abs(theirs.positions - native.positions).max() < 1e-15
