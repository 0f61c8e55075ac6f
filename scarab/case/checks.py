"""What a run of a case can count and hold, checked before anything runs: its steps,
its relaxation resets, its memory and disk, its balls' numbers and its contacts' rates.

Each check takes `error(key, problem)`, which makes the CaseError of a dotted key (a
table's `error_at`, or one naming the case's file), so that the same check serves a case
being read and a case derived from one (`scarab.case.variants`).
"""

import numpy as np

from ..columns import TRACE_COLUMNS, WIDEST
from ..limits import MAX_STEPS, ball_part, disk_problem, memory_problem, rows_part
from .rates import MAX_RATE, single_contact_rates


def check_steps(end_time, dt, ramps, error):
    """The run's steps end_time / dt, and the steps to the end of each ramp (key -> ramp
    time, s), at most MAX_STEPS: n dt must hold n exactly."""
    for key, span in {"control.end_time": end_time, **ramps}.items():
        steps = span / dt
        if steps > MAX_STEPS:
            raise error(key, f"{span!r} s is {steps:.3g} steps of dt = {dt!r} s, more than the 2**53 a run can count")


def ramp_times(gravity, loads):
    """Dotted key -> ramp time (s) of gravity and of each load."""
    return {"gravity.ramp_time": gravity.ramp_time, **{f"loads[{i}].ramp_time": load.ramp_time
                                                       for i, load in enumerate(loads)}}


def check_resets(relaxation, dt, end_time, error):
    """Each reset at least one step (dt, s) after the previous one and within the end time;
    error(key, problem) makes the exception."""
    previous = relaxation.average_from
    for i, t in enumerate(relaxation.reset_at):
        if t <= previous + dt:
            raise error(
                f"reset_at[{i}]",
                f"{t!r} s must come at least one step after {previous!r} s "
                f"(average_from or the previous reset; dt = {dt!r} s)",
            )
        if t > end_time:
            raise error(f"reset_at[{i}]", f"{t!r} s is after control.end_time = {end_time!r} s")
        previous = t


def check_resources(case, error):
    """Refuse a case whose balls and recorded rows (ledger, traces) will not fit in memory,
    or whose rows beyond the in-memory buffers will not fit on the temporary disk
    (scarab.limits)."""
    steps = case.n_steps
    ledger = (steps // case.energy_every + 2, len(WIDEST))  # (rows, values a row) at the most
    trace = ((steps // case.trace_every + 2) * len(case.trace_balls), len(TRACE_COLUMNS))
    parts = {"balls": ball_part(case.n_balls), "output.energy_every": rows_part("ledger", *ledger),
             "output.trace_every": rows_part("trace", *trace)}
    fewer = "; record fewer rows (output.energy_every, output.trace_every) or run fewer steps"
    problem = memory_problem(list(parts.values()))
    if problem is not None:
        key = max(parts, key=lambda name: parts[name][1])
        raise error(key, f"the run ({steps} steps) {problem}" + (fewer if key != "balls" else ""))
    problem = disk_problem([ledger, trace])
    if problem is not None:
        key = "output.energy_every" if ledger[0] * ledger[1] >= trace[0] * trace[1] else "output.trace_every"
        raise error(key, f"the run ({steps} steps) {problem}{fewer}")


def check_ball_memory(count, table, key):
    """Refuse `count` balls (about to be made) that will not fit in memory (scarab.limits)."""
    problem = memory_problem([ball_part(count)])
    if problem is not None:
        raise table.error(key, f"{count} balls {problem}")


def check_rates(case, error):
    """Each single contact's w^2 = k (1/m_i + 1/m_j) and damping rate at most MAX_RATE, the
    products of stiffness or dashpot and inverse mass the time-step estimate can hold."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        rates = single_contact_rates(case)
    for kind, (squared, gamma) in rates.items():
        key = "contact.ball_ball" if case.ball_wall is case.ball_ball else f"contact.{kind}"
        for what, value, unit in (("w^2 = k (1/m_i + 1/m_j)", squared, "1/s^2"),
                                  ("the damping rate c (1/m_i + 1/m_j) / 2", gamma, "1/s")):
            if not value <= MAX_RATE:
                raise error(key, f"{what} of a {kind.replace('_', '-')} contact with the lightest ball is "
                                 f"{value:.3g} {unit} (k, c: normal plus tangential and bond coefficients), "
                                 f"above the {MAX_RATE:g} the time-step estimate can hold")
