"""The comparison of one case across codes: a data model of plain numbers and tables.

`build_comparison` takes the case, each code's outcome (a RunResult, or why there is
none), the exact equilibrium where the case has a static end state, and the stored
baseline; it returns a `Comparison` whose checks form the verdict. Where three or more
codes measured a check, each of its lines also says how far that code departs from the
nearest of the others and which code, if any, is the odd one out (`odd_one_out`). Rendering (HTML, JSON,
CSV, JUnit) reads only this model.
"""

import dataclasses
import math
from functools import cached_property
import platform
from collections import Counter
from itertools import combinations
from dataclasses import dataclass, field
from datetime import datetime, timezone

import numpy as np
import pandas as pd

from .accuracy import contact_forces, energy_error, force_deviation, position_deviation
from .bulk import judge, measure
from .checks import check_references
from .solver import active_effects

PASS, FAIL, SKIP = "pass", "fail", "skipped"
NEAR = "near"             # a summary cell that passes within NEAR_LIMIT of its tolerance
NEAR_LIMIT = 0.5          # measured / tolerance above which a pass is near its limit (amber)
# the check groups of the summary, in its order: (group, what its checks measure)
GROUPS = (("run", "the run finished"), ("references", "published and analytical references"),
          ("equilibrium", "against the exact equilibrium"), ("native", "against the native solver"),
          ("statistics", "bulk measures against the native ensemble"), ("energy", "energy balance"),
          ("regression", "against the stored baseline"))
BUDGET_TERMS = ("work_gravity", "work_loads", "work_walls", "shear_stiffening", "elastic_ball_ball", "elastic_ball_wall", "elastic_shear",
                "elastic_bonds", "kinetic", "kinetic_rotational", "dissipated_damping", "dissipated_friction",
                "dissipated_rolling", "released_by_bonds", "removed_by_relaxation", "balance_error")


@dataclass
class CodeRun:
    """What one code gave: a result, or the reason it has none."""

    code: str
    status: str               # "ran", "failed", "interrupted", "not available"
    reason: str = ""
    result: object = None     # RunResult
    folder: str = ""


@dataclass(frozen=True)
class VerdictLine:
    """One line of the verdict."""

    code: str
    name: str
    tier: str                 # "reference" or "regression"
    measured: float
    tolerance: float
    status: str               # PASS, FAIL or SKIP
    detail: str = ""
    group: str = ""           # one of GROUPS, the summary's column
    departure: float = math.nan  # distance to the nearest other code's measured value, where 3 or more measured it
    odd_one_out: str = ""     # the code of this check that departs from the others' consensus ("": none)



@dataclass(frozen=True)
class SummaryCell:
    """The checks of one code in one group of the summary, in one number."""

    code: str
    group: str
    worst: float              # the largest measured / tolerance of its checks (nan: none measured)
    status: str               # FAIL if a check fails, else SKIP if none was measured, NEAR past NEAR_LIMIT, or PASS
    check: str                # the name of the check that sets it (the worst failed one, else the worst)
    count: int                # how many checks it sums up


@dataclass(frozen=True)
class Summary:
    """The verdict in one matrix: codes (rows) against check groups (columns)."""

    codes: tuple              # in the order of the checks
    groups: tuple             # (group, description) of the groups that have checks, in GROUPS order
    cells: dict               # (code, group) -> SummaryCell; none where a code has no check of a group

    def cell(self, code, group):
        return self.cells.get((code, group))


def ratio(check):
    """measured / tolerance of a VerdictLine (dimensionless; nan where nothing was measured;
    against a zero tolerance 0 if met exactly, else inf)."""
    if math.isnan(check.measured):
        return math.nan
    if check.tolerance == 0.0:
        return 0.0 if check.measured <= 0.0 else math.inf
    return check.measured / check.tolerance


def summarise(checks):
    """The Summary of a list of VerdictLines: for each code and group, the worst ratio of its
    checks and one status (a group not in GROUPS comes last, named by itself)."""
    known = dict(GROUPS)
    present = list(dict.fromkeys(c.group for c in checks))
    groups = tuple((g, d) for g, d in GROUPS if g in present) + tuple((g, g) for g in present if g not in known)
    codes = tuple(dict.fromkeys(c.code for c in checks))
    cells = {}
    for code in codes:
        for group, _ in groups:
            mine = [c for c in checks if c.code == code and c.group == group]
            if mine:
                cells[code, group] = _cell(code, group, mine)
    return Summary(codes, groups, cells)


def _cell(code, group, checks):
    def badness(check):  # a check that measured nothing ranks worst among the failed
        r = ratio(check)
        return math.inf if math.isnan(r) else r

    measured = [ratio(c) for c in checks if not math.isnan(ratio(c))]
    worst = max(measured, default=math.nan)
    failed = [c for c in checks if c.status == FAIL]
    if failed:
        return SummaryCell(code, group, worst, FAIL, max(failed, key=badness).name, len(checks))
    if not measured:
        return SummaryCell(code, group, worst, SKIP, checks[0].name, len(checks))
    setter = max((c for c in checks if not math.isnan(ratio(c))), key=ratio)
    return SummaryCell(code, group, worst, NEAR if worst > NEAR_LIMIT else PASS, setter.name, len(checks))


@dataclass
class Comparison:
    case_name: str
    case_description: str
    case_file: str
    case_sha256: str
    runs: list
    reference_name: str       # "exact equilibrium" or "scarab"
    checks: list
    positions: list           # rows: ball id, reference x y z, per code deviation from the reference (m)
    position_summary: list    # rows: code, max and RMS deviation from the reference (m)
    published: list           # rows: ball id, published x y z, per code x y z
    contacts: list            # rows: a, b, reference fn, per code fn and relative deviation
    shear_contacts: list      # rows: a, b, native |ft|, per code |ft| and |dft| / fn (scenes with shear springs)
    missing_contacts: list    # rows: code, contact, "missing" or "extra"
    budgets: list             # rows: code, final ledger terms
    costs: list               # rows: code, version, wall clock, steps, dt, effects
    provenance: dict
    extras: dict = field(default_factory=dict)  # arrays the figures use
    reference_note: str = ""  # which exact equilibrium the reference is, where the case has more than one
    mode: str = "ball by ball"  # or "statistics": judged by bulk measures against a native ensemble
    mode_reason: str = ""     # why the comparison is in its mode

    @cached_property
    def summary(self):
        """The summary matrix of the checks (`summarise`), computed once."""
        return summarise(self.checks)

    @property
    def passed(self):
        return all(c.status != FAIL for c in self.checks)

    def ran(self):
        return [r for r in self.runs if r.status == "ran"]

    def consensus(self):
        """The checks three or more codes measured, in order: (name, tier, code -> departure,
        the odd one out or "")."""
        rows = {}
        for key, check in zip(_line_keys(self.checks), self.checks):
            if not math.isnan(check.departure):
                row = rows.setdefault(key, (check.name, check.tier, {}, check.odd_one_out))
                row[2][check.code] = check.departure
        return list(rows.values())

    def checks_table(self):
        """The verdict as a DataFrame, one row a check: code, name, tier, measured,
        tolerance, status (PASS, FAIL, SKIP) and detail."""
        return pd.DataFrame([dataclasses.asdict(check) for check in self.checks],
                            columns=[f.name for f in dataclasses.fields(VerdictLine)])


def odd_one_out(measured, tolerances):
    """Which code departs from the consensus of the others in one check. `measured`: code ->
    the check's measured value, `tolerances`: code -> its tolerance (its own, from the case's
    [tolerances.<code>] where it has one). Two codes agree when their values differ by at most
    the larger of their two tolerances. Returns (code -> departure, the distance from its
    value to the nearest of the others'; the odd one out or None): the code that agrees with
    none of the others while the others all agree with each other (there is at most one; its
    departure then exceeds its tolerance). With fewer than three codes there is no consensus:
    ({}, None)."""
    if len(measured) < 3:
        return {}, None

    def agree(a, b):
        return abs(measured[a] - measured[b]) <= max(tolerances[a], tolerances[b])  # False where NaN (inf - inf)

    departures = {code: min(abs(value - v) for other, v in measured.items() if other != code)
                  for code, value in measured.items()}
    odd = [code for code in measured
           if not any(agree(code, other) for other in measured if other != code)
           and all(agree(a, b) for a, b in combinations([other for other in measured if other != code], 2))]
    return departures, odd[0] if len(odd) == 1 else None


def _line_keys(checks):
    """The key that matches the lines of one check across codes: name, tier and the line's
    order among its code's lines of that name and tier."""
    seen, keys = Counter(), []
    for check in checks:
        keys.append((check.name, check.tier, seen[check.code, check.name, check.tier]))
        seen[check.code, check.name, check.tier] += 1
    return keys


def with_consensus(checks):
    """`checks` (VerdictLine list) with the departure and odd one out of every check that three
    or more codes measured (a value, not skipped; the exact equilibrium's own lines aside, and
    the regression lines, each code against its own baseline), the lines of one check matched
    by `_line_keys`."""
    groups = {}
    for i, (key, check) in enumerate(zip(_line_keys(checks), checks)):
        if check.code != "exact" and check.group != "regression" and not math.isnan(check.measured):
            groups.setdefault(key, []).append(i)
    out = list(checks)
    for lines in groups.values():
        departures, odd = odd_one_out({checks[i].code: checks[i].measured for i in lines},
                                      {checks[i].code: checks[i].tolerance for i in lines})
        for i in lines if departures else ():
            out[i] = dataclasses.replace(checks[i], departure=departures[checks[i].code], odd_one_out=odd or "")
    return out


def _shear_forces(result):
    """Contact key -> shear force vector on ball a (N); empty without shear springs."""
    c = result.contacts
    return {} if c.shear is None else dict(zip(c.keys(), c.shear))


def _shear_rows(native, others):
    """Rows a, b, native |ft|, then per code |ft| and |ft - ft_native| / fn_native."""
    ours, fn = _shear_forces(native), contact_forces(native)
    theirs = {code: _shear_forces(result) for code, result in others.items()}
    rows = []
    for key, ft in sorted(ours.items(), key=lambda kv: (kv[0][0], str(kv[0][1]))):
        row = [key[0], key[1], float(np.linalg.norm(ft))]
        for forces in theirs.values():
            g = forces.get(key)
            row += [math.nan, math.nan] if g is None else [
                float(np.linalg.norm(g)), float(np.linalg.norm(g - ft)) / fn[key] if fn[key] > 0 else math.nan]
        rows.append(row)
    return rows


def _check(code, name, tier, measured, tolerance, detail="", group=""):
    if measured is None or (isinstance(measured, float) and math.isnan(measured)):
        return VerdictLine(code, name, tier, math.nan, tolerance, SKIP, detail, group)
    status = PASS if measured <= tolerance else FAIL
    return VerdictLine(code, name, tier, float(measured), tolerance, status, detail, group)


def _force_check(code, name, reference, result, tolerance, per_contact, group):
    """Contacts matched by pair; fails on any missing or extra contact."""
    worst, missing, extra = force_deviation(reference, result, per_contact)
    if missing or extra:
        detail = f"{len(missing)} missing, {len(extra)} extra contacts"
        return VerdictLine(code, name, "reference", worst, tolerance, FAIL, detail, group)
    return _check(code, name, "reference", worst, tolerance, group=group)


def _wall_check(code, native, peer, tolerance):
    """Each wall's force history (walls.csv) against the native one, where the case compares
    traces (the codes follow one path): the largest |dF| over the rows, relative to the
    largest native wall force; rows a peer cannot tell apart (NaN) are left out, a peer
    whose rows are all such is skipped."""
    name = "wall forces vs scarab (max |dF| / largest wall force)"
    if not (np.array_equal(native["t"], peer["t"]) and list(native["wall"]) == list(peer["wall"])):
        return VerdictLine(code, name, "reference", math.inf, tolerance, FAIL, "walls.csv rows differ", "native")
    ours, theirs = (np.stack([table[c] for c in ("fx", "fy", "fz")], axis=1) for table in (native, peer))
    known = ~np.isnan(theirs).any(axis=1)
    if not known.any():
        return _check(code, name, "reference", None, tolerance, "its walls share one force (LIGGGHTS' mesh walls)",
                      "native")
    scale = max(float(np.abs(ours).max()), 1e-300)
    return _check(code, name, "reference", float(np.abs(theirs[known] - ours[known]).max()) / scale, tolerance,
                  "" if known.all() else f"{int((~known).sum())} rows it cannot tell apart left out", "native")


def _references(code, refs):
    """The verdict lines of the case's [[references]] (scarab.checks.ReferenceCheck list)."""
    return [VerdictLine(code, f"{ref.name} ({ref.source or 'reference'})", "reference", ref.deviation, ref.tolerance,
                        PASS if ref.passed else FAIL,
                        f"measured {np.round(ref.measured, 12).tolist()}, reference {ref.expected}", "references")
            for ref in refs]


def _code_checks(case, run, reference, native, baseline):
    """The verdict lines of one code that ran."""
    tol, code, result = case.tolerances.of(run.code), run.code, run.result
    out = _references(code, check_references(case, result))
    if reference is not None and reference is not result:
        dev = float(position_deviation(result, reference).max())
        out.append(_check(code, "positions vs exact equilibrium (max, m)", "reference", dev, tol.position,
                          group="equilibrium"))
        # a dynamic run stops with residual forces ~ tolerance x mean force on every ball, so
        # against the static state force errors are measured on the scale of the mean force
        out.append(_force_check(code, "contact forces vs exact equilibrium (max |dfn| / mean fn)",
                                reference, result, tol.equilibrium_force_relative, per_contact=False,
                                group="equilibrium"))
    if native is not None and result is not native:
        out.append(_force_check(code, "contact forces vs scarab (max relative, per contact)",
                                native, result, tol.force_relative, per_contact=True, group="native"))
        if native.contacts.shear is not None:
            rows = _shear_rows(native, {code: result})
            worst = max((row[4] for row in rows if np.isfinite(row[4])), default=0.0)
            out.append(_check(code, "shear forces vs scarab (max |dft| / fn, per contact)", "reference",
                              worst if result.contacts.shear is not None else None, tol.force_relative,
                              group="native"))
    if result.energy is not None:
        measured = energy_error(result)
        limit = tol.energy_balance_relative if code == "scarab" else tol.peer_energy_balance_relative
        out.append(_check(code, "energy balance error / work put in (max)", "reference", measured,
                          limit, "" if measured is not None else "ledger not kept", "energy"))
    if tol.trace is not None and native is not None and result is not native and result.trace is not None:
        n = min(len(result.trace), len(native.trace))
        same_times = n > 0 and np.array_equal(result.trace[:n, :2], native.trace[:n, :2])
        dev = float(np.abs(result.trace[:n, 2:5] - native.trace[:n, 2:5]).max()) if same_times else math.inf
        out.append(_check(code, "traced positions vs scarab (max, m)", "reference", dev, tol.trace,
                          "" if same_times else "trace times differ", "native"))
        if native.walls is not None and result.walls is not None:
            out.append(_wall_check(code, native.walls, result.walls, tol.force_relative))
    if case.statistics is not None:  # chaotic runs: no ball-by-ball regression either (verification keeps none)
        return out
    stored = (baseline or {}).get(code)
    if stored is None:
        detail = "no baseline stored for this code (scarab compare --update-baseline)"
        out.append(_check(code, "positions vs baseline (max, m)", "regression", None, tol.regression_position, detail,
                          "regression"))
        out.append(_check(code, "contact forces vs baseline (max relative)", "regression", None,
                          tol.regression_force_relative, detail, "regression"))
    else:
        moved = np.abs(result.positions - np.array(stored["positions"])).max(axis=1)
        worst_ball = int(result.ids[int(np.argmax(moved))])
        out.append(_check(code, "positions vs baseline (max, m)", "regression", float(moved.max()),
                          tol.regression_position, f"largest move: ball {worst_ball}" if moved.max() > 0 else "",
                          "regression"))
        then, now = stored["contact_forces"], {f"{a}-{b}": f for (a, b), f in contact_forces(result).items()}
        changed = sorted(set(then) ^ set(now))
        rel = {k: abs(now[k] - then[k]) / max(abs(then[k]), 1e-300) for k in now if k in then}
        worst = max(rel, key=rel.get, default=None)
        detail = f"largest change: contact {worst}" if worst and rel[worst] > 0 else ""
        if changed:
            detail = f"contacts appeared or vanished: {', '.join(changed[:8])}"
        check = _check(code, "contact forces vs baseline (max relative)", "regression",
                       rel.get(worst, 0.0), tol.regression_force_relative, detail, "regression")
        if changed:
            check = dataclasses.replace(check, status=FAIL)
        out.append(check)
    return out


def baseline_of(runs):
    """The regression baseline of every one of `runs` (CodeRun list) that ran: positions and
    contact forces."""
    return {
        run.code: {
            "version": run.result.info.get("version", ""),
            "positions": run.result.positions.tolist(),
            "contact_forces": {f"{a}-{b}": f for (a, b), f in contact_forces(run.result).items()},
        }
        for run in runs if run.status == "ran"
    }


def _statistics_checks(case, ran, ensemble):
    """The verdict lines of every code that ran against the native `ensemble` (a list of
    BulkMeasures, scarab.ensemble), and code -> (its BulkMeasures, its Judgements)."""
    lines, judged = [], {}
    for run in ran:
        measures = measure(case, run.result, case.statistics)
        judged[run.code] = measures, judge(run.code, measures, ensemble, case.statistics)
        lines += [VerdictLine(run.code, f"{j.name} vs ensemble ({'z-score' if j.kind == 'scalar' else 'KS test'})",
                              "reference", j.statistic, j.limit, PASS if j.passed else FAIL, j.describe(), "statistics")
                  for j in judged[run.code][1]]
    return lines, judged


def mode_of(case):
    """(the comparison's mode, why): "statistics" where the case has a [statistics] table."""
    stats = case.statistics
    if stats is None:
        return "ball by ball", ("the case has no [statistics] table: every code's final positions and contact forces "
                                "are matched ball by ball and contact by contact")
    return "statistics", (f"the case has a [statistics] table: its runs are chaotic (a packing's stick-slip "
                          f"decisions amplify round-off), so every code is judged by bulk measures against an "
                          f"ensemble of {stats.ensemble} native runs ({stats.perturbation} perturbed): scalars by "
                          f"|x - mean| <= {stats.z:g} std, distributions by a two-sample Kolmogorov-Smirnov test at "
                          f"significance {stats.significance:g}; not ball by ball")


def build_comparison(case, runs, equilibrium=None, baseline=None, reference_failure=None, reference_note=None,
                     ensemble=None):
    """The comparison of `runs` (CodeRun list) of `case`; equilibrium: a RunResult or None;
    reference_failure: why the exact equilibrium the case calls for could not be found (a
    failed check; the native run is then the reference); reference_note: which of the
    case's exact equilibria `equilibrium` is, where it has more than one; ensemble: the
    native ensemble's BulkMeasures of a case with a [statistics] table, which then judges
    every code instead of the ball-by-ball checks."""
    ran = [r for r in runs if r.status == "ran"]
    mode, mode_reason = mode_of(case)
    native = next((r.result for r in ran if r.code == "scarab"), None) if ensemble is None else None
    reference = equilibrium if equilibrium is not None else native
    reference_name = ("native ensemble" if ensemble is not None else
                      "exact equilibrium" if equilibrium is not None else "scarab")
    checks = []
    if reference_failure is not None:
        checks.append(VerdictLine("exact", "the exact equilibrium was found", "reference", math.nan, 0.0, FAIL,
                                  reference_failure, "run"))
    for run in runs:
        if run.status in ("failed", "interrupted"):
            checks.append(VerdictLine(run.code, "the run finished", "reference", math.nan, 0.0, FAIL, run.reason, "run"))
        elif run.status == "ran":
            checks.extend(_code_checks(case, run, equilibrium, native, baseline))
    if equilibrium is not None:
        checks.extend(_references("exact", check_references(case, equilibrium)))
    judged = {}
    if ensemble is not None:
        lines, judged = _statistics_checks(case, ran, ensemble)
        checks.extend(lines)
    checks = with_consensus(checks)

    positions, position_summary = [], []
    if reference is not None:
        deviations = {r.code: position_deviation(r.result, reference) for r in ran if r.result is not reference}
        for k, ball in enumerate(case.ids.tolist()):
            positions.append([ball, *reference.positions[k].tolist(), *[float(d[k]) for d in deviations.values()]])
        position_summary = [[code, float(d.max()), float(np.sqrt(np.mean(d * d)))] for code, d in deviations.items()]
    published = []
    for ref in case.references:
        if ref.quantity == "position":
            k = int(np.searchsorted(case.ids, ref.ball))
            row = [ref.ball, *ref.value]
            for source in ([equilibrium] if equilibrium is not None else []) + [r.result for r in ran]:
                row += source.positions[k].tolist()
            published.append(row)
    contacts, missing = [], []
    if reference is not None:
        ours = contact_forces(reference)
        theirs = {r.code: contact_forces(r.result) for r in ran if r.result is not reference}
        for key, f in sorted(ours.items(), key=lambda kv: (kv[0][0], str(kv[0][1]))):
            row = [key[0], key[1], f]
            for forces in theirs.values():
                g = forces.get(key, math.nan)
                row += [g, abs(g - f) / f if f > 0 else math.nan]
            contacts.append(row)
        for code, forces in theirs.items():
            missing += [[code, f"{a}-{b}", "missing"] for a, b in sorted(set(ours) - set(forces), key=str)]
            missing += [[code, f"{a}-{b}", "extra"] for a, b in sorted(set(forces) - set(ours), key=str)]
    shear_contacts = []
    if native is not None and native.contacts.shear is not None:
        shear_contacts = _shear_rows(native, {r.code: r.result for r in ran if r.result is not native})
    budgets = []
    for run in ran:
        e = run.result.energy
        if e is not None:
            budgets.append([run.code] + [float(e[name][-1]) if name in e else math.nan for name in BUDGET_TERMS])
    costs = []
    effects = ", ".join(active_effects(case))  # what the case asks every code to model
    for run in runs:
        info = run.result.info if run.result is not None else {}
        costs.append([run.code, info.get("version", ""), info.get("wall_clock_s", math.nan), info.get("steps", ""),
                      info.get("dt", ""), effects, run.status, run.reason])
    provenance = {
        "case file": str(case.path),
        "case sha256": case.sha256,
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": f"{platform.node()} ({platform.machine()}, {platform.system()} {platform.release()})",
        "python": platform.python_version(),
    }
    for run in ran:
        provenance[f"{run.code} version"] = run.result.info.get("version", "")
        if run.result.info.get("command"):
            provenance[f"{run.code} command"] = run.result.info["command"]
    return Comparison(
        case_name=case.name, case_description=case.description, case_file=str(case.path),
        case_sha256=case.sha256, runs=runs, reference_name=reference_name, checks=checks,
        positions=positions, position_summary=position_summary, published=published, contacts=contacts, missing_contacts=missing,
        shear_contacts=shear_contacts,
        budgets=budgets, costs=costs, provenance=provenance,
        extras={"case": case, "reference": reference, "equilibrium": equilibrium,
                **({"ensemble": ensemble, "judgements": judged} if ensemble is not None else {})},
        reference_note=reference_note or "", mode=mode, mode_reason=mode_reason,
    )
