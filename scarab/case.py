"""A DEM case: balls, walls, contact laws, loads, control and references.

A case is read from a TOML file (format in README.md, examples in
`reference_cases/`) and validated completely before anything runs; every
problem raises `CaseError` naming the file and key. The result is a frozen
`Case` holding plain NumPy arrays over balls (SI units).
"""

import dataclasses
import hashlib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import CaseError
from .tomlschema import Table

QUANTITIES = {
    "position": "final position of `ball` (value: [x, y, z] in m)",
    "contact_force": "final normal force of contact `pair` (value in N)",
    "overlap": "final overlap of contact `pair` (value in m)",
    "contact_duration": "time `pair` spends in geometric contact (value in s)",
    "restitution": "ratio of separation to approach speed of `pair` (value: -)",
    "parabola": "largest deviation of `ball` from the free-flight parabola (value in m)",
}


@dataclass(frozen=True)
class Wall:
    """A fixed plane through `point` with unit `normal` pointing into the space.

    The normal is (p2 - p1) x (p3 - p1) for the three points as listed: list them
    counter-clockwise as seen from inside the space.
    """

    name: str
    point: np.ndarray
    normal: np.ndarray

    @property
    def axis(self):
        """Index 0, 1, 2 if the wall is normal to x, y, z, else None."""
        hits = np.flatnonzero(np.abs(self.normal) == 1.0)
        return int(hits[0]) if hits.size == 1 else None


@dataclass(frozen=True)
class ContactLaw:
    """Linear normal spring (N/m) and viscous dashpot (N s/m) of one contact, and its
    incremental shear spring (N/m) with Coulomb friction coefficient (-)."""

    normal_stiffness: float
    normal_damping: float
    shear_stiffness: float = 0.0
    friction: float = 0.0          # sliding coefficient
    static_friction: float = None  # static coefficient (>= friction); None: the same as friction

    @property
    def static_limit(self):
        """The static coefficient in force: static_friction, or friction if not given."""
        return self.friction if self.static_friction is None else self.static_friction


@dataclass(frozen=True)
class Ramp:
    """A force or acceleration growing linearly from 0 to `vector` over `ramp_time` (s)."""

    vector: np.ndarray
    ramp_time: float

    def factor(self, t):
        """Fraction of the full value at time t: min(t / ramp_time, 1)."""
        if self.ramp_time <= 0.0:
            return 1.0
        return min(t / self.ramp_time, 1.0)


@dataclass(frozen=True)
class Load(Ramp):
    """The same external force (N) applied to each ball of `balls` (ids)."""

    balls: tuple = ()


@dataclass(frozen=True)
class Relaxation:
    """The paper's scheme: at each reset time, balls go to their mean position
    over the preceding interval (from `average_from` or the previous reset) and
    all velocities are set to zero."""

    average_from: float
    reset_at: tuple


@dataclass(frozen=True)
class EquilibriumStop:
    """Stop once max |F_unbalanced| / mean |F_contact| < tolerance, after all ramps."""

    tolerance: float
    check_every: int


@dataclass(frozen=True)
class Bonds:
    """Glued, non-releasing links between ball pairs (the paper's "glued" bonds): a
    normal spring about the pair's distance when glued, resisting compression and
    tension, that breaks for good once its tension exceeds the tensile strength."""

    pairs: np.ndarray          # (k, 2) ball indices (not ids)
    normal_stiffness: float    # N/m
    tensile_strength: float    # N


@dataclass(frozen=True)
class Tolerances:
    """How closely codes must agree, in two tiers (after LAMMPS' granular tests): against
    the exact, published or analytical reference, and against a stored baseline."""

    position: float = 1e-10             # m: each code's final positions vs the exact equilibrium
    force_relative: float = 1e-6        # each contact force vs the exact equilibrium's
    trace: float = None                 # m: traced positions vs the native solver (None: not checked)
    energy_balance_relative: float = 1e-5  # max |balance error| / work put in, native solver
    peer_energy_balance_relative: float = 1e-5  # the same for YADE and LIGGGHTS, whose ledger
    # scripts sum the dashpot work to first order in dt (measured: the error scales with dt)
    regression_position: float = 1e-13  # m: positions vs the stored baseline
    regression_force_relative: float = 1e-10  # contact forces vs the stored baseline


@dataclass(frozen=True)
class SweepGrid:
    """The settings `scarab sweep` runs a case over by default, and `scarab compare` reports:
    time steps (s), YADE precisions, the headline error (a key of `scarab.accuracy.METRICS`;
    None: the sweep's default for the case) and the accuracy asked of it (in its unit; None:
    from the case's tolerances)."""

    dt: tuple
    precision: tuple = ("double",)
    metric: str = None
    accuracy: float = None


@dataclass(frozen=True)
class Reference:
    """A reference value a run is checked against (published, analytical or exact)."""

    quantity: str
    value: object
    tolerance: float
    relative: bool
    ball: int = None
    pair: tuple = None
    source: str = ""

    def describe(self):
        target = f"ball {self.ball}" if self.ball is not None else f"contact {self.pair[0]}-{self.pair[1]}"
        return f"{self.quantity} of {target}"


@dataclass(frozen=True)
class Case:
    """A validated case. Arrays are indexed by ball in id order."""

    name: str
    description: str
    path: Path
    sha256: str
    ids: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    radii: np.ndarray
    masses: np.ndarray
    inertias: np.ndarray       # moments of inertia, kg m^2 (default 2/5 m R^2, solid spheres)
    angular_velocities: np.ndarray  # rad/s at t = 0, (n, 3)
    walls: tuple
    ball_ball: ContactLaw
    ball_wall: ContactLaw
    damping_may_pull: bool
    gravity: Ramp
    loads: tuple
    dt: float
    end_time: float
    max_initial_overlap: float
    relaxation: Relaxation
    equilibrium: EquilibriumStop
    bonds: Bonds
    trace_balls: tuple
    trace_every: int
    energy_every: int
    references: tuple = field(default=())
    tolerances: Tolerances = field(default_factory=Tolerances)
    sweep: SweepGrid = None

    @property
    def n_balls(self):
        return len(self.ids)

    @property
    def n_steps(self):
        """Number of steps to reach end_time."""
        return int(round(self.end_time / self.dt))

    @property
    def ramp_end(self):
        """Time (s) after which gravity and all loads are constant."""
        return max([self.gravity.ramp_time] + [load.ramp_time for load in self.loads])

    def index_of(self, ball_ids):
        """Array indices of the given ball ids."""
        return np.searchsorted(self.ids, np.asarray(ball_ids))

    def wall_names(self):
        return [wall.name for wall in self.walls]


def load_case(path):
    """Read and validate a case file; raise CaseError on any problem."""
    path = Path(path)
    try:
        text = path.read_bytes()
    except OSError as exc:
        raise CaseError(path, None, f"cannot read the case file: {exc.strerror}") from None
    try:
        data = tomllib.loads(text.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise CaseError(path, None, f"not valid TOML: {exc}") from None
    return _build(path, hashlib.sha256(text).hexdigest(), Table(path, "", data))


def with_time_step(case, dt, trace_interval=None):
    """`case` integrated with the step dt (s) instead, everything else kept in time: the end
    time, ramps and relaxation times stay (steps n_steps = round(end_time / dt)), traced balls
    are sampled every trace_interval s (default: the case's own trace_every * dt) and the
    ledger and the equilibrium check as often in time as the case asks (to the nearest step).
    Raises CaseError for a step that leaves no step to run or between relaxation resets."""
    def error(key, problem):
        return CaseError(case.path, key, problem)

    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not (math.isfinite(dt) and dt > 0.0):
        raise error("control.dt", f"a time step must be a positive number of seconds, got {dt!r}")
    dt = float(dt)
    if case.end_time < dt:
        raise error("control.dt", f"{dt!r} s is longer than control.end_time = {case.end_time!r} s")
    if case.relaxation is not None:
        _check_resets(case.relaxation, dt, case.end_time, lambda key, problem: error(f"relaxation.{key}", problem))
    interval = case.trace_every * case.dt if trace_interval is None else trace_interval
    scale = case.dt / dt
    equilibrium = case.equilibrium
    if equilibrium is not None:
        equilibrium = dataclasses.replace(equilibrium, check_every=max(1, round(equilibrium.check_every * scale)))
    return dataclasses.replace(
        case, dt=dt, trace_every=max(1, round(interval / dt)), energy_every=max(1, round(case.energy_every * scale)),
        equilibrium=equilibrium,
    )


def _build(path, sha256, root):
    meta = root.table("case", required=True)
    name = meta.name("name", required=True)
    description = meta.string("description", "")
    meta.finish()

    ids, positions, velocities, radii, masses, inertias, spins = _read_balls(root.table("balls", required=True))
    walls = tuple(_read_wall(t) for t in root.tables("walls"))
    _check_unique([w.name for w in walls], root.key("walls"), "wall name", path)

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
    max_overlap = control.number("max_initial_overlap", 1e-9, minimum=0.0)
    control.finish()

    relaxation = _read_relaxation(root.table("relaxation"), dt, end_time)
    equilibrium = _read_equilibrium(root.table("equilibrium"))
    bonds_table = root.table("bonds")

    output = root.table("output")
    output = output if output is not None else Table(path, "output", {})
    trace_balls = tuple(output.integers("trace_balls", []))
    _check_ids_exist(trace_balls, ids, output, "trace_balls")
    trace_every = output.integer("trace_every", 1, minimum=1)
    energy_every = output.integer("energy_every", 10, minimum=1)
    output.finish()

    references = tuple(_read_reference(t, ids, walls) for t in root.tables("references"))
    tolerances = _read_tolerances(root.table("tolerances"))
    sweep = _read_sweep(root.table("sweep"))
    root.finish()

    case = Case(
        name=name, description=description, path=path, sha256=sha256,
        ids=ids, positions=positions, velocities=velocities, radii=radii, masses=masses,
        inertias=inertias, angular_velocities=spins,
        walls=walls, ball_ball=ball_ball, ball_wall=ball_wall, damping_may_pull=damping_may_pull,
        gravity=gravity_ramp, loads=loads, dt=dt, end_time=end_time,
        max_initial_overlap=max_overlap, relaxation=relaxation, equilibrium=equilibrium, bonds=None,
        trace_balls=trace_balls, trace_every=trace_every, energy_every=energy_every,
        references=references, tolerances=tolerances, sweep=sweep,
    )
    _check_geometry(case)
    if bonds_table is not None:
        case = dataclasses.replace(case, bonds=_read_bonds(bonds_table, case))
    for array in (ids, positions, velocities, radii, masses, inertias, spins):
        array.setflags(write=False)  # a case is input: no run may change it
    return case


def _read_balls(table):
    """Balls from explicit `[[balls.list]]` entries and `[[balls.grid]]` generators."""
    rows = []  # (id, position, velocity, radius, mass, key, inertia or None, angular velocity)
    for entry in table.tables("list"):
        rows.append((
            entry.integer("id", required=True, minimum=1),
            entry.vector("position", required=True),
            entry.vector("velocity", [0.0, 0.0, 0.0]),
            entry.number("radius", required=True, positive=True),
            entry.number("mass", required=True, positive=True),
            entry.key("id"),
            entry.number("inertia", None, positive=True),
            entry.vector("angular_velocity", [0.0, 0.0, 0.0]),
        ))
        entry.finish()
    for grid in table.tables("grid"):
        rows.extend(_grid_balls(grid, max((r[0] for r in rows), default=0)))
    table.finish()
    if not rows:
        raise table.error("list", "the case has no balls: give [[balls.list]] or [[balls.grid]] entries")
    seen = {}
    for row in rows:
        if row[0] in seen:
            raise CaseError(table.path, row[5], f"duplicate ball id {row[0]} (also at {seen[row[0]]})")
        seen[row[0]] = row[5]
    rows.sort(key=lambda r: r[0])
    radii = np.array([r[3] for r in rows], dtype=float)
    masses = np.array([r[4] for r in rows], dtype=float)
    inertias = np.array([0.4 * m * r * r if row[6] is None else row[6] for row, m, r in zip(rows, masses, radii)])
    return (
        np.array([r[0] for r in rows], dtype=np.int64),
        np.array([r[1] for r in rows], dtype=float),
        np.array([r[2] for r in rows], dtype=float),
        radii, masses, inertias,
        np.array([r[7] for r in rows], dtype=float),
    )


def _grid_balls(grid, last_id):
    """A rectangular grid of equal balls, numbered with x fastest, then y, then z."""
    first_id = grid.integer("first_id", last_id + 1, minimum=1)
    xs = grid.numbers("x", required=True)
    ys = grid.numbers("y", required=True)
    zs = grid.numbers("z", required=True)
    velocity = grid.vector("velocity", [0.0, 0.0, 0.0])
    radius = grid.number("radius", required=True, positive=True)
    mass = grid.number("mass", required=True, positive=True)
    grid.finish()
    rows, ball_id = [], first_id
    for z in zs:
        for y in ys:
            for x in xs:
                rows.append((ball_id, [x, y, z], velocity, radius, mass, grid.key("first_id"), None, [0.0, 0.0, 0.0]))
                ball_id += 1
    return rows


def _read_wall(table):
    name = table.name("name", required=True)
    p = np.array(table.vectors("points", count=3, required=True))
    normal = np.cross(p[1] - p[0], p[2] - p[0])
    size = np.linalg.norm(normal)
    span = max(np.linalg.norm(p[1] - p[0]), np.linalg.norm(p[2] - p[0]), 1e-300)
    if size <= 1e-12 * span * span:
        raise table.error("points", f"the three points {p.tolist()} are collinear: they do not define a plane")
    table.finish()
    normal = normal / size
    normal[np.abs(normal) < 1e-15] = 0.0  # exact axis-aligned normals stay exact
    normal /= np.linalg.norm(normal)
    return Wall(name, p[0], normal)


def _read_law(table):
    shear = table.number("shear_stiffness", 0.0, minimum=0.0)
    friction = table.number("friction", None, minimum=0.0)
    if shear > 0.0 and friction is None:
        raise table.error("friction", "is required with shear_stiffness: the Coulomb coefficient mu "
                          "(a large value for links that never slip)")
    if friction is not None and friction > 0.0 and shear == 0.0:
        raise table.error("shear_stiffness", "is required with friction: the shear spring (N/m) "
                          "that carries the tangential force until it slips")
    friction = friction or 0.0
    static = table.number("static_friction", None, minimum=0.0)
    if static is not None and static < friction:
        raise table.error("static_friction", f"{static!r} is below the sliding coefficient friction = {friction!r}")
    law = ContactLaw(
        table.number("normal_stiffness", required=True, positive=True),
        table.number("normal_damping", 0.0, minimum=0.0),
        shear, friction, static,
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
    _check_resets(relaxation, dt, end_time, table.error)
    return relaxation


def _check_resets(relaxation, dt, end_time, error):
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
    """`glue = "touching"` bonds every pair within max_initial_overlap of touching at the
    start; `pairs = [[a, b], ...]` bonds the listed ball ids."""
    from .neighbours import close_pairs

    glue = table.string("glue", None)
    listed = table.raw("pairs", None)
    if (glue is None) == (listed is None):
        raise table.error("glue", 'give either glue = "touching" or pairs = [[id, id], ...]')
    if glue is not None:
        if glue != "touching":
            raise table.error("glue", f'{glue!r} is not known; valid: "touching"')
        candidates = close_pairs(case.positions, 2.0 * case.radii.max() + case.max_initial_overlap)
        i, j = candidates[:, 0], candidates[:, 1]
        gap = np.linalg.norm(case.positions[j] - case.positions[i], axis=1) - case.radii[i] - case.radii[j]
        pairs = candidates[np.abs(gap) <= case.max_initial_overlap]
    else:
        ok = isinstance(listed, list) and all(
            isinstance(p, list) and len(p) == 2 and all(isinstance(v, int) and not isinstance(v, bool) for v in p)
            for p in listed
        )
        if not ok or not listed:
            raise table.error("pairs", f"must be a non-empty list of [ball id, ball id], got {listed!r}")
        _check_ids_exist([v for p in listed for v in p], case.ids, table, "pairs")
        pairs = np.sort(case.index_of(np.array(listed)), axis=1)
    bonds = Bonds(
        pairs=pairs.reshape(-1, 2),
        normal_stiffness=table.number("normal_stiffness", required=True, positive=True),
        tensile_strength=table.number("tensile_strength", required=True, positive=True),
    )
    table.finish()
    if len(bonds.pairs) == 0:
        raise table.error("glue", "no pair of balls touches at the start: nothing to glue")
    return bonds


def _read_tolerances(table):
    if table is None:
        return Tolerances()
    defaults = Tolerances()
    values = {
        name: table.number(name, getattr(defaults, name), positive=True)
        for name in Tolerances.__dataclass_fields__
    }
    table.finish()
    return Tolerances(**values)


def _read_sweep(table):
    if table is None:
        return None
    from scarab.adapters.yade import PRECISIONS

    from .accuracy import METRICS

    dt = table.numbers("dt", required=True, positive=True)
    precision = table.strings("precision", ["double"])
    for i, name in enumerate(precision):
        if name not in PRECISIONS:
            raise table.error(f"precision[{i}]", f"{name!r} is not known; valid: {', '.join(PRECISIONS)}")
    metric = table.string("metric", None)
    if metric is not None and metric not in METRICS:
        raise table.error("metric", f"{metric!r} is not known; valid: {', '.join(METRICS)}")
    grid = SweepGrid(tuple(dt), tuple(precision), metric, table.number("accuracy", None, positive=True))
    table.finish()
    return grid


def _read_reference(table, ids, walls):
    quantity = table.string("quantity", required=True)
    if quantity not in QUANTITIES:
        valid = "; ".join(f"{k}: {v}" for k, v in QUANTITIES.items())
        raise table.error("quantity", f"{quantity!r} is not known; valid: {valid}")
    ball, pair = None, None
    if quantity in ("position", "parabola"):
        ball = table.integer("ball", required=True)
        _check_ids_exist([ball], ids, table, "ball")
    else:
        pair = _read_pair(table, ids, walls)
    value = table.vector("value", required=True) if quantity == "position" else table.number("value", required=True)
    absolute = table.number("tolerance", minimum=0.0)
    relative = table.number("relative_tolerance", minimum=0.0)
    if (absolute is None) == (relative is None):
        raise table.error("tolerance", "give exactly one of tolerance (absolute, SI) or relative_tolerance")
    source = table.string("source", "")
    table.finish()
    return Reference(
        quantity, value, absolute if relative is None else relative, relative is not None,
        ball, pair, source,
    )


def _read_pair(table, ids, walls):
    pair = table.raw("pair", required=True)
    names = {w.name for w in walls}
    if not (isinstance(pair, list) and len(pair) == 2 and isinstance(pair[0], int)):
        raise table.error("pair", f"must be [ball id, ball id or wall name], got {pair!r}")
    _check_ids_exist([pair[0]], ids, table, "pair")
    if isinstance(pair[1], str):
        if pair[1] not in names:
            raise table.error("pair", f"wall {pair[1]!r} does not exist; walls: {sorted(names)}")
    else:
        _check_ids_exist([pair[1]], ids, table, "pair")
    return tuple(pair)


def _check_ids_exist(balls, ids, table, key):
    missing = sorted(set(balls) - set(ids.tolist()))
    if missing:
        raise table.error(key, f"ball id(s) {missing} do not exist; ids run from {ids.min()} to {ids.max()}")


def _check_unique(names, key, what, path):
    seen = set()
    for name in names:
        if name in seen:
            raise CaseError(path, key, f"duplicate {what} {name!r}")
        seen.add(name)


def _check_geometry(case):
    """Balls must start inside every wall and not overlap beyond max_initial_overlap."""
    from .neighbours import close_pairs

    tol = case.max_initial_overlap
    for wall in case.walls:
        gap = (case.positions - wall.point) @ wall.normal - case.radii
        worst = int(np.argmin(gap))
        if gap[worst] < -tol:
            raise CaseError(
                case.path, "walls",
                f"ball {case.ids[worst]} overlaps wall {wall.name!r} by {-gap[worst]:.6g} m "
                f"(its centre is {'outside' if gap[worst] < -case.radii[worst] else 'too close'}); "
                f"the allowed initial overlap is control.max_initial_overlap = {tol:.6g} m",
            )
    pairs = close_pairs(case.positions, 2.0 * case.radii.max())
    if len(pairs):
        i, j = pairs[:, 0], pairs[:, 1]
        gap = np.linalg.norm(case.positions[j] - case.positions[i], axis=1) - case.radii[i] - case.radii[j]
        worst = int(np.argmin(gap))
        if gap[worst] < -tol:
            a, b = case.ids[i[worst]], case.ids[j[worst]]
            raise CaseError(
                case.path, "balls",
                f"balls {a} and {b} overlap by {-gap[worst]:.6g} m at the start; "
                f"the allowed initial overlap is control.max_initial_overlap = {tol:.6g} m",
            )
