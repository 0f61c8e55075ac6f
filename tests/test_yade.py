"""What is particular to the YADE adapter (the shared physics tests are in test_peer_codes.py)."""

import shutil

import pytest

from scarab.adapters import run_case
from scarab.adapters.yade import render_script
from scarab.case import load_case
from scarab.checks import check_references
from scarab.errors import NotSupportedError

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
