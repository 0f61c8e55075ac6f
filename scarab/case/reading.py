"""Reading a case file into the data model, validating it completely: `load_case`.

Every table is read with `scarab.tomlschema.Table`, whose accessors check each key's type
and range; this module adds the rules between keys and tables (ids that exist, unique
names, friction with a shear spring, what a bond glues) and runs the checks of the whole
case (`scarab.case.geometry`, `scarab.case.checks`). Tables are read in a fixed order, so
that a file with several problems always reports the same first one.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np

from ..codenames import peer_names
from ..hertz import DAMPING_FITS
from ..tomlschema import Table, shown
from .balls import read_balls
from .checks import check_rates, check_resets, check_resources, check_steps, ramp_times
from .files import read_tables
from .geometry import check_initial_overlaps, check_inside_walls, check_spread, touching, wall_normal
from .model import (
    BALL_QUANTITIES, METRIC_NAMES, PERTURBATIONS, PRECISION_NAMES, QUANTITIES, SCENE_QUANTITIES, STATISTICS_MEASURES,
    VECTOR_QUANTITIES, Bonds, Case, ContactLaw, EquilibriumStop, Load, Ramp, Reference, Relaxation, StabilityLimits,
    Statistics, SweepGrid, Tolerances, Wall, WallMotion,
)


def load_case(path):
    """Read and validate a case file; raise CaseError on any problem."""
    path = Path(path)
    data, origins, sha256 = read_tables(path)
    return _build(path, sha256, Table(path, "", data, origins))


def _build(path, sha256, root):
    meta = root.table("case", required=True)
    name = meta.name("name", required=True)
    description = meta.string("description", "")
    meta.finish()

    balls = read_balls(root.table("balls", required=True))
    ids = balls.ids
    walls = tuple(_read_wall(t) for t in root.tables("walls"))
    _check_unique([w.name for w in walls], root.key("walls"), "wall name", root.error_at)

    contact = root.table("contact", required=True)
    ball_ball = _read_law(contact.table("ball_ball", required=True))
    ball_wall = _read_law(contact.table("ball_wall")) if contact.has("ball_wall") else ball_ball
    damping_may_pull = contact.boolean("damping_may_pull", False)
    contact.finish()

    gravity = root.table("gravity")
    if gravity is None:
        gravity_ramp = Ramp(np.zeros(3), 0.0)
    else:
        gravity_ramp = Ramp(
            np.array(gravity.vector("acceleration", required=True)),
            gravity.number("ramp_time", 0.0, minimum=0.0),
        )
        gravity.finish()
    loads = tuple(_read_load(t, ids) for t in root.tables("loads"))

    control = root.table("control", required=True)
    dt = control.number("dt", required=True, positive=True)
    end_time = control.number("end_time", required=True, positive=True)
    if end_time < dt:
        raise control.error("end_time", f"must be at least one step (dt = {dt!r} s), got {end_time!r}")
    check_steps(end_time, dt, ramp_times(gravity_ramp, loads), root.error_at)
    max_overlap = control.number("max_initial_overlap", 1e-9, minimum=0.0)
    control.finish()

    relaxation = _read_relaxation(root.table("relaxation"), dt, end_time)
    equilibrium = _read_equilibrium(root.table("equilibrium"))
    bonds_table = root.table("bonds")

    output = root.table("output")
    output = output if output is not None else root.child("output", {})
    trace_balls = tuple(output.integers("trace_balls", []))
    _check_ids_exist(trace_balls, ids, output, "trace_balls")
    trace_every = output.integer("trace_every", 1, minimum=1)
    energy_every = output.integer("energy_every", 10, minimum=1)
    vtk_every = output.integer("vtk_every", None, minimum=1)
    output.finish()

    references = tuple(_read_reference(t, ids, walls) for t in root.tables("references"))
    tolerances = _read_tolerances(root.table("tolerances"))
    stability = _read_stability(root.table("stability"))
    sweep = _read_sweep(root.table("sweep"))
    statistics = _read_statistics(root.table("statistics"), walls, len(ids))
    root.finish()

    case = Case(
        name=name, description=description, path=path, sha256=sha256,
        **balls.fields(), walls=walls, ball_ball=ball_ball, ball_wall=ball_wall, damping_may_pull=damping_may_pull,
        gravity=gravity_ramp, loads=loads, dt=dt, end_time=end_time,
        max_initial_overlap=max_overlap, relaxation=relaxation, equilibrium=equilibrium, bonds=None,
        trace_balls=trace_balls, trace_every=trace_every, energy_every=energy_every, vtk_every=vtk_every,
        references=references, tolerances=tolerances, stability=stability, sweep=sweep, statistics=statistics,
    )
    check_spread(case, root.error_at)
    check_inside_walls(case, root.error_at)
    check_initial_overlaps(case, root.error_at)
    if bonds_table is not None:
        case = dataclasses.replace(case, bonds=_read_bonds(bonds_table, case))
    _check_motion(case, root.error_at)
    check_rates(case, root.error_at)
    check_resources(case, root.error_at)
    for array in balls.fields().values():
        array.setflags(write=False)  # a case is input: no run may change it
    return case


def _read_wall(table):
    """A wall from its name and three points (its normal: `geometry.wall_normal`), and its
    motion, if it moves."""
    name = table.name("name", required=True)
    points = np.array(table.vectors("points", count=3, required=True))
    normal = wall_normal(points, table.error)
    motion = _read_motion(table)
    table.finish()
    return Wall(name, points[0], normal, motion)


def _read_motion(table):
    """A wall's translation: `velocity = [vx, vy, vz]` (m/s, constant from t = 0), or
    `velocity_schedule = [[t, vx, vy, vz], ...]` (s, m/s: piecewise linear between the rows,
    the first at t = 0, the times ascending, held at the last row's after it); None if the
    wall has neither."""
    if table.has("velocity") and table.has("velocity_schedule"):
        raise table.error("velocity_schedule", "give either velocity (constant) or velocity_schedule, not both")
    if table.has("velocity"):
        velocity = np.array([table.vector("velocity")])
        return None if not np.any(velocity) else WallMotion(np.zeros(1), velocity)
    if not table.has("velocity_schedule"):
        return None
    rows = table.raw("velocity_schedule")
    if not isinstance(rows, list) or not rows or not all(isinstance(r, list) and len(r) == 4 for r in rows):
        raise table.error("velocity_schedule", f"must be a non-empty list of rows [t, vx, vy, vz] (s, m/s), "
                                               f"got {shown(rows)}")
    knots = np.array([[table.check_number(f"velocity_schedule[{i}][{c}]", v) for c, v in enumerate(row)]
                      for i, row in enumerate(rows)])
    if knots[0, 0] != 0.0:
        raise table.error("velocity_schedule[0][0]", f"the first row is at t = 0, got {knots[0, 0]!r} s")
    later = np.flatnonzero(np.diff(knots[:, 0]) <= 0.0)
    if later.size:
        k = int(later[0]) + 1
        raise table.error(f"velocity_schedule[{k}][0]", f"times must ascend: {knots[k, 0]!r} s follows "
                                                       f"{knots[k - 1, 0]!r} s")
    if not np.any(knots[:, 1:]):
        return None
    return WallMotion(knots[:, 0].copy(), knots[:, 1:].copy())


def _check_motion(case, error):
    """A wall's schedule rows at least a step apart, and no wall moving half the smallest radius
    in one step; and what moving walls cannot be combined with: the paper's relaxation (its
    resets put the balls at mean positions the walls have left), an equilibrium stop while a
    wall keeps moving, bonds, and tangential dashpots on the walls (whose work on a moving wall
    the ledger does not book yet)."""
    smallest = float(case.radii.min())
    for i, wall in enumerate(case.walls):
        if wall.motion is None:
            continue
        key = f"walls[{i}]." + ("velocity" if len(wall.motion.times) == 1 else "velocity_schedule")
        close = np.flatnonzero(np.diff(wall.motion.times) < case.dt)
        if close.size:
            k = int(close[0]) + 1
            raise error(f"walls[{i}].velocity_schedule[{k}][0]",
                        f"rows must be at least one step apart (control.dt = {case.dt!r} s): {wall.motion.times[k]!r} s "
                        f"follows {wall.motion.times[k - 1]!r} s")
        fastest = float(np.max(np.linalg.norm(wall.motion.velocities, axis=1)))
        if not fastest * case.dt <= 0.5 * smallest:
            raise error(key, f"wall {wall.name!r} moves up to {fastest:.6g} m/s, {fastest * case.dt:.6g} m a step of "
                             f"dt = {case.dt!r} s: more than half the smallest radius ({smallest!r} m), which no "
                             "contact can follow; lower its speed or dt")
        if case.relaxation is not None:
            raise error(key, f"wall {wall.name!r} moves: the [relaxation] resets (mean positions, zero velocities) "
                             "are for fixed walls; remove one of the two")
        if case.equilibrium is not None and not wall.motion.settles:
            raise error(key, f"wall {wall.name!r} never comes to rest, so the [equilibrium] stop cannot come: end "
                             "its velocity_schedule with a row of zero velocity, or remove [equilibrium]")
        if case.bonds is not None:
            raise error(key, f"wall {wall.name!r} moves: bonds in a case with moving walls are not supported yet")
        if case.ball_wall.tangential_damping > 0.0:
            raise error(key, f"wall {wall.name!r} moves: tangential dashpots on ball-wall contacts "
                             "(contact.ball_wall.tangential_damping) are not supported with moving walls yet")


LAW_MODELS = ("linear", "hertz")
LINEAR_ONLY = ("normal_stiffness", "normal_damping", "shear_stiffness", "tangential_damping",
               "rolling_friction")  # keys a hertz table does not take
HERTZ_ONLY_BECAUSE = {  # why: what a hertz table has instead
    "normal_stiffness": "Hertz's normal stiffness comes from young_modulus and poisson_ratio",
    "normal_damping": "Hertz's dashpot comes from restitution",
    "shear_stiffness": "Mindlin's shear stiffness 8 G* sqrt(R* overlap) comes from young_modulus and "
                       "poisson_ratio (give friction for it)",
    "tangential_damping": "a Hertz contact has no tangential dashpot (LIGGGHTS' tangential_damping off)",
    "rolling_friction": "rolling resistance on Hertz contacts is not implemented",
}


def _read_law(table):
    model = table.string("model", "linear")
    if model not in LAW_MODELS:
        raise table.error("model", f"{shown(model)} is not a contact law: use one of {', '.join(LAW_MODELS)}")
    return _read_hertz(table) if model == "hertz" else _read_linear(table)


def _read_hertz(table):
    """A hertz table: the bodies' Young's modulus (Pa) and Poisson's ratio, the coefficient
    of restitution of LIGGGHTS' hertz dashpot (1: no dashpot) and the Coulomb coefficients
    of Mindlin's shear springs (friction 0 or absent: frictionless; static_friction, default
    friction, the limit a sticking link holds to)."""
    for key in LINEAR_ONLY:
        if table.has(key):
            raise table.error(key, f"is a linear law's, not a hertz contact's: {HERTZ_ONLY_BECAUSE[key]} (a hertz "
                                   "table takes young_modulus, poisson_ratio, restitution, friction, static_friction)")
    poisson = table.number("poisson_ratio", required=True)
    if not -1.0 < poisson < 0.5:
        raise table.error("poisson_ratio", f"must lie in (-1, 0.5) for an elastic solid, got {poisson!r}")
    restitution = table.number("restitution", 1.0, positive=True)
    if restitution > 1.0:
        raise table.error("restitution", f"must lie in (0, 1], got {restitution!r}")
    damping_fit = table.string("damping_fit", "liggghts")
    if damping_fit not in DAMPING_FITS:
        valid = "; ".join(f"{k!r}: {v}" for k, v in DAMPING_FITS.items())
        raise table.error("damping_fit", f"{shown(damping_fit)} is not a Hertz damping fit; valid: {valid}")
    friction, static = _coulomb(table, 0.0)
    if static is not None and friction == 0.0:
        raise table.error("static_friction", "needs friction > 0: a frictionless Hertz contact has no shear spring")
    law = ContactLaw(0.0, 0.0, friction=friction, static_friction=static, model="hertz",
                     young_modulus=table.number("young_modulus", required=True, positive=True),
                     poisson_ratio=poisson, restitution=restitution, damping_fit=damping_fit)
    table.finish()
    return law


def _coulomb(table, default):
    """(friction, static_friction or None) of a table: both >= 0, static_friction not below
    friction."""
    friction = table.number("friction", default, minimum=0.0)
    static = table.number("static_friction", None, minimum=0.0)
    if static is not None and friction is not None and static < friction:
        raise table.error("static_friction", f"{static!r} is below the sliding coefficient friction = {friction!r}")
    return friction, static


def _read_linear(table):
    shear = table.number("shear_stiffness", 0.0, minimum=0.0)
    friction, static = _coulomb(table, None)
    if shear > 0.0 and friction is None:
        raise table.error("friction", "is required with shear_stiffness: the Coulomb coefficient mu "
                          "(a large value for links that never slip)")
    if friction is not None and friction > 0.0 and shear == 0.0:
        raise table.error("shear_stiffness", "is required with friction: the shear spring (N/m) "
                          "that carries the tangential force until it slips")
    friction = friction or 0.0
    if static is not None and shear == 0.0:
        raise table.error("static_friction", "needs shear_stiffness: without a shear spring no link sticks")
    for key in ("tangential_damping", "rolling_friction"):
        if table.number(key, 0.0, minimum=0.0) > 0.0 and shear == 0.0:
            raise table.error(key, "needs shear_stiffness: without a shear spring the balls do not turn")
    law = ContactLaw(
        table.number("normal_stiffness", required=True, positive=True),
        table.number("normal_damping", 0.0, minimum=0.0),
        shear, friction, static,
        table.number("tangential_damping", 0.0, minimum=0.0),
        table.number("rolling_friction", 0.0, minimum=0.0),
    )
    table.finish()
    return law


def _read_load(table, ids):
    balls = table.integers("balls", required=True)
    if not balls:
        raise table.error("balls", "must list at least one ball id")
    _check_ids_exist(balls, ids, table, "balls")
    load = Load(
        np.array(table.vector("force", required=True)),
        table.number("ramp_time", 0.0, minimum=0.0),
        tuple(balls),
    )
    table.finish()
    return load


def _read_relaxation(table, dt, end_time):
    if table is None:
        return None
    start = table.number("average_from", required=True, minimum=0.0)
    resets = table.numbers("reset_at", required=True, minimum=0.0)
    table.finish()
    relaxation = Relaxation(start, tuple(resets))
    check_resets(relaxation, dt, end_time, table.error)
    return relaxation


def _read_equilibrium(table):
    if table is None:
        return None
    stop = EquilibriumStop(
        table.number("tolerance", required=True, positive=True),
        table.integer("check_every", 10, minimum=1),
    )
    table.finish()
    return stop


def _read_bonds(table, case):
    """`glue = "touching"` bonds every ball pair and ball-wall pair within
    max_initial_overlap of touching at the start; `pairs = [[id, id or wall], ...]` bonds
    the listed ones. `[[bonds.strength]]` entries give single bonds other strengths."""
    glue = table.string("glue", None)
    listed = table.raw("pairs", None)
    if (glue is None) == (listed is None):
        raise table.error("glue", 'give either glue = "touching" or pairs = [[id, id or wall name], ...]')
    if glue is not None:
        if glue != "touching":
            raise table.error("glue", f'{glue!r} is not known; valid: "touching"')
        pairs, walls = touching(case)
    else:
        if not isinstance(listed, list) or not listed:
            raise table.error("pairs", "must be a non-empty list of [ball id, ball id or wall name], "
                                       f"got {shown(listed)}")
        bonded = [_read_pair(table.child(table.key(f"pairs[{k}]"), {"pair": p}), case.ids, case.walls)
                  for k, p in enumerate(listed)]
        pairs, walls = _bond_indices(case, bonded, table)
    if len(pairs) + len(walls) == 0:
        raise table.error("glue", "nothing touches at the start: nothing to glue")
    count = len(pairs) + len(walls)
    tensile = np.full(count, table.number("tensile_strength", required=True, positive=True))
    shear = np.full(count, table.number("shear_strength", None, positive=True) or math.inf)
    keys = [(int(case.ids[a]), int(case.ids[b])) for a, b in pairs]
    keys += [(int(case.ids[a]), case.walls[w].name) for a, w in walls]
    for entry in table.tables("strength"):
        pair = _read_pair(entry, case.ids, case.walls)
        if pair not in keys and pair[::-1] not in keys:
            raise entry.error("pair", f"{list(pair)} is not bonded; bonded: {[list(k) for k in keys]}")
        k = keys.index(pair) if pair in keys else keys.index(pair[::-1])
        tensile[k] = entry.number("tensile_strength", tensile[k], positive=True)
        shear[k] = entry.number("shear_strength", None, positive=True) or shear[k]
        entry.finish()
    bonds = Bonds(
        pairs=pairs, walls=walls,
        normal_stiffness=table.number("normal_stiffness", required=True, positive=True),
        normal_damping=table.number("normal_damping", 0.0, minimum=0.0),
        shear_stiffness=table.number("shear_stiffness", 0.0, minimum=0.0),
        bending_stiffness=table.number("bending_stiffness", 0.0, minimum=0.0),
        twisting_stiffness=table.number("twisting_stiffness", 0.0, minimum=0.0),
        tensile_strength=tensile, shear_strength=shear,
    )
    table.finish()
    for array in (pairs, walls, tensile, shear):
        array.setflags(write=False)
    return bonds


def _bond_indices(case, bonded, table):
    """Index arrays of listed bonds ((ball id, ball id or wall name) tuples) of the [bonds]
    `table` (whose file errors name)."""
    names = case.wall_names()
    pairs = sorted({tuple(sorted(case.index_of([a, b]).tolist())) for a, b in bonded if not isinstance(b, str)})
    walls = sorted({(int(case.index_of([a])[0]), names.index(b)) for a, b in bonded if isinstance(b, str)})
    if any(a == b for a, b in pairs):
        raise table.error("pairs", "a ball cannot be bonded to itself")
    return np.array(pairs, dtype=int).reshape(-1, 2), np.array(walls, dtype=int).reshape(-1, 2)


def _read_stability(table):
    if table is None:
        return StabilityLimits()
    expect = table.string("expect", None)
    if expect not in (None, "stable", "unstable"):
        raise table.error("expect", f'{expect!r} is not known; valid: "stable", "unstable"')
    limits = StabilityLimits(
        overlap_fraction=table.number("overlap_fraction", StabilityLimits.overlap_fraction, positive=True),
        energy_error=table.number("energy_error", StabilityLimits.energy_error, positive=True),
        override_time_step_guard=table.boolean("override_time_step_guard", False),
        expect=expect,
    )
    table.finish()
    return limits


def _tolerance_values(table, defaults):
    """Every tolerance of `table` (a [tolerances] table or a peer's own), `defaults` for the rest."""
    values = {
        name: table.number(name, getattr(defaults, name), positive=True)
        for name in Tolerances.__dataclass_fields__ if name != "by_code"
    }
    table.finish()
    return dataclasses.replace(defaults, **values)


def _read_tolerances(table):
    """[tolerances], with [tolerances.NAME] overriding any of its keys for the code NAME alone
    (where a peer's discretisation differs, with the reason): every registered code but the
    native solver (scarab.codenames), YADE, LIGGGHTS and those of other packages."""
    if table is None:
        return Tolerances()
    peers = {code: table.table(code) for code in peer_names()}
    shared = _tolerance_values(table, Tolerances())
    by_code = {code: _tolerance_values(own, shared) for code, own in peers.items() if own is not None}
    return dataclasses.replace(shared, by_code=by_code)


def _read_sweep(table):
    if table is None:
        return None
    dt = table.numbers("dt", required=True, positive=True)
    precision = table.strings("precision", ["double"])
    for i, name in enumerate(precision):
        if name not in PRECISION_NAMES:
            raise table.error(f"precision[{i}]", f"{name!r} is not known; valid: {', '.join(PRECISION_NAMES)}")
    metric = table.string("metric", None)
    if metric is not None and metric not in METRIC_NAMES:
        raise table.error("metric", f"{metric!r} is not known; valid: {', '.join(METRIC_NAMES)}")
    damping = table.numbers("damping", None, minimum=0.0)
    grid = SweepGrid(tuple(dt), tuple(precision), metric, table.number("accuracy", None, positive=True),
                     tuple(damping) if damping else (None,))
    table.finish()
    return grid


MAX_ENSEMBLE = 1000  # native runs a [statistics] ensemble may ask for


def _read_statistics(table, walls, n_balls):
    """[statistics]: the bulk measures a case is judged by (scarab.bulk), the measurement
    region, the native ensemble and the tests' limits; a measure the scene cannot give (wall
    forces without walls, contact measures of a single ball) is refused, so that no case is
    judged by nothing."""
    if table is None:
        return None
    def needs(name):  # what the scene lacks for the measure, or None
        if name == "wall_force" and not walls:
            return "wall_force needs walls, and the case has none"
        if name in ("force_distribution", "fabric") and n_balls < 2:
            return f"{name} measures ball-ball contacts, and the case has one ball"
        return None

    measures = table.strings("measures", [m for m in STATISTICS_MEASURES if needs(m) is None])
    for i, name in enumerate(measures):
        if name not in STATISTICS_MEASURES or name in measures[:i]:
            problem = "is listed twice" if name in STATISTICS_MEASURES else "is not a measure"
            valid = "; ".join(f"{k}: {v}" for k, v in STATISTICS_MEASURES.items())
            raise table.error(f"measures[{i}]", f"{shown(name)} {problem}; valid: {valid}")
        if needs(name) is not None:
            raise table.error(f"measures[{i}]", needs(name))
    region = table.vectors("region", count=2)
    if ("packing_fraction" in measures) != (region is not None):
        raise table.error("region", "is the packing fraction's measurement box [[x0, y0, z0], [x1, y1, z1]] (m): "
                                    "give it exactly when measures include packing_fraction")
    if region is not None and not all(low < high for low, high in zip(*region)):
        raise table.error("region", f"must be [[x0, y0, z0], [x1, y1, z1]] with x0 < x1, y0 < y1, z0 < z1 (m), "
                                    f"got {region}")
    ensemble = table.integer("ensemble", Statistics.ensemble, minimum=3)
    if ensemble > MAX_ENSEMBLE:
        raise table.error("ensemble", f"must be at most {MAX_ENSEMBLE} native runs, got {ensemble}")
    perturbation = table.string("perturbation", Statistics.perturbation)
    if perturbation not in PERTURBATIONS:
        valid = "; ".join(f"{k!r}: {v}" for k, v in PERTURBATIONS.items())
        raise table.error("perturbation", f"{shown(perturbation)} is not known; valid: {valid}")
    significance = table.number("significance", Statistics.significance, positive=True)
    if significance >= 1.0:
        raise table.error("significance", f"must lie in (0, 1), got {significance!r}")
    statistics = Statistics(tuple(measures), None if region is None else np.array(region), ensemble, perturbation,
                            table.number("z", Statistics.z, positive=True), significance)
    table.finish()
    return statistics


def _read_reference(table, ids, walls):
    quantity = table.string("quantity", required=True)
    if quantity not in QUANTITIES:
        valid = "; ".join(f"{k}: {v}" for k, v in QUANTITIES.items())
        raise table.error("quantity", f"{quantity!r} is not known; valid: {valid}")
    ball, pair, window = None, None, None
    if quantity in SCENE_QUANTITIES:
        pass
    elif quantity in BALL_QUANTITIES:
        ball = table.integer("ball", required=True)
        _check_ids_exist([ball], ids, table, "ball")
    else:
        pair = _read_pair(table, ids, walls)
    if quantity == "acceleration":
        window = tuple(table.vector("window", required=True, length=2))
        if not 0.0 <= window[0] < window[1]:
            raise table.error("window", f"must be [t0, t1] with 0 <= t0 < t1 (s), got {list(window)}")
    bounce = None
    if quantity == "bounce_height":
        if not isinstance(pair[1], str):
            raise table.error("pair", f"must be [ball id, wall name] for a bounce_height, got {list(pair)}")
        bounce = table.integer("bounce", required=True, minimum=1)
    vector = quantity in VECTOR_QUANTITIES
    value = table.vector("value", required=True) if vector else table.number("value", required=True)
    absolute = table.number("tolerance", minimum=0.0)
    relative = table.number("relative_tolerance", minimum=0.0)
    if (absolute is None) == (relative is None):
        raise table.error("tolerance", "give exactly one of tolerance (absolute, SI) or relative_tolerance")
    source = table.string("source", "")
    table.finish()
    return Reference(
        quantity, value, absolute if relative is None else relative, relative is not None,
        ball, pair, source, window, bounce,
    )


def _read_pair(table, ids, walls):
    """`pair = [ball id, ball id or wall name]` of `table`, checked to exist."""
    pair = table.raw("pair", required=True)
    names = {w.name for w in walls}
    shape_ok = isinstance(pair, list) and len(pair) == 2 and _is_id(pair[0]) and (
        _is_id(pair[1]) or isinstance(pair[1], str))
    if not shape_ok:
        raise table.error("pair", f"must be [ball id, ball id or wall name], got {shown(pair)}")
    table.check_integer_size("pair[0]", pair[0])
    _check_ids_exist([pair[0]], ids, table, "pair")
    if isinstance(pair[1], str):
        if pair[1] not in names:
            raise table.error("pair", f"wall {shown(pair[1])} does not exist; walls: {sorted(names)}")
    else:
        table.check_integer_size("pair[1]", pair[1])
        _check_ids_exist([pair[1]], ids, table, "pair")
    return tuple(pair)


def _is_id(value):
    return isinstance(value, int) and not isinstance(value, bool)


def _check_ids_exist(balls, ids, table, key):
    """Every one of `balls` among the case's `ids` (sorted), found by bisection."""
    wanted = np.asarray(balls, dtype=np.int64)
    found = ids[np.minimum(np.searchsorted(ids, wanted), len(ids) - 1)] == wanted
    missing = sorted(set(wanted[~found].tolist()))
    if missing:
        raise table.error(key, f"ball id(s) {missing} do not exist; ids run from {ids.min()} to {ids.max()}")


def _check_unique(names, key, what, error):
    seen = set()
    for name in names:
        if name in seen:
            raise error(key, f"duplicate {what} {name!r}")
        seen.add(name)
