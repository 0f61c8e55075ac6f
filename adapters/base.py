"""The adapter interface, after ASE's calculators: a stateless template that
writes input, executes and reads results (`PeerAdapter.run`), split from a `Profile`
that knows how to launch one program (its executable, version query, environment, and
whether it runs on N workers through mpirun). The codes themselves are registered through
entry points (`scarab.adapters.registry`); `run_case` runs any of them.
"""

import math
import os
import re
import shutil
import signal
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from scarab.errors import NotSupportedError, RunError, ScarabError, UsageError
from scarab.interrupts import Interrupted
from scarab.results import attach_contact_points, check_against, write_result
from scarab.runfolder import claim, write_manifest
from scarab.stability import InstabilityError, result_problem

from .registry import get_adapter


STOP_GRACE_S = 2.0  # s a stopped program's process group has between SIGTERM and SIGKILL
POLL_S = 0.25       # s between two looks at a running program's log for its step count


# OpenMPI refuses to start as root unless told (CI containers run as root)
MPI_AS_ROOT = {"OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1"}


@dataclass(frozen=True)
class Profile:
    """How to launch an external program: its executable, the arguments that make it print
    its version, extra environment variables, and `mpi`: whether N workers are N MPI
    processes (mpirun) rather than threads the program's own arguments ask for."""

    executable: str
    version_args: tuple = ()
    env: dict = field(default_factory=dict)
    mpi: bool = False

    def path(self):
        """Absolute path of the executable, or RunError if it is not installed."""
        found = shutil.which(self.executable)
        if found is None:
            raise RunError(f"{self.executable} is not installed (not found on PATH)")
        return found

    def version(self, timeout):
        """First line the program prints for its version arguments, within `timeout` s."""
        argv = [self.path(), *self.version_args]
        with tempfile.TemporaryFile("w+") as out:
            try:
                run_process(argv, None, timeout, out, subprocess.STDOUT)
            except subprocess.TimeoutExpired:
                raise RunError(f"{argv[0]} {' '.join(self.version_args)} did not answer within {timeout:g} s "
                               "and was stopped") from None
            out.seek(0)
            lines = [line for line in out.read().splitlines() if line.strip()]
        return lines[0].strip() if lines else "unknown"

    def launch(self, arguments, procs):
        """(argv, env) to run the program with `arguments` on `procs` workers: through mpirun
        for an MPI program (RunError if mpirun is not installed); env None for the caller's."""
        argv = [self.path(), *arguments]
        env = {**self.env, **(MPI_AS_ROOT if self.mpi and procs > 1 else {})}
        if self.mpi and procs > 1:
            mpirun = shutil.which("mpirun")
            if mpirun is None:
                raise RunError(f"mpirun is not installed (not found on PATH): {self.executable} cannot run on "
                               f"{procs} processes; install openmpi-bin or use one process")
            argv = [mpirun, "--oversubscribe", "-np", str(procs), *argv]
        return argv, ({**os.environ, **env} if env else None)


def checked_timeout(timeout):
    """`timeout` (s) if it is a positive, finite number; UsageError (exit 2) otherwise."""
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not (0.0 < timeout < math.inf):
        raise UsageError(f"--timeout must be a positive, finite number of seconds, got {timeout!r}")
    return float(timeout)


def run_process(argv, cwd, timeout, stdout, stderr, env=None, poll=None):
    """Run argv in a process group of its own and return its exit code. If it runs past
    `timeout` seconds (TimeoutExpired) or this process is interrupted, the whole group is
    stopped (SIGTERM, then SIGKILL after STOP_GRACE_S), so no child of it keeps running.
    `poll()`, if given, is called every POLL_S s while it runs and once when it has ended."""
    process = subprocess.Popen(argv, cwd=cwd, stdout=stdout, stderr=stderr, env=env, start_new_session=True)
    try:
        if poll is None:
            return process.wait(timeout=timeout)
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            try:
                code = process.wait(timeout=max(0.0, min(POLL_S, left)))
            except subprocess.TimeoutExpired:
                if left <= POLL_S:
                    raise
                poll()
                continue
            poll()
            return code
    except BaseException:
        _stop_group(process)
        raise


class LogProgress:
    """A running program's progress from its log: each call (run_process's `poll`) reads the
    whole lines added to `path` since the last, and passes the largest step count found on
    them (group 1 of `pattern`, a multi-line regular expression) to
    `progress(step, n_steps, t)` with t = step dt (s), if it grew."""

    def __init__(self, progress, path, pattern, n_steps, dt):
        self.progress, self.path, self.pattern = progress, Path(path), re.compile(pattern, re.M)
        self.n_steps, self.dt, self.offset, self.last = n_steps, dt, 0, -1

    def __call__(self):
        try:
            with open(self.path, "rb") as log:
                log.seek(self.offset)
                added = log.read()
        except OSError:  # not written yet
            return
        whole = added.rfind(b"\n") + 1  # a line still being written is read next time
        self.offset += whole
        steps = [int(m.group(1)) for m in self.pattern.finditer(added[:whole].decode(errors="replace"))]
        if steps and max(steps) > self.last:
            self.last = max(steps)
            self.progress(self.last, self.n_steps, self.last * self.dt)


def _stop_group(process):
    for number, grace in ((signal.SIGTERM, STOP_GRACE_S), (signal.SIGKILL, None)):
        try:
            os.killpg(process.pid, number)
        except ProcessLookupError:
            return
        try:
            process.wait(timeout=grace)
            return
        except subprocess.TimeoutExpired:
            continue


def execute(argv, folder, timeout, env=None, label="the program", poll=None):
    """Run argv in folder; keep command.txt, stdout.log and stderr.log there; `poll` as for
    run_process.

    Raises RunError naming the logs if the program is missing, exits non-zero
    or runs past `timeout` seconds (its whole process group is then stopped).
    Returns the wall-clock seconds taken.
    """
    folder = Path(folder)
    (folder / "command.txt").write_text(" ".join(str(a) for a in argv) + "\n")
    stdout, stderr = folder / "stdout.log", folder / "stderr.log"
    started = time.perf_counter()
    with open(stdout, "w") as out, open(stderr, "w") as err:
        try:
            code = run_process(argv, folder, checked_timeout(timeout), out, err, env, poll)
        except FileNotFoundError:
            raise RunError(f"{label}: {argv[0]} is not installed") from None
        except subprocess.TimeoutExpired:
            raise RunError(
                f"{label} did not finish within {timeout:g} s and was stopped; "
                f"partial output and logs are kept in {folder} (see {stderr.name}, {stdout.name})"
            ) from None
    if code != 0:
        raise RunError(f"{label} failed with exit code {code}; see {stderr} and {stdout}")
    return time.perf_counter() - started


def provenance(code, version, executable, folder, case, dt_limit, wall_clock_s):
    """The run.json fields every external code's run records the same way."""
    return {
        "code": code,
        "version": version,
        "executable": executable,
        "command": (Path(folder) / "command.txt").read_text().strip(),
        "case": case.name,
        "case_file": str(case.path),
        "case_sha256": case.sha256,
        "dt": case.dt,
        "critical_dt_estimate": float(dt_limit),
        "critical_dt_method": dt_limit.method,
        "wall_clock_s": wall_clock_s,
        "equilibrium_stop": case.equilibrium is not None,
        "n_balls": case.n_balls,
    }


class Adapter:
    """What every code offers: check that it can express a case, and run it."""

    name = "abstract"

    def check_supported(self, case):
        """Raise NotSupportedError for a case feature the code cannot express."""

    def run(self, case, folder, progress=None, unsafe_dt=False, timeout=3600.0, precision=None, ledger=True,
            procs=1, vtk=False):
        """Run `case` into `folder`; progress(step, n_steps, t), if given, is called with the
        steps done as it runs (a peer's from its log) and at the end. Without `ledger` a peer
        code skips the per-step energy sums that slow it down; ledger terms that need them are NaN. `procs`: parallel
        workers (native: kernel threads; LIGGGHTS: MPI processes; YADE: threads). With `vtk`
        or the case's [output] vtk_every, ParaView files (scarab.paraview): the native solver
        a frame every vtk_every steps, a peer its final state."""
        raise NotImplementedError


class PeerAdapter(Adapter):
    """An external program run through files, after ASE's GenericFileIOCalculator: the
    template `run` is the same for every peer, which fills in the steps below."""

    label = "the program"  # its name in messages
    exports_hertz = False  # whether its input can carry Hertz contacts (scarab.hertz)
    exports_motion = False  # whether its input can move walls (Wall.motion)
    mindlin_model = None  # its law of Mindlin's shear springs on Hertz contacts, where it exports them
    damping_fits = ("liggghts",)  # the Hertz dashpots (scarab.hertz.DAMPING_FITS) its input can carry
    step_log = None  # (file in the run folder, LogProgress pattern) where it writes its step count as it runs

    def refuse_shared_gaps(self, case, friction_model):
        """What no peer exports: bonds, Hertz contacts (but where `exports_hertz`), moving walls
        (but where `exports_motion`), and a
        static friction coefficient apart from the sliding one on contacts with shear springs
        (`friction_model`, or on Hertz contacts its `mindlin_model`, has one coefficient; a peer
        without a mindlin_model refuses frictional Hertz itself, saying why)."""
        if case.bonds is not None:
            raise NotSupportedError(f"not supported by {self.label}: bonds are not exported to {self.label} yet")
        if not self.exports_hertz and case.hertz:
            raise NotSupportedError(f"not supported by {self.label}: Hertz contacts are not exported to {self.label} "
                                    "yet (the native solver, YADE, LIGGGHTS and LAMMPS run them)")
        for kind, law in (("ball-ball", case.ball_ball), ("ball-wall", case.ball_wall)):
            if law.hertz and law.restitution < 1.0 and law.damping_fit not in self.damping_fits:
                raise NotSupportedError(
                    f"not supported by {self.label}: {kind} damping_fit {law.damping_fit!r} (its Hertz dashpot is "
                    f"scarab.hertz's {' or '.join(map(repr, self.damping_fits))})")
        if not self.exports_motion and case.moving_walls:
            names = ", ".join(repr(w.name) for w in case.moving_walls)
            raise NotSupportedError(f"not supported by {self.label}: moving walls ({names}) are not exported to "
                                    f"{self.label} yet")
        for kind, law in (("ball-ball", case.ball_ball), ("ball-wall", case.ball_wall)):
            if law.shear_spring and law.static_limit != law.friction:
                if law.hertz and self.mindlin_model is None:
                    continue  # it refuses frictional Hertz itself, for its tangential law
                model = self.mindlin_model if law.hertz else friction_model
                raise NotSupportedError(
                    f"not supported by {self.label}: {kind} static_friction {law.static_limit!r} different from "
                    f"friction {law.friction!r} ({model} has one Coulomb coefficient)")

    def profile(self, precision):
        """The Profile that runs `precision` ("double" or a higher one); NotSupportedError else."""
        raise NotImplementedError

    def write_input(self, case, folder, ledger):
        """Write the program's input for `case` into `folder`; return what the later steps need."""
        raise NotImplementedError

    def arguments(self, inputs, ledger, procs):
        """The program's command-line arguments (after the executable)."""
        raise NotImplementedError

    def check_log(self, folder, inputs, error=None):
        """After the program ran: a RunError saying more than `error` (the failed run's, or
        None if it exited 0) where its own log tells more; None where there is nothing to say."""
        return error

    def version(self, profile, folder, timeout):
        """The program's version, once it ran in `folder`."""
        return profile.version(timeout)

    def read_results(self, case, folder, inputs):
        """The program's results as a RunResult whose info holds what only it knows (steps,
        simulated time, loop time, equilibrium reached, unbalanced ratio)."""
        raise NotImplementedError

    def run(self, case, folder, progress=None, unsafe_dt=False, timeout=3600.0, precision=None, ledger=True,
            procs=1, vtk=False):
        from scarab.timestep import time_step_limit

        dt_limit = time_step_limit(case, unsafe_dt)
        precision = precision or "double"
        profile = self.profile(precision)
        folder = Path(folder).resolve()  # a run folder of this run alone (scarab.runfolder)
        inputs = self.write_input(case, folder, ledger)
        argv, env = profile.launch(self.arguments(inputs, ledger, procs), procs)
        poll = None
        if progress is not None and self.step_log is not None:
            poll = LogProgress(progress, folder / self.step_log[0], self.step_log[1], case.n_steps, case.dt)
        try:
            wall = execute(argv, folder, timeout, env=env, label=self.label, poll=poll)
        except RunError as exc:
            raise self.check_log(folder, inputs, exc) from None
        problem = self.check_log(folder, inputs)
        if problem is not None:
            raise problem
        version = self.version(profile, folder, timeout)
        (folder / "version.txt").write_text(version + "\n")
        try:
            result = self.read_results(case, folder, inputs)
            check_against(case, result)
        except (ValueError, IndexError, KeyError, OSError) as exc:
            raise RunError(f"{self.label}'s output in {folder} is unreadable ({exc}); "
                           f"see its files and {folder / 'stdout.log'}") from None
        own = result.info
        result.info = provenance(self.name, version, argv[0], folder, case, dt_limit, wall)
        result.info.update({"precision": precision, "procs": procs, **own})
        attach_contact_points(case, result)
        frames = _frames(case, folder, vtk)
        if frames is not None:
            frames.write_result(case, result)
        write_result(result, folder)
        return result


def _frames(case, folder, vtk):
    """The ParaView series (scarab.paraview.Frames) of a run of `case` into `folder` if it asks
    for one (`vtk`, or the case's [output] vtk_every), else None."""
    if not vtk and case.vtk_every is None:
        return None
    from scarab.paraview import Frames, frame_every

    return Frames(folder, frame_every(case), case.n_steps)


class NativeAdapter(Adapter):
    """The native Scarab solver, in process."""

    name = "scarab"

    def run(self, case, folder, progress=None, unsafe_dt=False, timeout=3600.0, precision=None, ledger=True,
            procs=1, vtk=False, kernel="auto"):
        from scarab.solver import run

        if precision not in (None, "double"):
            raise NotSupportedError(f"not supported by scarab: precision {precision!r} (it computes in double)")
        result = run(case, progress=progress, unsafe_dt=unsafe_dt, kernel=kernel, threads=procs,
                     frames=_frames(case, folder, vtk))
        write_result(result, folder)
        return result


def run_case(case, code, folder, overwrite=False, **options):
    """Run `case` with `code` into `folder` (scarab.runfolder: the folder becomes this run's;
    one holding files no run wrote is refused unless `overwrite`); return its RunResult. A
    peer code's results get the same instability checks the native solver makes while it
    runs. Whatever ends the run, its folder keeps what it had and run.json says how it
    ended: a failure or an instability (status failed), an interrupt (status interrupted,
    the results up to the step it stopped at)."""
    adapter = get_adapter(code)
    adapter.check_supported(case)
    if "timeout" in options:
        checked_timeout(options["timeout"])
    folder = claim(folder, overwrite)
    identity = {"code": code, "case": case.name, "case_file": str(case.path), "case_sha256": case.sha256}
    try:
        result = adapter.run(case, folder, **options)
        problem = None if code == "scarab" else result_problem(case, result, case.stability)
        if problem is not None:
            raise InstabilityError(
                f"{code} ran case {case.name} but its results show it became unstable: {problem}; "
                f"its results and logs are kept in {folder}", result)
    except InstabilityError as exc:  # keep what was computed up to the step it was found
        _keep(exc.partial, folder, identity, "failed", str(exc))
        raise InstabilityError(f"{exc}; results up to that step are in {folder}", exc.partial) from None
    except ScarabError as exc:
        _keep(None, folder, identity, "failed", str(exc))
        raise
    except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM (scarab.interrupts)
        partial = exc.partial if isinstance(exc, Interrupted) else None
        _keep(partial, folder, identity, "interrupted", str(exc) or "interrupted")
        step = f" at step {exc.step}" if isinstance(exc, Interrupted) and exc.step is not None else ""
        raise Interrupted(f"{code} run of case {case.name} interrupted{step}: results up to there are in {folder}",
                          partial, getattr(exc, "step", None)) from None
    return result


def _keep(partial, folder, identity, status, reason):
    """Write what a run that did not complete had: its partial results where there are any."""
    if partial is not None:
        write_result(partial, folder, status, reason)
    else:
        write_manifest(folder, identity, status, reason)
