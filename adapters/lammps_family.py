"""What LIGGGHTS and LAMMPS share: LIGGGHTS is a LAMMPS derivative, so both read the same
`read_data` file, write the same dump and thermo formats, take ramps, loads and relaxation
windows the same way and keep the same deck-side ledger (thermo columns ke, Ebw, Wg, Wl, Dw,
ratio, nbb, ncon, nacc2, erot; see scarab.adapters.liggghts' docstring for each term).
The values both decks are rendered from are scarab.adapters.lammps_family_decks'; each adapter
adds its own, and reads its own contact dumps into pair rows.

Pair rows: one row per ball-ball contact, columns (id_i, id_j, normal force N, overlap m), the
normal force signed (positive pushes apart), nan where a dump did not hold it. The ledger's
ball-ball terms are summed from them: elastic 1/2 kn delta^2, dashpot dissipation per step
1/2 (Fd(n-1) + Fd(n)) (delta(n) - delta(n-1)) with Fd = Fn - kn delta (PairSpring; for Hertz
contacts 2/5 f_el delta and Fn - f_el, f_el = 4/3 E* sqrt(R*) delta^1.5).
"""

import math
from collections import defaultdict
from dataclasses import dataclass
import re
from pathlib import Path

import numpy as np

from scarab import hertz
from scarab.columns import ledger_columns
from scarab.energy import ledger_table
from scarab.errors import NotSupportedError, RunError
from scarab.results import WALL_COLUMNS, Contacts, RunResult, add_wall_rows, wall_table

from .base import PeerAdapter, execute

PAIR_COLUMNS = 4  # id_i, id_j, normal force, overlap
NO_PAIRS = np.zeros((0, PAIR_COLUMNS))
TRACED = [0, 2, 3, 4, 5, 6, 7, 8, 9, 10]  # id, x, v and f: the columns of positions.dump a trace row holds


DUMP_HEADER = re.compile(
    r"ITEM: TIMESTEP\n(\d+)\nITEM: NUMBER OF \w+\n(\d+)\nITEM: BOX BOUNDS[^\n]*\n[^\n]*\n[^\n]*\n[^\n]*\n"
    r"ITEM: (?:ENTRIES|ATOMS) ([^\n]*)\n"
)


def read_dump_blocks(path):
    """[(timestep, 2-D float array)] of a LAMMPS custom/local dump (one regex split and one
    numpy conversion for the whole file)."""
    parts = DUMP_HEADER.split(Path(path).read_text())
    if parts[0].strip() or len(parts) < 5:
        raise ValueError(f"{Path(path).name} is not a LAMMPS dump")
    steps, counts = [int(v) for v in parts[1::4]], [int(v) for v in parts[2::4]]
    ncol = len(parts[3].split())
    text = " ".join(parts[4::4])
    # (np.fromstring reads a string of blanks alone as [-1.0]: empty dumps must stay empty)
    values = np.fromstring(text, dtype=float, sep=" ") if text.strip() else np.zeros(0)
    if values.size != sum(counts) * ncol:
        raise ValueError(f"{Path(path).name} has {values.size} numbers, expected {sum(counts) * ncol} (truncated?)")
    values = values.reshape(-1, ncol)
    out, i = [], 0
    for step, n in zip(steps, counts):
        out.append((step, values[i:i + n]))
        i += n
    return out


def single_block(path):
    blocks = read_dump_blocks(path)
    if len(blocks) != 1:
        raise ValueError(f"{path.name} holds {len(blocks)} blocks, expected 1")
    return blocks[0][1]


def parse_thermo(text, name):
    """(column names, rows) of every thermo table in the text of the log `name`."""
    rows, cols = [], None
    lines = text.split("\n")
    i = 0
    while i < len(lines):
        if lines[i].lstrip().startswith("Step ") and "Time" in lines[i]:
            cols = [re.sub(r"^[cvf]_", "", name) for name in lines[i].split()]
            i += 1
            while i < len(lines) and not lines[i].lstrip().startswith("Loop time"):
                parts = lines[i].split()
                if len(parts) == len(cols):
                    try:
                        rows.append([float(v) for v in parts])
                    except ValueError:
                        pass
                i += 1
        i += 1
    if cols is None or not rows:
        raise ValueError(f"{name} has no thermo output")
    return cols, rows


class PairSpring:
    """The elastic normal force (N) and energy (J) of pair rows under the case's ball-ball
    law: kn delta and 1/2 kn delta^2, or Hertz's f_el = 4/3 E* sqrt(R*) delta^1.5 (R* from
    the pair's radii, by id) and 2/5 f_el delta (scarab.hertz)."""

    def __init__(self, case):
        self.law = case.ball_ball
        if self.law.hertz:
            self.radius = np.zeros(int(case.ids.max()) + 1)
            self.radius[case.ids] = case.radii

    def force(self, rows):
        if not self.law.hertz:
            return self.law.normal_stiffness * rows[:, 3]
        ra, rb = self.radius[rows[:, 0].astype(np.int64)], self.radius[rows[:, 1].astype(np.int64)]
        factor, _ = hertz.factors(self.law, ra * rb / (ra + rb), np.zeros(len(rows)))
        return hertz.spring_and_dashpot(factor, 0.0, rows[:, 3])[0]

    def energy(self, rows):
        """The springs' energy of pair rows (0 for none)."""
        if not len(rows):
            return 0.0
        if not self.law.hertz:
            return 0.5 * self.law.normal_stiffness * float(rows[:, 3] @ rows[:, 3])
        return hertz.ELASTIC_SHARE * float(self.force(rows) @ np.maximum(rows[:, 3], 0.0))


def contact_rows(blocks, spring, nmax):
    """(index of the block, contact key, overlap m, dashpot force Fd = Fn - f_el N) of
    every row of the pair-row `blocks`, one array each (f_el: `spring`, a PairSpring)."""
    rows = np.concatenate(blocks) if blocks else NO_PAIRS
    block = np.repeat(np.arange(len(blocks)), np.array([len(arr) for arr in blocks], dtype=np.int64))
    a, b = rows[:, 0].astype(np.int64), rows[:, 1].astype(np.int64)
    key = np.minimum(a, b) * (nmax + 1) + np.maximum(a, b)
    return block, key, rows[:, 3], rows[:, 2] - spring.force(rows)


def dashpot_work(blocks, post, spring, nmax):
    """Cumulative ball-ball dashpot dissipation (J) at each of the per-step `blocks`
    [(step, rows)]: per step the sum over contacts of 1/2 (Fd(n-1) + Fd(n)) (delta(n) -
    delta(n-1)), a contact absent on one side counting 0 there; after a reset step the
    previous state is the post-reset one (post: {reset step: rows})."""
    earlier = [post.get(step, arr) for step, arr in blocks[:-1]]
    later = [arr for _, arr in blocks[1:]]
    b0, k0, d0, f0 = contact_rows(earlier, spring, nmax)
    b1, k1, d1, f1 = contact_rows(later, spring, nmax)
    span = (nmax + 1) ** 2  # keys are below it: one code per (step, contact)
    _, i0, i1 = np.intersect1d(b0 * span + k0, b1 * span + k1, assume_unique=True, return_indices=True)
    gone, new = np.ones(len(k0), bool), np.ones(len(k1), bool)
    gone[i0] = new[i1] = False
    step_work = np.bincount(b1[i1], 0.5 * (f0[i0] + f1[i1]) * (d1[i1] - d0[i0]), len(later))
    step_work -= np.bincount(b0[gone], 0.5 * f0[gone] * d0[gone], len(later))
    step_work += np.bincount(b1[new], 0.5 * f1[new] * d1[new], len(later))
    return np.concatenate([[0.0], np.cumsum(step_work)])


def pair_energies(folder, spring, nmax, post, ledger, to_pairs):
    """{step: ball-ball elastic energy} and {step: cumulative dashpot dissipation} (J) from
    loc.dump, its blocks made pair rows by `to_pairs` (see the module docstring); post:
    {reset step: post-reset pair rows}. Without the ledger the dump is written every
    energy_every steps only: the dissipation cannot be summed and is NaN."""
    path = Path(folder) / "loc.dump"
    blocks = {}
    for step, arr in read_dump_blocks(path) if path.exists() else []:
        if step not in blocks:  # a step a chunk's start dumped again
            blocks[step] = to_pairs(arr)
    elastic = {step: spring.energy(arr) for step, arr in blocks.items()}
    if not ledger:
        return elastic, dict.fromkeys(blocks, math.nan)
    work = dashpot_work(list(blocks.items()), post, spring, nmax)
    return elastic, dict(zip(blocks, work))


def final_state(folder, case, label):
    """positions.dump, the state at the last step: one row a ball (id, mass, x y z, vx vy vz,
    fx fy fz, wx wy wz), sorted by id. ValueError unless it holds every ball of `case` once,
    each with the case's mass."""
    rows = single_block(Path(folder) / "positions.dump")
    ids = rows[:, 0].astype(np.int64)
    if ids.tolist() != sorted(case.ids.tolist()):
        raise ValueError("positions.dump does not hold every ball once")
    if not np.array_equal(rows[:, 1], case.masses[case.index_of(ids)]):
        raise ValueError(f"{label}'s masses differ from the case's (positions.dump)")
    return rows


def in_case_order(case, rows, first, last):
    """Columns first..last-1 of per-ball `rows` (id in column 0), one row a ball of `case`
    in the case's order."""
    out = np.empty((case.n_balls, last - first))
    out[case.index_of(rows[:, 0].astype(np.int64))] = rows[:, first:last]
    return out


def ball_wall_contacts(deck, rows, state_of, case, t):
    """The ball-wall contacts of walls.dump `rows` (the state at time t, s) that overlap or
    carry force: (ball, wall name, normal force N clamped at 0, overlap m, unit normal from the
    ball into the wall, shear force on the ball N). `state_of`: each ball's row of
    positions.dump by id."""
    radius_of = dict(zip(case.ids.tolist(), case.radii.tolist()))
    out = []
    for row in rows:
        i = int(row[0])
        for wall, fn, overlap, shear in wall_contacts(deck, row, state_of[i], radius_of[i], case, t):
            if fn > 0.0 or overlap > 0.0:
                out.append((i, wall["name"], max(fn, 0.0), overlap, -np.array(wall["normal"]), shear))
    return out


def wall_contacts(deck, row, ball, radius, case, t):
    """(wall, normal force N, overlap m, shear force N) of one ball against every wall (where it
    is at time t, s), from its row of
    walls.dump and its row `ball` of positions.dump (id, mass, x, v, f). A primitive wall's fix
    stores its own force on the ball; all mesh walls share one fix (LIGGGHTS allows one mesh
    wall/gran), so their summed force F is split over the mesh walls the ball overlaps by
    solving sum_w fn_w n_w = F (least squares; exact for up to three walls of independent
    normals), or, where their normals are dependent (a ball between the floor and a lid),
    by the contact law (dependent_split)."""
    x = ball[2:5]
    out, touching = [], []
    for w in deck["walls"]:
        normal = np.array(w["normal"])
        overlap = radius - float((x - case.walls[w["k"] - 1].point_at(t)) @ normal)
        force = row[w["force_column"]: w["force_column"] + 3]
        if w["mesh"]:
            if overlap > 0.0:
                touching.append((w, normal, overlap, force))
        else:
            fn = float(force @ normal)
            out.append((w, fn, overlap, force - fn * normal))
    if touching:
        normals = np.array([t[1] for t in touching]).T
        if np.linalg.matrix_rank(normals, tol=RANK_TOLERANCE) < len(touching):
            fn = dependent_split(normals, np.array([t[2] for t in touching]), touching[0][3], ball, case)
        else:
            fn, *_ = np.linalg.lstsq(normals, touching[0][3], rcond=None)
        # the shear force of one mesh wall is the rest of the shared force; of several, unknown
        rest = touching[0][3] - normals @ fn if len(touching) == 1 else np.full(3, math.nan)
        out += [(t[0], float(f), t[2], rest) for t, f in zip(touching, fn)]
    return out


SPLIT_TOLERANCE = 1e-9  # of the forces summed: how closely the law's split must give the shared force
RANK_TOLERANCE = 1e-6   # singular value of the touching walls' unit normals below which the law splits their force


def dependent_split(normals, overlaps, summed, ball, case):
    """Normal forces (N) of mesh walls whose unit normals ((3, k), into the ball) are dependent,
    which their summed force `summed` (N) cannot tell apart: each from the contact law at the
    ball's dumped state, k_n overlap + c_n approach speed (Hertz's where the law is; clamped at 0 unless the case's
    dashpots may pull), the approach speed from the velocity the dashpot saw, the half step
    v - f dt / (2 m). Held to reproduce the summed force along the normals within
    SPLIT_TOLERANCE of the forces, or the output is refused as unreadable."""
    law = case.ball_wall
    velocity = ball[5:8] - ball[8:11] * case.dt / (2.0 * ball[1])
    stiffness, damping = law.normal_stiffness * np.maximum(overlaps, 0.0), law.normal_damping
    if law.hertz:  # R* and m* of a wall contact: the ball's
        radius = case.radii[case.index_of([int(ball[0])])[0]]
        stiffness, damping = hertz.spring_and_dashpot(*hertz.factors(law, radius, ball[1]), overlaps)
    fn = stiffness - damping * (velocity @ normals)
    if not case.damping_may_pull:
        fn = np.maximum(fn, 0.0)
    directions, singular, _ = np.linalg.svd(normals, full_matrices=False)
    missing = directions[:, singular > RANK_TOLERANCE].T @ (summed - normals @ fn)  # along the normals' span
    if np.linalg.norm(missing) > SPLIT_TOLERANCE * (np.linalg.norm(summed) + np.abs(fn).sum()):
        raise ValueError(f"the shared force of the mesh walls a ball touches with dependent normals at "
                         f"{ball[2:5].tolist()} is not what their contact law gives ({np.linalg.norm(missing):.3g} N off)")
    return fn


def contacts_table(contacts, shear):
    """The Contacts of (a, b, fn, overlap, normal, shear on a) tuples; shear forces only
    where the scene has shear springs."""
    a, b, fn, overlap, normal, on_a = zip(*contacts) if contacts else ((),) * 6
    return Contacts(np.array(a, dtype=np.int64), np.array(b, dtype=object), np.array(fn), np.array(overlap),
                    (np.array(normal) + 0.0).reshape(-1, 3), shear=np.array(on_a).reshape(-1, 3) if shear else None)


@dataclass(frozen=True)
class Reset:
    """A relaxation reset the run made: the balls' rows just after it (id, x y z, vx vy vz,
    fx fy fz; post_reset_pos_J.dump), the ball-ball contact rows just after it
    (post_reset_J.dump) and the work (J) gravity and the loads, held at their value at the
    reset's time t_r, did over the jump from x_before to the mean positions."""

    state: np.ndarray
    pairs: np.ndarray
    work_gravity: float
    work_loads: float


def resets_made(folder, deck, case, to_pairs):
    """{step: Reset} of the relaxation resets the run made (a run stopped in equilibrium
    makes none after its stop); `deck`: the deck's derived values (resets, bb_dump), `to_pairs`
    makes a contact dump's rows pair rows."""
    made = {}
    for j, reset in enumerate(deck["resets"], 1):
        if (Path(folder) / f"post_reset_pos_{j}.dump").exists():
            made[reset["step"]] = read_reset(folder, j, reset["step"] * case.dt, case,
                                             to_pairs if deck["bb_dump"] else None)
    return made


def read_reset(folder, j, t, case, to_pairs):
    """Reset number j, at time t (s), from its dumps; `to_pairs`: how the ball-ball contact
    dump's rows become pair rows (None: there are no ball-ball contacts to read)."""
    folder = Path(folder)
    before = single_block(folder / f"pre_reset_pos_{j}.dump")
    after = single_block(folder / f"post_reset_pos_{j}.dump")
    jump = np.zeros((3, case.n_balls))
    jump[:, case.index_of(before[:, 0].astype(np.int64))] = (after[:, 1:4] - before[:, 1:4]).T
    work_gravity = case.gravity.factor(t) * float(case.gravity.vector @ (jump @ case.masses))
    work_loads = sum(c.factor(t) * float(np.vdot(c.vector.T, jump[:, case.index_of(c.balls)]))
                     for c in case.load_classes)
    rows = to_pairs(single_block(folder / f"post_reset_{j}.dump")) if to_pairs else NO_PAIRS
    return Reset(after, rows, work_gravity, work_loads)


@dataclass(frozen=True)
class Thermo:
    """The deck's thermo output (its log): `column` (name -> index), each step's first
    row (`rows`), at each reset made the row of the run 0 after it (`after_reset`: the
    state after the reset) and the last step."""

    column: dict
    rows: dict
    after_reset: dict
    last_step: int


def read_thermo(text, name, resets):
    """The Thermo of the run that wrote the log `name` (its text), whose resets made were at
    the steps `resets`. ValueError unless the running sums' sample count holds steps 0..n at
    every row n (the running mean of the step number, nacc2, is n/2)."""
    names, rows = parse_thermo(text, name)
    column = {heading: k for k, heading in enumerate(names)}
    for row in rows:
        if abs(row[column["nacc2"]] - 0.5 * row[0]) > 1e-9 * max(1.0, row[0]):
            raise ValueError(f"accumulator sample count is not step+1 at step {int(row[0])}")
    first, after = {}, {}
    for row in rows:
        step = int(row[0])
        if step not in first:
            first[step] = row
        elif step in resets and step not in after:
            after[step] = row
    return Thermo(column, first, after, int(rows[-1][0]))


def trace_table(folder, case, resets, state, last_step):
    """The traced balls' rows (t, id, x y z, vx vy vz, fx fy fz) at every trace_every-th step
    and the last: from trace.dump, at a reset step the state after the reset (as natively),
    at the last step the final state."""
    traced = set(int(b) for b in case.trace_balls)
    if not traced:
        return np.zeros((0, 11))
    trace = {}
    if (Path(folder) / "trace.dump").exists():
        for step, rows in read_dump_blocks(Path(folder) / "trace.dump"):
            if step <= last_step:
                trace.setdefault(step, rows)
    for step, rows in [(step, reset.state) for step, reset in resets.items()] + [(last_step, state[:, TRACED])]:
        if step % case.trace_every == 0 or step == last_step:
            trace[step] = rows[[int(i) in traced for i in rows[:, 0]]]
    return np.concatenate([np.column_stack([np.full(len(rows), step * case.dt), rows])
                           for step, rows in sorted(trace.items())])


def pair_ledger(folder, deck, spring, nmax, resets, final_pairs, thermo, to_pairs):
    """{step: ball-ball elastic energy} and {step: cumulative ball-ball dashpot dissipation}
    (J), NaN at steps a sampled dump skipped; zero with a single ball."""
    if not deck["bb_dump"]:
        zero = dict.fromkeys(thermo.rows, 0.0)
        return zero, dict(zero)
    elastic, dissipated = pair_energies(folder, spring, nmax, {step: r.pairs for step, r in resets.items()},
                                        deck["ledger"], to_pairs)
    elastic.setdefault(thermo.last_step, spring.energy(final_pairs))
    return defaultdict(lambda: math.nan, elastic), defaultdict(lambda: math.nan, dissipated)


def measured_terms(case, deck, thermo, pairs, resets, spring):
    """The ledger's terms the deck measures (column -> list over the rows, every energy_every-th
    step and the last; see the module docstring). At a reset step the state terms are those
    after the reset (as natively); the resets add the energy they took out and the work of the
    external forces over their jumps."""
    col, (elastic_pairs, dissipated_pairs) = thermo.column, pairs
    terms = defaultdict(list)
    removed = jump_gravity = jump_loads = 0.0
    for step in sorted(thermo.rows):
        sums = thermo.rows[step]  # the running sums of the work and of the wall dissipation
        state = thermo.after_reset.get(step, sums)
        kinetic, elastic_walls = state[col["ke"]], state[col["Ebw"]]
        elastic = elastic_pairs[step]
        if step in thermo.after_reset:
            reset, after = resets[step], spring.energy(resets[step].pairs)
            before = sums[col["ke"]] + elastic + sums[col["Ebw"]]
            removed += before - (kinetic + after + elastic_walls) + reset.work_gravity + reset.work_loads
            jump_gravity += reset.work_gravity
            jump_loads += reset.work_loads
            elastic = after
        if step % case.energy_every and step != thermo.last_step:
            continue
        ledger = deck["ledger"]
        terms["t"].append(step * case.dt)
        terms["kinetic"].append(kinetic)
        terms["elastic_ball_ball"].append(elastic)
        terms["elastic_ball_wall"].append(elastic_walls)
        terms["work_gravity"].append(sums[col["Wg"]] + jump_gravity if ledger else math.nan)
        terms["work_loads"].append(sums[col["Wl"]] + jump_loads if ledger else math.nan)
        terms["dissipated_damping"].append(sums[col["Dw"]] + dissipated_pairs[step] if ledger else math.nan)
        terms["removed_by_relaxation"].append(removed)
        if deck["rotation"]:
            terms["kinetic_rotational"].append(state[col["erot"]])
        if deck.get("moving"):
            terms["work_walls"].append(sums[col["Ww"]] if ledger else math.nan)
    return terms


def energy_ledger(case, deck, thermo, pairs, resets, spring):
    """energy.csv's columns (scarab.energy.ledger_columns of the scene): the measured terms,
    nan for those the deck does not measure (shear energy, friction and rolling losses), and
    balance_error, by scarab.energy.ledger_table as every peer's."""
    measured = measured_terms(case, deck, thermo, pairs, resets, spring)
    return ledger_table(measured, ledger_columns(rotation=deck["rotation"], rolling=deck["rolling"],
                                                 moving_walls=bool(deck.get("moving")), mindlin=deck["mindlin"]))


def wall_history(case, deck, thermo):
    """walls.csv's columns (scarab.results.WALL_COLUMNS) at the ledger's rows: each wall's
    force from the balls, minus the thermo lines' sum of its fix's stored force (the deck's
    `history_walls`; at a reset step the state after the reset, as natively), NaN for a wall
    the deck cannot tell apart; None where the deck has no walls or records no wall forces."""
    if not deck["walls"] or "history_walls" not in deck:
        return None
    recorded = {w["k"] for w in deck["history_walls"]}
    walls = {name: [] for name in WALL_COLUMNS}
    for step in sorted(thermo.rows):
        if step % case.energy_every and step != thermo.last_step:
            continue
        row = thermo.after_reset.get(step, thermo.rows[step])
        forces = [[-row[thermo.column[f"wf{w['k']}[{c}]"]] for c in (1, 2, 3)] if w["k"] in recorded
                  else [math.nan] * 3 for w in deck["walls"]]
        add_wall_rows(walls, step * case.dt, case.walls, forces)
    return wall_table(walls)


def unbalanced_ratio(case, thermo):
    """The equilibrium criterion at the last step, as the native solver reports it: None
    without an equilibrium stop or without an overlapping contact (the deck's 1e300)."""
    row = thermo.rows[thermo.last_step]
    if case.equilibrium is None or row[thermo.column["ncon"]] == 0:
        return None
    return float(row[thermo.column["ratio"]])


# ----------------------------------------------------------------------------- running
def log_errors(log):
    """The ^ERROR lines of the log file `log` (LIGGGHTS reports errors only there)."""
    path = Path(log)
    if not path.exists():
        return []
    return [line.rstrip() for line in path.read_text(errors="replace").splitlines() if line.startswith("ERROR")]


def log_problem(log, label, error=None):
    """The RunError of a run of the program `label` that failed with `error` (a RunError)
    or, exited 0, logged ^ERROR lines in `log`, quoting them and naming the log; None if it
    exited 0 and logged none."""
    errors = log_errors(log)
    if error is None:
        return RunError(f"{label} exited 0 but reported: {' | '.join(errors)} (see {log})") if errors else None
    return RunError(f"{error}; {label} reported: {' | '.join(errors)} (see {log})" if errors
                    else f"{error}; see also {log}")


def deck_arguments(log, deck="deck"):
    """The arguments that run `deck` logging to `log`. The screen output goes to stdout.log
    (with -screen none, reading a mesh segfaults in LIGGGHTS 3.8.0)."""
    return ["-in", deck, "-log", log]


def run_logged(profile, log, label, folder, timeout, deck, procs):
    """Run `deck` in folder with the program `label` of `profile`, logging to `log` (on `procs`
    MPI processes through mpirun if more than one), for decks run outside an adapter
    (benchmarks' bare decks); RunError as log_problem makes it. Returns the wall-clock
    seconds."""
    argv, env = profile.launch(deck_arguments(log, deck), procs)
    try:
        seconds = execute(argv, folder, timeout, env=env, label=label)
    except RunError as exc:
        raise log_problem(Path(folder) / log, label, exc) from None
    found = log_problem(Path(folder) / log, label)
    if found is not None:
        raise found
    return seconds


def logged_version(log, pattern, prefix):
    """prefix + the first group of `pattern` on one of the first lines of `log` ("unknown"
    without a log or a match)."""
    path = Path(log)
    if not path.exists():
        return "unknown"
    for line in path.read_text(errors="replace").splitlines()[:5]:
        match = pattern.match(line)
        if match:
            return prefix + match.group(1)
    return "unknown"


# ----------------------------------------------------------------------------- the adapter
# a thermo line of the log (the decks flush it as it is written): the step, then numbers
THERMO_STEP = r"^[ \t]*(\d+)[ \t]+[-+]?(?:\d|\.\d|nan|inf)"


class DeckAdapter(PeerAdapter):
    """A LAMMPS-family program run on a rendered deck (`deck`, `data.lmp`; its log `log`), read
    back from the dumps and thermo lines both decks write. A subclass gives its Profile
    (`program`), the pattern of its log's version line (`version_line`), the key of its
    derived template values (`derived`), the friction model named in refusals, and renders
    (`template_values`, `write_inputs`) and reads its contact dumps (`pair_reader`,
    `pair_contacts`)."""

    program = None
    log = None
    version_line = None
    derived = None
    friction_model = None

    @property
    def step_log(self):
        """The log and the pattern of its thermo lines, from which progress is read."""
        return (self.log, THERMO_STEP)

    def template_values(self, case, ledger=True):
        raise NotImplementedError

    def write_inputs(self, folder, case, values):
        raise NotImplementedError

    def pair_reader(self, case):
        """The function making the contact dumps' rows pair rows."""
        raise NotImplementedError

    def pair_contacts(self, rows, pairs, position_of, deck):
        """The ball-ball contacts (a, b, fn, overlap, unit normal a to b, shear force on a) of
        the final contact dump's `rows` (and their pair rows); `deck`: the derived values."""
        raise NotImplementedError

    def check_supported(self, case):
        self.refuse_shared_gaps(case, self.friction_model)
        self.template_values(case)  # walls, masses, relaxation schedule, the code's own refusals

    def profile(self, precision):
        if precision != "double":
            raise NotSupportedError(f"not supported by {self.label}: precision {precision!r} (it computes in double)")
        return self.program

    def write_input(self, case, folder, ledger):
        values = self.template_values(case, ledger)
        self.write_inputs(folder, case, values)
        return values

    def arguments(self, values, ledger, procs):
        return deck_arguments(self.log)

    def check_log(self, folder, values, error=None):
        """log_problem of the program's log: `error` with the ^ERROR lines it logged."""
        return log_problem(Path(folder) / self.log, self.label, error)

    def version(self, profile, folder, timeout):
        """The version the head of the program's log names ("unknown" without one)."""
        return logged_version(Path(folder) / self.log, self.version_line, self.label + " ")

    def read_results(self, case, folder, values):
        deck = values[self.derived]
        needed = ["positions.dump"] + (["contacts.dump"] if deck["bb_dump"] else []) + (["walls.dump"] if deck["walls"] else [])
        missing = [n for n in needed if not (folder / n).exists()]
        if missing:
            raise RunError(f"{self.label} exited 0 but did not write {', '.join(missing)}; see {folder / self.log}")
        spring = PairSpring(case)
        to_pairs = self.pair_reader(case)
        state = final_state(folder, case, self.label)
        state_of = {int(row[0]): row for row in state}
        position_of = {i: row[2:5] for i, row in state_of.items()}
        final_pairs, contacts = NO_PAIRS, []
        if deck["bb_dump"]:
            rows = single_block(folder / "contacts.dump")
            final_pairs = to_pairs(rows)
            contacts = self.pair_contacts(rows, final_pairs, position_of, deck)
        walls = single_block(folder / "walls.dump") if deck["walls"] else np.zeros((0, 1))
        resets = resets_made(folder, deck, case, to_pairs)
        log = (folder / self.log).read_text(errors="replace")
        thermo = read_thermo(log, self.log, resets)
        contacts += ball_wall_contacts(deck, walls, state_of, case, thermo.last_step * case.dt)
        pairs = pair_ledger(folder, deck, spring, int(case.ids.max()), resets, final_pairs, thermo, to_pairs)
        return RunResult(
            ids=case.ids.copy(), positions=in_case_order(case, state, 2, 5),
            velocities=in_case_order(case, state, 5, 8), contacts=contacts_table(contacts, deck["rotation"]),
            energy=energy_ledger(case, deck, thermo, pairs, resets, spring),
            trace=trace_table(folder, case, resets, state, thermo.last_step),
            spins=in_case_order(case, state, 11, 14) if deck["rotation"] else None,
            walls=wall_history(case, deck, thermo),
            info={
                "steps": thermo.last_step,
                "unbalanced_ratio": unbalanced_ratio(case, thermo),
                "simulated_time": thermo.last_step * case.dt,
                "loop_s": sum(float(s) for s in re.findall(r"^Loop time of (\S+)", log, re.M)),
                "equilibrium_reached": re.search(r"^SCARAB_EQUILIBRIUM step \d+", log, re.M) is not None,
                "wall_ids": {w["id"]: w["name"] for w in deck["walls"]},
            },
        )
