"""`scarab compare`: one case through every code, the exact equilibrium, a report and a verdict.

The codes run in parallel processes (one per code, up to the number of cores), each
into DIR/<code>/; the exact equilibrium (where the case has an equilibrium stop, so
a static end state) into DIR/equilibrium/. Codes that are not installed, or cannot
express the case, are reported as not available with the reason. Exit codes: 0 every
check passes, 1 a check fails, 2 the comparison could not run.
"""

import json
import os
import shutil
import time
from concurrent.futures import as_completed
from pathlib import Path

from .errors import NotSupportedError, ScarabError
from .executors import executor

CODES = ("scarab", "yade", "liggghts")
EXECUTABLES = {"yade": "yade", "liggghts": "liggghts"}


class ComparisonError(ScarabError):
    """The comparison could not run (exit code 2)."""


def _run_one(case_path, code, folder, ledger):
    """In a worker process: load the case, run one code, return (code, RunResult)."""
    from scarab.adapters import run_case
    from scarab.case import load_case

    options = {} if code == "scarab" else {"ledger": ledger}
    return code, run_case(load_case(case_path), code, folder, **options)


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
            junit=None, ledger=True, sweep=True, progress=print, scheduler=None):
    """Run the comparison, write the run folders, the report and its tables; return
    (Comparison, exit code). Where the case has a [sweep] table (and `sweep`), the report
    also shows what accuracy costs: the sweep over its time steps (`scarab.sweep`), run
    into OUT/sweep/; it informs, it is not part of the verdict. The codes run in local
    processes, or on the dask.distributed cluster at `scheduler` (an address)."""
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
    with executor(scheduler, workers=max(1, min(len(todo), os.cpu_count() or 1))) as pool:
        futures = {pool.submit(_run_one, str(case.path), code, str(out / code), ledger): code for code in todo}
        equilibrium = None
        # frictional and bonded statics depend on the loading path: the exact solver is no
        # reference for them, so such a case is judged against the native solver
        if has_exact_equilibrium(case):
            equilibrium = solve_equilibrium(case)
            write_result(equilibrium, out / "equilibrium")
            progress(f"  exact equilibrium: residual {equilibrium.info['max_residual_force_N']:.2g} N")
        for future in as_completed(futures):
            code = futures[future]
            try:
                _, result = future.result()
                runs[code] = CodeRun(code, "ran", result=result, folder=str(out / code))
                progress(f"  {code}: done in {time.perf_counter() - started:.1f} s "
                         f"({result.info.get('steps')} steps)")
            except ScarabError as exc:
                runs[code] = CodeRun(code, "failed", str(exc), folder=str(out / code))
                progress(f"  {code}: FAILED ({exc})")
    ordered = [runs[code] for code in codes]

    path = baseline_path(case)
    baseline = json.loads(path.read_text()) if path.exists() else None
    result = build_comparison(case, ordered, equilibrium, baseline)
    if update_baseline:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(baseline_of(result), indent=1) + "\n")
        progress(f"  baseline written: {path}")
        result = build_comparison(case, ordered, equilibrium, json.loads(path.read_text()))
    if sweep and case.sweep is not None:
        from scarab.sweep import run_sweep

        progress(f"  what accuracy costs: the sweep over dt = {', '.join(f'{dt:.6g}' for dt in case.sweep.dt)} s")
        result.extras["sweep"] = run_sweep(case, codes, out=out / "sweep", progress=progress, scheduler=scheduler)
    report.write_text(render_html(result))
    write_tables(result, report.with_suffix(""))
    if junit is not None:
        write_junit(result, junit)
    return result, 0 if result.passed else 1
