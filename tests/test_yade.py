"""What is particular to the YADE adapter (the shared physics tests are in test_peer_codes.py)."""

import shutil

import pytest

from scarab.adapters import run_case
from scarab.adapters.yade import render_script
from scarab.case import load_case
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
