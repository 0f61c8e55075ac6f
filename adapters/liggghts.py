"""LIGGGHTS adapter: a case as a LIGGGHTS-PUBLIC 3.8.0 input deck, run, and read back.

Model in LIGGGHTS: `pair_style gran model hooke/stiffness` with `absolute_damping on`,
tangential off, or `tangential history` with `coefficientFriction` where the case has
shear springs (LIGGGHTS' conventions, lever R - overlap/2 and slip rescaling, are the
native solver's: they agree to round-off; shear energy and friction loss are not
measured, their ledger columns are NaN), and walls with the same model: `fix wall/gran ... primitive` planes for
walls normal to an axis, otherwise one `fix mesh/surface` triangle per wall (an STL file written
into the run folder) that covers the wall's plane across the simulation box and a radius and
a skin beyond it, all mesh walls in one `fix wall/gran ... mesh` (LIGGGHTS allows only one);
their summed force on a ball is split over the walls it touches by the walls' normals. With
mesh walls the box is fixed (`boundary f f f`): a ball that leaves it is lost, which the deck
makes an error (`thermo_modify lost error`), so no contact is ever missed beyond a triangle's
edge. (The triangles are no larger than that: LIGGGHTS' mesh neighbour search visits every bin
of a triangle's bounding box at each setup.)
Two atom types (1 = balls, 2 = walls) and `fix property/global ... peratomtypepair` give the
ball-ball and ball-wall contacts their own per-contact kn and cn. `limitForce on` clamps
Fn >= 0; it is switched off when the case has `damping_may_pull`. Masses are exact: the
density is the double for which LIGGGHTS' 4/3 pi r^3 rho gives m bit for bit (checked on the
dumped masses).

Time semantics. `nve/sphere` is velocity Verlet, but the force of step n is computed after
the first half kick, with v_(n-1/2): positions follow the leapfrog sequence of the native
solver (v_(1/2) = v_0 + a_0 dt/2), only with the kick split into two halves (round-off level
differences). Gravity and loads at step n use t_n = n dt. The deck runs in chunks (equilibrium
checks, resets); a chunk that continues the previous one is `run N pre no`, which in 3.8.0 skips
the whole setup (src/run.cpp: no re-initialisation, no force recomputation, which a full setup
would make with the whole-step velocity v_n instead of v_(n-1/2)), so a chunked run gives the
uninterrupted run's numbers bit for bit. A relaxation reset sets the positions to the
window mean and the whole-step velocity to zero (as the native solver does), then the
equilibrium check of that step, if any, is made on the state after the reset (as natively).

Energy ledger (energy.csv), every term measured on its own, none a residual:
- kinetic: `compute ke` of the whole-step velocities, from the thermo lines.
- elastic_ball_ball: 1/2 kn sum delta^2 over the pair/gran/local overlaps (loc.dump).
- elastic_ball_wall: 1/2 kn d^2, d = R - (x-p).n > 0, atom variables in the deck.
- work_gravity, work_loads: trapezoid in time per step, 1/2 (F_(n-1) + F_n) . (x_n - x_(n-1)) with
  x_n - x_(n-1) = dt v_(n-1/2), summed in the deck (fix ave/time running); plus, at each reset,
  the work W_jump of gravity and loads held at their value at t_r over the jump
  x_mean - x_before (computed here from pre_reset_pos_J.dump and post_reset_pos_J.dump).
- dissipated_damping: walls in the deck, dt sum (Fn - kn d) u per step (u the approach speed
  at v_(n-1/2): cn u^2, or -kn d u where the clamp acts); ball-ball here from the per-step
  contact dump, sum over contacts of 1/2 (Fd(n-1) + Fd(n)) (delta(n) - delta(n-1)) with
  Fd = |F| - kn delta. The contact period is ~30 steps, so this needs every step.
- removed_by_relaxation: at each reset (K + E)_before - (K + E)_after + W_jump, i.e. kinetic +
  elastic + potential of gravity and loads held at t_r, before minus after.
- balance_error = K + E + dissipated + removed - W_gravity - W_loads - (K + E)(0).
Cost: the per-step ball-ball dump is the expensive part (LIGGGHTS formats some six million
numbers on the paper case, and the adapter reads them back). The deck cannot sum this term
itself: LIGGGHTS-PUBLIC 3.8.0 has no per-contact arithmetic (compute reduce sums one column of
a local compute, with no products, no sum of squares and no local-style variables), pair gran
tallies no energy, and its `computeDissipatedEnergy` option only accumulates, per atom, the
dashpot force before the clamp. The dump holds only the two ids, the force on i and the
overlap; the force and overlap are written with 12 significant digits (%.12g; ids %.0f).
Justification: Fd is a difference of two ~1e3 N numbers, so its error is ~1e-9 N, and the
dissipation error is below 1e-9 N * sum |d delta| (~1e-12 J here), far below the O(dt^2)
integration error the balance measures; the elastic energy 1/2 kn delta^2 from 12 digits is
relatively 1e-12 exact. Final contacts and the post-reset states use 17 digits. Without the
ledger the contacts are dumped every energy_every steps, their overlaps alone.
"""

import itertools
import math
import re
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scarab.columns import ledger_columns
from scarab.energy import ledger_table
from scarab.errors import NotSupportedError, RunError
from scarab.results import Contacts, RunResult
from scarab.schedule import schedule_of

from .base import PeerAdapter, Profile, execute
from .context import case_context, exact_argument, plane_triangle
from .templating import environment

EXECUTABLE = "liggghts"
PROFILE = Profile(EXECUTABLE, mpi=True)
LOG = "log.liggghts"
VERSION_LINE = re.compile(r"^LIGGGHTS \((Version [^,)]*)")
# ball-ball contact dumps: ids, force on i, overlap; and where the dashpot may pull or shear
# springs act, also both positions, to give the normal force its sign and direction
LOC_COLUMNS = "c_pgl[7] c_pgl[8] c_pgl[10] c_pgl[11] c_pgl[12] c_pgl[13]"
LOC_POSITIONS = " c_pgl[1] c_pgl[2] c_pgl[3] c_pgl[4] c_pgl[5] c_pgl[6]"
LOCFMT_FAST = "%.0f %.0f %.12g %.12g %.12g %.12g"
LOCFMT_FULL = "%.0f %.0f %.17g %.17g %.17g %.17g"
OVERLAP = 5  # the overlap's column in these rows
TRACED = [0, 2, 3, 4, 5, 6, 7, 8, 9, 10]  # id, x, v and f: the columns of positions.dump a trace row holds
# without the ledger the periodic dump holds the overlaps alone (for the elastic energy)
LOC_OVERLAPS, LOCFMT_OVERLAPS = "c_pgl[13]", "%.12g"
AXES = "xyz"


# ----------------------------------------------------------------------------- rendering
def density_for_mass(m, r):
    """The density for which LIGGGHTS' read_data (rmass = 4 pi/3 rad^3 rho, rad = diameter/2)
    gives exactly m, or None."""
    rad = 0.5 * (2.0 * r)
    return exact_argument(lambda rho: 4.0 * math.pi / 3.0 * rad * rad * rad * rho, m, m / (4.0 / 3.0 * math.pi * r ** 3))


def scene_bounds(balls, walls):
    """(low, high) corners (m) of the box around the balls and the walls' points."""
    low = np.array([min(b[c] - b["r"] for b in balls) for c in AXES])
    high = np.array([max(b[c] + b["r"] for b in balls) for c in AXES])
    for w in walls:
        low, high = np.minimum(low, w["point"]), np.maximum(high, w["point"])
    return low, high


def plane_foot(wall, x):
    """The point (m) of the wall's plane nearest to x."""
    normal = np.asarray(wall["normal"])
    return x - float(np.dot(x - np.asarray(wall["point"]), normal)) * normal


def simulation_box(balls, walls, mesh_walls):
    """(low, high) corners (m) of LIGGGHTS' simulation box: the scene's bounds, and the feet on
    the mesh walls' planes of the scene's centre (their triangles' centres: LIGGGHTS deletes
    a mesh element whose centre is outside the box), with a margin of half the largest extent
    plus four of the largest radii on every side."""
    low, high = scene_bounds(balls, walls)
    centre = 0.5 * (low + high)
    for w in mesh_walls:
        foot = plane_foot(w, centre)
        low, high = np.minimum(low, foot), np.maximum(high, foot)
    margin = 0.5 * float((high - low).max()) + 4.0 * max(b["r"] for b in balls)
    return low - margin, high + margin


def mesh_triangle(wall, centre, low, high, reach):
    """The vertices (m) of a mesh wall's one triangle: in the wall's plane, centred on the foot
    of `centre`, its inscribed circle as wide as the sphere about `centre` that holds the box
    (low, high) grown by `reach` (m) on every side. So it covers every point of the plane a
    ball touches while its centre is at most `reach` minus its radius outside the box, and it
    is no larger: the cost of LIGGGHTS' mesh neighbour search grows with the bins of the
    triangle's bounding box."""
    corners = np.array(list(itertools.product(*zip(low - reach, high + reach))))
    inradius = float(np.linalg.norm(corners - centre, axis=1).max())
    return plane_triangle(wall["point"], wall["normal"], centre, inradius)


def wall_values(case_walls, balls, box, reach):
    """The deck's values of each wall, numbered k = 1.. with fix id wk: walls normal to an
    axis are primitive planes; the others mesh walls of one triangle (an STL file) covering
    the plane across the simulation `box` (low, high corners, m) and `reach` (m) beyond it,
    so also for a ball whose centre is a skin outside the box. `terms` lists (axis letter,
    column 1-3, normal component) of the normal's non-zero components."""
    centre = 0.5 * np.add(*scene_bounds(balls, case_walls))
    walls = []
    for k, w in enumerate(case_walls, 1):
        mesh = w["axis"] is None
        walls.append(dict(
            k=k, id=f"w{k}", name=w["name"], mesh=mesh, point=w["point"], normal=w["normal"],
            letter=None if mesh else AXES[w["axis"]], position=w["position"],
            offset=float(np.dot(w["point"], w["normal"])),
            terms=[(AXES[c], c + 1, w["normal"][c]) for c in range(3) if w["normal"][c] != 0.0],
            vertices=mesh_triangle(w, centre, *box, reach) if mesh else None,
            force_fix="wm" if mesh else f"w{k}",
        ))
    return walls


def force_fixes(walls):
    """The ids of the fixes whose stored forces walls.dump holds, in its column order: each
    primitive wall's own, then `wm`, the one fix of all mesh walls (LIGGGHTS allows one).
    Each wall gets `force_column`, the first of its three columns in a walls.dump row."""
    fixes = [w["id"] for w in walls if not w["mesh"]] + (["wm"] if any(w["mesh"] for w in walls) else [])
    for w in walls:
        w["force_column"] = 1 + 3 * fixes.index(w["force_fix"])
    return fixes


def gravity_values(g):
    """Gravity (m/s^2, by component) as `fix gravity` takes it: magnitude, unit direction
    (zero without gravity), and (axis letter, component) of its non-zero components."""
    gnorm = math.sqrt(sum(c * c for c in g))
    return dict(gnorm=gnorm, gdir=[c / gnorm if gnorm > 0 else 0.0 for c in g],
                gterms=[(AXES[c], g[c]) for c in range(3) if g[c] != 0.0])


def load_values(loads, balls, dt):
    """Each load with what the deck's work sum needs: whether its balls share one mass m (kg),
    then sum_i v_(n-1/2),i = N vcm - dt/(2m) sum_i f_i; and (axis letter, force N) of its
    non-zero components."""
    mass_of = {b["id"]: b["m"] for b in balls}
    out = []
    for load in loads:
        masses = {mass_of[i] for i in load["balls"]}
        m = min(masses)
        out.append(dict(load, equal_mass=len(masses) == 1, m=m, dt_2m=dt / (2.0 * m),
                        terms=[(AXES[c], load["force"][c]) for c in range(3) if load["force"][c] != 0.0]))
    return out


def reset_values(schedule):
    """The relaxation resets of `schedule`: step n_r and nrep, the number of whole steps of
    its averaging window (`fix ave/atom 1 nrep n_r` averages steps n_r - nrep + 1 .. n_r)."""
    return [dict(step=step, nrep=step - first + 1) for first, step in schedule.windows()]


def run_segments(schedule):
    """The deck's runs, each from the previous stop to the next step where the deck must
    stop (an equilibrium check or a reset of `schedule`, or its end): dicts of kind "run"
    with start, stop, gap = stop - start (steps), check (bool) and reset (its number from 1,
    0 for none). Runs of the same gap that continue the run with an equilibrium check alone
    become one LIGGGHTS loop: kind "loop", count runs of gap steps from start to stop."""
    checks = set(schedule.checks())
    number = {step: j for j, step in enumerate(schedule.resets, 1)}
    stops = sorted(checks | set(number) | {schedule.end})
    runs = [dict(kind="run", start=start, stop=stop, gap=stop - start, check=stop in checks, reset=number.get(stop, 0))
            for start, stop in zip([0] + stops[:-1], stops)]
    return merged_loops(runs)


def merged_loops(runs):
    """`runs` with each stretch of two or more consecutive runs that continue a run (start >
    0), end in an equilibrium check alone and have the same gap merged into one loop."""
    def plain(run):
        return run["check"] and not run["reset"] and run["start"] > 0

    segments = []
    for (loops, gap), group in itertools.groupby(runs, key=lambda run: (plain(run), run["gap"])):
        group = list(group)
        if loops and len(group) > 1:
            segments.append(dict(kind="loop", start=group[0]["start"], stop=group[-1]["stop"], gap=gap,
                                 count=len(group)))
        else:
            segments += group
    return segments


def data_ball_values(balls):
    """Each ball as data.lmp gives it: diameter and the density that gives its mass exactly,
    or, where no double density does, the nearest one and `set_mass` (the deck then sets
    the mass outright)."""
    out = []
    for b in balls:
        density = density_for_mass(b["m"], b["r"])
        out.append(dict(b, diameter=2.0 * b["r"], set_mass=density is None,
                        density=b["m"] / (4.0 / 3.0 * math.pi * b["r"] ** 3) if density is None else density))
    return out


def contact_model_values(values):
    """The pair style's model options: shear springs (tangential history, and with them
    rotation), the tangential dashpot, rolling resistance (cdt), absolute damping, and the
    force limit Fn >= 0 unless the case's dashpot may pull."""
    laws = [values[law] for law in ("ball_ball", "ball_wall")]
    shear = any(law["kt"] > 0.0 for law in laws)
    tangential_damping = any(law["ct"] > 0.0 for law in laws)
    rolling = any(law["mur"] > 0.0 for law in laws)
    return dict(
        tangential="history" if shear else "off", rotation=shear,
        rolling=rolling, rolling_model=" rolling_friction cdt" if rolling else "",
        options=f"absolute_damping on tangential_damping {'on' if tangential_damping else 'off'} limitForce "
                + ("off" if values["damping_may_pull"] else "on"),
    )


def contact_dump_values(signed, ledger, energy_every):
    """Columns and formats of the ball-ball contact dumps (see LOC_COLUMNS): with `signed`
    (a dashpot that may pull, or shear springs) also both positions, to give the normal
    force its sign and direction. With the ledger the periodic dump is written every step;
    without it every energy_every steps, the overlaps alone. The final and post-reset dumps
    hold full rows with 17 digits, the positions always do."""
    positions, position_format = (LOC_POSITIONS, " %.17g" * 6) if signed else ("", "")
    return dict(
        loc_every=1 if ledger else energy_every,
        loc_dump_columns=LOC_COLUMNS + positions if ledger else LOC_OVERLAPS,
        loc_dump_format=LOCFMT_FAST + position_format if ledger else LOCFMT_OVERLAPS,
        loc_columns=LOC_COLUMNS + positions,
        locfmt_full=LOCFMT_FULL + position_format,
    )


def template_values(case, ledger=True, bare_steps=None):
    """The template's variables: the case context plus `lg`, LIGGGHTS' derived values, the
    run's steps taken from `scarab.schedule.schedule_of(case)`.

    Without `ledger` only the ball-ball overlaps are dumped, every energy_every steps (the
    per-step contact dump is most of a run's cost): elastic energies stay exact, the
    ball-ball dashpot dissipation and so the balance become NaN.
    With `bare_steps` (an int) the values render the bare deck: the case as a LIGGGHTS user
    would run it for that many steps, with the harness's contact model, walls, gravity and
    load ramps, skin and neighbour settings, and no harness computes, thermo columns, dumps,
    equilibrium checks or relaxation resets: the anchor of the harness's cost."""
    values = case_context(case)
    dt, balls = values["dt"], values["balls"]
    schedule = schedule_of(case)
    skin = 0.25 * min(b["r"] for b in balls)
    low, high = simulation_box(balls, values["walls"], [w for w in values["walls"] if w["axis"] is None])
    walls = wall_values(values["walls"], balls, (low, high), max(b["r"] for b in balls) + skin)
    mesh_walls = [w for w in walls if w["mesh"]]
    model = contact_model_values(values)
    values["lg"] = dict(
        n_end=schedule.end, n_ramp=schedule.ramps_end, resets=reset_values(schedule), segments=run_segments(schedule),
        walls=walls, mesh_walls=mesh_walls, force_fixes=force_fixes(walls),
        **gravity_values(values["gravity"]["g"]), half_dt=0.5 * dt, loads=load_values(values["loads"], balls, dt),
        skin=skin, balls=data_ball_values(balls),
        box={f"{c}{end}": float(corner[i]) for end, corner in (("lo", low), ("hi", high)) for i, c in enumerate(AXES)},
        # with mesh walls the box is fixed: a ball leaving it (and the triangles) is lost, an error
        boundary="f f f" if mesh_walls else "m m m",
        bare=bare_steps is not None, bare_steps=bare_steps,
        store_force="" if bare_steps is not None else " store_force yes",
        ledger=ledger, bb_dump=len(balls) > 1, **model,
        **contact_dump_values(values["damping_may_pull"] or model["rotation"], ledger, values["energy_every"]),
    )
    return values


def stl_triangle(solid, vertices, normal):
    """An ASCII STL file of one triangle, numbers with 17 significant digits."""
    number = lambda v: format(float(v), ".17g")  # noqa: E731
    lines = [f"solid {solid}", "  facet normal " + " ".join(number(c) for c in normal), "    outer loop"]
    lines += ["      vertex " + " ".join(number(c) for c in vertex) for vertex in vertices]
    lines += ["    endloop", "  endfacet", f"endsolid {solid}", ""]
    return "\n".join(lines)


def render_deck(case, values=None):
    """(deck text, data file text) for `case`, from template_values(case) or `values`."""
    values = template_values(case) if values is None else values
    env = environment()
    deck = re.sub(r"\n{3,}", "\n\n", env.get_template("liggghts_deck.j2").render(**values))
    data = env.get_template("liggghts_data.j2").render(name=values["name"], balls=values["lg"]["balls"],
                                                        box=values["lg"]["box"])
    return deck, data


def write_inputs(folder, case, values):
    """Write the deck, data.lmp and the mesh walls' STL files of `values` into folder."""
    folder = Path(folder)
    deck, data = render_deck(case, values)
    (folder / "deck").write_text(deck)
    (folder / "data.lmp").write_text(data)
    for wall in values["lg"]["mesh_walls"]:
        (folder / f"{wall['id']}.stl").write_text(stl_triangle(wall["id"], wall["vertices"], wall["normal"]))


# ----------------------------------------------------------------------------- running
def log_errors(folder):
    """The ^ERROR lines of LIGGGHTS' log in folder (LIGGGHTS reports errors only there)."""
    path = Path(folder) / LOG
    if not path.exists():
        return []
    return [line.rstrip() for line in path.read_text(errors="replace").splitlines() if line.startswith("ERROR")]


def deck_arguments(deck="deck"):
    """LIGGGHTS' arguments; its screen output goes to stdout.log (with -screen none, reading
    a mesh segfaults in 3.8.0), its log to LOG."""
    return ["-in", deck, "-log", LOG]


def deck_problem(folder, error=None, box=None):
    """The RunError of a LIGGGHTS run in `folder` that failed with `error` (a RunError)
    or, exited 0, logged ^ERROR lines (LIGGGHTS reports errors only in its log), quoting
    them and naming the log; None if it exited 0 and logged none. `box`: the simulation
    box, to say plainly that a lost ball left it."""
    errors = log_errors(folder)
    log = Path(folder) / LOG
    if error is None:
        return RunError(f"LIGGGHTS exited 0 but reported: {' | '.join(errors)} (see {log})") if errors else None
    said = f"{error}; LIGGGHTS reported: {' | '.join(errors)} (see {log})" if errors else f"{error}; see also {log}"
    return explain_lost_ball(RunError(said), box) if box is not None else RunError(said)


def run_deck(folder, timeout, deck="deck", procs=1):
    """Run `liggghts -in deck` in folder (on `procs` MPI processes through mpirun if more than
    one), for decks run outside the adapter (benchmarks' bare decks); RunError as the adapter
    raises it. Returns the wall-clock seconds."""
    argv, env = PROFILE.launch(deck_arguments(deck), procs)
    try:
        seconds = execute(argv, folder, timeout, env=env, label="LIGGGHTS")
    except RunError as exc:
        raise deck_problem(folder, exc) from None
    problem = deck_problem(folder)
    if problem is not None:
        raise problem
    return seconds


def explain_lost_ball(error, box):
    """The RunError `error`, said plainly if LIGGGHTS lost atoms: with mesh walls the box is
    fixed and their triangles cover only it, so a ball that leaves it must stop the run."""
    if "Lost atoms" not in str(error):
        return error
    bounds = ", ".join(f"{c} {box[c + 'lo']!r} to {box[c + 'hi']!r}" for c in AXES)
    return RunError(f"{error}; a ball left LIGGGHTS' simulation box ({bounds} m), which is fixed where "
                    "there are mesh walls: their triangles end just beyond it")


def log_version(folder):
    """LIGGGHTS' version from the head of its log ("unknown" without a log)."""
    path = Path(folder) / LOG
    if not path.exists():
        return "unknown"
    for line in path.read_text(errors="replace").splitlines()[:5]:
        match = VERSION_LINE.match(line)
        if match:
            return "LIGGGHTS " + match.group(1)
    return "unknown"


# ----------------------------------------------------------------------------- reading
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


def parse_thermo(path):
    """(column names, rows) of every thermo table in the log."""
    rows, cols = [], None
    lines = path.read_text(errors="replace").split("\n")
    i = 0
    while i < len(lines):
        if lines[i].lstrip().startswith("Step ") and "Time" in lines[i]:
            cols = lines[i].split()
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
        raise ValueError(f"{path.name} has no thermo output")
    return cols, rows


def normal_force(rows):
    """Normal force (N) of each ball-ball contact row of a local dump: |F| where the force
    is normal and cannot pull, else its signed normal part -F_i . (x_j - x_i) / |x_j - x_i|
    (rows then hold positions)."""
    force = rows[:, 2:5]
    if rows.shape[1] < 12:
        return np.sqrt(np.einsum("ij,ij->i", force, force))
    d = rows[:, 9:12] - rows[:, 6:9]
    return -np.einsum("ij,ij->i", force, d) / np.linalg.norm(d, axis=1)


def contact_rows(blocks, kbb, nmax):
    """(index of the block, contact key, overlap m, dashpot force Fd = Fn - kn delta N) of
    every row of ball-ball contact `blocks` (full rows), one array each."""
    rows = np.concatenate(blocks) if blocks else np.zeros((0, 6))
    block = np.repeat(np.arange(len(blocks)), np.array([len(arr) for arr in blocks], dtype=np.int64))
    a, b = rows[:, 0].astype(np.int64), rows[:, 1].astype(np.int64)
    key = np.minimum(a, b) * (nmax + 1) + np.maximum(a, b)
    return block, key, rows[:, OVERLAP], normal_force(rows) - kbb * rows[:, OVERLAP]


def dashpot_work(blocks, post, kbb, nmax):
    """Cumulative ball-ball dashpot dissipation (J) at each of the per-step `blocks`
    [(step, rows)]: per step the sum over contacts of 1/2 (Fd(n-1) + Fd(n)) (delta(n) -
    delta(n-1)), a contact absent on one side counting 0 there; after a reset step the
    previous state is the post-reset one (post: {reset step: rows})."""
    earlier = [post.get(step, arr) for step, arr in blocks[:-1]]
    later = [arr for _, arr in blocks[1:]]
    b0, k0, d0, f0 = contact_rows(earlier, kbb, nmax)
    b1, k1, d1, f1 = contact_rows(later, kbb, nmax)
    span = (nmax + 1) ** 2  # keys are below it: one code per (step, contact)
    _, i0, i1 = np.intersect1d(b0 * span + k0, b1 * span + k1, assume_unique=True, return_indices=True)
    gone, new = np.ones(len(k0), bool), np.ones(len(k1), bool)
    gone[i0] = new[i1] = False
    step_work = np.bincount(b1[i1], 0.5 * (f0[i0] + f1[i1]) * (d1[i1] - d0[i0]), len(later))
    step_work -= np.bincount(b0[gone], 0.5 * f0[gone] * d0[gone], len(later))
    step_work += np.bincount(b1[new], 0.5 * f1[new] * d1[new], len(later))
    return np.concatenate([[0.0], np.cumsum(step_work)])


def pair_energies(folder, kbb, nmax, post, ledger):
    """{step: ball-ball elastic energy} and {step: cumulative dashpot dissipation} (J) from
    loc.dump (see the module docstring); post: {reset step: post-reset local dump rows}.
    Without the ledger the dump holds the overlaps alone, every energy_every steps: the
    dissipation cannot be summed and is NaN."""
    path = Path(folder) / "loc.dump"
    blocks = {}
    for step, arr in read_dump_blocks(path) if path.exists() else []:
        blocks.setdefault(step, arr)  # a step a chunk's start dumped again
    column = OVERLAP if ledger else 0
    elastic = {step: 0.5 * kbb * float(arr[:, column] @ arr[:, column]) for step, arr in blocks.items()}
    if not ledger:
        return elastic, dict.fromkeys(blocks, math.nan)
    work = dashpot_work(list(blocks.items()), post, kbb, nmax)
    return elastic, dict(zip(blocks, work))


def elastic_pair_energy(rows, kbb):
    """1/2 kn sum delta^2 (J) of full ball-ball contact rows (the final and post-reset dumps)."""
    return 0.5 * kbb * float(rows[:, OVERLAP] @ rows[:, OVERLAP]) if len(rows) else 0.0


def final_state(folder, case):
    """positions.dump, the state at the last step: one row a ball (id, mass, x y z, vx vy vz,
    fx fy fz, wx wy wz), sorted by id. ValueError unless it holds every ball of `case` once,
    each with the case's mass."""
    rows = single_block(Path(folder) / "positions.dump")
    ids = rows[:, 0].astype(np.int64)
    if ids.tolist() != sorted(case.ids.tolist()):
        raise ValueError("positions.dump does not hold every ball once")
    if not np.array_equal(rows[:, 1], case.masses[case.index_of(ids)]):
        raise ValueError("LIGGGHTS' masses differ from the case's (positions.dump)")
    return rows


def in_case_order(case, rows, first, last):
    """Columns first..last-1 of per-ball `rows` (id in column 0), one row a ball of `case`
    in the case's order."""
    out = np.empty((case.n_balls, last - first))
    out[case.index_of(rows[:, 0].astype(np.int64))] = rows[:, first:last]
    return out


def pair_contacts(rows, position_of):
    """The ball-ball contacts of full contact rows (contacts.dump) that overlap or carry
    force: (a, b, normal force N, overlap m, unit normal from a to b, shear force on a N),
    a < b; the shear force is the force on a less its normal part."""
    out = []
    for row, fn in zip(rows, normal_force(rows)):
        i, j = int(row[0]), int(row[1])
        fn, overlap = float(fn), float(row[OVERLAP])
        if not (fn > 0.0 or overlap > 0.0):
            continue
        a, b = min(i, j), max(i, j)
        d = position_of[b] - position_of[a]
        normal = d / math.sqrt(float(d @ d))
        on_a = row[2:5] if a == i else -row[2:5]
        out.append((a, str(b), fn, overlap, normal, on_a - (on_a @ normal) * normal))
    return out


def ball_wall_contacts(lg, rows, position_of, radius_of):
    """The ball-wall contacts of walls.dump `rows` that overlap or carry force: (ball, wall
    name, normal force N clamped at 0, overlap m, unit normal from the ball into the wall,
    shear force on the ball N)."""
    out = []
    for row in rows:
        i = int(row[0])
        for wall, fn, overlap, shear in wall_contacts(lg, row, position_of[i], radius_of[i]):
            if fn > 0.0 or overlap > 0.0:
                out.append((i, wall["name"], max(fn, 0.0), overlap, -np.array(wall["normal"]), shear))
    return out


def wall_contacts(lg, row, x, radius):
    """(wall, normal force N, overlap m, shear force N) of one ball against every wall, from its row of
    walls.dump. A primitive wall's fix stores its own force on the ball; all mesh walls
    share one fix (LIGGGHTS allows one mesh wall/gran), so their summed force F is split
    over the mesh walls the ball overlaps by solving sum_w fn_w n_w = F (least squares;
    exact for up to three walls of independent normals)."""
    out, touching = [], []
    for w in lg["walls"]:
        normal = np.array(w["normal"])
        overlap = radius - float((x - np.array(w["point"])) @ normal)
        force = row[w["force_column"]: w["force_column"] + 3]
        if w["mesh"]:
            if overlap > 0.0:
                touching.append((w, normal, overlap, force))
        else:
            fn = float(force @ normal)
            out.append((w, fn, overlap, force - fn * normal))
    if touching:
        normals = np.array([t[1] for t in touching]).T
        if np.linalg.matrix_rank(normals) < len(touching):
            raise ValueError(f"a ball touches mesh walls with dependent normals at {x.tolist()}")
        fn, *_ = np.linalg.lstsq(normals, touching[0][3], rcond=None)
        # the shear force of one mesh wall is the rest of the shared force; of several, unknown
        rest = touching[0][3] - normals @ fn if len(touching) == 1 else np.full(3, math.nan)
        out += [(t[0], float(f), t[2], rest) for t, f in zip(touching, fn)]
    return out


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


def resets_made(folder, lg, case):
    """{step: Reset} of the relaxation resets the run made (a run stopped in equilibrium
    makes none after its stop)."""
    made = {}
    for j, reset in enumerate(lg["resets"], 1):
        if (Path(folder) / f"post_reset_pos_{j}.dump").exists():
            made[reset["step"]] = read_reset(folder, j, reset["step"] * case.dt, case, lg["bb_dump"])
    return made


def read_reset(folder, j, t, case, pairs):
    """Reset number j, at time t (s), from its dumps; `pairs`: whether there are ball-ball
    contacts to read."""
    folder = Path(folder)
    before = single_block(folder / f"pre_reset_pos_{j}.dump")
    after = single_block(folder / f"post_reset_pos_{j}.dump")
    jump = np.zeros((3, case.n_balls))
    jump[:, case.index_of(before[:, 0].astype(np.int64))] = (after[:, 1:4] - before[:, 1:4]).T
    work_gravity = case.gravity.factor(t) * float(case.gravity.vector @ (jump @ case.masses))
    work_loads = sum(load.factor(t) * float(load.vector @ jump[:, case.index_of(load.balls)].sum(1))
                     for load in case.loads)
    rows = single_block(folder / f"post_reset_{j}.dump") if pairs else np.zeros((0, 6))
    return Reset(after, rows, work_gravity, work_loads)


@dataclass(frozen=True)
class Thermo:
    """LIGGGHTS' thermo output (log.liggghts): `column` (name -> index), each step's first
    row (`rows`), at each reset made the row of the run 0 after it (`after_reset`: the
    state after the reset) and the last step."""

    column: dict
    rows: dict
    after_reset: dict
    last_step: int


def read_thermo(folder, resets):
    """The Thermo of the run in `folder`, whose resets made were at the steps `resets`.
    ValueError unless the running sums' sample count holds steps 0..n at every row n (the
    running mean of the step number, nacc2, is n/2)."""
    names, rows = parse_thermo(Path(folder) / LOG)
    column = {name: k for k, name in enumerate(names)}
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


def pair_ledger(folder, lg, kbb, nmax, resets, final_pairs, thermo):
    """{step: ball-ball elastic energy} and {step: cumulative ball-ball dashpot dissipation}
    (J), NaN at steps a sampled dump skipped; zero with a single ball."""
    if not lg["bb_dump"]:
        zero = dict.fromkeys(thermo.rows, 0.0)
        return zero, dict(zero)
    elastic, dissipated = pair_energies(folder, kbb, nmax, {step: r.pairs for step, r in resets.items()},
                                        lg["ledger"])
    elastic.setdefault(thermo.last_step, elastic_pair_energy(final_pairs, kbb))
    return defaultdict(lambda: math.nan, elastic), defaultdict(lambda: math.nan, dissipated)


def measured_terms(case, lg, thermo, pairs, resets, kbb):
    """The ledger's terms LIGGGHTS measures (column -> list over the rows, every energy_every-th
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
            reset, after = resets[step], elastic_pair_energy(resets[step].pairs, kbb)
            before = sums[col["ke"]] + elastic + sums[col["Ebw"]]
            removed += before - (kinetic + after + elastic_walls) + reset.work_gravity + reset.work_loads
            jump_gravity += reset.work_gravity
            jump_loads += reset.work_loads
            elastic = after
        if step % case.energy_every and step != thermo.last_step:
            continue
        ledger = lg["ledger"]
        terms["t"].append(step * case.dt)
        terms["kinetic"].append(kinetic)
        terms["elastic_ball_ball"].append(elastic)
        terms["elastic_ball_wall"].append(elastic_walls)
        terms["work_gravity"].append(sums[col["Wg"]] + jump_gravity if ledger else math.nan)
        terms["work_loads"].append(sums[col["Wl"]] + jump_loads if ledger else math.nan)
        terms["dissipated_damping"].append(sums[col["Dw"]] + dissipated_pairs[step] if ledger else math.nan)
        terms["removed_by_relaxation"].append(removed)
        if lg["rotation"]:
            terms["kinetic_rotational"].append(state[col["erot"]])
    return terms


def energy_ledger(case, lg, thermo, pairs, resets, kbb):
    """energy.csv's columns (scarab.energy.ledger_columns of the scene): the measured terms,
    nan for those LIGGGHTS does not measure (shear energy, friction and rolling losses), and
    balance_error, by scarab.energy.ledger_table as every peer's."""
    measured = measured_terms(case, lg, thermo, pairs, resets, kbb)
    return ledger_table(measured, ledger_columns(rotation=lg["rotation"], rolling=lg["rolling"]))


def unbalanced_ratio(case, thermo):
    """The equilibrium criterion at the last step, as the native solver reports it: None
    without an equilibrium stop or without an overlapping contact (the deck's 1e300)."""
    row = thermo.rows[thermo.last_step]
    if case.equilibrium is None or row[thermo.column["ncon"]] == 0:
        return None
    return float(row[thermo.column["ratio"]])


class LiggghtsAdapter(PeerAdapter):
    """Runs a case in LIGGGHTS-PUBLIC 3.8.0 (Debian package), double precision."""

    name = "liggghts"
    label = "LIGGGHTS"

    def check_supported(self, case):
        self.refuse_shared_gaps(case, "hooke/stiffness")
        template_values(case)  # walls, masses, relaxation schedule

    def profile(self, precision):
        if precision != "double":
            raise NotSupportedError(f"not supported by LIGGGHTS: precision {precision!r} (it computes in double)")
        return PROFILE

    def write_input(self, case, folder, ledger):
        values = template_values(case, ledger)
        write_inputs(folder, case, values)
        return values

    def arguments(self, values, ledger, procs):
        return deck_arguments()

    def check_log(self, folder, values, error=None):
        return deck_problem(folder, error, values["lg"]["box"])

    def version(self, profile, folder, timeout):
        return log_version(folder)

    def read_results(self, case, folder, values):
        lg = values["lg"]
        needed = ["positions.dump"] + (["contacts.dump"] if lg["bb_dump"] else []) + (["walls.dump"] if lg["walls"] else [])
        missing = [n for n in needed if not (folder / n).exists()]
        if missing:
            raise RunError(f"LIGGGHTS exited 0 but did not write {', '.join(missing)}; see {folder / LOG}")
        kbb = values["ball_ball"]["kn"]
        state = final_state(folder, case)
        final_pairs = single_block(folder / "contacts.dump") if lg["bb_dump"] else np.zeros((0, 6))
        position_of = {int(row[0]): row[2:5] for row in state}
        radius_of = dict(zip(case.ids.tolist(), case.radii.tolist()))
        walls = single_block(folder / "walls.dump") if lg["walls"] else np.zeros((0, 1))
        contacts = pair_contacts(final_pairs, position_of) + ball_wall_contacts(lg, walls, position_of, radius_of)
        resets = resets_made(folder, lg, case)
        thermo = read_thermo(folder, resets)
        pairs = pair_ledger(folder, lg, kbb, int(case.ids.max()), resets, final_pairs, thermo)
        log = (folder / LOG).read_text(errors="replace")
        return RunResult(
            ids=case.ids.copy(), positions=in_case_order(case, state, 2, 5),
            velocities=in_case_order(case, state, 5, 8), contacts=contacts_table(contacts, lg["rotation"]),
            energy=energy_ledger(case, lg, thermo, pairs, resets, kbb),
            trace=trace_table(folder, case, resets, state, thermo.last_step),
            spins=in_case_order(case, state, 11, 14) if lg["rotation"] else None,
            info={
                "steps": thermo.last_step,
                "unbalanced_ratio": unbalanced_ratio(case, thermo),
                "simulated_time": thermo.last_step * case.dt,
                "loop_s": sum(float(s) for s in re.findall(r"^Loop time of (\S+)", log, re.M)),
                "equilibrium_reached": re.search(r"^SCARAB_EQUILIBRIUM step \d+", log, re.M) is not None,
                "wall_ids": {w["id"]: w["name"] for w in lg["walls"]},
            },
        )
