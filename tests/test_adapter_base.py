"""The shared adapter machinery: one interface, external programs that misbehave."""

import time

import numpy as np
import pytest

from scarab.adapters import get_adapter, run_case
from scarab.adapters.base import STOP_GRACE_S, LogProgress, execute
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


def test_a_watched_program_reports_its_steps_and_is_still_stopped_at_its_timeout(tmp_path):
    """With a progress poll the program's log is read while it runs, and the timeout holds."""
    calls = []
    poll = LogProgress(lambda *a: calls.append(a), tmp_path / "stdout.log", r"^STEP (\d+)$", 10, 0.5)
    script = "for n in 1 2 3; do echo STEP $n; sleep 0.3; done; sleep 30"
    started = time.monotonic()
    with pytest.raises(RunError, match="did not finish within 2 s"):
        execute(["sh", "-c", script], tmp_path, timeout=2, label="Slow", poll=poll)
    assert time.monotonic() - started < 2 + STOP_GRACE_S + 1.0
    assert [step for step, _, _ in calls] == sorted({1, 2, 3} & {step for step, _, _ in calls})
    assert calls[-1] == (3, 10, 1.5) and len(calls) >= 2  # seen while it ran, not only at the end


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
