"""`scarab compare`: one case through every code, the exact equilibrium, a report and a verdict.

The codes run in parallel processes (one per code, up to the number of cores), each
into DIR/<code>/; the exact equilibrium (where the case has an equilibrium stop, so
a static end state) into DIR/equilibrium/. Codes that are not installed, or cannot
express the case, are reported as not available with the reason.

The report, its JSON and CSV tables and the JUnit file come out whenever the comparison
could start: a code that failed, hung past the timeout or wrote unreadable output is a
failed check with its reason and its folder's logs; an exact equilibrium that cannot be
found is a failed check with its reason (the native run is then the reference); the other
checks still run. Exit codes: 0 every check passes, 1 a check fails, 2 the comparison
could not run (bad input).
"""

import json
import os
import shutil
import time
import traceback
from concurrent.futures import as_completed
from pathlib import Path

from .errors import NotSupportedError, ScarabError
from .executors import executor

CODES = ("scarab", "yade", "liggghts")
EXECUTABLES = {"yade": "yade", "liggghts": "liggghts"}


class ComparisonError(ScarabError):
    """The comparison could not run (exit code 2)."""


def _run_one(case_path, code, folder, ledger, timeout):
    """In a worker process: load the case, run one code, return (code, RunResult)."""
    from scarab.adapters import run_case
    from scarab.case import load_case

    options = {} if code == "scarab" else {"ledger": ledger, "timeout": timeout}
    return code, run_case(load_case(case_path), code, folder, **options)


def _internal_failure(code, folder, exc):
    """The reason a run ended in an unexpected exception; its traceback is kept in
    folder/internal_error.log."""
    log = Path(folder) / "internal_error.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    log.write_text("".join(traceback.format_exception(exc)))
    return f"internal error in the {code} run ({type(exc).__name__}: {exc}); traceback in {log}"


def baseline_path(case):
    """Where the regression baseline of a case is stored: baselines/<name>.json beside it."""
    return Path(case.path).resolve().parent / "baselines" / f"{case.name}.json"


def availability(code, case):
    """None if `code` can run `case` here, else the reason it cannot."""
    from scarab.adapters import get_adapter

    executable = EXECUTABLES.get(code)
    if executable is not None and shutil.which(executable) is None:
        return f"{executable} is not installed (not found on PATH)"
    try:
        get_adapter(code).check_supported(case)
    except NotSupportedError as exc:
        return str(exc)
    return None


def compare(case, codes=CODES, out=None, report=None, require=False, update_baseline=False,
            junit=None, ledger=True, sweep=True, progress=print, scheduler=None, timeout=3600.0):
    """Run the comparison, write the run folders, the report and its tables; return
    (Comparison, exit code). Where the case has a [sweep] table (and `sweep`), the report
    also shows what accuracy costs: the sweep over its time steps (`scarab.sweep`), run
    into OUT/sweep/; it informs, it is not part of the verdict. The codes run in local
    processes, or on the dask.distributed cluster at `scheduler` (an address); a peer code
    that runs longer than `timeout` seconds is stopped and fails."""
    from scarab.equilibrium import has_exact_equilibrium, solve_equilibrium
    from scarab.reports.comparison import CodeRun, baseline_of, build_comparison
    from scarab.reports.render import render_html, write_junit, write_tables
    from scarab.results import write_result

    unknown = [code for code in codes if code not in CODES]
    if unknown:
        raise ComparisonError(f"unknown code(s) {unknown}; available: {', '.join(CODES)}")
    out = Path(out if out is not None else Path("runs") / case.name)
    report = Path(report if report is not None else out / "report.html")
    out.mkdir(parents=True, exist_ok=True)
    report.parent.mkdir(parents=True, exist_ok=True)

    runs = {}
    for code in codes:
        reason = availability(code, case)
        if reason is not None:
            if require:
                raise ComparisonError(f"{code} is required but not available: {reason}")
            progress(f"  {code}: not available ({reason})")
            runs[code] = CodeRun(code, "not available", reason)
    todo = [code for code in codes if code not in runs]
    started = time.perf_counter()
    equilibrium, reference_failure = None, None
    with executor(scheduler, workers=max(1, min(len(todo), os.cpu_count() or 1))) as pool:
        futures = {pool.submit(_run_one, str(case.path), code, str(out / code), ledger, timeout): code
                   for code in todo}
        # frictional and bonded statics depend on the loading path: the exact solver is no
        # reference for them, so such a case is judged against the native solver
        if has_exact_equilibrium(case):
            try:
                equilibrium = solve_equilibrium(case)
            except ScarabError as exc:
                reference_failure = str(exc)
                progress(f"  exact equilibrium: FAILED ({exc})")
            else:
                write_result(equilibrium, out / "equilibrium")
                progress(f"  exact equilibrium: residual {equilibrium.info['max_residual_force_N']:.2g} N")
        for future in as_completed(futures):
            code = futures[future]
            try:
                _, result = future.result()
            except ScarabError as exc:
                runs[code] = CodeRun(code, "failed", str(exc), folder=str(out / code))
                progress(f"  {code}: FAILED ({exc})")
            except Exception as exc:  # a bug in a worker: the comparison goes on, the report names it
                runs[code] = CodeRun(code, "failed", _internal_failure(code, out / code, exc), folder=str(out / code))
                progress(f"  {code}: FAILED ({runs[code].reason})")
            else:
                runs[code] = CodeRun(code, "ran", result=result, folder=str(out / code))
                progress(f"  {code}: done in {time.perf_counter() - started:.1f} s "
                         f"({result.info.get('steps')} steps)")
    ordered = [runs[code] for code in codes]

    path = baseline_path(case)
    baseline = json.loads(path.read_text()) if path.exists() else None
    result = build_comparison(case, ordered, equilibrium, baseline, reference_failure)
    if update_baseline:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(baseline_of(result), indent=1) + "\n")
        progress(f"  baseline written: {path}")
        result = build_comparison(case, ordered, equilibrium, json.loads(path.read_text()), reference_failure)
    if sweep and case.sweep is not None:
        from scarab.sweep import run_sweep

        progress(f"  what accuracy costs: the sweep over dt = {', '.join(f'{dt:.6g}' for dt in case.sweep.dt)} s")
        try:
            result.extras["sweep"] = run_sweep(case, codes, out=out / "sweep", progress=progress, scheduler=scheduler)
        except ScarabError as exc:  # the sweep informs; the verdict stands without it
            result.extras["sweep_failure"] = str(exc)
            progress(f"  the sweep could not run: {exc}")
    report.write_text(render_html(result))
    write_tables(result, report.with_suffix(""))
    if junit is not None:
        write_junit(result, junit)
    return result, 0 if result.passed else 1
