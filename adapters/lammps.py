"""LAMMPS adapter: a case as a LAMMPS (29 Sep 2021, Debian's `lmp`) input deck, run, and read back.

Model in LAMMPS (GRANULAR package): `pair_style granular` with `hooke kn cn` and `damping
velocity` (Fn = kn delta + cn u, cn absolute in N s/m, u the approach speed), `limit_damping`
(Fn >= 0) unless the case's dashpot may pull; tangential `linear_nohistory 0 0` (no shear
force) or, where the case has shear springs, `linear_history kt 0 mu` (Ft = -kt xi capped at
mu |Fn|; no tangential dashpot: LAMMPS' is xgammat times the normal dashpot and acts while a
link slips too, which the native one does not, so a case with one is refused). Walls: `fix
wall/gran granular` with the ball-wall law, one fix a wall: `xplane/yplane/zplane lo NULL`
(or NULL hi) for walls normal to an axis, `wall/gran/region` on a `region plane` for the
others and for moving walls (`region ... move` with the wall's exact displacement as formulas of
`time`, lammps_family_decks.motion_formulas; the region's velocity is the displacement's
difference over the step, as the native contacts see it, and the deck's ledger takes the
wall's place and velocity and sums its work by parts, as LIGGGHTS' deck does); each keeps
(`contacts`) its force on every ball it touches. One atom type; masses are
exact as in LIGGGHTS (the same read_data formula, scarab.adapters.lammps_family_decks). Loads are
per-atom values as in LIGGGHTS, one `fix addforce` on all a ramp class: each ball's total force
of the class in `fix property/atom d_lfKx d_lfKy d_lfKz` (`set atom ID d_lfKx fx ...`), which the
atom-style variables read through `compute property/atom` (in this version they cannot name
d_lfKx themselves); no atom group a load (LAMMPS allows 32 groups).

Hertz contacts (scarab.hertz) are `hertz/material E eta nu` (Fn = kh sqrt(R* delta) delta, kh =
4/3 E*, R* and m* as natively, a wall R* = R, m* = m) with `damping tsuji`: c = alpha sqrt(m*
kh sqrt(R* delta)), the native c = 2 sqrt(5/6) beta sqrt(2 E* sqrt(R* delta) m*) when alpha =
sqrt(5) beta. (This LAMMPS has no `coeff_restitution` damping, which later versions added after
LIGGGHTS' and MFIX's.) Its two inputs are not the case's numbers, measured and read in its
source: `damping tsuji` takes a restitution cor and uses Tsuji's fit alpha(cor), a polynomial
(tsuji_alpha), so the deck gives the cor whose alpha is sqrt(5) beta (tsuji_coefficient; for e
= 1 the dashpot is `damping velocity` 0); pair granular's kh is 4/3 E / (2 (1 - nu^2)), but fix
wall/gran's is 4/3 E / (2 (1 - nu)), (1 + nu) times stiffer (a wall impact at nu = 0.3 ends 6.6e-6
m from the native one), so the walls get E / (1 + nu) (hertz_moduli: each the double whose kh is
the native one). Fix wall/gran also turns its cor into alpha at every init (each run but those
with `pre no`), not once: where relaxation resets run `run 0`, the wall fixes are defined again
before it (frictionless Hertz walls keep no history). The ledger's Hertz terms are 2/5 f_el
delta, f_el = kh sqrt(R*) delta^1.5 (lammps_family.PairSpring for the pairs, the walls in the
deck). Refused: Hertz contacts in a case with shear springs or friction (Mindlin's law, native and
in LIGGGHTS, is not mapped onto pair granular's `tangential mindlin` here yet), and an equilibrium stop with Hertz ball pairs (its indicator needs their elastic forces,
which pair granular does not report apart from the dashpot's, and the deck has no per-contact
arithmetic for K delta^1.5).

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

import numpy as np

from scarab import hertz
from scarab.errors import NotSupportedError
from scarab.schedule import schedule_of

from .base import Profile
from .context import case_context, exact_argument
from .lammps_family import NO_PAIRS, DeckAdapter, run_logged
from .lammps_family_decks import (
    common_deck_values, common_wall_values, contact_dump_values, deck_runs, motion_formulas, render_inputs,
    simulation_box, write_deck,
)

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
    if case.hertz and (shear or any(law["mu"] > 0.0 for _, law in laws)):
        raise NotSupportedError(
            f"not supported by {LABEL}: Hertz contacts in a case with shear springs or friction (a Hertz contact's "
            "tangential law is Mindlin's, which is not mapped onto pair granular's tangential mindlin yet; the "
            "native solver and LIGGGHTS run it)")
    if case.hertz and values["ball_ball"]["hertz"] and case.equilibrium is not None and case.n_balls > 1:
        raise NotSupportedError(
            f"not supported by {LABEL}: an equilibrium stop with Hertz ball-ball contacts (its indicator needs their "
            "elastic forces K delta^1.5, which pair granular does not report apart from the dashpot's, and the deck "
            "has no per-contact arithmetic)")
    if shear and case.moving_walls:
        raise NotSupportedError(
            f"not supported by {LABEL}: shear springs with moving walls (pair granular's tangential law takes "
            "the lever R, not R - overlap/2, at a wall contact: a ball dragged by a moving floor ends 5.8e-7 m from "
            "the native one, and a frictional packing under a moving lid parts from it, 1.7e-3 m on "
            "uniaxial_compression; frictionless moving-wall cases agree to 4e-13 m)")
    if shear and values["damping_may_pull"]:
        raise NotSupportedError(
            f"not supported by {LABEL}: damping_may_pull with shear springs (LAMMPS caps friction at mu |Fn|, "
            "the native solver at mu max(Fn, 0))")
    if shear and not np.allclose(case.inertias, SOLID_SPHERE * case.masses * case.radii ** 2, rtol=1e-14, atol=0.0):
        raise NotSupportedError(
            f"not supported by {LABEL}: moments of inertia other than a solid sphere's 2/5 m R^2 "
            "(nve/sphere fixes that one)")


def tsuji_alpha(cor):
    """alpha of LAMMPS' `damping tsuji` for its coefficient cor: Tsuji's fit, as fix wall/gran
    (29 Sep 2021) evaluates it with pow (pair granular's products give it within an ulp)."""
    return (1.2728 - 4.2783 * cor + 11.087 * math.pow(cor, 2) - 22.348 * math.pow(cor, 3) + 27.467 * math.pow(cor, 4)
            - 18.022 * math.pow(cor, 5) + 4.8218 * math.pow(cor, 6))


def tsuji_coefficient(restitution):
    """The `damping tsuji` coefficient whose alpha is sqrt(5) beta(e), LIGGGHTS' (the native)
    Hertz dashpot: the double nearest the root, alpha falling monotonically from 1.2728 at 0 and
    from above 4 at -0.3 to below 0 at 1.1 (its minimum is at 1.119)."""
    target = math.sqrt(5.0) * hertz.damping_ratio(restitution)
    low, high = -0.3, 1.1
    for _ in range(200):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if tsuji_alpha(middle) > target else (low, middle)
    return min((low, high), key=lambda cor: abs(tsuji_alpha(cor) - target))


def hertz_moduli(law):
    """(pair E, wall E) (Pa) to give LAMMPS for a Hertz law (context values): the doubles for
    which pair granular's kh = 4/3 / ((1 - nu^2)/E + (1 - nu^2)/E) and fix wall/gran's kh = E / (2
    (1 - nu)) 4/3 are the native 4/3 E / (2 (1 - nu^2)) (a wall: E / (1 + nu)), or the nearest."""
    nu, kh = law["nu"], law["kh"]
    guesses = (law["E"], law["E"] / (1.0 + nu))
    rules = (lambda e: 4.0 / 3.0 * (1.0 / ((1.0 - nu * nu) / e + (1.0 - nu * nu) / e)),
             lambda e: e / (2.0 * (1.0 - nu)) * (4.0 / 3.0))
    exact = [exact_argument(rule, kh, guess) for rule, guess in zip(rules, guesses)]
    return tuple(guess if found is None else found for found, guess in zip(exact, guesses))


def hertz_values(law):
    """What the deck's `hertz/material` of a Hertz law (context values) takes: E of the pairs
    and of the walls (hertz_moduli), nu, and its dashpot: `damping tsuji` with its coefficient
    (tsuji_coefficient), or `damping velocity` 0 for e = 1; None for a linear law."""
    if not law["hertz"]:
        return None
    pair, wall = hertz_moduli(law)
    tsuji = law["e"] < 1.0
    return dict(pair_E=pair, wall_E=wall, nu=law["nu"], damping="tsuji" if tsuji else "velocity",
                eta=tsuji_coefficient(law["e"]) if tsuji else 0.0)


def wall_values(case_walls, dt):
    """The deck's values of each wall (lammps_family_decks.common_wall_values), with `region`
    for a wall normal to no axis or moving (a region plane, moved by `region move` with its
    `motion_formulas`), else the plane's lo or hi, its position (the other None, NULL in the
    deck); force_column, the first of its three columns in a walls.dump row."""
    walls = common_wall_values(case_walls)
    for wall, w in zip(walls, case_walls):
        motion = w["motion"]
        region = w["axis"] is None or motion is not None
        wall.update(region=region, mesh=False, force_column=1 + 3 * (wall["k"] - 1),
                    lo=w["position"] if not region and w["sense"] > 0 else None,
                    hi=w["position"] if not region and w["sense"] < 0 else None,
                    motion=None if motion is None else motion_formulas(motion, w["normal"], dt))
    return walls


def template_values(case, ledger=True, bare_steps=None):
    """The template's variables: the case context plus `lm`, LAMMPS' derived values (those
    both decks take, lammps_family_decks.common_deck_values, and its own), the run's steps
    taken from scarab.schedule.schedule_of(case). Without `ledger` the ball-ball
    contacts are dumped every energy_every steps only (ids and distances: the elastic energy
    stays exact, the dashpot dissipation and so the balance become NaN). With `bare_steps`
    (an int) the bare deck: the case as a LAMMPS user would run it for that many steps (the
    same contact law, walls, ramps, skin and neighbour settings; none of the harness's
    computes, thermo columns, dumps, checks or resets)."""
    values = case_context(case)
    refusals(case, values)
    schedule = schedule_of(case)
    deck = common_deck_values(values, schedule, simulation_box(values["balls"], values["walls"], []), ledger,
                              bare_steps)
    checks, shear = schedule.checks(), deck["rotation"]
    walls = wall_values(values["walls"], values["dt"])
    deck.update(
        # the runs stop only at resets (and check there after the reset): fix halt checks inside them
        segments=deck_runs(schedule, {step for step in schedule.resets if schedule.is_check(step)}),
        check_every=schedule.check_every, first_check=checks[0] if len(checks) else 0,
        walls=walls, moving=[w for w in walls if w["motion"] is not None],
        history_walls=walls if bare_steps is None else [],  # each wall's own fix: walls.csv for every wall
        limit="" if values["damping_may_pull"] else " limit_damping",
        pair_hertz=hertz_values(values["ball_ball"]), wall_hertz=hertz_values(values["ball_wall"]),
        # fix wall/gran turns a tsuji coefficient into alpha at every init: define the walls again before one
        redefine_walls=values["ball_wall"]["hertz"] and values["ball_wall"]["e"] < 1.0,
        contacts="" if bare_steps is not None else " contacts",
        **contact_dump_values(ledger, values["energy_every"], (LOC_COLUMNS, LOCFMT_FAST),
                              (LOC_DISTANCES, LOCFMT_DISTANCES),
                              (LOC_COLUMNS + (LOC_SHEAR if shear else ""), LOCFMT_FULL + (" %.17g" * 3 if shear else ""))),
    )
    values["lm"] = deck
    return values


def render_deck(case, values=None):
    """(deck text, data file text) for `case`, from template_values(case) or `values`."""
    values = template_values(case) if values is None else values
    return render_inputs("lammps_deck.j2", values, "lm", code=LABEL, module="lammps", style="sphere", types=1)


def write_inputs(folder, case, values):
    """Write the deck and data.lmp of `values` into folder."""
    write_deck(folder, *render_deck(case, values))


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


def pair_contacts(rows, pairs, position_of, deck):
    """The ball-ball contacts of the final dump: (a, b, normal force N, overlap m, unit normal
    from a to b, shear force on a N), a < b; pair/local's p1-p3 are the shear force on i
    where the `deck`'s balls turn."""
    shear = deck["rotation"]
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
    exports_hertz = True
    exports_motion = True

    template_values = staticmethod(template_values)
    write_inputs = staticmethod(write_inputs)
    pair_reader = staticmethod(pair_reader)
    pair_contacts = staticmethod(pair_contacts)
