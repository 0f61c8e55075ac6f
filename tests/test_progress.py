"""A run's progress: the callback gets monotone step counts from the native solver and from a
peer's log while the peer runs; `scarab run` shows them as a bar with rate and time left on a
terminal, and prints nothing of it where stderr is not one."""

import os
import pty
import shutil
import subprocess
import sys

import pytest

from scarab.adapters import CODES, run_case
from scarab.adapters.base import LogProgress
from scarab.adapters.lammps_family import THERMO_STEP
from scarab.cli import main
from scarab.solver import run

from conftest import case_path


def _recorder():
    calls = []
    return calls, lambda step, n_steps, t: calls.append((step, n_steps, t))


def _assert_monotone(calls, case, result):
    """Step counts that only grow, end where the run ended, against the case's steps and time."""
    steps = [step for step, _, _ in calls]
    assert steps and steps == sorted(set(steps)) and steps[-1] == result.info["steps"]
    assert all(n == case.n_steps and t == step * case.dt for step, n, t in calls)


def test_a_native_run_reports_its_steps(paper_case):
    calls, progress = _recorder()
    result = run(paper_case, progress=progress)
    assert calls[0][0] == 256 and len(calls) >= 2  # from step 256 on, and where it stopped (equilibrium)
    _assert_monotone(calls, paper_case, result)
    assert result.info["steps"] < paper_case.n_steps


@pytest.mark.parametrize("code", ["yade", "liggghts", "lammps"])
def test_a_peer_run_reports_its_steps_from_its_log(code, paper_case, tmp_path):
    if shutil.which(CODES[code].executable) is None:
        pytest.skip(f"{code} is not installed (.ci/install installs it)")
    calls, progress = _recorder()
    result = run_case(paper_case, code, tmp_path / code, progress=progress, ledger=False)
    _assert_monotone(calls, paper_case, result)


def test_log_progress_reads_whole_new_lines_only(tmp_path):
    """LIGGGHTS' thermo lines: a line still being written waits for its end, other lines and
    a step that does not grow are not reported, a log not there yet is no error."""
    log = tmp_path / "log.liggghts"
    calls, progress = _recorder()
    poll = LogProgress(progress, log, THERMO_STEP, 1000, 1e-3)
    poll()
    log.write_text("LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0)\n  50 atoms\nStep Time c_ke\n"
                   "       0 0 1.5\n      20 0.02 -nan\n      60 0.0")
    poll()
    with log.open("a") as f:
        f.write("6 1e-3\nLoop time of 0.1 on 1 procs for 60 steps with 50 atoms\n  40 0.04 2\n")
    poll()
    poll()
    assert calls == [(20, 1000, 0.02), (60, 1000, 0.06)]


def _on_a_terminal(argv):
    """(exit code, what `scarab` wrote to stderr) with stderr a pseudo-terminal."""
    master, slave = pty.openpty()
    try:
        process = subprocess.run([sys.executable, "-m", "scarab.cli", *argv], stdout=subprocess.DEVNULL,
                                 stderr=slave, timeout=300)
    finally:
        os.close(slave)
    written = b""
    while True:
        try:
            chunk = os.read(master, 65536)
        except OSError:  # the terminal's other end is closed: all read
            break
        if not chunk:
            break
        written += chunk
    os.close(master)
    return process.returncode, written.decode()


def test_scarab_run_shows_a_bar_on_a_terminal_and_nothing_elsewhere(tmp_path, capsys):
    case = str(case_path("paper_50_balls"))
    assert main(["run", case, "--out", str(tmp_path / "piped")]) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and "8620 steps" in captured.out
    code, shown = _on_a_terminal(["run", case, "--out", str(tmp_path / "terminal")])
    assert code == 0
    last = shown.split("\r")[-2]  # the bar as it was left
    assert "8.62k/9.14k" in last and "step/s" in last and "<00:00" in last and "t = 0.015085 s" in last, shown
