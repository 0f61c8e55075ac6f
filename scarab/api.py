"""Scarab as a library: what the command line does, as functions (exported as `scarab.load_case`,
`scarab.run`, `scarab.read_run` and `scarab.compare`).

    import scarab
    case = scarab.load_case("reference_cases/paper_50_balls.toml")
    run = scarab.run(case, code="liggghts", out="runs/paper_liggghts")
    run.positions.head()                      # pandas DataFrames of the run folder's tables
    comparison, exit_code = scarab.compare(case, out="runs/paper")
    comparison.checks_table()

`compare` runs the comparison (`scarab.verification`) and writes its report (`scarab.reports`):
the top layer, beside the command line, so that neither the comparison nor the reports
have to know about the other's place.
"""

import json
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from .case import load_case  # noqa: F401 (scarab.load_case)
from .verification import compare as run_comparison
from .verification import default_folder
from .errors import UsageError
from .results import read_result, read_table
from .runfolder import usable_file, usable_folder


@dataclass(frozen=True)
class Run:
    """A run folder read back: its tables as pandas DataFrames (SI units: positions in m,
    velocities in m/s, spins in rad/s, forces in N, energies in J, times in s; columns as in
    README.md's "Output files") and run.json as a dict."""

    folder: Path
    info: dict                  # run.json
    positions: pd.DataFrame     # positions.csv: id, x, y, z (and vx..vz, wx..wz)
    contacts: pd.DataFrame      # contacts.csv: a, b, fn, overlap, normal (and point, shear)
    energy: pd.DataFrame = None  # energy.csv: t and the ledger's terms
    trace: pd.DataFrame = None   # trace.csv: t, id, x, y, z, vx, vy, vz, fx, fy, fz

    def result(self):
        """The same folder as a RunResult of NumPy arrays (what the comparison works on)."""
        return read_result(self.folder)


def read_run(folder):
    """The run folder `folder` (written by `scarab run`, `run` or a comparison) as a Run.
    ValueError naming the file where a table is missing, cut off or not a table."""
    folder = Path(folder)
    tables = {}
    for name in ("positions", "contacts", "energy", "trace"):
        path = folder / f"{name}.csv"
        if path.exists():
            tables[name] = read_table(path)
        elif name in ("positions", "contacts"):
            raise ValueError(f"{folder} is not a finished run folder: it has no {path.name}")
    info = json.loads((folder / "run.json").read_text()) if (folder / "run.json").exists() else {}
    return Run(folder, info, **tables)


def run(case, code="scarab", out=None, save_state=None, **options):
    """Run `case` (a Case, or the path of a case file) in `code` ("scarab", "yade",
    "liggghts", "lammps" or any registered code, scarab.adapters.CODES) into the run folder
    `out` (default runs/<case name>/<code>), as `scarab run` does, and return it read back
    as a Run. With `save_state` (a path ending in .csv, .npy or
    .parquet, outside the run folder) the final packing is also written there, as by
    `--save-state`. `options` are those of scarab.adapters.run_case (ledger, procs,
    precision, timeout, overwrite, kernel, progress, ...)."""
    case = load_case(case) if isinstance(case, (str, Path)) else case
    folder = Path(out) if out is not None else default_folder(case) / code
    run_saving_state(case, code, folder, save_state, **options)
    return read_run(folder)


def run_saving_state(case, code, folder, save_state=None, **options):
    """scarab.adapters.run_case of `case` in `code` into `folder`, and with `save_state` the
    run's final packing written to that file once the run completes (its place is checked
    before anything runs: UsageError); returns the RunResult. `scarab run` and `run` both
    run this way."""
    from .adapters import run_case

    state = _state_file(save_state, Path(folder)) if save_state is not None else None
    result = run_case(case, code, folder, **options)
    if state is not None:
        _save_state(case, result, state)
    return result


def _state_file(path, out):
    """The --save-state file, checked before the run: a file that can be written, with a
    suffix that gives its format, outside the run folder (whose run.json lists only the
    run's own files)."""
    from .case.ballfiles import SAVED_FORMATS, saved_format

    path = usable_file(path, "--save-state")
    if saved_format(path) is None:
        raise UsageError(f"--save-state {path}: give a file ending in "
                         f"{', '.join('.' + kind for kind in SAVED_FORMATS)} (its format)")
    if path.resolve().is_relative_to(out.resolve()):
        raise UsageError(f"--save-state {path}: lies in the run folder {out}; give a path outside it")
    return path


def _save_state(case, result, path):
    """Write the run's final packing to `path` (scarab.case.ballfiles.write_packing): ids,
    positions (m), velocities (m/s), radii (m), masses (kg), spins (rad/s; a run without
    torques keeps the case's own) and moments of inertia (kg m^2)."""
    from .case.ballfiles import write_packing

    index = case.index_of(result.ids)
    spins = result.spins if result.spins is not None else case.angular_velocities[index]  # no torques: as given
    write_packing(path, result.ids, result.positions, result.velocities, case.radii[index], case.masses[index], spins,
                  case.inertias[index])


def compare(case, codes=None, out=None, report=None, require=False, update_baseline=False, junit=None, ledger=True,
            sweep=True, progress=print, scheduler=None, timeout=3600.0, overwrite=False):
    """Run `case` through every code of `codes` (default: all) into `out` (default
    runs/<case name>), write the report (`report`, default OUT/report.html, with its JSON and
    CSV tables, and `junit` if given), and return (Comparison, exit code). The report's
    place is checked before anything runs. `case`: a Case or the path of a case file. See
    `scarab.verification.compare` for the rest."""
    from .adapters import CODES
    from .reports.render import write_report

    case = load_case(case) if isinstance(case, (str, Path)) else case
    out = usable_folder(out if out is not None else default_folder(case), "--out")
    report = usable_file(report if report is not None else out / "report.html", "--report")
    if junit is not None:
        usable_file(junit, "--junit")
    comparison, code = run_comparison(
        case, tuple(CODES) if codes is None else codes, out, require, update_baseline, ledger, sweep, progress,
        scheduler, timeout, overwrite)
    write_report(comparison, report, junit)
    return comparison, code
