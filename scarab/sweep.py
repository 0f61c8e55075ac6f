"""`scarab sweep`: what accuracy costs. A case runs over a grid of time steps (and YADE
precisions) in each code that can express it; each run is measured against the case's
reference (`scarab.accuracy`) and costed by its wall clock; the table gives the observed
order of convergence per code, the Pareto front of error against cost and the cheapest
setting per code that meets an accuracy (`scarab.convergence`).

Every run keeps the case's times: the end time, ramps and relaxation times, and its
traced balls are sampled at one common interval (a multiple of every step), so that
trajectories compare at the same instants. The reference trajectory is the case's
analytical one (a `parabola` reference) or a native run at a quarter of the finest step.
A step above the critical estimate is refused for that point (unless unsafe_dt). Runs go
to an executor (`scarab.executors`): local processes, or a dask.distributed cluster.
"""

import math
import os
import platform
from concurrent.futures import as_completed
from dataclasses import dataclass, field
from datetime import datetime, timezone
from fractions import Fraction
from pathlib import Path

from .accuracy import METRICS, analytical_trajectories, round_off_floor, run_errors
from .adapters import CODES, availability
from .case import PRECISION_NAMES, with_damping, with_time_step
from .convergence import cheapest, observed_order, pareto_front
from .errors import CaseError, ScarabError, SweepError, TimeStepError
from .stability import InstabilityError
from .executors import executor

REFINEMENT = 4  # the reference trajectory's step is the finest step of the grid over this


@dataclass(frozen=True)
class Setting:
    """One point of the grid: a code, its floating-point precision, a time step (s) and the
    normal dashpot c_n (N s/m; None: the case's own)."""

    code: str
    precision: str
    dt: float
    damping: float = None

    @property
    def series(self):
        """The curve this setting is on: the code, its precision unless double, its dashpot
        if it is a variant."""
        name = self.code if self.precision == "double" else f"{self.code} {self.precision}"
        return name if self.damping is None else f"{name} c={self.damping:g}"

    def folder(self, out):
        return Path(out) / self.series.replace(" ", "_") / f"dt_{self.dt:.6g}"


@dataclass
class Point:
    """A setting's outcome. status: "ran", "refused" (the step guard or the case's times
    refuse the step), "unstable" (the run lost stability: scarab.stability), "failed"
    (the run raised another error), "not available", or "pending" while it runs."""

    setting: Setting
    status: str
    reason: str = ""
    cost: float = math.nan     # wall clock of the run, s
    steps: int = None
    errors: dict = field(default_factory=lambda: dict.fromkeys(METRICS, math.nan))
    notes: list = field(default_factory=list)
    folder: str = ""


@dataclass
class Sweep:
    """A finished sweep: its points and what they say."""

    case_name: str
    case_file: str
    points: list
    metric: str              # the headline error: a key of METRICS
    accuracy: float          # what the headline error must meet (its unit), or None
    accuracy_source: str     # where the accuracy comes from
    reference: str           # what trajectories are measured against
    trace_interval: float    # s, the common sampling interval of traced balls
    orders: dict             # series -> {metric: observed order or None}
    front: list              # per point: on the Pareto front of the headline error against cost
    cheapest: dict           # code -> index of its cheapest point meeting the accuracy, or None
    provenance: dict

    def series(self):
        """The curves, in the order of the grid."""
        return list(dict.fromkeys(p.setting.series for p in self.points))

    @property
    def failed(self):
        return [p for p in self.points if p.status == "failed"]


def parse_list(text):
    """Comma-separated items, stripped, empty ones dropped."""
    return [item.strip() for item in text.split(",") if item.strip()]


def parse_positive(text, option, what):
    """A positive, finite number from text; SweepError naming the option otherwise."""
    text = text.strip()
    try:
        value = float(text)
    except ValueError:
        raise SweepError(f"{option}: {text!r} is not a number ({what})") from None
    if not (math.isfinite(value) and value > 0.0):
        raise SweepError(f"{option}: {text} is not a positive, finite number ({what})")
    return value


def parse_dampings(text, option="--damping"):
    """Normal dashpot variants (N s/m, >= 0) from a comma-separated list; SweepError else."""
    values = []
    for item in text.split(","):
        item = item.strip()
        try:
            value = float(item)
        except ValueError:
            raise SweepError(f"{option}: {item!r} is not a number (dashpots in N s/m, comma separated)") from None
        if not (math.isfinite(value) and value >= 0.0):
            raise SweepError(f"{option}: {item} is not a finite number >= 0 (a dashpot in N s/m)")
        values.append(value)
    return tuple(dict.fromkeys(values))


def parse_time_steps(text, option="--dt"):
    """Time steps (s) from a comma-separated list, finest last; SweepError for anything else."""
    steps = [parse_positive(item, option, "time steps in s, comma separated") for item in text.split(",")]
    return tuple(sorted(set(steps), reverse=True))


def plan(codes, time_steps, precisions, dampings=(None,)):
    """The grid: every code at every step and dashpot variant, YADE also in each precision
    asked."""
    problem = CODES.unusable(codes) if codes else f"no codes given; available: {', '.join(CODES)}"
    if problem is not None:
        raise SweepError(problem)
    bad = [p for p in precisions if p not in PRECISION_NAMES]
    if bad or not precisions:
        raise SweepError(f"unknown precision(s) {bad}; valid: {', '.join(PRECISION_NAMES)}")
    higher = [c for c in codes if len(CODES[c].precisions) > 1]
    if any(p != "double" for p in precisions) and not higher:
        raise SweepError(f"precisions {', '.join(precisions)}: only "
                         f"{', '.join(c for c in CODES if len(CODES[c].precisions) > 1)} computes in other than "
                         "double; add it to the codes")
    return [Setting(code, precision, dt, damping) for code in codes
            for precision in (precisions if code in higher else ("double",))
            for damping in dampings for dt in time_steps]


def _exact(value):
    """A float as the exact decimal fraction it was written as."""
    return Fraction(repr(float(value)))


def common_trace_interval(case, time_steps):
    """The smallest common multiple of all the time steps (s) that is at least the case's own
    trace interval: every run then samples its traced balls at the same instants."""
    steps = [_exact(dt) for dt in time_steps]
    common = Fraction(math.lcm(*[s.numerator for s in steps]), math.gcd(*[s.denominator for s in steps]))
    wanted = _exact(case.trace_every * case.dt)
    return float(max(1, math.ceil(wanted / common)) * common)


def default_metric(case):
    """The headline error of a case: its references where it has them (their tolerances are
    the accuracy the case states), else the exact equilibrium's positions, else its
    trajectory where it traces balls, else the energy balance."""
    from .equilibrium import has_exact_equilibrium

    if case.references:
        return "reference"
    if has_exact_equilibrium(case):
        return "position"
    return "trajectory" if case.trace_balls else "energy"


def default_accuracy(case, metric):
    """(accuracy, where it comes from) for a metric, from the case's tolerances."""
    tol = case.tolerances
    return {
        "position": (tol.position, "tolerances.position"),
        "force": (tol.equilibrium_force_relative, "tolerances.equilibrium_force_relative"),
        "reference": (1.0, "each reference's own tolerance"),
        "energy": (tol.energy_balance_relative, "tolerances.energy_balance_relative"),
        "trajectory": (tol.trace, "tolerances.trace"),
    }[metric]


def _run(case, code, precision, folder, ledger, unsafe_dt):
    """In a worker: one run of the grid; returns its RunResult."""
    from scarab.adapters import run_case

    return run_case(case, code, folder, precision=precision, ledger=ledger, unsafe_dt=unsafe_dt)


def _refusal(case, dt, guarded):
    """Why the case cannot run at step dt (the case's times, or the step guard if
    `guarded`), or None."""
    from .timestep import check_time_step

    try:
        variant = with_time_step(case, dt)
        if guarded:
            check_time_step(variant)
    except (CaseError, TimeStepError) as exc:
        return str(exc)
    return None


def _trajectory_reference(case, dt):
    """(what trajectories are measured against, whether that is a native run at step dt)."""
    if not case.trace_balls:
        return "none: the case traces no ball", False
    if analytical_trajectories(case):
        return "the analytical trajectory (parabola references)", False
    refused = _refusal(case, dt, guarded=True)
    if refused:
        return f"none: the reference step {dt:.6g} s is refused ({refused})", False
    return f"a native run at dt = {dt:.6g} s (the finest step / {REFINEMENT})", True


def _resolve(case, metric, accuracy):
    """(headline metric, accuracy, where the accuracy comes from): given, else the case's
    [sweep] table, else the defaults."""
    grid = case.sweep
    metric = metric or (grid.metric if grid else None) or default_metric(case)
    if metric not in METRICS:
        raise SweepError(f"unknown metric {metric!r}; valid: {', '.join(METRICS)}")
    if accuracy is not None:
        return metric, accuracy, "given"
    if grid is not None and grid.accuracy is not None:
        return metric, grid.accuracy, "[sweep].accuracy of the case"
    return (metric, *default_accuracy(case, metric))


def run_sweep(case, codes=tuple(CODES), time_steps=None, precisions=None, out=None, metric=None, accuracy=None,
              scheduler=None, unsafe_dt=False, peer_ledger=False, progress=print, dampings=None):
    """Run the grid and measure it; returns a Sweep. Arguments left None come from the
    case's [sweep] table, else defaults. The peer codes run without their per-step energy
    sums unless peer_ledger (their cost is then the program's own; their energy error NaN)."""
    grid = case.sweep
    time_steps = time_steps or (grid.dt if grid else None)
    if not time_steps:
        raise SweepError(f"{case.path}: no time steps to sweep: give --dt LIST or a [sweep] table with dt")
    time_steps = tuple(sorted(set(time_steps), reverse=True))
    precisions = tuple(precisions or (grid.precision if grid else ("double",)))
    dampings = tuple(dampings or (grid.damping if grid else (None,)))
    metric, accuracy, accuracy_source = _resolve(case, metric, accuracy)
    settings = plan(codes, time_steps, precisions, dampings)
    out = Path(out if out is not None else Path("runs") / case.name / "sweep")

    # a dashpot variant has its own critical step
    refusals = {(dt, c): _refusal(with_damping(case, c), dt, guarded=not unsafe_dt)
                for dt in time_steps for c in dampings}
    reference_dt = float(_exact(time_steps[-1]) / REFINEMENT)
    reference_name, needs_reference = _trajectory_reference(case, reference_dt)
    sampled = sorted({dt for (dt, _), refused in refusals.items() if refused is None})
    sampled += [reference_dt] if needs_reference else []
    interval = common_trace_interval(case, sampled or time_steps)
    if case.trace_balls and interval > case.end_time:
        progress(f"  the steps have no common multiple within the end time ({interval:.4g} s): trajectories "
                 "are compared at no shared instant; choose steps in simple ratios (e.g. halving)")

    points, jobs, reasons = [], [], {}
    for setting in settings:
        if setting.code not in reasons:
            reasons[setting.code] = availability(setting.code, case)
            if reasons[setting.code] is not None:
                progress(f"  {setting.code}: not available ({reasons[setting.code]})")
        folder = str(setting.folder(out))
        if reasons[setting.code] is not None:
            points.append(Point(setting, "not available", reasons[setting.code], folder=folder))
        elif refusals[setting.dt, setting.damping] is not None:
            refused = refusals[setting.dt, setting.damping]
            progress(f"  {setting.series} dt = {setting.dt:.6g} s: refused ({refused})")
            points.append(Point(setting, "refused", refused, folder=folder))
        else:
            jobs.append((len(points), with_time_step(with_damping(case, setting.damping), setting.dt, interval)))
            points.append(Point(setting, "pending", folder=folder))
    reference_job = with_time_step(case, reference_dt, interval) if needs_reference else None

    results, reference, equilibrium = _execute(
        case, points, jobs, reference_job, out, scheduler, unsafe_dt, peer_ledger, progress)
    if reference_job is not None and reference is None:
        reference_name = "none: the reference run failed"
    for k, result in results.items():
        points[k].errors, points[k].notes = run_errors(case, result, equilibrium, reference)
    return _summarise(case, points, metric, accuracy, accuracy_source, reference_name, interval, scheduler)


def _execute(case, points, jobs, reference_job, out, scheduler, unsafe_dt, peer_ledger, progress):
    """Run the jobs ((index into points, case variant)) and the reference; mark the points
    ran or failed; return ({index: RunResult}, reference RunResult or None, exact
    equilibrium or None)."""
    from .equilibrium import has_exact_equilibrium, solve_equilibrium

    where = f"the dask scheduler at {scheduler}" if scheduler else f"{os.cpu_count() or 1} local processes"
    total = len(jobs) + (reference_job is not None)
    progress(f"  {total} runs on {where}")
    results, reference, equilibrium = {}, None, None
    with executor(scheduler) as pool:
        futures = {}
        for k, variant in jobs:
            s = points[k].setting
            futures[pool.submit(_run, variant, s.code, s.precision, points[k].folder, peer_ledger, unsafe_dt)] = k
        if reference_job is not None:
            futures[pool.submit(_run, reference_job, "scarab", "double", str(out / "reference"), True, False)] = None
        if has_exact_equilibrium(case):
            equilibrium = solve_equilibrium(case)
        for done, future in enumerate(as_completed(futures), 1):
            k = futures[future]
            label = "reference" if k is None else f"{points[k].setting.series} dt = {points[k].setting.dt:.6g} s"
            try:
                result = future.result()
            except InstabilityError as exc:  # an answer about this step, not a failure
                progress(f"  [{done}/{total}] {label}: UNSTABLE ({exc})")
                if k is not None:
                    points[k].status, points[k].reason = "unstable", str(exc)
                continue
            except ScarabError as exc:
                progress(f"  [{done}/{total}] {label}: FAILED ({exc})")
                if k is not None:
                    points[k].status, points[k].reason = "failed", str(exc)
                continue
            progress(f"  [{done}/{total}] {label}: {result.info.get('steps')} steps, "
                     f"{result.info['wall_clock_s']:.2f} s")
            if k is None:
                reference = result
            else:
                results[k] = result
                points[k].status, points[k].cost = "ran", float(result.info["wall_clock_s"])
                points[k].steps = result.info.get("steps")
    return results, reference, equilibrium


def _summarise(case, points, metric, accuracy, accuracy_source, reference_name, interval, scheduler):
    """The Sweep: orders of convergence per series, the Pareto front, the cheapest points."""
    ran = [p.status == "ran" for p in points]
    headline = [p.errors[metric] if ok else math.nan for p, ok in zip(points, ran)]
    costs = [p.cost if ok else math.nan for p, ok in zip(points, ran)]
    orders = {}
    for series in dict.fromkeys(p.setting.series for p in points):
        members = [p for p, ok in zip(points, ran) if ok and p.setting.series == series]
        orders[series] = {
            name: observed_order([p.setting.dt for p in members], [p.errors[name] for p in members],
                                 round_off_floor(case, name))
            for name in METRICS
        }
    best = {}
    for code in dict.fromkeys(p.setting.code for p in points):
        index = [k for k, p in enumerate(points) if p.setting.code == code]
        pick = cheapest([costs[k] for k in index], [headline[k] for k in index], accuracy)
        best[code] = None if pick is None else index[pick]
    provenance = {
        "case file": str(case.path),
        "case sha256": case.sha256,
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": f"{platform.node()} ({platform.machine()}, {os.cpu_count()} cores)",
        "executor": f"dask.distributed at {scheduler}" if scheduler else "local processes",
    }
    return Sweep(
        case_name=case.name, case_file=str(case.path), points=points, metric=metric, accuracy=accuracy,
        accuracy_source=accuracy_source, reference=reference_name, trace_interval=interval, orders=orders,
        front=pareto_front(costs, headline).tolist(), cheapest=best, provenance=provenance,
    )
