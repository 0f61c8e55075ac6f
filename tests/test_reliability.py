"""No folder, signal or peer failure ends in a traceback, a hang or a silent wrong result
(issue 14): the command line's exit codes 0/1/2/3/130, one line each, and run folders that
say what they hold. Misbehaving peers are fake executables put first on PATH."""

import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

from scarab.case import load_case
from scarab.cli import main
from scarab.results import write_result
from scarab.solver import run

from conftest import case_path

SCARAB = [sys.executable, "-m", "scarab.cli"]


def _scarab(*args, env=None, timeout=120):
    done = subprocess.run([*SCARAB, *map(str, args)], capture_output=True, text=True, timeout=timeout, env=env)
    assert "Traceback" not in done.stderr + done.stdout, done.stderr
    return done


def _manifest(folder):
    return json.loads((Path(folder) / "run.json").read_text())


# ----------------------------------------------------------------------------- folders
@pytest.mark.parametrize("make, option", [
    (lambda tmp: (tmp / "file").write_text("x") and ["--out", tmp / "file"], "is a file"),
    (lambda tmp: (tmp / "file").write_text("x") and ["--out", tmp / "file" / "sub"], "which is a file"),
    (lambda tmp: ["--out", Path("/proc/scarab_cannot_be_here")], "cannot be made a folder"),
], ids=["out-is-a-file", "out-under-a-file", "out-not-creatable"])
def test_an_out_that_cannot_be_a_folder_is_one_line_of_exit_2(tmp_path, capsys, make, option):
    args = make(tmp_path)
    assert main(["run", str(case_path("free_fall")), *map(str, args)]) == 2
    err = capsys.readouterr().err
    assert option in err and err.count("\n") == 1


def test_a_report_that_cannot_be_a_file_is_refused_before_any_run(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["compare", str(case_path("free_fall")), "--codes", "scarab", "--out", str(out),
                 "--report", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert not (out / "scarab").exists()  # nothing ran


def test_a_run_folder_belongs_to_one_run(tmp_path, capsys):
    """A second run removes exactly the files the first listed; a folder holding anything
    else is refused, unless --overwrite, which leaves those files alone."""
    folder = tmp_path / "run"
    assert main(["run", str(case_path("free_fall")), "--out", str(folder)]) == 0
    first = _manifest(folder)
    assert first["status"] == "completed" and "positions.csv" in first["files"] and "trace.csv" in first["files"]
    (folder / "trace.csv").write_text("stale\n")  # as if left by the earlier run
    assert main(["run", str(case_path("resting_ball")), "--out", str(folder)]) == 0
    second = _manifest(folder)
    assert second["case"] == "resting_ball" and set(second["files"]) == {p.name for p in folder.iterdir()} - {"run.json"}
    (folder / "notes.txt").write_text("mine")
    assert main(["run", str(case_path("free_fall")), "--out", str(folder)]) == 2
    assert "holds files no run of this folder wrote (notes.txt)" in capsys.readouterr().err
    assert main(["run", str(case_path("free_fall")), "--out", str(folder), "--overwrite"]) == 0
    third = _manifest(folder)
    assert (folder / "notes.txt").read_text() == "mine" and third["not_ours"] == ["notes.txt"]
    assert "notes.txt" not in third["files"] and not list(folder.glob("*.part"))


def _fake(folder, name, script):
    """An executable `name` in `folder` running the shell `script`; PATH with it first."""
    folder.mkdir(exist_ok=True)
    program = folder / name
    program.write_text("#!/bin/sh\n" + script + "\n")
    program.chmod(program.stat().st_mode | stat.S_IEXEC)
    return {**os.environ, "PATH": f"{folder}{os.pathsep}{os.environ['PATH']}"}


VERSION = 'if [ "$1" = "--version" ]; then echo "Yade 2023.02a (fake)"; exit 0; fi\n'


def test_a_failed_peer_run_over_a_native_folder_leaves_its_own_logs_only(tmp_path):
    folder = tmp_path / "run"
    assert _scarab("run", case_path("free_fall"), "--out", folder).returncode == 0
    env = _fake(tmp_path / "bin", "yade", VERSION + "echo broken >&2; exit 1")
    done = _scarab("run", case_path("free_fall"), "--code", "yade", "--out", folder, env=env)
    assert done.returncode == 1 and "YADE failed with exit code 1" in done.stderr
    manifest = _manifest(folder)
    assert manifest["status"] == "failed" and manifest["code"] == "yade" and "exit code 1" in manifest["reason"]
    assert not (folder / "positions.csv").exists()  # the native run's results are gone, not mixed in
    assert (folder / "stderr.log").read_text() == "broken\n" and "stderr.log" in manifest["files"]


# ----------------------------------------------------------------------------- peers that misbehave
def _fake_yade_output(tmp_path, case_name, corrupt):
    """A fake yade that writes the native results of `case_name` as its own output (YADE's
    script writes the common form), after `corrupt(folder)` has spoiled them."""
    source = tmp_path / "source"
    write_result(run(load_case(case_path(case_name))), source)
    corrupt(source)
    script = VERSION + (f'mkdir -p "$5"; cp {source}/*.csv "$5"/\n'
                        'echo "YADE_RESULT stop=end_time n=10 t=0.1 ratio=None loop_s=0.1 script_s=0.2"')
    return _fake(tmp_path / "bin", "yade", script)


def _truncate_last_number(folder):
    path = folder / "positions.csv"
    path.write_text(path.read_text().rstrip("\n")[:-3])


def _foreign_ball(folder):
    path = folder / "positions.csv"
    lines = path.read_text().splitlines()
    lines[1] = "99," + lines[1].split(",", 1)[1]
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("corrupt, reason", [
    (_truncate_last_number, "truncated"), (_foreign_ball, "ids not in the case: [99]"),
], ids=["truncated-number", "unknown-ball"])
def test_peer_output_is_validated_before_it_is_accepted(tmp_path, corrupt, reason):
    env = _fake_yade_output(tmp_path, "free_fall", corrupt)
    done = _scarab("run", case_path("free_fall"), "--code", "yade", "--out", tmp_path / "run", env=env)
    assert done.returncode == 1 and reason in done.stderr and "unreadable" in done.stderr


def test_a_peer_hanging_on_its_version_query_is_stopped_at_the_timeout(tmp_path):
    env = _fake(tmp_path / "bin", "yade", 'if [ "$1" = "--version" ]; then sleep 300; fi')
    started = time.perf_counter()
    done = _scarab("run", case_path("free_fall"), "--code", "yade", "--timeout", "2", "--out", tmp_path / "run",
                   env=env)
    assert done.returncode == 1 and "did not answer within 2 s" in done.stderr
    assert time.perf_counter() - started < 30


def _alive(pid):
    """Whether process `pid` still runs (a zombie waiting for its reaper does not)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


def test_a_timeout_stops_the_peers_whole_process_group(tmp_path):
    """The fake peer starts a child of its own and hangs; at the timeout both are gone."""
    pids = tmp_path / "child.pid"
    env = _fake(tmp_path / "bin", "yade", VERSION + f"sleep 300 & echo $! > {pids}; wait")
    done = _scarab("run", case_path("free_fall"), "--code", "yade", "--timeout", "2", "--out", tmp_path / "run",
                   env=env)
    assert done.returncode == 1 and "did not finish within 2 s" in done.stderr
    assert not _alive(int(pids.read_text()))
    assert _manifest(tmp_path / "run")["status"] == "failed"


@pytest.mark.parametrize("value", ["nan", "-5", "inf", "0"])
def test_a_timeout_that_is_no_positive_finite_number_is_bad_input(tmp_path, capsys, value):
    assert main(["run", str(case_path("free_fall")), "--code", "yade", "--timeout", value,
                 "--out", str(tmp_path / "run")]) == 2
    assert "--timeout must be a positive, finite number" in capsys.readouterr().err


# ----------------------------------------------------------------------------- signals
def _in_the_foreground():
    """Ctrl-C as a terminal delivers it to a foreground program: the default disposition. A
    test run started in the background (`pytest &`) ignores SIGINT, and its children inherit
    that (Python then installs no KeyboardInterrupt handler), as a shell's background jobs do."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _interrupt(args, number, after, env=None, ready=None):
    """Start `scarab ARGS`, send signal `number` once `ready()` (or after `after` s), and
    return the finished process."""
    process = subprocess.Popen([*SCARAB, *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, env=env, preexec_fn=_in_the_foreground)
    deadline = time.perf_counter() + 60
    time.sleep(after)
    while ready is not None and not ready() and time.perf_counter() < deadline:
        time.sleep(0.1)
    process.send_signal(number)
    out, err = process.communicate(timeout=120)
    assert "Traceback" not in out + err, err
    return process.returncode, out, err


@pytest.mark.parametrize("number", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupted_native_run_keeps_its_results_up_to_the_step_it_stopped_at(tmp_path, number):
    folder, case = tmp_path / "run", tmp_path / "longer.toml"
    # ten times the hard case's 1e6 steps, so that the signal at 3 s finds the run in its loop
    case.write_text(f'[case]\nextends = "{case_path("hard/long_undamped")}"\nname = "longer"\n'
                    '[control]\nend_time = 20.0\n')
    code, _, err = _interrupt(["run", case, "--out", folder], number, 3.0)
    assert code == 130 and err.count("\n") == 1 and "interrupted at step" in err and str(folder) in err
    manifest = _manifest(folder)
    step = manifest["interrupted"]["step"]
    assert manifest["status"] == "interrupted" and manifest["steps"] == step > 0
    energy = (folder / "energy.csv").read_text().splitlines()
    assert abs(float(energy[-1].split(",")[0]) - step * manifest["dt"]) < 1e-9  # the ledger ends at that step


def test_an_interrupted_peer_run_stops_the_peers_process_group(tmp_path):
    pids = tmp_path / "child.pid"
    env = _fake(tmp_path / "bin", "yade", VERSION + f"sleep 300 & echo $! > {pids}; wait")
    folder = tmp_path / "run"
    code, _, err = _interrupt(["run", case_path("free_fall"), "--code", "yade", "--out", folder], signal.SIGINT,
                              0.5, env=env, ready=pids.exists)
    assert code == 130 and "interrupted" in err and err.count("\n") == 1
    time.sleep(0.5)
    assert not _alive(int(pids.read_text()))
    assert _manifest(folder)["status"] == "interrupted"


def test_an_interrupted_comparison_writes_the_report_of_what_finished(tmp_path):
    """The native run finishes at once; the fake peer hangs until the interrupt stops it."""
    pids = tmp_path / "child.pid"
    env = _fake(tmp_path / "bin", "yade", VERSION + f"sleep 300 & echo $! > {pids}; wait")
    out = tmp_path / "out"
    def ready():  # the peer hangs and the native run has finished (they run side by side)
        native = out / "scarab" / "run.json"
        return pids.exists() and native.exists() and json.loads(native.read_text())["status"] == "completed"

    code, printed, _ = _interrupt(["compare", case_path("resting_ball"), "--codes", "scarab,yade", "--out", out],
                                  signal.SIGINT, 0.5, env=env, ready=ready)
    assert code == 130 and "INTERRUPTED" in printed
    data = json.loads((out / "report.json").read_text())
    statuses = {r["code"]: r["status"] for r in data["runs"]}
    assert statuses == {"scarab": "ran", "yade": "interrupted"}
    assert any(c["code"] == "scarab" and c["status"] == "pass" for c in data["checks"])
    assert _manifest(out / "yade")["status"] == "interrupted" and not _alive(int(pids.read_text()))


# ----------------------------------------------------------------------------- bugs
def test_an_internal_error_is_one_line_naming_the_log_with_its_traceback(monkeypatch, capsys):
    import scarab.case

    def broken(path):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(scarab.case, "load_case", broken)
    assert main(["check", str(case_path("free_fall"))]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error (ZeroDivisionError: a bug)" in err
    log = Path(err.split("the traceback is in ")[1].split(";")[0])
    assert "ZeroDivisionError" in log.read_text() and "Traceback" in log.read_text()
    log.unlink()


def test_a_sweep_out_that_cannot_be_a_folder_is_refused_before_any_run(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    assert main(["sweep", str(case_path("free_fall")), "--codes", "scarab", "--dt", "1e-4",
                 "--out", str(tmp_path / "file")]) == 2
    assert "is a file" in capsys.readouterr().err


def test_a_liggghts_that_exits_0_and_writes_nothing_is_a_failed_run_naming_its_log(tmp_path):
    env = _fake(tmp_path / "bin", "liggghts", "exit 0")
    folder = tmp_path / "run"
    done = _scarab("run", case_path("free_fall"), "--code", "liggghts", "--out", folder, env=env)
    assert done.returncode == 1 and "LIGGGHTS exited 0 but did not write positions.dump" in done.stderr
    assert done.stderr.count("\n") == 1 and _manifest(folder)["status"] == "failed"


def test_liggghts_runs_a_case_whose_masses_no_density_gives(tmp_path):
    """LIGGGHTS sets masses from densities; where no double density gives a ball its mass
    bit for bit, the deck sets that mass outright, and LIGGGHTS follows the native solver."""
    from scarab.adapters.lammps_family_decks import density_for_mass

    text = case_path("head_on_undamped").read_text()
    case = load_case(case_path("head_on_undamped"))
    odd = next(m for m in (0.4607990657554417, 0.3008087004820545, 0.123456789012345)
               if density_for_mass(m, float(case.radii[0])) is None)
    path = tmp_path / "odd.toml"
    path.write_text(text.replace("mass = 0.02", f"mass = {odd!r}", 1))
    done = _scarab("run", path, "--code", "liggghts", "--out", tmp_path / "lg")
    assert done.returncode == 0, done.stderr
    native = run(load_case(path))
    from scarab.results import read_result

    peer = read_result(tmp_path / "lg")
    assert abs(peer.positions - native.positions).max() < 1e-15
