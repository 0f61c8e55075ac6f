"""Scarab as a library: what the command line does, as functions.

    from scarab.api import compare
    comparison, code = compare(load_case("reference_cases/paper_50_balls.toml"), out="runs/paper")

`compare` runs the comparison (`scarab.compare`) and writes its report (`scarab.reports`):
the top layer, beside the command line, so that neither the comparison nor the reports
have to know about the other's place.
"""

from .compare import compare as run_comparison
from .compare import default_folder
from .runfolder import usable_file, usable_folder


def compare(case, codes=None, out=None, report=None, require=False, update_baseline=False, junit=None, ledger=True,
            sweep=True, progress=print, scheduler=None, timeout=3600.0, overwrite=False):
    """Run `case` through every code of `codes` (default: all) into `out` (default
    runs/<case name>), write the report (`report`, default OUT/report.html, with its JSON and
    CSV tables, and `junit` if given), and return (Comparison, exit code). The report's
    place is checked before anything runs. See `scarab.compare.compare` for the rest."""
    from .adapters import CODES
    from .reports.render import write_report

    out = usable_folder(out if out is not None else default_folder(case), "--out")
    report = usable_file(report if report is not None else out / "report.html", "--report")
    if junit is not None:
        usable_file(junit, "--junit")
    comparison, code = run_comparison(
        case, tuple(CODES) if codes is None else codes, out, require, update_baseline, ledger, sweep, progress,
        scheduler, timeout, overwrite)
    write_report(comparison, report, junit)
    return comparison, code
