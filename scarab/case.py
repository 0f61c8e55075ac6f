"""A DEM case: balls, walls, contact laws, loads, control and references.

A case is read from a TOML file (format in README.md, examples in
`reference_cases/`) and validated completely before anything runs; every
problem raises `CaseError` naming the file and key. The result is a frozen
`Case` holding plain NumPy arrays over balls (SI units).
"""

import dataclasses
import functools
import math
import hashlib
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import CaseError
from .stability import StabilityLimits
from .tomlschema import Table

PEER_CODES = ("yade", "liggghts")  # the codes a case can give tolerances of their own
QUANTITIES = {
    "position": "final position of `ball` (value: [x, y, z] in m)",
    "contact_force": "final normal force of contact `pair` (value in N)",
    "overlap": "final overlap of contact `pair` (value in m)",
    "contact_duration": "time `pair` spends in geometric contact (value in s)",
    "restitution": "ratio of separation to approach speed of `pair` (value: -)",
    "parabola": "largest deviation of `ball` from the free-flight parabola (value in m)",
    "velocity": "final velocity of `ball` (value: [vx, vy, vz] in m/s)",
    "spin": "final angular velocity of `ball` (value: [wx, wy, wz] in rad/s)",
    "acceleration": "mean acceleration of `ball` over `window` = [t0, t1] s, the slope of its traced "
                    "velocity (value: [ax, ay, az] in m/s^2)",
    "bond_break_time": "time the bond of `pair` broke (value in s)",
    "kinetic_energy": "kinetic energy of all balls at the end, translation and rotation (value in J)",
}
SCENE_QUANTITIES = ("kinetic_energy",)
VECTOR_QUANTITIES = ("position", "velocity", "spin", "acceleration")
BALL_QUANTITIES = VECTOR_QUANTITIES + ("parabola",)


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
    """Linear normal spring (N/m) and viscous dashpot (N s/m) of one contact, its
    incremental shear spring (N/m) with Coulomb friction coefficient (-), a tangential
    dashpot (N s/m, acting while the link sticks) and a rolling friction coefficient (-)."""

    normal_stiffness: float
    normal_damping: float
    shear_stiffness: float = 0.0
    friction: float = 0.0          # sliding coefficient
    static_friction: float = None  # static coefficient (>= friction); None: the same as friction
    tangential_damping: float = 0.0  # c_t, N s/m
    rolling_friction: float = 0.0    # mu_r of the constant directional torque model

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
    """Glued, non-releasing links (the paper's "glued" bonds) between ball pairs and
    between balls and walls, beside their ordinary contacts: springs about the state they
    were glued in that resist stretch and compression (N/m, with an optional dashpot,
    N s/m), shear (N/m), bending and twisting (N m/rad). A bond breaks for good once its
    tension or its shear force exceeds its strength (N, per bond)."""

    pairs: np.ndarray          # (k, 2) ball indices (not ids) of ball-ball bonds
    walls: np.ndarray          # (kw, 2) ball index, wall index of ball-wall bonds
    normal_stiffness: float    # N/m
    normal_damping: float      # N s/m
    shear_stiffness: float     # N/m
    bending_stiffness: float   # N m/rad
    twisting_stiffness: float  # N m/rad
    tensile_strength: np.ndarray  # N, per bond (ball pairs first, then ball-wall)
    shear_strength: np.ndarray    # N, per bond; inf: never breaks in shear

    @property
    def count(self):
        return len(self.pairs) + len(self.walls)

    @property
    def turning(self):
        """Whether the bonds exert moments (shear, bending or twisting springs)."""
        return self.shear_stiffness > 0.0 or self.bending_stiffness > 0.0 or self.twisting_stiffness > 0.0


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
    by_code: dict = field(default_factory=dict)  # peer code -> its own Tolerances ([tolerances.yade])

    def of(self, code):
        """The tolerances `code`'s checks use: its own table where the case has one."""
        return self.by_code.get(code, self)


@dataclass(frozen=True)
class SweepGrid:
    """The settings `scarab sweep` runs a case over by default, and `scarab compare` reports:
    time steps (s), YADE precisions, normal dashpot variants, the headline error (a key of `scarab.accuracy.METRICS`;
    None: the sweep's default for the case) and the accuracy asked of it (in its unit; None:
    from the case's tolerances)."""

    dt: tuple
    precision: tuple = ("double",)
    metric: str = None
    accuracy: float = None
    damping: tuple = (None,)  # normal dashpots c_n (N s/m) to run each step with; None: the case's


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
    window: tuple = None  # (t0, t1) in s, for quantities measured over an interval

    def describe(self):
        if self.ball is None and self.pair is None:
            return self.quantity.replace("_", " ")
        target = f"ball {self.ball}" if self.ball is not None else f"contact {self.pair[0]}-{self.pair[1]}"
        return f"{self.quantity} of {target}"


@dataclass(frozen=True)
class Case:
    """A validated case. Arrays are indexed by ball in id order (in a `renumbered` copy,
    in the order it was given)."""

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
    stability: StabilityLimits = field(default_factory=StabilityLimits)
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

    @functools.cached_property
    def _ids_ascending(self):
        return np.argsort(self.ids, kind="stable")

    def index_of(self, ball_ids):
        """Array indices of the given ball ids."""
        ascending = self._ids_ascending
        return ascending[np.searchsorted(self.ids, np.asarray(ball_ids), sorter=ascending)]

    def renumbered(self, order):
        """The same case with its balls in `order` (ball k of the copy is ball order[k] of
        this one): the same ids, walls, loads and bonds, the ball arrays permuted."""
        index_in_copy = np.empty_like(order)
        index_in_copy[order] = np.arange(len(order))
        bonds = self.bonds
        if bonds is not None:
            walls = bonds.walls.copy()
            walls[:, 0] = index_in_copy[walls[:, 0]]
            bonds = dataclasses.replace(bonds, pairs=index_in_copy[bonds.pairs], walls=walls)
        return dataclasses.replace(
            self, ids=self.ids[order], positions=self.positions[order], velocities=self.velocities[order],
            radii=self.radii[order], masses=self.masses[order], inertias=self.inertias[order],
            angular_velocities=self.angular_velocities[order], bonds=bonds,
        )

    def wall_names(self):
        return [wall.name for wall in self.walls]


def load_case(path):
    """Read and validate a case file; raise CaseError on any problem."""
    path = Path(path)
    data, digest = _read_toml(path, ())
    return _build(path, digest.hexdigest(), Table(path, "", data))


def _read_toml(path, seen):
    """The file's tables, with `case.extends = "other.toml"` (a path relative to the
    file) resolved: the other case's tables, overridden key by key by this file's (a
    table merges, any other value replaces). Returns (data, sha256 of all texts read)."""
    try:
        text = path.read_bytes()
    except OSError as exc:
        raise CaseError(path, None, f"cannot read the case file: {exc.strerror}") from None
    try:
        data = tomllib.loads(text.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise CaseError(path, None, f"not valid TOML: {exc}") from None
    base = data.get("case", {}).pop("extends", None) if isinstance(data.get("case"), dict) else None
    if base is None:
        return data, hashlib.sha256(text)
    if not isinstance(base, str):
        raise CaseError(path, "case.extends", f"must be the path of another case file, got {base!r}")
    other = (path.parent / base).resolve()
    if other in seen or len(seen) > 8:
        raise CaseError(path, "case.extends", f"{base!r} extends itself (a cycle of case files)")
    base_data, digest = _read_toml(other, seen + (path.resolve(),))
    digest.update(text)
    return _merged(base_data, data), digest


def _merged(base, override):
    merged = dict(base)
    for key, value in override.items():
        both_tables = isinstance(value, dict) and isinstance(merged.get(key), dict)
        merged[key] = _merged(merged[key], value) if both_tables else value
    return merged


def with_damping(case, damping):
    """`case` with the normal dashpot c_n = damping (N s/m) on every contact law; None: as it is."""
    if damping is None:
        return case
    laws = {name: dataclasses.replace(getattr(case, name), normal_damping=float(damping))
            for name in ("ball_ball", "ball_wall")}
    return dataclasses.replace(case, **laws)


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
    stability = _read_stability(root.table("stability"))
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
        references=references, tolerances=tolerances, stability=stability, sweep=sweep,
    )
    _check_geometry(case)
    if bonds_table is not None:
        case = dataclasses.replace(case, bonds=_read_bonds(bonds_table, case))
    for array in (ids, positions, velocities, radii, masses, inertias, spins):
        array.setflags(write=False)  # a case is input: no run may change it
    return case


def _read_balls(table):
    """Balls from explicit `[[balls.list]]` entries and `[[balls.grid]]` and
    `[[balls.random]]` generators."""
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
    for cloud in table.tables("random"):
        rows.extend(_random_balls(cloud, max((r[0] for r in rows), default=0)))
    table.finish()
    if not rows:
        raise table.error("list", "the case has no balls: give [[balls.list]], [[balls.grid]] or [[balls.random]] entries")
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


def _random_balls(cloud, last_id):
    """A loose random cloud, reproducible from its seed: `count` balls with radii uniform
    in `radius` ([min, max] or one value, m) and mass from `density` (kg/m^3), each in its
    own cell of a lattice of spacing 2.2 R_max filling `box` ([[x0, y0, z0], [x1, y1, z1]],
    m), at a random place in the cell, so no two touch. Cells are drawn at random; ids run
    from the lowest cell up (z, then y, then x)."""
    first_id = cloud.integer("first_id", last_id + 1, minimum=1)
    count = cloud.integer("count", required=True, minimum=1)
    box = np.array(cloud.vectors("box", 2, required=True), dtype=float)
    radius = cloud.raw("radius", required=True)
    sizes = cloud.numbers("radius", required=True, minimum=0.0)
    if len(sizes) > 2 or min(sizes) <= 0.0 or sizes[0] > sizes[-1]:
        raise cloud.error("radius", f"must be one radius or [min, max] with 0 < min <= max (m), got {radius!r}")
    density = cloud.number("density", required=True, positive=True)
    seed = cloud.integer("seed", required=True, minimum=0)
    velocity = cloud.vector("velocity", [0.0, 0.0, 0.0])
    cloud.finish()
    low, high = sizes[0], sizes[-1]
    cell = 2.2 * high
    shape = np.floor((box[1] - box[0]) / cell).astype(int)
    if np.any(shape < 1) or int(np.prod(shape)) < count:
        raise cloud.error("count", f"{count} balls of radius up to {high!r} m do not fit loosely in the box "
                                   f"{box.tolist()}: it holds at most {int(np.prod(np.maximum(shape, 0)))}")
    rng = np.random.default_rng(seed)
    cells = np.sort(rng.choice(int(np.prod(shape)), size=count, replace=False))
    index = np.stack(np.unravel_index(cells, shape[::-1]), axis=1)[:, ::-1]  # (x, y, z) cell indices
    radii = rng.uniform(low, high, count) if high > low else np.full(count, high)
    slack = 0.5 * cell - radii
    centres = box[0] + (index + 0.5) * cell + rng.uniform(-1.0, 1.0, (count, 3)) * slack[:, None]
    masses = 4.0 * np.pi / 3.0 * radii * radii * radii * density  # LIGGGHTS' order: its densities stay exact
    key = cloud.key("count")
    return [(first_id + k, centres[k].tolist(), velocity, float(radii[k]), float(masses[k]), key, None, [0.0, 0.0, 0.0])
            for k in range(count)]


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
        pairs, walls = _touching(case)
    else:
        if not isinstance(listed, list) or not listed:
            raise table.error("pairs", f"must be a non-empty list of [ball id, ball id or wall name], got {listed!r}")
        bonded = [_read_pair(Table(table.path, table.key(f"pairs[{k}]"), {"pair": p}), case.ids, case.walls)
                  for k, p in enumerate(listed)]
        pairs, walls = _bond_indices(case, bonded, table.key("pairs"))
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


def _touching(case):
    """(ball pairs (k, 2), ball-wall pairs (kw, 2)) of indices within max_initial_overlap
    of touching."""
    from .neighbours import close_pairs

    tol = case.max_initial_overlap
    candidates = close_pairs(case.positions, 2.0 * case.radii.max() + tol)
    i, j = candidates[:, 0], candidates[:, 1]
    gap = np.linalg.norm(case.positions[j] - case.positions[i], axis=1) - case.radii[i] - case.radii[j]
    walls = []
    for w, wall in enumerate(case.walls):
        wall_gap = (case.positions - wall.point) @ wall.normal - case.radii
        walls += [(b, w) for b in np.flatnonzero(np.abs(wall_gap) <= tol)]
    return candidates[np.abs(gap) <= tol].reshape(-1, 2), np.array(walls, dtype=int).reshape(-1, 2)


def _bond_indices(case, bonded, key):
    """Index arrays of listed bonds ((ball id, ball id or wall name) tuples)."""
    names = case.wall_names()
    pairs = sorted({tuple(sorted(case.index_of([a, b]).tolist())) for a, b in bonded if not isinstance(b, str)})
    walls = sorted({(int(case.index_of([a])[0]), names.index(b)) for a, b in bonded if isinstance(b, str)})
    if any(a == b for a, b in pairs):
        raise CaseError(case.path, key, "a ball cannot be bonded to itself")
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
    """[tolerances], with [tolerances.yade] and [tolerances.liggghts] overriding any of its
    keys for that code alone (where a peer's discretisation differs, with the reason)."""
    if table is None:
        return Tolerances()
    peers = {code: table.table(code) for code in PEER_CODES}
    shared = _tolerance_values(table, Tolerances())
    by_code = {code: _tolerance_values(own, shared) for code, own in peers.items() if own is not None}
    return dataclasses.replace(shared, by_code=by_code)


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
    damping = table.numbers("damping", None, minimum=0.0)
    grid = SweepGrid(tuple(dt), tuple(precision), metric, table.number("accuracy", None, positive=True),
                     tuple(damping) if damping else (None,))
    table.finish()
    return grid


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
        ball, pair, source, window,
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
