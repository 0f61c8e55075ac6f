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


def run(case, code="scarab", out=None, **options):
    """Run `case` (a Case, or the path of a case file) in `code` ("scarab", "yade",
    "liggghts" or any registered code, scarab.adapters.CODES) into the run folder `out`
    (default runs/<case name>/<code>), as `scarab run` does, and return it read back as a Run. `options` are those of scarab.adapters.run_case
    (ledger, procs, precision, timeout, overwrite, kernel, ...)."""
    from .adapters import run_case

    case = load_case(case) if isinstance(case, (str, Path)) else case
    folder = Path(out) if out is not None else default_folder(case) / code
    run_case(case, code, folder, **options)
    return read_run(folder)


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
