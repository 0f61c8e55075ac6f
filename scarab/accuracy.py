"""How far a run is from its case's reference: one number per kind of error.

`scarab compare` judges runs with these measures and `scarab sweep` tabulates them
against cost. The references are the exact static equilibrium (where the case has
one), the case's own [[references]], the run's energy ledger, and a reference
trajectory: the analytical parabola where the case states one, else a finer run.
"""

import math

import numpy as np

from .checks import check_references
from .measure import parabola

# metric -> (CSV column, unit, what it measures)
METRICS = {
    "position": ("position_error_m", "m", "final positions against the exact equilibrium, max |x - x_exact|"),
    "force": ("force_error_relative", "-",
              "contact forces against the exact equilibrium, max |fn - fn_exact| / mean fn_exact"),
    "reference": ("reference_error_per_tolerance", "-",
                  "the case's [[references]]: the largest deviation in units of its tolerance"),
    "energy": ("energy_balance_relative", "-", "energy ledger: max |balance error| / work put in"),
    "trajectory": ("trajectory_error_m", "m",
                   "traced positions against the reference trajectory, max |x - x_ref| over shared times"),
}
ROUND_OFF = 1e3 * np.finfo(float).eps  # relative size below which an error is round-off


def position_deviation(result, reference):
    """Distance (m) of each ball from its position in `reference` (same ball order)."""
    return np.linalg.norm(result.positions - reference.positions, axis=1)


def contact_forces(result):
    """{(a, b): fn (N)} of the contacts in touch."""
    return dict(zip(result.contacts.keys(), result.contacts.fn.tolist()))


def force_deviation(reference, result, per_contact):
    """Largest |fn - fn_ref| over the contacts both have, divided by the contact's own fn_ref
    (per_contact) or by the mean fn_ref; and the contacts missing from and extra in `result`."""
    ours, theirs = contact_forces(reference), contact_forces(result)
    missing, extra = sorted(set(ours) - set(theirs), key=str), sorted(set(theirs) - set(ours), key=str)
    common = [k for k in ours if k in theirs]
    mean = float(np.mean([ours[k] for k in common])) if common else 1.0
    scale = {k: (ours[k] if per_contact else mean) for k in common}
    worst = max((abs(theirs[k] - ours[k]) / scale[k] for k in common if scale[k] > 0), default=0.0)
    return worst, missing, extra


def energy_input(energy):
    """Energy (J) put into a run: the work of gravity and loads, the largest the moving
    walls' work and the Mindlin springs' stiffening reached (they may go back: walls
    withdraw, overlaps shrink), plus what is stored at the start (kinetic, rotational,
    springs, bonds)."""
    from .energy import STORED

    start = ["kinetic", "elastic_ball_ball", "elastic_ball_wall"] + sorted(STORED)
    stored = sum(float(energy[name][0]) for name in start if name in energy and np.isfinite(energy[name][0]))
    reached = sum(float(np.max(np.abs(energy[name]))) for name in ("work_walls", "shear_stiffening") if name in energy)
    return abs(float(energy["work_gravity"][-1])) + abs(float(energy["work_loads"][-1])) + reached + abs(stored)


def energy_error(result):
    """max |balance error| / energy_input (-), None where the ledger was not kept (NaN terms)."""
    if result.energy is None:
        return None
    balance = np.abs(result.energy["balance_error"])
    if not np.all(np.isfinite(balance)):
        return None
    return float(balance.max() / max(energy_input(result.energy), 1e-300))


def trace_deviation(result, reference):
    """Largest distance (m) between the traced positions of `result` and `reference` at the
    sample times t > 0 both have (equal to a millionth of the smaller step), and how many."""
    if result.trace is None or reference.trace is None or not len(result.trace):
        return math.nan, 0
    tolerance = 1e-6 * min(result.info["dt"], reference.info["dt"])
    worst, shared = 0.0, 0
    for ball in np.unique(result.trace[:, 1]):  # the few traced balls, not a time loop
        ours = result.trace[result.trace[:, 1] == ball]
        theirs = reference.trace[reference.trace[:, 1] == ball]
        if not len(theirs):
            continue
        near = np.minimum(np.searchsorted(theirs[:, 0], ours[:, 0] - tolerance), len(theirs) - 1)
        same = (np.abs(theirs[near, 0] - ours[:, 0]) <= tolerance) & (ours[:, 0] > 0.0)
        if same.any():
            gap = np.linalg.norm(ours[same, 2:5] - theirs[near[same], 2:5], axis=1)
            worst, shared = max(worst, float(gap.max())), shared + int(same.sum())
    return (worst, shared) if shared else (math.nan, 0)


def analytical_trajectories(case):
    """Balls whose trajectory the case states analytically (its `parabola` references)."""
    return [ref.ball for ref in case.references if ref.quantity == "parabola"]


def length_scale(case):
    """Size (m) of the scene's coordinates, the scale of position round-off."""
    return float(np.abs(case.positions).max() + case.radii.max())


def round_off_floor(case, metric):
    """Value of `metric` below which it is round-off, not a measure of the time step."""
    if metric in ("position", "trajectory"):
        return ROUND_OFF * length_scale(case)
    if metric == "reference":
        scales = [1.0 if ref.relative else (float(np.abs(ref.value).max()) or length_scale(case))
                  for ref in case.references]
        return ROUND_OFF * max((s / max(ref.tolerance, 1e-300) for s, ref in zip(scales, case.references)),
                               default=0.0)
    return ROUND_OFF


def run_errors(case, result, equilibrium=None, trajectory=None):
    """({metric: value or NaN}, [notes]) of one run. equilibrium: the exact static state
    (RunResult) or None; trajectory: a finer run (RunResult) to measure the traced balls
    against, or None (then the case's analytical trajectories, if any)."""
    errors = {name: math.nan for name in METRICS}
    notes = []
    if equilibrium is not None:
        errors["position"] = float(position_deviation(result, equilibrium).max())
        errors["force"], missing, extra = force_deviation(equilibrium, result, per_contact=False)
        if missing or extra:
            notes.append(f"{len(missing)} contacts missing, {len(extra)} extra against the exact equilibrium")
    if case.references:
        try:
            checks = check_references(case, result)
        except ValueError as exc:  # e.g. a contact that never closes at this step
            notes.append(f"references not measurable: {exc}")
        else:
            errors["reference"] = max((c.deviation / max(c.tolerance, 1e-300) for c in checks), default=math.nan)
    energy = energy_error(result)
    if energy is None:
        notes.append("energy ledger not kept")
    else:
        errors["energy"] = energy
    analytical = analytical_trajectories(case)
    if analytical and result.trace is not None:
        errors["trajectory"] = max(parabola(case, result, ball) for ball in analytical)
    elif trajectory is not None:
        errors["trajectory"], shared = trace_deviation(result, trajectory)
        if not shared:
            notes.append("no sample time shared with the reference trajectory")
    return errors, notes
