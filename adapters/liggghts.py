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
Hertz contacts (scarab.hertz) are `model hertz` (its dashpot is the native one, from
`coefficientRestitution`), both atom types of the Hertz law's `youngsModulus` and
`poissonsRatio` (so a case whose two kinds have different Hertz materials is refused), with
`hard_particles yes` above 1e9 Pa and `soft_particles yes` below 5e6 Pa (3.8.0 refuses such
moduli without them; it refuses nu < 0 and e <= 0.05 outright, so do we); the ledger's Hertz
terms are 2/5 f_el delta with f_el = 4/3 Y* sqrt(R*) delta^1.5 (R* from each pair's radii,
by id; walls in the deck with R* = R). An equilibrium stop with Hertz ball pairs is refused:
the deck's indicator sums kn delta over the pair/gran/local overlaps. A Hertz law with friction
is `model hertz tangential history` with its `coefficientFriction` (`tangential_damping off`):
Mindlin's kt = 8 Geff sqrt(R* delta), Geff the native G* (scarab.hertz), the native springs
(measured on hertz_oblique_impact: positions to 9e-19 m, velocities 7e-15 m/s, spins 9e-14
rad/s); LIGGGHTS has one Coulomb coefficient, so static_friction != friction is refused
(PeerAdapter.check_supported). The ledger's shear_stiffening, 1/2 (kt(n) - kt(n-1)) xi(n-1) .
xi(n) a step, needs each contact's shear stretch at consecutive steps, which the deck does not
dump, as it does not for elastic_shear and dissipated_friction (which a frictional balance
needs as well): the three are NaN, so is a frictional case's balance_error.
Moving walls (Wall.motion) are mesh walls moved by `fix move/mesh ... linear/variable`, whose
velocity formula of `time` is the wall's mean velocity over each step (motion_formulas), so that
at t_n the mesh is where the native solver puts the wall, knots inside steps included; the
mesh's velocity is what its contacts' dashpots and shear springs see, as natively. Measured
offset: the mesh has no velocity at the setup's force evaluation (t = 0), so a wall already
moving at t = 0 misses its dashpots' c_n v there (1e-10 m in the traces of a lid pressing
DEM-03's stack at 0.05 m/s); from rest it follows the native run to round-off. The deck's
ledger takes the wall's place and velocity into its wall terms and sums the work it does on the
balls by the trapezoidal rule, as natively (work_walls: summed by parts, F_n . (dp_n + dp_(n+1)) / 2
a step, the next step's displacement dp_(n+1) known from the schedule). LIGGGHTS has one
mesh fix for all mesh walls, which cannot tell their forces apart, so a moving wall must be the
only mesh wall (the others fixed and normal to an axis); other cases are refused.
Two atom types (1 = balls, 2 = walls) and `fix property/global ... peratomtypepair` give the
ball-ball and ball-wall contacts their own per-contact kn and cn. `limitForce on` clamps
Fn >= 0; it is switched off when the case has `damping_may_pull`. Masses are exact: the
density is the double for which LIGGGHTS' 4/3 pi r^3 rho gives m bit for bit (checked on the
dumped masses).
Loads are per-atom values (lammps_family_decks.load_values): per ramp class (the loads of one ramp
time) a `fix property/atom lfK vector` holds each ball's total force of the class, set ball by
ball (`set atom ID property/atom lfK fx fy fz`; 3.8.0 sets a new property/atom only after a run
has set it up, so a `run 0` comes first), and one `fix addforce` on all applies it times the
class's ramp factor (atom-style variables f_lfK[1..3]*v_frK). No atom group a load: LIGGGHTS
allows 32 groups, which capped a case at 30 loads when each load was one.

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
Wall force history (walls.csv): each primitive wall's stored force, and a lone mesh wall's,
summed over the balls in the deck (compute reduce) and printed on the thermo lines; several
mesh walls share one fix, whose sum cannot be split: their columns are NaN.
"""

import itertools
import math
import re
from pathlib import Path

import numpy as np

from scarab.errors import NotSupportedError, RunError
from scarab.schedule import schedule_of

from .base import Profile
from .context import case_context, plane_triangle
from .lammps_family import DeckAdapter, run_logged
from .lammps_family_decks import (
    AXES, common_deck_values, common_wall_values, contact_dump_values, deck_runs, motion_formulas, render_inputs,
    scene_bounds, simulation_box, write_deck,
)

EXECUTABLE = "liggghts"
PROFILE = Profile(EXECUTABLE, mpi=True)
LOG = "log.liggghts"
LABEL = "LIGGGHTS"
VERSION_LINE = re.compile(r"^LIGGGHTS \((Version [^,)]*)")
# ball-ball contact dumps: ids, force on i, overlap; and where the dashpot may pull or shear
# springs act, also both positions, to give the normal force its sign and direction
LOC_COLUMNS = "c_pgl[7] c_pgl[8] c_pgl[10] c_pgl[11] c_pgl[12] c_pgl[13]"
LOC_POSITIONS = " c_pgl[1] c_pgl[2] c_pgl[3] c_pgl[4] c_pgl[5] c_pgl[6]"
LOCFMT_FAST = "%.0f %.0f %.12g %.12g %.12g %.12g"
LOCFMT_FULL = "%.0f %.0f %.17g %.17g %.17g %.17g"
OVERLAP = 5  # the overlap's column in these rows
# without the ledger the periodic dump holds the overlaps alone (for the elastic energy); with
# Hertz ball pairs also the ids (their energy needs the pair's radii)
LOC_OVERLAPS, LOCFMT_OVERLAPS = "c_pgl[13]", "%.12g"
LOC_ID_OVERLAPS, LOCFMT_ID_OVERLAPS = "c_pgl[7] c_pgl[8] c_pgl[13]", "%.0f %.0f %.12g"


# ----------------------------------------------------------------------------- rendering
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


def is_mesh(wall):
    """Whether a wall (case_context's) is a mesh wall in the deck: it is not normal to an axis,
    or it moves (LIGGGHTS moves meshes, not primitive planes)."""
    return wall["axis"] is None or wall["motion"] is not None


def motion_refusals(case):
    """What LIGGGHTS' one mesh fix cannot tell apart: a moving wall is a mesh wall, and its
    force and work must be its own, so it must be the only mesh wall (the others normal to
    an axis and fixed)."""
    moving = case.moving_walls
    meshes = [w["name"] for w in case_context(case)["walls"] if is_mesh(w)]
    if moving and len(meshes) > 1:
        raise NotSupportedError(
            f"not supported by {LABEL}: wall {moving[0].name!r} moves, so it is a mesh wall, and all mesh walls "
            f"({', '.join(map(repr, meshes))}) share LIGGGHTS' one mesh fix, whose force on a ball cannot be split "
            "into theirs: a moving wall's work needs its own (a moving wall must be the only one, the others "
            "fixed and normal to an axis)")


def wall_values(case_walls, balls, box, reach, dt):
    """The deck's values of each wall (lammps_family_decks.common_wall_values): fixed walls
    normal to an axis are primitive planes at `position`; the others mesh walls of one
    triangle (an STL file, its `vertices`) covering the plane across the simulation `box`
    (low, high corners, m) and `reach` (m) beyond it, so also for a ball whose centre is a
    skin outside the box (a moving wall's as far again as it may travel); a moving wall also
    its `motion_formulas`. `force_fix`: the fix that stores the wall's force on the balls."""
    centre = 0.5 * np.add(*scene_bounds(balls, case_walls))
    walls = common_wall_values(case_walls)
    for wall, w in zip(walls, case_walls):
        mesh, motion = is_mesh(w), w["motion"]
        travel = 0.0 if motion is None else float(np.ptp(np.array([w["point"], *w["path"]]), axis=0).sum())
        wall.update(mesh=mesh, position=w["position"], force_fix="wm" if mesh else wall["id"],
                    vertices=mesh_triangle(w, centre, *box, reach + travel) if mesh else None,
                    motion=None if motion is None else motion_formulas(motion, w["normal"], dt))
    return walls


def history_walls(walls):
    """The walls whose force on the balls the thermo lines can carry, each wall's sum over
    balls of its fix's stored force: every primitive wall, and the mesh wall where there is
    only one (all mesh walls share one fix, whose sum does not tell them apart)."""
    meshes = [w for w in walls if w["mesh"]]
    return [w for w in walls if not w["mesh"] or len(meshes) == 1]


def force_fixes(walls):
    """The ids of the fixes whose stored forces walls.dump holds, in its column order: each
    primitive wall's own, then `wm`, the one fix of all mesh walls (LIGGGHTS allows one).
    Each wall gets `force_column`, the first of its three columns in a walls.dump row."""
    fixes = [w["id"] for w in walls if not w["mesh"]] + (["wm"] if any(w["mesh"] for w in walls) else [])
    for w in walls:
        w["force_column"] = 1 + 3 * fixes.index(w["force_fix"])
    return fixes


def run_segments(schedule):
    """The deck's runs (lammps_family_decks.deck_runs), stopping at every equilibrium check of
    `schedule`. Runs of the same gap that continue the run with an equilibrium check alone
    become one LIGGGHTS loop: kind "loop", count runs of gap steps from start to stop."""
    return merged_loops(deck_runs(schedule, set(schedule.checks())))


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


def contact_model_values(values, deck):
    """The normal model of the ball pairs and of the walls (`pair_model`, `wall_model`):
    hooke/stiffness, or hertz where the law is Hertz's; the model options (`pair_options`,
    `wall_options`): absolute damping (hooke/stiffness), the tangential dashpot, and the force
    limit Fn >= 0 unless the case's dashpot may pull; shear springs (tangential history, where
    the `deck`'s balls turn) and rolling resistance (cdt); `hertz`, the Hertz material (E,
    nu) both atom types get, or None."""
    tangential_damping = any(values[law]["ct"] > 0.0 for law in ("ball_ball", "ball_wall"))
    limit = "off" if values["damping_may_pull"] else "on"

    def model(law):
        if law["hertz"]:
            return "hertz", f"tangential_damping off limitForce {limit}"
        return "hooke/stiffness", f"absolute_damping on tangential_damping {'on' if tangential_damping else 'off'} " \
                                  f"limitForce {limit}"

    (pair_model, pair_options), (wall_model, wall_options) = model(values["ball_ball"]), model(values["ball_wall"])
    hertz = next((values[kind] for kind in ("ball_ball", "ball_wall") if values[kind]["hertz"]), None)
    return dict(
        tangential="history" if deck["rotation"] else "off",
        rolling_model=" rolling_friction cdt" if deck["rolling"] else "",
        pair_model=pair_model, pair_options=pair_options, wall_model=wall_model, wall_options=wall_options,
        hertz=hertz, restitution=[values[k]["e"] if values[k]["hertz"] else 1.0 for k in ("ball_ball", "ball_wall")],
    )


def hertz_refusals(case):
    """NotSupportedError for the Hertz cases the deck cannot express: two Hertz kinds of
    different materials (LIGGGHTS gives each atom type one material: balls and walls then
    both get the one), a negative Poisson's ratio or a restitution at or below 0.05 (3.8.0
    refuses them), and an equilibrium stop with Hertz ball pairs (the deck's indicator
    sums kn delta over the pair/gran/local overlaps; 3.8.0 has no per-contact arithmetic for
    K delta^1.5 with K from each pair's radii)."""
    laws = [law for law in (case.ball_ball, case.ball_wall) if law.hertz]
    if len({(law.young_modulus, law.poisson_ratio) for law in laws}) > 1:
        raise NotSupportedError(f"not supported by {LABEL}: Hertz ball-ball and ball-wall contacts of different "
                                "materials (each atom type has one Young's modulus and Poisson's ratio)")
    for law in laws:  # the ranges LIGGGHTS-PUBLIC 3.8.0's global_properties.cpp accepts
        if law.poisson_ratio < 0.0:
            raise NotSupportedError(f"not supported by {LABEL}: a negative Poisson's ratio ({law.poisson_ratio!r}; "
                                    "it takes 0 <= poissonsRatio <= 0.5)")
        if law.restitution <= 0.05:
            raise NotSupportedError(f"not supported by {LABEL}: restitution {law.restitution!r} (it takes 0.05 < "
                                    "coefficientRestitution <= 1)")
    if case.ball_ball.hertz and case.equilibrium is not None and case.n_balls > 1:
        raise NotSupportedError(f"not supported by {LABEL}: an equilibrium stop with Hertz ball-ball contacts (the "
                                "deck's indicator cannot sum their forces K delta^1.5 in 3.8.0)")


def contact_dumps(signed, ledger, energy_every, hertz):
    """lammps_family_decks.contact_dump_values of LIGGGHTS' dumps (see LOC_COLUMNS): with
    `signed` (a dashpot that may pull, or shear springs) also both positions, to give the
    normal force its sign and direction; without the ledger the periodic dump holds the
    overlaps alone (with `hertz` ball pairs, ids and overlaps). The final and post-reset dumps
    hold full rows with 17 digits, the positions always do."""
    positions, position_format = (LOC_POSITIONS, " %.17g" * 6) if signed else ("", "")
    overlaps = (LOC_ID_OVERLAPS, LOCFMT_ID_OVERLAPS) if hertz else (LOC_OVERLAPS, LOCFMT_OVERLAPS)
    return contact_dump_values(ledger, energy_every, (LOC_COLUMNS + positions, LOCFMT_FAST + position_format),
                               overlaps, (LOC_COLUMNS + positions, LOCFMT_FULL + position_format))


def template_values(case, ledger=True, bare_steps=None):
    """The template's variables: the case context plus `lg`, LIGGGHTS' derived values (those
    both decks take, lammps_family_decks.common_deck_values, and its own), the run's steps
    taken from `scarab.schedule.schedule_of(case)`.

    Without `ledger` only the ball-ball overlaps are dumped, every energy_every steps (the
    per-step contact dump is most of a run's cost): elastic energies stay exact, the
    ball-ball dashpot dissipation and so the balance become NaN.
    With `bare_steps` (an int) the values render the bare deck: the case as a LIGGGHTS user
    would run it for that many steps, with the harness's contact model, walls, gravity and
    load ramps, skin and neighbour settings, and no harness computes, thermo columns, dumps,
    equilibrium checks or relaxation resets: the anchor of the harness's cost."""
    hertz_refusals(case)
    motion_refusals(case)
    values = case_context(case)
    balls = values["balls"]
    schedule = schedule_of(case)
    box = simulation_box(balls, values["walls"], [w for w in values["walls"] if is_mesh(w)])
    deck = common_deck_values(values, schedule, box, ledger, bare_steps)
    walls = wall_values(values["walls"], balls, box, max(b["r"] for b in balls) + deck["skin"], values["dt"])
    mesh_walls = [w for w in walls if w["mesh"]]
    deck.update(
        segments=run_segments(schedule), walls=walls, mesh_walls=mesh_walls, force_fixes=force_fixes(walls),
        moving=[w for w in walls if w["motion"] is not None],
        history_walls=history_walls(walls),
        # with mesh walls the box is fixed: a ball leaving it (and the triangles) is lost, an error
        boundary="f f f" if mesh_walls else "m m m",
        store_force="" if bare_steps is not None else " store_force yes",
        **contact_model_values(values, deck),
        **contact_dumps(values["damping_may_pull"] or deck["rotation"], ledger, values["energy_every"],
                        values["ball_ball"]["hertz"]),
    )
    values["lg"] = deck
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
    return render_inputs("liggghts_deck.j2", values, "lg", code=LABEL, module="liggghts", style="granular", types=2)


def write_inputs(folder, case, values):
    """Write the deck, data.lmp and the mesh walls' STL files of `values` into folder."""
    write_deck(folder, *render_deck(case, values))
    for wall in values["lg"]["mesh_walls"]:
        (Path(folder) / f"{wall['id']}.stl").write_text(stl_triangle(wall["id"], wall["vertices"], wall["normal"]))


# ----------------------------------------------------------------------------- running
def run_deck(folder, timeout, deck="deck", procs=1):
    """Run `liggghts -in deck` in folder (on `procs` MPI processes through mpirun if more than
    one), for decks run outside the adapter (benchmarks' bare decks); RunError as the adapter
    raises it. Returns the wall-clock seconds."""
    return run_logged(PROFILE, LOG, LABEL, folder, timeout, deck, procs)


def explain_lost_ball(error, box):
    """The RunError `error` (or None), said plainly if LIGGGHTS lost atoms: with mesh walls the
    box is fixed and their triangles cover only it, so a ball that leaves it must stop the run."""
    if "Lost atoms" not in str(error):
        return error
    bounds = ", ".join(f"{c} {box[c + 'lo']!r} to {box[c + 'hi']!r}" for c in AXES)
    return RunError(f"{error}; a ball left LIGGGHTS' simulation box ({bounds} m), which is fixed where "
                    "there are mesh walls: their triangles end just beyond it")


# ----------------------------------------------------------------------------- reading
def normal_force(rows):
    """Normal force (N) of each ball-ball contact row of a local dump: |F| where the force
    is normal and cannot pull, else its signed normal part -F_i . (x_j - x_i) / |x_j - x_i|
    (rows then hold positions)."""
    force = rows[:, 2:5]
    if rows.shape[1] < 12:
        return np.sqrt(np.einsum("ij,ij->i", force, force))
    d = rows[:, 9:12] - rows[:, 6:9]
    return -np.einsum("ij,ij->i", force, d) / np.linalg.norm(d, axis=1)


def pair_rows(rows):
    """Pair rows (scarab.adapters.lammps_family) of LIGGGHTS' ball-ball contact dump rows:
    ids, normal force, overlap; of overlaps alone (the dump without the ledger), nan but
    the overlap; of ids and overlaps (the same, Hertz pairs), nan for the force."""
    if rows.shape[1] == 1:
        return np.column_stack([np.full((len(rows), 3), math.nan), rows[:, 0]])
    if rows.shape[1] == 3:
        return np.column_stack([rows[:, :2], np.full(len(rows), math.nan), rows[:, 2]])
    return np.column_stack([rows[:, 0], rows[:, 1], normal_force(rows), rows[:, OVERLAP]])


def pair_contacts(rows, pairs, position_of):
    """The ball-ball contacts of full contact rows (contacts.dump) that overlap or carry
    force, their pair rows `pairs` (pair_reader's: a, b, normal force, overlap): (a, b,
    normal force N, overlap m, unit normal from a to b, shear force on a N), a < b; the shear
    force is the force on a less its normal part."""
    out = []
    for row, pair in zip(rows, pairs):
        i, j = int(row[0]), int(row[1])
        fn, overlap = float(pair[2]), float(pair[3])
        if not (fn > 0.0 or overlap > 0.0):
            continue
        a, b = min(i, j), max(i, j)
        d = position_of[b] - position_of[a]
        normal = d / math.sqrt(float(d @ d))
        on_a = row[2:5] if a == i else -row[2:5]
        out.append((a, str(b), fn, overlap, normal, on_a - (on_a @ normal) * normal))
    return out


class LiggghtsAdapter(DeckAdapter):
    """Runs a case in LIGGGHTS-PUBLIC 3.8.0 (Debian package), double precision."""

    name = "liggghts"
    label = LABEL
    program = PROFILE
    log = LOG
    version_line = VERSION_LINE
    derived = "lg"
    friction_model = "hooke/stiffness"
    mindlin_model = "model hertz tangential history"
    exports_hertz = True
    exports_motion = True

    template_values = staticmethod(template_values)
    write_inputs = staticmethod(write_inputs)

    def check_log(self, folder, values, error=None):
        """DeckAdapter.check_log, saying plainly that a lost ball left the deck's box."""
        return explain_lost_ball(super().check_log(folder, values, error), values["lg"]["box"])

    def pair_reader(self, case):
        return pair_rows

    def pair_contacts(self, rows, pairs, position_of, deck):
        return pair_contacts(rows, pairs, position_of)
