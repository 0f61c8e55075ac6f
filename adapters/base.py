"""The adapter interface, after ASE's calculators: a stateless template that
writes input, executes and reads results, split from a `Profile` that knows how
to launch one program (executable, version, extra options).
"""

import importlib
import shutil
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

from scarab.errors import NotSupportedError, RunError
from scarab.results import write_result
from scarab.stability import InstabilityError, result_problem


@dataclass(frozen=True)
class Profile:
    """How to launch an external program."""

    executable: str
    options: tuple = ()
    version_args: tuple = ()
    env: dict = field(default_factory=dict)

    def path(self):
        """Absolute path of the executable, or RunError if it is not installed."""
        found = shutil.which(self.executable)
        if found is None:
            raise RunError(f"{self.executable} is not installed (not found on PATH)")
        return found

    def version(self):
        """First line the program prints for its version arguments."""
        done = subprocess.run(
            [self.path(), *self.version_args], capture_output=True, text=True, timeout=60
        )
        lines = [line for line in (done.stdout + done.stderr).splitlines() if line.strip()]
        return lines[0].strip() if lines else "unknown"


def execute(argv, folder, timeout, env=None, label="the program"):
    """Run argv in folder; keep command.txt, stdout.log and stderr.log there.

    Raises RunError naming the logs if the program is missing, exits non-zero
    or runs past `timeout` seconds. Returns the wall-clock seconds taken.
    """
    folder = Path(folder)
    (folder / "command.txt").write_text(" ".join(str(a) for a in argv) + "\n")
    stdout, stderr = folder / "stdout.log", folder / "stderr.log"
    started = time.perf_counter()
    with open(stdout, "w") as out, open(stderr, "w") as err:
        try:
            process = subprocess.run(argv, cwd=folder, stdout=out, stderr=err, timeout=timeout, env=env)
        except FileNotFoundError:
            raise RunError(f"{label}: {argv[0]} is not installed") from None
        except subprocess.TimeoutExpired:
            raise RunError(
                f"{label} did not finish within {timeout:g} s and was stopped; "
                f"partial output and logs are kept in {folder} (see {stderr.name}, {stdout.name})"
            ) from None
    if process.returncode != 0:
        raise RunError(
            f"{label} failed with exit code {process.returncode}; see {stderr} and {stdout}"
        )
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
        "critical_dt_estimate": dt_limit,
        "wall_clock_s": wall_clock_s,
        "equilibrium_stop": case.equilibrium is not None,
        "n_balls": case.n_balls,
    }


class Adapter:
    """Template of a run: check the case, write inputs, execute, read results."""

    name = "abstract"

    def check_supported(self, case):
        """Raise NotSupportedError for a case feature the code cannot express."""

    def run(self, case, folder, progress=None, unsafe_dt=False, timeout=3600.0, precision=None, ledger=True,
            procs=1):
        """Run `case` into `folder`. Without `ledger` a peer code skips the per-step energy
        sums that slow it down; ledger terms that need them are NaN. `procs`: parallel
        workers (native: kernel threads; LIGGGHTS: MPI processes; YADE: threads)."""
        raise NotImplementedError


class NativeAdapter(Adapter):
    """The native Scarab solver, in process."""

    name = "scarab"

    def run(self, case, folder, progress=None, unsafe_dt=False, timeout=3600.0, precision=None, ledger=True,
            procs=1, kernel="auto"):
        from scarab.solver import run

        if precision not in (None, "double"):
            raise NotSupportedError(f"not supported by scarab: precision {precision!r} (it computes in double)")
        try:
            result = run(case, progress=progress, unsafe_dt=unsafe_dt, kernel=kernel, threads=procs)
        except InstabilityError as exc:  # keep what was computed up to the step it was found
            write_result(exc.partial, folder)
            raise InstabilityError(f"{exc}; results up to that step are in {folder}", exc.partial) from None
        write_result(result, folder)
        return result


# code name -> (module, class); imported on demand, so a native run loads no templates
ADAPTERS = {
    "scarab": (__name__, "NativeAdapter"),
    "yade": ("scarab.adapters.yade", "YadeAdapter"),
    "liggghts": ("scarab.adapters.liggghts", "LiggghtsAdapter"),
}


def get_adapter(code):
    if code not in ADAPTERS:
        raise NotSupportedError(f"unknown code {code!r}; available: {', '.join(sorted(ADAPTERS))}")
    module, name = ADAPTERS[code]
    return getattr(importlib.import_module(module), name)()


def run_case(case, code, folder, **options):
    """Run `case` with `code` into `folder`; return its RunResult. A peer code's results
    get the same instability checks the native solver makes while it runs."""
    adapter = get_adapter(code)
    adapter.check_supported(case)
    Path(folder).mkdir(parents=True, exist_ok=True)
    result = adapter.run(case, folder, **options)
    problem = None if code == "scarab" else result_problem(case, result, case.stability)
    if problem is not None:
        raise InstabilityError(
            f"{code} ran case {case.name} but its results show it became unstable: {problem}; "
            f"its results and logs are kept in {folder}", result)
    return result
