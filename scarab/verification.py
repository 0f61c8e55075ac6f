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
import signal
import time
import traceback
from concurrent.futures import BrokenExecutor, CancelledError, as_completed
from pathlib import Path

from .adapters import CODES, availability
from .comparison import CodeRun, baseline_of, build_comparison
from .errors import ScarabError
from .executors import executor
from .interrupts import EXIT_CODE
from .runfolder import usable_folder, write_text



class ComparisonError(ScarabError):
    """The comparison could not run (exit code 2)."""


_RUNNING = []  # in a worker process: non-empty while it runs a code


def _worker_signals():
    """A local worker's SIGINT: an interrupt while it runs a code (the run stops and keeps what
    it had), nothing while it waits for work (Ctrl-C reaches the whole process group)."""
    def interrupt(number, frame):
        if _RUNNING:
            raise KeyboardInterrupt

    signal.signal(signal.SIGINT, interrupt)


def _run_one(case, code, folder, ledger, timeout, overwrite):
    """In a worker process: run one code on `case` (the Case itself, which may differ from its
    file: a variant, a generated or moved case), return (code, RunResult)."""
    from scarab.adapters import run_case

    options = {} if code == "scarab" else {"ledger": ledger, "timeout": timeout}
    _RUNNING.append(code)
    try:
        return code, run_case(case, code, folder, overwrite=overwrite, **options)
    finally:
        _RUNNING.remove(code)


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


def compare(case, codes=tuple(CODES), out=None, require=False, update_baseline=False, ledger=True, sweep=True,
            progress=print, scheduler=None, timeout=3600.0, overwrite=False):
    """Run the comparison into the run folders under `out`; return (Comparison, exit code).
    Where the case has a [sweep] table (and `sweep`), the comparison also holds what
    accuracy costs: the sweep over its time steps (`scarab.sweep`), run into OUT/sweep/; it
    informs, it is not part of the verdict. The codes run in local processes, or on the
    dask.distributed cluster at `scheduler` (an address); a peer code that runs longer than
    `timeout` seconds is stopped and fails. Interrupted (Ctrl-C, SIGTERM), it stops the runs
    still going and returns the comparison of what finished with the exit code 130. The
    report is written from the Comparison (`scarab.api.compare` does both)."""
    from scarab.adapters.base import checked_timeout
    from scarab.equilibrium import has_exact_equilibrium

    problem = CODES.unusable(codes)
    if problem is not None:
        raise ComparisonError(problem)
    out = usable_folder(out if out is not None else default_folder(case), "--out")
    checked_timeout(timeout)
    out.mkdir(parents=True, exist_ok=True)

    runs = {}
    for code in codes:
        reason = availability(code, case)
        if reason is not None:
            if require:
                raise ComparisonError(f"{code} is required but not available: {reason}")
            progress(f"  {code}: not available ({reason})")
            runs[code] = CodeRun(code, "not available", reason)
    todo = [code for code in codes if code not in runs]
    ensemble = None
    if case.statistics is not None:  # chaotic: judged against the native ensemble's spread (scarab.ensemble)
        from scarab.comparison import mode_of
        from scarab.ensemble import run_ensemble

        progress(f"  statistics mode: {mode_of(case)[1]}")
        try:
            ensemble = run_ensemble(case, out / "ensemble", scheduler, overwrite=overwrite, progress=progress)
        except ScarabError as exc:  # a member failed: without the ensemble there is no verdict
            raise ComparisonError(f"the native ensemble of {case.name} could not run: {exc}") from None
    started = time.perf_counter()
    equilibrium, reference_failure, interrupted = None, None, False
    with executor(scheduler, max(1, min(len(todo), os.cpu_count() or 1)), _worker_signals) as pool:
        futures = {pool.submit(_run_one, case, code, str(out / code), ledger, timeout, overwrite): code
                   for code in todo}
        try:
            # frictional and bonded statics depend on the loading path: the exact solver is no
            # reference for them, so such a case is judged against the native solver
            if has_exact_equilibrium(case) and ensemble is None:
                equilibrium, reference_failure = _exact_reference(case, out / "equilibrium", overwrite, progress)
            for future in as_completed(futures):
                runs[futures[future]] = _outcome(futures[future], future, out, started, progress)
        except KeyboardInterrupt:
            interrupted = True
            progress("  interrupted: stopping the runs still going; the report shows what finished")
            _stop(pool, futures)
            for future, code in futures.items():
                if code not in runs:
                    runs[code] = _outcome(code, future, out, started, progress)
    ordered = [runs[code] for code in codes]
    reference_note = None
    native = runs.get("scarab")
    if equilibrium is not None and not interrupted and native is not None and native.status == "ran":
        equilibrium, reference_note = _reached_reference(case, equilibrium, native.result, out / "equilibrium_reached",
                                                         overwrite, progress)
    if equilibrium is not None:
        reference_note = _with_saddle_note(equilibrium, reference_note, progress)
    _write_final_states(case, ordered, equilibrium, out)

    path = baseline_path(case)
    baseline = json.loads(path.read_text()) if path.exists() else None
    if update_baseline and case.statistics is not None:
        progress("  no baseline written: a case judged by its [statistics] is not compared ball by ball")
    elif update_baseline and not interrupted:
        # the codes that ran replace their entries; a code that failed keeps its old one
        baseline = {**(baseline or {}), **baseline_of(ordered)}
        path.parent.mkdir(parents=True, exist_ok=True)
        write_text(path, json.dumps(baseline, indent=1) + "\n")
        progress(f"  baseline written: {path}")
    result = build_comparison(case, ordered, equilibrium, baseline, reference_failure, reference_note, ensemble)
    if sweep and case.sweep is not None and not interrupted:
        from scarab.sweep import run_sweep

        progress(f"  what accuracy costs: the sweep over dt = {', '.join(f'{dt:.6g}' for dt in case.sweep.dt)} s")
        try:
            result.extras["sweep"] = run_sweep(case, codes, out=out / "sweep", progress=progress, scheduler=scheduler)
        except ScarabError as exc:  # the sweep informs; the verdict stands without it
            result.extras["sweep_failure"] = str(exc)
            progress(f"  the sweep could not run: {exc}")
    return result, EXIT_CODE if interrupted else 0 if result.passed else 1


def default_folder(case):
    """Where a comparison of `case` goes by default: runs/<case name>."""
    return Path("runs") / case.name


def _write_final_states(case, runs, equilibrium, out):
    """OUT/vtk/<code>_balls.vtu and <code>_contacts.vtu: the final state of every code that
    ran and of the exact equilibrium, to overlay in ParaView (scarab.paraview)."""
    from scarab.paraview import KINDS, write_result_state

    states = [(run.code, run.result) for run in runs if run.result is not None]
    for name, result in states + ([("equilibrium", equilibrium)] if equilibrium is not None else []):
        write_result_state([out / "vtk" / f"{name}_{kind}.vtu" for kind in KINDS], case, result)


def _exact_reference(case, folder, overwrite, progress):
    """(the exact equilibrium, written to `folder`, None), or (None, why it cannot be found)."""
    from scarab.equilibrium import solve_into

    try:
        equilibrium = solve_into(case, folder, overwrite)
    except ScarabError as exc:
        progress(f"  exact equilibrium: FAILED ({exc})")
        return None, str(exc)
    progress(f"  exact equilibrium: residual {equilibrium.info['max_residual_force_N']:.2g} N")
    return equilibrium, None


def _reached_reference(case, exact, native, folder, overwrite, progress):
    """(the exact equilibrium the native run settled into, a note) where it is another than
    the one from the case's start (scarab.equilibrium.reached_equilibrium), written to
    `folder`; else (exact, None)."""
    from scarab.equilibrium import reached_equilibrium
    from scarab.results import write_result
    from scarab.runfolder import claim

    reached, note = reached_equilibrium(case, exact, native)
    if note is not None:
        write_result(reached, claim(folder, overwrite))
        progress(f"  exact equilibrium: {note} (written to {folder})")
    return reached, note


def _with_saddle_note(equilibrium, note, progress):
    """`note` (or None) with what scarab.equilibrium.saddle_note says of `equilibrium`."""
    from scarab.equilibrium import saddle_note

    saddle = saddle_note(equilibrium)
    if saddle is None:
        return note
    progress(f"  exact equilibrium: {saddle}")
    return f"{note}; {saddle}" if note else saddle


def _outcome(code, future, out, started, progress):
    """The CodeRun of one code's finished, failed or stopped run."""
    folder = str(out / code)
    try:
        _, result = future.result()
    except ScarabError as exc:
        progress(f"  {code}: FAILED ({exc})")
        return CodeRun(code, "failed", str(exc), folder=folder)
    except (KeyboardInterrupt, CancelledError, BrokenExecutor) as exc:
        reason = str(exc) or f"stopped before it finished ({type(exc).__name__})"
        progress(f"  {code}: interrupted ({reason})")
        return CodeRun(code, "interrupted", reason, folder=folder)
    except Exception as exc:  # a bug in a worker: the comparison goes on, the report names it
        reason = _internal_failure(code, out / code, exc)
        progress(f"  {code}: FAILED ({reason})")
        return CodeRun(code, "failed", reason, folder=folder)
    progress(f"  {code}: done in {time.perf_counter() - started:.1f} s ({result.info.get('steps')} steps)")
    return CodeRun(code, "ran", result=result, folder=folder)


def _stop(pool, futures):
    """Cancel the runs not started and interrupt the ones going: their worker processes get
    SIGINT, so a native run stops at a whole step and keeps it and a peer's process group is
    stopped, each leaving its folder with what it had (a dask cluster cancels its own)."""
    for future in futures:
        future.cancel()
    for process in getattr(pool, "_processes", {}).values():
        try:
            os.kill(process.pid, signal.SIGINT)
        except ProcessLookupError:
            pass
