"""The real LIGGGHTS through the adapter, against the native solver and the references."""

import shutil

import numpy as np
import pytest

from scarab.adapters import run_case
from scarab.adapters.liggghts import render_deck, run_deck
from scarab.case import load_case
from scarab.checks import check_references
from scarab.errors import CaseError, RunError

from conftest import case_path

pytestmark = pytest.mark.skipif(shutil.which("liggghts") is None, reason="liggghts is not installed")


@pytest.fixture(scope="module")
def liggghts_paper(tmp_path_factory, paper_case):
    return run_case(paper_case, "liggghts", tmp_path_factory.mktemp("liggghts_paper"))


def test_paper_case_matches_the_exact_equilibrium(liggghts_paper, paper_equilibrium):
    assert liggghts_paper.info["equilibrium_reached"]
    assert liggghts_paper.info["version"].startswith("LIGGGHTS Version LIGGGHTS-PUBLIC 3.8")
    assert np.abs(liggghts_paper.positions - paper_equilibrium.positions).max() < 1e-10
    assert abs(liggghts_paper.contacts.force_of(31, 46) - 1259.01) < 0.01


def test_paper_case_contact_forces_match_scarab(liggghts_paper, paper_run):
    ours = dict(zip(paper_run.contacts.keys(), paper_run.contacts.fn))
    theirs = dict(zip(liggghts_paper.contacts.keys(), liggghts_paper.contacts.fn))
    assert set(ours) == set(theirs)
    worst = max(abs(theirs[k] - ours[k]) / ours[k] for k in ours)
    assert worst < 1e-6


def test_loading_phase_and_ledger_agree_with_scarab(liggghts_paper, paper_run):
    """LIGGGHTS' velocity Verlet computes the force of step n after the first half kick, with
    v(n-1/2), so positions obey the native leapfrog recurrence; only the kick is applied as two
    halves (v + f dt/2m + f dt/2m instead of v + f dt/m) and forces are summed in another order.
    The offset that remains is that round-off: measured 2.8e-17 m on ball 46's z(t) over the
    whole loading; 1e-14 m (2e-9 of the 5.5e-6 m overlaps) leaves room for other builds.
    Ledger terms are compared at the common record times (both stop at step 8620)."""
    ours, theirs = paper_run.trace_of(46), liggghts_paper.trace_of(46)
    n = min(len(ours["t"]), len(theirs["t"]))
    assert n > 1000
    assert np.allclose(ours["t"][:n], theirs["t"][:n], rtol=1e-12, atol=0)
    assert np.abs(ours["z"][:n] - theirs["z"][:n]).max() < 1e-14
    e, f = paper_run.energy, liggghts_paper.energy
    m = min(len(e["t"]), len(f["t"]))
    assert np.allclose(e["t"][:m], f["t"][:m], rtol=1e-12, atol=0)
    scale = e["work_loads"][-1]
    # state terms and external work: the same trajectory, so round-off differences only
    for term in ("kinetic", "elastic_ball_ball", "elastic_ball_wall", "work_gravity", "work_loads",
                 "removed_by_relaxation"):
        assert np.abs(e[term][:m] - f[term][:m]).max() < 1e-9 * scale, term
    # dissipation: trapezoid in the overlap from the contact dump (12 digits) here, trapezoid in
    # time natively; they differ at O(dt) of a 2e-4 J term
    assert np.abs(e["dissipated_damping"][:m] - f["dissipated_damping"][:m]).max() < 1e-6 * scale
    # the balance measures the integration error (contacts made or broken inside a step)
    assert np.abs(f["balance_error"]).max() < 1e-6 * scale


@pytest.mark.parametrize("name", ["resting_ball", "free_fall", "head_on_undamped", "head_on_c14", "head_on_c43"])
def test_analytical_cases(tmp_path, name):
    case = load_case(case_path(name))
    result = run_case(case, "liggghts", tmp_path / name)
    checks = check_references(case, result)
    assert checks and all(c.passed for c in checks), [(c.name, c.measured, c.expected) for c in checks]


def test_pulling_dashpot_switches_the_clamp_off(paper_case):
    deck, _ = render_deck(load_case(case_path("head_on_c14")))
    assert "limitForce off" in deck and "limitForce on" not in deck
    deck, _ = render_deck(paper_case)
    assert "limitForce on" in deck and "limitForce off" not in deck


def test_liggghts_error_is_surfaced_with_its_error_line(tmp_path):
    (tmp_path / "deck").write_text("units si\natom_style granular\nthis_is_not_a_command 1 2 3\n")
    with pytest.raises(RunError, match=r"ERROR.*this_is_not_a_command") as info:
        run_deck(shutil.which("liggghts"), tmp_path, timeout=60)
    assert "log.liggghts" in str(info.value)
    assert (tmp_path / "command.txt").exists() and (tmp_path / "log.liggghts").exists()


def test_injection_through_names_is_impossible(tmp_path):
    text = case_path("free_fall").read_text()
    hostile = text.replace('name = "free_fall"', 'name = "x\\nshell touch /tmp/pwned\\n"')
    path = tmp_path / "hostile.toml"
    path.write_text(hostile)
    with pytest.raises(CaseError, match="case.name"):
        load_case(path)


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
