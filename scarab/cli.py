"""The `scarab` command line.

    scarab run CASE [--code scarab|yade|liggghts|...] --out DIR [--save-state FILE] [--vtk]
    scarab equilibrium CASE --out DIR
    scarab compare CASE [--codes LIST]   (every code, the exact equilibrium, a report)
    scarab sweep CASE --dt LIST [--codes LIST] (error against cost over time steps)
    scarab check CASE            (validate a case file and print its critical step)

Exit codes: 0 success, 1 a run failed, 2 bad input, 3 a bug (the traceback goes to a
log file the message names), 130 interrupted (Ctrl-C or SIGTERM: what ran is kept).
Errors print as one message, never a traceback.
"""

import argparse
import os
import sys
import tempfile
import time
import traceback
from pathlib import Path

from .adapters import CODES
from .codenames import NATIVE
from .verification import ComparisonError, default_folder
from .errors import CaseError, ScarabError, SweepError, TimeStepError, UsageError
from .interrupts import EXIT_CODE, Interrupted, terminate_as_interrupt
from .runfolder import usable_file, usable_folder

INTERNAL_ERROR = 3  # exit code of a bug: never an answer, the test suite fails on it


class _ProgressBar:
    """`scarab run`'s progress, a progress(step, n_steps, t) for any code: on a terminal a tqdm
    bar of the steps with their rate and the time left, and the simulated time t (s) beside
    it; where `stream` (default stderr) is not a terminal, nothing at all."""

    def __init__(self, stream=None):
        self.stream = sys.stderr if stream is None else stream
        self.shown, self.bar = self.stream.isatty(), None

    def __call__(self, step, n_steps, t):
        if not self.shown:
            return
        if self.bar is None:
            from tqdm import tqdm

            try:  # a terminal that tells no size (a bare pty: 0 x 0, where tqdm shows nothing) is 80 x 24
                sized = min(os.get_terminal_size(self.stream.fileno())) > 0
            except (OSError, ValueError):
                sized = False
            size = {"dynamic_ncols": True} if sized else {"ncols": 80, "nrows": 24}
            self.bar = tqdm(total=n_steps, unit="step", unit_scale=True, file=self.stream, mininterval=0.25,
                            leave=True, **size)
        self.bar.set_postfix_str(f"t = {t:.6g} s", refresh=False)
        self.bar.update(step - self.bar.n)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.close()


def _summary(result, out):
    info = result.info
    lines = [f"{info.get('code')} {info.get('version', '')}: case {info.get('case')}"]
    if "steps" in info:
        if info.get("equilibrium_stop"):
            stop = ", equilibrium " + ("reached" if info.get("equilibrium_reached") else "not reached")
        else:
            stop = ""
        lines.append(
            f"  {info['steps']} steps of {info['dt']:.4g} s to t = {info['simulated_time']:.6g} s"
            f"{stop}, {info['wall_clock_s']:.3f} s wall clock"
        )
    else:
        lines.append(
            f"  static equilibrium, largest residual force {info['max_residual_force_N']:.3g} N "
            f"after {info['newton_iterations']} Newton iterations"
        )
    if result.energy is not None:
        lines.append(f"  energy balance error at the end: {result.energy['balance_error'][-1]:.3e} J")
    lines.append(f"  {len(result.contacts.fn)} contacts; results in {out}/")
    return "\n".join(lines)


def _sweep(case, args):
    """`scarab sweep`: run, write the report and its tables, print the findings."""
    from .accuracy import METRICS
    from .reports.render import write_sweep_report
    from .sweep import parse_dampings, parse_list, parse_positive, parse_time_steps, run_sweep

    codes = parse_list(args.codes)
    steps = parse_time_steps(args.dt) if args.dt is not None else None
    precisions = parse_list(args.precision) if args.precision is not None else None
    dampings = parse_dampings(args.damping) if args.damping is not None else None
    accuracy = parse_positive(args.accuracy, "--accuracy", "in the unit of the headline error") \
        if args.accuracy is not None else None
    out = usable_folder(args.out or Path("runs") / case.name / "sweep", "--out")
    report = usable_file(args.report or out / "sweep.html", "--report")
    print(f"scarab sweep {case.name}: {', '.join(codes)}")
    sweep = run_sweep(case, codes, steps, precisions, out, args.metric, accuracy, args.scheduler,
                      args.unsafe_dt, args.peer_ledger, dampings=dampings)
    write_sweep_report(sweep, report)
    unit = METRICS[sweep.metric][1].replace("-", "(relative)")
    orders = ", ".join(f"{series} {'-' if o[sweep.metric] is None else format(o[sweep.metric], '.2f')}"
                       for series, o in sweep.orders.items())
    print(f"  observed order in dt of the {sweep.metric} error: {orders}")
    if sweep.accuracy is not None:
        picks = ", ".join(
            f"{code} none" if k is None else
            f"{code} dt = {sweep.points[k].setting.dt:.6g} s ({sweep.points[k].cost:.2f} s)"
            for code, k in sweep.cheapest.items())
        print(f"  cheapest with {sweep.metric} error <= {sweep.accuracy:.3g} {unit}: {picks}")
    print(f"{len(sweep.points)} settings, {len(sweep.failed)} failed; report: {report}")
    return 1 if sweep.failed else 0


def _at_least(least):
    """An argparse type: a whole number >= least."""
    def whole(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if value < least:
            raise argparse.ArgumentTypeError(f"{value} is not at least {least}")
        return value
    return whole


def _ball_range(text):
    """MIN:MAX balls of a generated family, 2 <= MIN <= MAX."""
    try:
        low, high = (int(v) for v in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not MIN:MAX, two whole numbers such as 10:2000") from None
    if not 2 <= low <= high:
        raise argparse.ArgumentTypeError(f"{text!r}: need 2 <= MIN <= MAX")
    return low, high


def _parser():
    parser = argparse.ArgumentParser(prog="scarab", description="Scarab DEM solver and code-verification harness")
    commands = parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run", help="run a case through one code")
    run.add_argument("case", type=Path)
    run.add_argument("--out", type=Path, required=True, help="run folder to write")
    run.add_argument("--code", default="scarab", help=f"one of {', '.join(CODES)} (default scarab)")
    run.add_argument("--unsafe-dt", action="store_true", help="skip the critical time step guard")
    run.add_argument("--timeout", type=float, default=3600.0, help="seconds an external code may run")
    run.add_argument("--overwrite", action="store_true",
                     help="run into a folder that holds files no run of it wrote (they are left as they are)")
    run.add_argument("--precision", default=None, help=f"YADE precision: {', '.join(CODES['yade'].precisions)}")
    run.add_argument("--no-ledger", action="store_true",
                     help="YADE, LIGGGHTS and LAMMPS: skip the per-step energy sums (much faster; the energy file "
                          "then has nan for the terms summed step by step, work, dissipation and removal by "
                          "relaxation, and for the balance); the native ledger is always kept")
    run.add_argument("--procs", type=_at_least(1), default=1,
                     help="parallel workers: native kernel threads, LIGGGHTS and LAMMPS MPI processes (mpirun), "
                          "YADE threads")
    run.add_argument("--save-state", type=Path, default=None,
                     help="also write the final packing (id, x, y, z, radius, mass, vx, vy, vz, wx, wy, wz, inertia) "
                          "as .csv, .npy or .parquet, for a later case's [[balls.file]]")
    run.add_argument("--vtk", action="store_true",
                     help="ParaView files: the native solver a frame every [output] vtk_every steps "
                          "(default: a hundredth of the run), a peer code its final state")
    run.add_argument("--kernel", default="auto", choices=["auto", "numpy", "compiled"],
                     help="native solver only: the compiled step (auto: where built) or the NumPy reference")
    eq = commands.add_parser("equilibrium", help="exact static equilibrium under the final loads")
    eq.add_argument("case", type=Path)
    eq.add_argument("--out", type=Path, required=True)
    eq.add_argument("--overwrite", action="store_true", help="as for run")
    cmp = commands.add_parser("compare", help="run a case through every code and write a comparison report")
    cmp.add_argument("case", type=Path)
    cmp.add_argument("--codes", default=",".join(CODES), help="comma-separated codes to run")
    cmp.add_argument("--out", type=Path, default=None, help="folder for the run folders (default runs/<case name>)")
    cmp.add_argument("--report", type=Path, default=None, help="HTML report path (default OUT/report.html)")
    cmp.add_argument("--require", action="store_true", help="a code that is not available is an error")
    cmp.add_argument("--update-baseline", action="store_true", help="store these results as the regression baseline")
    cmp.add_argument("--junit", type=Path, default=None, help="also write each check as a JUnit XML test case")
    cmp.add_argument("--no-ledger", action="store_true", help="peer codes skip their per-step energy sums")
    cmp.add_argument("--scheduler", default=None,
                     help="dask.distributed scheduler address to run the codes on (default: local processes)")
    cmp.add_argument("--no-sweep", action="store_true", help="skip the case's [sweep] (what accuracy costs)")
    cmp.add_argument("--timeout", type=float, default=3600.0, help="seconds each peer code may run")
    cmp.add_argument("--overwrite", action="store_true", help="as for run, for every code's folder")
    sweep = commands.add_parser("sweep", help="run a case over a grid of time steps in each code: error against cost")
    sweep.add_argument("case", type=Path)
    sweep.add_argument("--codes", default=",".join(CODES), help="comma-separated codes to run")
    sweep.add_argument("--dt", default=None, help="comma-separated time steps in s (default: the case's [sweep] dt)")
    sweep.add_argument("--damping", default=None,
                       help="comma-separated normal dashpots c_n (N s/m) to run every step with, "
                            "besides none: the case's own")
    sweep.add_argument("--precision", default=None,
                       help=f"comma-separated YADE precisions: {', '.join(CODES['yade'].precisions)} "
                            "(the other codes run double)")
    sweep.add_argument("--out", type=Path, default=None, help="folder for the run folders (default runs/<case name>/sweep)")
    sweep.add_argument("--report", type=Path, default=None, help="HTML report path (default OUT/sweep.html)")
    sweep.add_argument("--metric", default=None,
                       help="headline error: position, force, reference, energy or trajectory (default: the case's)")
    sweep.add_argument("--accuracy", default=None,
                       help="what the headline error must meet, in its unit (default: from the case's tolerances)")
    sweep.add_argument("--scheduler", default=None, help="dask.distributed scheduler address to run on (default: local processes)")
    sweep.add_argument("--unsafe-dt", action="store_true", help="run steps above the estimated critical step too")
    sweep.add_argument("--peer-ledger", action="store_true",
                       help="YADE, LIGGGHTS and LAMMPS also keep the per-step energy sums (counted in their cost)")
    check = commands.add_parser("check", help="validate a case file")
    check.add_argument("case", type=Path)
    gen = commands.add_parser("generate", help="write the case of a seed of the generated family (scarab.generate)")
    gen.add_argument("seed", type=_at_least(0))
    gen.add_argument("--out", type=Path, required=True,
                     help="folder to write generated_<seed>.toml (generated_<seed>_closed.toml) into")
    gen.add_argument("--balls", type=_ball_range, default=(10, 2000), help="MIN:MAX balls, log-uniform (default 10:2000)")
    gen.add_argument("--closed", action="store_true", help="boxes closed by a lid that squeezes the balls")
    return parser


def main(argv=None):
    if NATIVE not in CODES:  # an install that predates the entry points, or is broken
        print(f"scarab: error: {CODES.unusable([NATIVE])}", file=sys.stderr)
        return 2
    args = _parser().parse_args(argv)
    for problem in CODES.problems:  # another package's code that cannot be used; the others can
        print(f"scarab: warning: {problem}", file=sys.stderr)
    terminate_as_interrupt()
    try:
        return _command(args)
    except Interrupted as exc:
        print(f"scarab: {exc}", file=sys.stderr)
        return EXIT_CODE
    except KeyboardInterrupt:
        print("scarab: interrupted", file=sys.stderr)
        return EXIT_CODE
    except Exception as exc:  # a bug: one line, the traceback in a log, exit 3
        log = Path(tempfile.gettempdir()) / f"scarab-internal-error-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.log"
        log.write_text(f"scarab {' '.join(sys.argv[1:] if argv is None else argv)}\n"
                       + "".join(traceback.format_exception(exc)))
        print(f"scarab: internal error ({type(exc).__name__}: {exc}); the traceback is in {log}; "
              "please report it", file=sys.stderr)
        return INTERNAL_ERROR


def _generate(args):
    """`scarab generate`: the member of args.seed written into args.out."""
    from .generate import Family, write_generated

    args.out.mkdir(parents=True, exist_ok=True)
    print(f"scarab generate: seed {args.seed}, {args.balls[0]}-{args.balls[1]} balls"
          f"{', closed box' if args.closed else ''} (a pour, then exact equilibria: minutes for a thousand balls)",
          flush=True)
    path = write_generated(args.seed, args.out, Family(balls=args.balls, closed=args.closed))
    print(f"  {path}")
    return 0


def _command(args):
    """Carry out one parsed command; its exit code (errors a user can act on are one line)."""
    try:
        if args.command == "generate":
            return _generate(args)
        from .case import load_case

        case = load_case(args.case)
        if args.command == "check":
            from .timestep import critical_time_step

            print(f"{args.case}: valid; {case.n_balls} balls, {len(case.walls)} walls, "
                  f"dt = {case.dt:.4g} s, estimated critical step {critical_time_step(case):.4g} s")
            return 0
        if args.command == "compare":
            from .api import compare

            codes = [c.strip() for c in args.codes.split(",") if c.strip()]
            print(f"scarab compare {case.name}: {', '.join(codes)}")
            comparison, code = compare(
                case, codes, args.out, args.report, args.require, args.update_baseline, args.junit,
                ledger=not args.no_ledger, sweep=not args.no_sweep, scheduler=args.scheduler,
                timeout=args.timeout, overwrite=args.overwrite,
            )
            failed = [c for c in comparison.checks if c.status == "fail"]
            for c in failed:
                print(f"  FAIL {c.code}: {c.name}: measured {c.measured:.4g}, tolerance {c.tolerance:.4g} {c.detail}")
            for c in comparison.checks:
                if c.code == c.odd_one_out:
                    print(f"  odd one out: {c.code} in {c.name}: departs from the others by {c.departure:.4g} "
                          f"(tolerance {c.tolerance:.4g})")
            verdict = "INTERRUPTED" if code == EXIT_CODE else "PASS" if comparison.passed else f"FAIL ({len(failed)} checks)"
            report = args.report or (args.out or default_folder(case)) / "report.html"
            print(f"{verdict}: {len(comparison.checks)} checks; report: {report}")
            return code
        if args.command == "sweep":
            return _sweep(case, args)
        if args.command == "equilibrium":
            from .equilibrium import solve_into

            result = solve_into(case, args.out, args.overwrite)
        else:
            from .api import run_saving_state

            problem = CODES.unusable([args.code])
            if problem is not None:
                raise UsageError(problem)
            native = {"kernel": args.kernel} if args.code == "scarab" else {}
            with _ProgressBar() as progress:
                result = run_saving_state(
                    case, args.code, args.out, args.save_state, progress=progress, unsafe_dt=args.unsafe_dt,
                    timeout=args.timeout, precision=args.precision, ledger=not args.no_ledger, procs=args.procs,
                    overwrite=args.overwrite, vtk=args.vtk, **native,
                )
            if args.save_state is not None:
                print(f"  final packing of {len(result.ids)} balls in {args.save_state}")
        print(_summary(result, args.out))
        return 0
    except (CaseError, TimeStepError, ComparisonError, SweepError, UsageError) as exc:
        print(f"scarab: error: {exc}", file=sys.stderr)
        return 2
    except ScarabError as exc:
        print(f"scarab: error: {exc}", file=sys.stderr)
        return 1
    except MemoryError as exc:  # beyond what the case's estimate foresaw (scarab.limits)
        print(f"scarab: error: out of memory, although the case's estimate fit: {exc or 'no detail'}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
