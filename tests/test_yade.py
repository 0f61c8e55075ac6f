"""The real YADE through the adapter, against the native solver and the references."""

import shutil

import numpy as np
import pytest

from scarab.adapters import run_case
from scarab.adapters.yade import render_script
from scarab.case import load_case
from scarab.checks import check_references
from scarab.errors import CaseError, NotSupportedError

from conftest import case_path

pytestmark = pytest.mark.skipif(shutil.which("yade") is None, reason="yade is not installed (.ci/install installs it)")


@pytest.fixture(scope="module")
def yade_paper(tmp_path_factory, paper_case):
    return run_case(paper_case, "yade", tmp_path_factory.mktemp("yade_paper"))


def test_paper_case_matches_the_exact_equilibrium(yade_paper, paper_equilibrium):
    assert yade_paper.info["equilibrium_reached"]
    assert np.abs(yade_paper.positions - paper_equilibrium.positions).max() < 1e-10
    assert abs(yade_paper.contacts.force_of(31, 46) - 1259.01) < 0.01


def test_paper_case_contact_forces_match_scarab(yade_paper, paper_run):
    ours = dict(zip(paper_run.contacts.keys(), paper_run.contacts.fn))
    theirs = dict(zip(yade_paper.contacts.keys(), yade_paper.contacts.fn))
    assert set(ours) == set(theirs)
    worst = max(abs(theirs[k] - ours[k]) / ours[k] for k in ours)
    assert worst < 1e-6


def test_loading_phase_and_ledger_agree_with_scarab(yade_paper, paper_run):
    """Both codes are leapfrog with the dashpot on v(n-1/2) and forces at t_n: the same
    recurrence, so ball 46's z(t) may differ only by round-off (1e-15 m allowed)."""
    ours, theirs = paper_run.trace_of(46), yade_paper.trace_of(46)
    assert np.array_equal(ours["t"], theirs["t"])
    assert np.abs(ours["z"] - theirs["z"]).max() < 1e-15
    e, f = paper_run.energy, yade_paper.energy
    scale = e["work_loads"][-1]
    for term in ("kinetic", "elastic_ball_ball", "elastic_ball_wall", "work_gravity", "work_loads",
                 "removed_by_relaxation"):
        assert np.abs(e[term] - f[term]).max() < 1e-9 * scale, term
    # dissipation: midpoint rule in the script, trapezoid natively; they differ at O(dt)
    assert np.abs(e["dissipated_damping"] - f["dissipated_damping"]).max() < 1e-6 * scale
    assert np.abs(f["balance_error"]).max() < 1e-6 * scale


@pytest.mark.parametrize(
    "name", ["resting_ball", "free_fall", "head_on_undamped", "head_on_clamped_c14", "head_on_clamped_c43"]
)
def test_analytical_cases(tmp_path, name):
    case = load_case(case_path(name))
    result = run_case(case, "yade", tmp_path / name)
    checks = check_references(case, result)
    assert checks and all(c.passed for c in checks), [(c.name, c.measured, c.expected) for c in checks]


def test_pulling_dashpot_is_refused_before_running(tmp_path):
    case = load_case(case_path("head_on_c14"))
    with pytest.raises(NotSupportedError, match="not supported by YADE: damping_may_pull"):
        run_case(case, "yade", tmp_path / "refused")
    assert not (tmp_path / "refused" / "script.py").exists()


def test_injection_through_names_is_impossible(tmp_path):
    text = case_path("free_fall").read_text()
    hostile = text.replace('name = "free_fall"', 'name = "x\\")\\nimport os; os.system(\\"touch /tmp/pwned\\")#"')
    path = tmp_path / "hostile.toml"
    path.write_text(hostile)
    with pytest.raises(CaseError, match="case.name"):
        load_case(path)


def test_script_holds_only_rendered_numbers(paper_case):
    script = render_script(paper_case)
    assert "CASE_NAME = \"paper_50_balls\"" in script
    assert "DT = 1.75e-06" in script
    # every wall name is a quoted JSON string literal
    for name in paper_case.wall_names():
        assert f'("{name}",' in script
