"""LAMMPS adapter: a case as a LAMMPS (29 Sep 2021, Debian's `lmp`) input deck, run, and read back.

Model in LAMMPS (GRANULAR package): `pair_style granular` with `hooke kn cn` and `damping
velocity` (Fn = kn delta + cn u, cn absolute in N s/m, u the approach speed), `limit_damping`
(Fn >= 0) unless the case's dashpot may pull; tangential `linear_nohistory 0 0` (no shear
force) or, where the case has shear springs, `linear_history kt 0 mu` (Ft = -kt xi capped at
mu |Fn|; no tangential dashpot: LAMMPS' is xgammat times the normal dashpot and acts while a
link slips too, which the native one does not, so a case with one is refused). Walls: `fix
wall/gran granular` with the ball-wall law, one fix a wall: `xplane/yplane/zplane lo NULL`
(or NULL hi) for walls normal to an axis, `wall/gran/region` on a `region plane` for the
others; each keeps (`contacts`) its force on every ball it touches. One atom type; masses are
exact as in LIGGGHTS (the same read_data formula, scarab.adapters.lammps_family). Loads are
per-atom values as in LIGGGHTS, one `fix addforce` on all a ramp class: each ball's total force
of the class in `fix property/atom d_lfKx d_lfKy d_lfKz` (`set atom ID d_lfKx fx ...`), which the
atom-style variables read through `compute property/atom` (in this version they cannot name
d_lfKx themselves); no atom group a load (LAMMPS allows 32 groups).

Time semantics. `nve/sphere` is velocity Verlet with the force of step n computed after the
first half kick, with v_(n-1/2), as in LIGGGHTS: the native leapfrog sequence up to round-off.
Unlike LIGGGHTS 3.8.0, `run N pre no` still recomputes the forces (Verlet::setup_minimal), with
the whole-step velocity v_n instead of v_(n-1/2), which would change the dashpot force of the
step a run continues from. So the deck does not stop for equilibrium checks: `fix halt` checks
scarab.schedule's criterion inside the run at the schedule's steps and ends it there. The runs
stop only at relaxation resets, which set v = 0 and recompute the forces anyway (the check of a
reset step is made after it, as natively), and at the end.

Energy ledger (energy.csv): as LIGGGHTS' (scarab.adapters.liggghts' docstring), the same deck
variables: kinetic, wall elastic energy, wall dashpot dissipation and the work of gravity and
loads summed inside LAMMPS (compute reduce of atom variables, fix ave/time running sums), the
resets' terms from their dumps. The ball-ball terms come from a contact dump (every step with
the ledger, every energy_every steps without): LAMMPS 29 Sep 2021 has no per-contact arithmetic
in a deck (no local-style variables; compute reduce sums one column of a local compute) and its
granular pair styles tally no energy, and an overlap R_i + R_j - r needs each pair's radii, which
no local compute gives. The dump holds the ids, the distance r (%.17g: the overlap is then LAMMPS'
own to the bit) and the signed normal force (pair/local `force`, %.12g). The equilibrium
criterion's sum of overlaps is made in the deck: sum_i R_i c_i - sum r (c_i the contacts of
ball i, compute contact/atom).
"""

import math
import re
from pathlib import Path

import numpy as np

from scarab.errors import NotSupportedError
from scarab.schedule import schedule_of

from .base import Profile
from .context import case_context
from .lammps_family import (
    AXES, NO_PAIRS, DeckAdapter, data_ball_values, gravity_values, load_values,
    reset_values, run_logged, simulation_box,
)
from .templating import environment

EXECUTABLE = "lmp"
PROFILE = Profile(EXECUTABLE, mpi=True)
LOG = "log.lammps"
LABEL = "LAMMPS"
VERSION_LINE = re.compile(r"^LAMMPS \(([^)]*)\)")
# ball-ball contact dumps: ids, distance, signed normal force; the final and post-reset ones
# also the shear force on i where there are shear springs
LOC_COLUMNS = "c_pp[1] c_pp[2] c_pl[1] c_pl[2]"
LOC_SHEAR = " c_pl[3] c_pl[4] c_pl[5]"
LOCFMT_FAST = "%.0f %.0f %.17g %.12g"
LOCFMT_FULL = "%.0f %.0f %.17g %.17g"
LOC_DISTANCES, LOCFMT_DISTANCES = "c_pp[1] c_pp[2] c_pl[1]", "%.0f %.0f %.17g"  # without the ledger
SOLID_SPHERE = 0.4  # LAMMPS' nve/sphere: I = 0.4 m R^2


# ----------------------------------------------------------------------------- rendering
def refusals(case, values):
    """NotSupportedError for what the deck cannot express (beyond the peers' shared gaps)."""
    laws = [(kind, values[kind]) for kind in ("ball_ball", "ball_wall")]
    for kind, law in laws:
        if law["mur"] > 0.0:
            raise NotSupportedError(
                f"not supported by {LABEL}: {kind} rolling_friction (the native constant directional torque has no "
                "counterpart in pair granular, whose `rolling sds` is a spring-dashpot-slider)")
        if law["ct"] > 0.0:
            raise NotSupportedError(
                f"not supported by {LABEL}: {kind} tangential_damping (LAMMPS' tangential dashpot is xgammat times "
                "the normal one and also acts while a link slips; the native one acts only while it sticks)")
    shear = any(law["kt"] > 0.0 for _, law in laws)
    if shear and values["damping_may_pull"]:
        raise NotSupportedError(
            f"not supported by {LABEL}: damping_may_pull with shear springs (LAMMPS caps friction at mu |Fn|, "
            "the native solver at mu max(Fn, 0))")
    if shear and not np.allclose(case.inertias, SOLID_SPHERE * case.masses * case.radii ** 2, rtol=1e-14, atol=0.0):
        raise NotSupportedError(
            f"not supported by {LABEL}: moments of inertia other than a solid sphere's 2/5 m R^2 "
            "(nve/sphere fixes that one)")


def wall_values(case_walls):
    """The deck's values of each wall, numbered k = 1.. with fix id wk: for a wall normal to an
    axis the plane's letter and lo/hi (its position, None, NULL in the deck, on the other side); a
    region plane for the others. `terms` lists (axis letter, column 1-3, normal component) of
    the normal's non-zero components; force_column, the first of its three columns in a
    walls.dump row."""
    walls = []
    for k, w in enumerate(case_walls, 1):
        region = w["axis"] is None
        walls.append(dict(
            k=k, id=f"w{k}", name=w["name"], region=region, mesh=False, point=w["point"], normal=w["normal"],
            letter=None if region else AXES[w["axis"]],
            lo=w["position"] if not region and w["sense"] > 0 else None,
            hi=w["position"] if not region and w["sense"] < 0 else None,
            offset=float(np.dot(w["point"], w["normal"])),
            terms=[(AXES[c], c + 1, w["normal"][c]) for c in range(3) if w["normal"][c] != 0.0],
            force_column=1 + 3 * (k - 1),
        ))
    return walls


def run_segments(schedule):
    """The deck's runs: from the start to each relaxation reset and on to the end (dicts with
    start, stop, gap = stop - start steps, reset: its number from 1 or 0, check: whether the
    reset's step is an equilibrium check, made after the reset)."""
    number = {step: j for j, step in enumerate(schedule.resets, 1)}
    stops = sorted(set(number) | {schedule.end})
    return [dict(start=start, stop=stop, gap=stop - start, reset=number.get(stop, 0),
                 check=stop in number and schedule.is_check(stop))
            for start, stop in zip([0] + stops[:-1], stops)]


def template_values(case, ledger=True, bare_steps=None):
    """The template's variables: the case context plus `lm`, LAMMPS' derived values, the run's
    steps taken from scarab.schedule.schedule_of(case). Without `ledger` the ball-ball
    contacts are dumped every energy_every steps only (ids and distances: the elastic energy
    stays exact, the dashpot dissipation and so the balance become NaN). With `bare_steps`
    (an int) the bare deck: the case as a LAMMPS user would run it for that many steps (the
    same contact law, walls, ramps, skin and neighbour settings; none of the harness's
    computes, thermo columns, dumps, checks or resets)."""
    values = case_context(case)
    refusals(case, values)
    dt, balls = values["dt"], values["balls"]
    schedule = schedule_of(case)
    low, high = simulation_box(balls, values["walls"], [])
    checks = schedule.checks()
    values["lm"] = dict(
        n_end=schedule.end, n_ramp=schedule.ramps_end, resets=reset_values(schedule), segments=run_segments(schedule),
        check_every=schedule.check_every, first_check=checks[0] if len(checks) else 0,
        walls=wall_values(values["walls"]), **gravity_values(values["gravity"]["g"]), half_dt=0.5 * dt,
        loads=load_values(values["loads"]), skin=0.25 * min(b["r"] for b in balls),
        balls=data_ball_values(balls),
        box={f"{c}{end}": float(corner[i]) for end, corner in (("lo", low), ("hi", high)) for i, c in enumerate(AXES)},
        limit="" if values["damping_may_pull"] else " limit_damping",
        contacts="" if bare_steps is not None else " contacts",
        bare=bare_steps is not None, bare_steps=bare_steps, ledger=ledger, bb_dump=len(balls) > 1,
        rotation=any(values[law]["kt"] > 0.0 for law in ("ball_ball", "ball_wall")), rolling=False,
        loc_every=1 if ledger else values["energy_every"],
        loc_dump_columns=LOC_COLUMNS if ledger else LOC_DISTANCES,
        loc_dump_format=LOCFMT_FAST if ledger else LOCFMT_DISTANCES,
    )
    shear = values["lm"]["rotation"]
    values["lm"].update(loc_columns=LOC_COLUMNS + (LOC_SHEAR if shear else ""),
                        locfmt_full=LOCFMT_FULL + (" %.17g %.17g %.17g" if shear else ""))
    return values


def render_deck(case, values=None):
    """(deck text, data file text) for `case`, from template_values(case) or `values`."""
    values = template_values(case) if values is None else values
    env = environment()
    deck = re.sub(r"\n{3,}", "\n\n", env.get_template("lammps_deck.j2").render(**values))
    data = env.get_template("lammps_data.j2").render(
        code=LABEL, module="lammps", style="sphere", types=1, name=values["name"], balls=values["lm"]["balls"],
        box=values["lm"]["box"])
    return deck, data


def write_inputs(folder, case, values):
    """Write the deck and data.lmp of `values` into folder."""
    deck, data = render_deck(case, values)
    (Path(folder) / "deck").write_text(deck)
    (Path(folder) / "data.lmp").write_text(data)


# ----------------------------------------------------------------------------- running
def run_deck(folder, timeout, deck="deck", procs=1):
    """Run `lmp -in deck` in folder (on `procs` MPI processes through mpirun if more than one),
    for decks run outside the adapter (benchmarks' bare decks); RunError as the adapter
    raises it. Returns the wall-clock seconds."""
    return run_logged(PROFILE, LOG, LABEL, folder, timeout, deck, procs)


# ----------------------------------------------------------------------------- reading
def pair_reader(case):
    """A function making LAMMPS' ball-ball contact dump rows (ids, distance r, normal force
    if dumped) pair rows (scarab.adapters.lammps_family): the overlap is R_i + R_j - r, as
    LAMMPS computes it."""
    radius = np.zeros(int(case.ids.max()) + 1)
    radius[case.ids] = case.radii

    def pair_rows(rows):
        if not len(rows):
            return NO_PAIRS
        i, j = rows[:, 0].astype(np.int64), rows[:, 1].astype(np.int64)
        fn = rows[:, 3] if rows.shape[1] > 3 else np.full(len(rows), math.nan)
        return np.column_stack([rows[:, 0], rows[:, 1], fn, (radius[i] + radius[j]) - rows[:, 2]])

    return pair_rows


def pair_contacts(rows, pairs, position_of, shear):
    """The ball-ball contacts of the final dump: (a, b, normal force N, overlap m, unit normal
    from a to b, shear force on a N), a < b; pair/local's p1-p3 are the shear force on i."""
    out = []
    for row, pair in zip(rows, pairs):
        i, j = int(row[0]), int(row[1])
        a, b = min(i, j), max(i, j)
        d = position_of[b] - position_of[a]
        on_i = row[4:7] if shear else np.zeros(3)
        out.append((a, str(b), float(pair[2]), float(pair[3]), d / math.sqrt(float(d @ d)),
                    on_i if a == i else -on_i))
    return out


class LammpsAdapter(DeckAdapter):
    """Runs a case in LAMMPS (Debian's 29 Sep 2021 build with GRANULAR), double precision."""

    name = "lammps"
    label = LABEL
    program = PROFILE
    log = LOG
    version_line = VERSION_LINE
    derived = "lm"
    friction_model = "pair granular linear_history"

    def template_values(self, case, ledger=True):
        return template_values(case, ledger)

    def write_inputs(self, folder, case, values):
        write_inputs(folder, case, values)

    def pair_reader(self, case):
        return pair_reader(case)

    def pair_contacts(self, rows, pairs, position_of, derived):
        return pair_contacts(rows, pairs, position_of, derived["rotation"])
