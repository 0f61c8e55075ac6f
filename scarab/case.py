"""A DEM case: balls, walls, contact laws, loads, control and references.

A case is read from a TOML file (format in README.md, examples in
`reference_cases/`) and validated completely before anything runs; every
problem raises `CaseError` naming the file and key. The result is a frozen
`Case` holding plain NumPy arrays over balls (SI units).
"""

import dataclasses
import functools
import hashlib
import math
import stat
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import CaseError
from .energy import WIDEST_LEDGER
from .limits import MAX_CASE_BYTES, MAX_EXTENDS, MAX_STEPS, ball_part, disk_problem, memory_problem, rows_part
from .results import TRACE_COLUMNS
from .stability import StabilityLimits
from .tomlschema import MAX_INTEGER, Table, shown

PEER_CODES = ("yade", "liggghts")  # the codes a case can give tolerances of their own
PRECISION_NAMES = ("double", "longdouble", "float128")  # what a code may compute in ([sweep] precision)
METRIC_NAMES = ("position", "force", "reference", "energy", "trajectory")  # scarab.accuracy.METRICS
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
    data, origins, digest = _read_chain(path, ())
    return _build(path, digest.hexdigest(), Table(path, "", data, origins))


def _read_chain(path, chain):
    """The file's tables, with `case.extends = "other.toml"` (a path relative to the file)
    resolved: the other case's tables, overridden key by key by this file's (a table
    merges, any other value replaces). `chain`: the files that extend this one, each
    (file, resolved path). Returns (data, origins: dotted key -> the file that gave it,
    sha256 of all texts read, the deepest base first)."""
    text = _read_case_file(path, chain)
    try:
        data = tomllib.loads(text.decode("utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:  # TOMLDecodeError is a ValueError, as are over-long integers
        raise CaseError(path, None, f"not valid TOML: {exc}") from None
    except RecursionError:
        raise CaseError(path, None, "not valid TOML here: arrays or tables nested deeper than the parser's "
                                    "recursion can follow") from None
    base = _base_of(path, data, chain)
    origins = _origins(data, path, "")
    if base is None:
        return data, origins, hashlib.sha256(text)
    base_data, base_origins, digest = _read_chain(base, chain + ((path, path.resolve()),))
    digest.update(text)
    return _merged(base_data, data), {**base_origins, **origins}, digest


def _read_case_file(path, chain):
    """The bytes of a case file: a regular file of at most MAX_CASE_BYTES. A base that
    cannot be read is an error of the file and key that point at it."""
    def error(problem):
        if not chain:
            return CaseError(path, None, f"cannot read the case file: {problem}")
        pointing = chain[-1][0]
        return CaseError(pointing, "case.extends", f"the base case file {str(path)!r} {problem}")

    try:
        status = path.stat()
        if not stat.S_ISREG(status.st_mode):
            raise error("is not a regular file")
        if status.st_size > MAX_CASE_BYTES:
            raise error(f"has {status.st_size} bytes, more than the {MAX_CASE_BYTES} a case file may have "
                        "(generate many balls with [[balls.grid]] or [[balls.random]])")
        with open(path, "rb") as handle:
            text = handle.read(MAX_CASE_BYTES + 1)
    except OSError as exc:
        raise error(f"cannot be read: {exc.strerror}") from None
    if len(text) > MAX_CASE_BYTES:
        raise error(f"grew beyond the {MAX_CASE_BYTES} bytes a case file may have while it was read")
    return text


def _base_of(path, data, chain):
    """The file `case.extends` names (removed from `data`), or None; refused if it closes a
    cycle or the chain would pass through more than MAX_EXTENDS files."""
    meta = data.get("case")
    base = meta.pop("extends", None) if isinstance(meta, dict) else None
    if base is None:
        return None

    def error(problem):
        return CaseError(path, "case.extends", problem)

    if not isinstance(base, str) or not base or "\0" in base:
        raise error(f"must be the path of another case file (a non-empty string without NUL characters), "
                    f"got {shown(base)}")
    try:
        other = (path.parent / base).resolve()
        here = path.resolve()
    except (OSError, RuntimeError) as exc:  # a loop of symbolic links
        raise error(f"{base!r} cannot be resolved: {exc}") from None
    files = [resolved for _, resolved in chain] + [here]
    if other in files:
        cycle = " -> ".join(str(f) for f in files[files.index(other):] + [other])
        raise error(f"{base!r} closes a cycle of case files: {cycle}")
    if len(chain) >= MAX_EXTENDS:
        raise error(f"{base!r} would make the chain of extended case files from {files[0]} longer than "
                    f"{MAX_EXTENDS} files")
    return path.parent / base


def _origins(data, path, prefix):
    """Dotted key -> path for every key of `data` and of its tables (arrays are leaves)."""
    origins = {}
    for key, value in data.items():
        dotted = f"{prefix}.{key}" if prefix else key
        origins[dotted] = path
        if isinstance(value, dict):
            origins.update(_origins(value, path, dotted))
    return origins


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
    Raises CaseError for a step that leaves no step to run or between relaxation resets, or
    makes more steps or rows than the run can count or hold."""
    def error(key, problem):
        return CaseError(case.path, key, problem)

    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not (math.isfinite(dt) and dt > 0.0):
        raise error("control.dt", f"a time step must be a positive number of seconds, got {dt!r}")
    dt = float(dt)
    if case.end_time < dt:
        raise error("control.dt", f"{dt!r} s is longer than control.end_time = {case.end_time!r} s")
    _check_steps(case.end_time, dt, _ramps(case.gravity, case.loads), error)
    if case.relaxation is not None:
        _check_resets(case.relaxation, dt, case.end_time, lambda key, problem: error(f"relaxation.{key}", problem))
    interval = case.trace_every * case.dt if trace_interval is None else trace_interval
    scale = case.dt / dt
    equilibrium = case.equilibrium
    if equilibrium is not None:
        equilibrium = dataclasses.replace(equilibrium, check_every=max(1, round(equilibrium.check_every * scale)))
    stepped = dataclasses.replace(
        case, dt=dt, trace_every=max(1, round(interval / dt)), energy_every=max(1, round(case.energy_every * scale)),
        equilibrium=equilibrium,
    )
    _check_resources(stepped, error)
    return stepped


def _build(path, sha256, root):
    meta = root.table("case", required=True)
    name = meta.name("name", required=True)
    description = meta.string("description", "")
    meta.finish()

    ids, positions, velocities, radii, masses, inertias, spins = _read_balls(root.table("balls", required=True))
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
    _check_steps(end_time, dt, _ramps(gravity_ramp, loads), root.error_at)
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
    _check_spread(case, root.error_at)
    _check_geometry(case, root.error_at)
    if bonds_table is not None:
        case = dataclasses.replace(case, bonds=_read_bonds(bonds_table, case))
    _check_rates(case, root.error_at)
    _check_resources(case, root.error_at)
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
    _check_ball_memory(len(rows), table, "list")
    for grid in table.tables("grid"):
        rows.extend(_grid_balls(grid, max((r[0] for r in rows), default=0), len(rows)))
    for cloud in table.tables("random"):
        rows.extend(_random_balls(cloud, max((r[0] for r in rows), default=0), len(rows)))
    table.finish()
    if not rows:
        raise table.error("list", "the case has no balls: give [[balls.list]], [[balls.grid]] or [[balls.random]] entries")
    seen = {}
    for row in rows:
        if row[0] in seen:
            raise table.error_at(row[5], f"duplicate ball id {row[0]} (also at {seen[row[0]]})")
        seen[row[0]] = row[5]
    rows.sort(key=lambda r: r[0])
    if rows[-1][0] > MAX_INTEGER:
        raise table.error_at(rows[-1][5], f"ball ids run up to {rows[-1][0]}, beyond 2**53 = {MAX_INTEGER} "
                                          "(the largest integer a float64 holds exactly)")
    radii = np.array([r[3] for r in rows], dtype=float)
    masses = np.array([r[4] for r in rows], dtype=float)
    with np.errstate(over="ignore"):
        inertias = np.array([0.4 * m * r * r if row[6] is None else row[6] for row, m, r in zip(rows, masses, radii)])
    balls = (
        np.array([r[0] for r in rows], dtype=np.int64),
        np.array([r[1] for r in rows], dtype=float),
        np.array([r[2] for r in rows], dtype=float),
        radii, masses, inertias,
        np.array([r[7] for r in rows], dtype=float),
    )
    _check_ball_products(balls, [r[5] for r in rows], table)
    return balls


def _check_ball_memory(count, table, key):
    """Refuse `count` balls (about to be made) that will not fit in memory (scarab.limits)."""
    problem = memory_problem([ball_part(count)])
    if problem is not None:
        raise table.error(key, f"{count} balls {problem}")


def _check_ball_products(balls, keys, table):
    """Each ball's mass and moment of inertia positive and finite (generated masses are
    density times volume, default inertias 2/5 m R^2: either may overflow or underflow),
    and its kinetic energies 1/2 m |v|^2 and 1/2 I |w|^2 (J) finite."""
    ids, _, velocities, _, masses, inertias, spins = balls
    with np.errstate(over="ignore", invalid="ignore"):
        energies = {
            "kinetic energy 1/2 m |v|^2 (J)": 0.5 * masses * np.einsum("ij,ij->i", velocities, velocities),
            "rotational energy 1/2 I |w|^2 (J)": 0.5 * inertias * np.einsum("ij,ij->i", spins, spins),
        }
    checks = [(what, values, np.isfinite(values) & (values > 0.0))
              for what, values in (("mass (kg)", masses), ("moment of inertia (kg m^2)", inertias))]
    checks += [(what, values, np.isfinite(values)) for what, values in energies.items()]
    for what, values, good in checks:
        if not good.all():
            k = int(np.argmin(good))
            raise table.error_at(keys[k].rsplit(".", 1)[0], f"the {what} of ball {ids[k]} is {float(values[k])!r}: "
                                                          "its mass, radius and velocities must keep it a finite "
                                                          "float64 (masses and inertias above 0)")


def _grid_balls(grid, last_id, made):
    """A rectangular grid of equal balls, numbered with x fastest, then y, then z; refused
    before it is made if `made` balls and these will not fit in memory."""
    first_id = grid.integer("first_id", last_id + 1, minimum=1)
    xs = grid.numbers("x", required=True)
    ys = grid.numbers("y", required=True)
    zs = grid.numbers("z", required=True)
    _check_ball_memory(made + len(xs) * len(ys) * len(zs), grid, "x")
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


def _random_balls(cloud, last_id, made):
    """A loose random cloud, reproducible from its seed: `count` balls with radii uniform
    in `radius` ([min, max] or one value, m) and mass from `density` (kg/m^3), each in its
    own cell of a lattice of spacing 2.2 R_max filling `box` ([[x0, y0, z0], [x1, y1, z1]],
    m), at a random place in the cell, so no two touch. Cells are drawn at random; ids run
    from the lowest cell up (z, then y, then x). Refused before it is made if `made` balls
    and these will not fit in memory, or if the lattice has more than 2**53 cells."""
    first_id = cloud.integer("first_id", last_id + 1, minimum=1)
    count = cloud.integer("count", required=True, minimum=1)
    _check_ball_memory(made + count, cloud, "count")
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
    with np.errstate(over="ignore"):
        lattice = np.floor((box[1] - box[0]) / cell)  # cells along x, y, z (inf where that overflows)
    room = math.prod(lattice.tolist()) if np.all(lattice >= 1.0) else 0.0  # cells in the box
    if room > MAX_INTEGER:
        raise cloud.error("box", f"{box.tolist()} holds more than 2**53 cells of 2.2 R_max = {cell!r} m "
                                 "(the most the random draw can number): make it smaller or the balls bigger")
    if room < count:
        raise cloud.error("count", f"{count} balls of radius up to {high!r} m do not fit loosely in the box "
                                   f"{box.tolist()}: it holds at most {int(room)}")
    shape = lattice.astype(int)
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
    """A wall from three points; its normal is computed on the points' differences scaled
    by a power of two (exact), so that planes of any finite size neither overflow nor
    underflow and the normal has the same bits as unscaled."""
    name = table.name("name", required=True)
    p = np.array(table.vectors("points", count=3, required=True))
    with np.errstate(over="ignore", invalid="ignore"):
        edges = p[1:] - p[0]
    span = float(np.abs(edges).max())
    if not math.isfinite(span):
        raise table.error("points", f"the points {p.tolist()} lie further apart than a float64 can hold")
    if span == 0.0:
        raise table.error("points", f"the three points {p.tolist()} coincide: they do not define a plane")
    edges = np.ldexp(edges, -math.frexp(span)[1])  # the largest component now in [0.5, 1)
    normal = np.cross(edges[0], edges[1])
    size = np.linalg.norm(normal)
    if size <= 1e-12 * max(np.linalg.norm(edges[0]), np.linalg.norm(edges[1])) ** 2:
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
            raise table.error("pairs", "must be a non-empty list of [ball id, ball id or wall name], "
                                       f"got {shown(listed)}")
        bonded = [_read_pair(table.child(table.key(f"pairs[{k}]"), {"pair": p}), case.ids, case.walls)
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
    missing = sorted(set(balls) - set(ids.tolist()))
    if missing:
        raise table.error(key, f"ball id(s) {missing} do not exist; ids run from {ids.min()} to {ids.max()}")


def _check_unique(names, key, what, error):
    seen = set()
    for name in names:
        if name in seen:
            raise error(key, f"duplicate {what} {name!r}")
        seen.add(name)


def _check_spread(case, error):
    """The neighbour search (scarab/_kernel.c) grids the balls' bounding box in cells of at
    least their largest diameter and numbers the cells with 64-bit integers: fewer than
    2**62 of them."""
    with np.errstate(over="ignore", invalid="ignore"):
        spread = np.ptp(case.positions, axis=0)
        cells = spread / (2.0 * float(case.radii.max())) + 1.0
    if not math.prod(cells.tolist()) < 2.0**62:
        raise error("balls", f"the balls' centres spread over {spread.tolist()} m, {cells.tolist()} of their largest "
                             "diameter: a grid of such cells would have more than 2**62, the most the neighbour "
                             "search can number")


def _check_rates(case, error):
    """Each single contact's w^2 = k (1/m_i + 1/m_j) and damping rate at most MAX_RATE, the
    products of stiffness or dashpot and inverse mass the time-step estimate can hold."""
    from .timestep import MAX_RATE, single_contact_rates

    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        rates = single_contact_rates(case)
    for kind, (squared, gamma) in rates.items():
        key = "contact.ball_ball" if case.ball_wall is case.ball_ball else f"contact.{kind}"
        for what, value, unit in (("w^2 = k (1/m_i + 1/m_j)", squared, "1/s^2"),
                                  ("the damping rate c (1/m_i + 1/m_j) / 2", gamma, "1/s")):
            if not value <= MAX_RATE:
                raise error(key, f"{what} of a {kind.replace('_', '-')} contact with the lightest ball is "
                                 f"{value:.3g} {unit} (k, c: normal plus tangential and bond coefficients), "
                                 f"above the {MAX_RATE:g} the time-step estimate can hold")


def _check_steps(end_time, dt, ramps, error):
    """The run's steps end_time / dt, and the steps to the end of each ramp (key -> ramp
    time, s), at most MAX_STEPS: n dt must hold n exactly."""
    for key, span in {"control.end_time": end_time, **ramps}.items():
        steps = span / dt
        if steps > MAX_STEPS:
            raise error(key, f"{span!r} s is {steps:.3g} steps of dt = {dt!r} s, more than the 2**53 a run can count")


def _ramps(gravity, loads):
    """Dotted key -> ramp time (s) of gravity and of each load."""
    return {"gravity.ramp_time": gravity.ramp_time, **{f"loads[{i}].ramp_time": load.ramp_time
                                                       for i, load in enumerate(loads)}}


def _check_resources(case, error):
    """Refuse a case whose balls and recorded rows (ledger, traces) will not fit in memory,
    or whose rows beyond the in-memory buffers will not fit on the temporary disk
    (scarab.limits)."""
    steps = case.n_steps
    ledger = (steps // case.energy_every + 2, WIDEST_LEDGER)  # (rows, values a row) at the most
    trace = ((steps // case.trace_every + 2) * len(case.trace_balls), len(TRACE_COLUMNS))
    parts = {"balls": ball_part(case.n_balls), "output.energy_every": rows_part("ledger", *ledger),
             "output.trace_every": rows_part("trace", *trace)}
    fewer = "; record fewer rows (output.energy_every, output.trace_every) or run fewer steps"
    problem = memory_problem(list(parts.values()))
    if problem is not None:
        key = max(parts, key=lambda name: parts[name][1])
        raise error(key, f"the run ({steps} steps) {problem}" + (fewer if key != "balls" else ""))
    problem = disk_problem([ledger, trace])
    if problem is not None:
        key = "output.energy_every" if ledger[0] * ledger[1] >= trace[0] * trace[1] else "output.trace_every"
        raise error(key, f"the run ({steps} steps) {problem}{fewer}")


def _check_geometry(case, error):
    """Balls must start inside every wall and not overlap beyond max_initial_overlap."""
    from .neighbours import close_pairs

    tol = case.max_initial_overlap
    for wall in case.walls:
        gap = (case.positions - wall.point) @ wall.normal - case.radii
        worst = int(np.argmin(gap))
        if gap[worst] < -tol:
            raise error(
                "walls",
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
            raise error(
                "balls",
                f"balls {a} and {b} overlap by {-gap[worst]:.6g} m at the start; "
                f"the allowed initial overlap is control.max_initial_overlap = {tol:.6g} m",
            )
