"""The shared adapter machinery: one interface, external programs that misbehave."""

import numpy as np
import pytest

from scarab.adapters import get_adapter, run_case
from scarab.adapters.base import execute
from scarab.case import load_case
from scarab.errors import NotSupportedError, RunError
from scarab.results import read_result

from conftest import case_path


def test_missing_program_is_reported(tmp_path):
    with pytest.raises(RunError, match="not installed"):
        execute(["no-such-dem-code-xyz"], tmp_path, timeout=5, label="NoCode")


def test_failing_program_keeps_its_logs(tmp_path):
    with pytest.raises(RunError, match="exit code 3") as info:
        execute(["sh", "-c", "echo partial; echo broken >&2; exit 3"], tmp_path, timeout=5, label="Fake")
    assert "stderr.log" in str(info.value)
    assert (tmp_path / "stderr.log").read_text() == "broken\n"
    assert (tmp_path / "stdout.log").read_text() == "partial\n"
    assert (tmp_path / "command.txt").exists()


def test_hanging_program_is_stopped(tmp_path):
    with pytest.raises(RunError, match="did not finish within 0.5 s"):
        execute(["sh", "-c", "echo started; sleep 30"], tmp_path, timeout=0.5, label="Slow")
    assert (tmp_path / "stdout.log").read_text() == "started\n"


def test_unknown_code_is_refused():
    with pytest.raises(NotSupportedError, match=r"unknown code\(s\) \['abaqus'\]"):
        get_adapter("abaqus")


def test_native_solver_through_the_common_interface(tmp_path):
    case = load_case(case_path("free_fall"))
    result = run_case(case, "scarab", tmp_path / "run")
    back = read_result(tmp_path / "run")
    assert np.array_equal(back.positions, result.positions)
    assert np.array_equal(back.trace, result.trace)
    assert back.info["code"] == "scarab"
