"""The data model of a case: frozen dataclasses in SI units, and the vocabularies a case
file is checked against.

A `Case` holds its balls as NumPy arrays in id order and the rest as the dataclasses
below (walls, contact laws, ramps and loads, the relaxation scheme, the equilibrium stop,
bonds, tolerances, instability limits, the sweep grid and reference values). Nothing here
reads a file or checks a value: `scarab.case.reading` builds these from a case file.
"""

import bisect
import dataclasses
import functools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

PRECISION_NAMES = ("double", "longdouble", "float128")  # what a code may compute in ([sweep] precision)
METRIC_NAMES = ("position", "force", "reference", "energy", "trajectory")  # scarab.accuracy.METRICS
QUANTITIES = {
    "position": "final position of `ball` (value: [x, y, z] in m)",
    "contact_force": "final normal force of contact `pair` (value in N)",
    "overlap": "final overlap of contact `pair` (value in m)",
    "contact_duration": "time `pair` spends in geometric contact (value in s)",
    "restitution": "ratio of separation to approach speed of `pair` (value: -)",
    "max_overlap": "largest overlap of `pair` over its trace (value in m)",
    "bounce_height": "largest height of the ball of `pair` = [ball, wall] above the wall (its centre's distance "
                     "from the plane) after its `bounce`-th contact with it and before the next (value in m)",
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
STATISTICS_MEASURES = {  # scarab.bulk computes them
    "packing_fraction": "solid fraction in `region`",
    "coordination": "mean contacts per ball (rattlers apart) and their distribution",
    "force_distribution": "P(f/<f>) of the ball-ball normal forces",
    "fabric": "anisotropy of the contact normals' fabric tensor",
    "wall_force": "each wall's normal force",
    "kinetic_energy": "kinetic energy of all balls",
    "speed": "mean and spread of the balls' speeds",
}
PERTURBATIONS = {
    "positions": "each ball's initial position moved by 1e-12 of its radius (normal, seeded by the member)",
    "relabel": "the balls numbered in a random order (seeded by the member)",
}


@dataclass(frozen=True)
class StabilityLimits:
    """Thresholds of the instability checks, and what a hard case expects (a case's
    `[stability]` table)."""

    overlap_fraction: float = 0.5  # overlap / smaller radius of the pair
    energy_error: float = 0.1      # |balance error| / energy given
    override_time_step_guard: bool = False  # run above the estimated critical step on purpose
    expect: str = None             # "stable" or "unstable": the property a hard case must keep


def sphere_masses(radii, density):
    """Masses (kg) of solid spheres of `radii` (m) and `density` (kg/m^3), 4/3 pi R^3 rho in
    LIGGGHTS' order of operations, so that its densities give these masses exactly. A value
    beyond float64 is inf, which the ball checks refuse with its key, not a warning."""
    with np.errstate(over="ignore", under="ignore"):
        return 4.0 * np.pi / 3.0 * radii * radii * radii * density


def solid_sphere_inertias(masses, radii):
    """Moments of inertia (kg m^2) of solid spheres, 2/5 m R^2 (inf or 0 beyond float64, refused
    by the ball checks)."""
    with np.errstate(over="ignore", under="ignore"):
        return 0.4 * masses * radii * radii


@dataclass(slots=True)
class Ball:
    """One ball as a case file gives it, listed or generated, before the balls become the
    Case's arrays. A record of reading only, so not frozen (that would cost a setattr call
    per field of every ball)."""

    id: int
    position: list                     # m
    velocity: list                     # m/s
    radius: float                      # m
    mass: float                        # kg
    key: str                           # the dotted key errors about the ball name
    inertia: float = None              # kg m^2; None: 2/5 m R^2, a solid sphere
    angular_velocity: tuple = (0.0, 0.0, 0.0)  # rad/s


@dataclass(frozen=True)
class WallMotion:
    """A wall's translation: its velocity (m/s) is piecewise linear in time between the knots
    (`times`, s, ascending from 0; `velocities`, (k, 3)) and stays at the last knot's after
    it. A constant velocity is one knot at t = 0."""

    times: np.ndarray
    velocities: np.ndarray

    @functools.cached_property
    def _pieces(self):
        """(knot times as a list, the slope (m/s^2, (k, 3)) after each knot, 0 after the
        last, and the displacement (m, (k, 3)) at each knot: the segments' trapezoids)."""
        slopes = np.vstack([np.diff(self.velocities, axis=0) / np.diff(self.times)[:, None], np.zeros((1, 3))])
        steps = np.diff(self.times)[:, None] * 0.5 * (self.velocities[1:] + self.velocities[:-1])
        return self.times.tolist(), slopes, np.concatenate([np.zeros((1, 3)), np.cumsum(steps, axis=0)])

    def _knot(self, t):
        """The knot at or before time t (s): its index and t less its time."""
        times = self._pieces[0]
        k = bisect.bisect_right(times, t) - 1
        return k, t - times[k]

    def velocity(self, t):
        """The velocity (m/s, (3,)) at time t (s >= 0)."""
        if math.isinf(t):
            return self.velocities[-1].copy()
        k, since = self._knot(t)
        return self.velocities[k] + self._pieces[1][k] * since

    def displacement(self, t):
        """The exact displacement (m, (3,)) from t = 0 to t (s >= 0; inf where the wall comes
        to rest): the integral of the piecewise linear velocity."""
        _, slopes, travelled = self._pieces
        if math.isinf(t):
            return travelled[-1].copy()
        k, since = self._knot(t)
        return travelled[k] + since * (self.velocities[k] + 0.5 * since * slopes[k])

    def turns(self):
        """The times (s) inside its segments where a velocity component changes sign: with the
        knots, where the wall's path turns back."""
        times, v = self.times, self.velocities
        return [float(times[k] + (times[k + 1] - times[k]) * v[k, c] / (v[k, c] - v[k + 1, c]))
                for k in range(len(times) - 1) for c in range(3) if v[k, c] * v[k + 1, c] < 0.0]

    @property
    def settles(self):
        """Whether the wall comes to rest after its last knot."""
        return not np.any(self.velocities[-1] != 0.0)


@dataclass(frozen=True)
class Wall:
    """A plane through `point` (at t = 0) with unit `normal` pointing into the space; fixed,
    or translated by its `motion` (WallMotion).

    The normal is (p2 - p1) x (p3 - p1) for the three points as listed: list them
    counter-clockwise as seen from inside the space.
    """

    name: str
    point: np.ndarray
    normal: np.ndarray
    motion: WallMotion = None

    def point_at(self, t):
        """The wall's point (m) at time t (s)."""
        return self.point if self.motion is None else self.point + self.motion.displacement(t)

    @property
    def axis(self):
        """Index 0, 1, 2 if the wall is normal to x, y, z, else None."""
        hits = np.flatnonzero(np.abs(self.normal) == 1.0)
        return int(hits[0]) if hits.size == 1 else None


@dataclass(frozen=True)
class ContactLaw:
    """The law of one kind of contact. model "linear": a normal spring (N/m) and viscous
    dashpot (N s/m), an incremental shear spring (N/m) with Coulomb friction coefficient (-),
    a tangential dashpot (N s/m, acting while the link sticks) and a rolling friction
    coefficient (-). model "hertz": Hertz's normal force 4/3 E* sqrt(R*) overlap^(3/2) of
    two bodies of Young's modulus `young_modulus` (Pa) and Poisson's ratio `poisson_ratio`,
    with LIGGGHTS' `model hertz` dashpot for the coefficient of restitution `restitution`
    (scarab.hertz), and with friction > 0 Mindlin's shear spring k_t = 8 G* sqrt(R* overlap)
    (scarab.hertz.shear_factors); its normal_stiffness, normal_damping and shear_stiffness are
    0 (unused)."""

    normal_stiffness: float
    normal_damping: float
    shear_stiffness: float = 0.0
    friction: float = 0.0          # sliding coefficient
    static_friction: float = None  # static coefficient (>= friction); None: the same as friction
    tangential_damping: float = 0.0  # c_t, N s/m
    rolling_friction: float = 0.0    # mu_r of the constant directional torque model
    model: str = "linear"          # "linear" or "hertz"
    young_modulus: float = 0.0     # Pa, of both bodies (hertz)
    poisson_ratio: float = 0.0     # of both bodies (hertz)
    restitution: float = 1.0       # coefficient of restitution of LIGGGHTS' hertz dashpot (hertz)
    damping_fit: str = "liggghts"  # how restitution sets the Hertz dashpot: a key of scarab.hertz.DAMPING_FITS

    @property
    def static_limit(self):
        """The static coefficient in force: static_friction, or friction if not given."""
        return self.friction if self.static_friction is None else self.static_friction

    @property
    def hertz(self):
        return self.model == "hertz"

    @property
    def mindlin(self):
        """Whether the law has Mindlin's shear springs: Hertz's law with friction."""
        return self.hertz and self.friction > 0.0

    @property
    def shear_spring(self):
        """Whether the law has shear springs: linear ones (k_t > 0) or Mindlin's."""
        return self.shear_stiffness > 0.0 or self.mindlin

    @property
    def dashpot(self):
        """Whether the normal force has a dashpot: c_n > 0, or a Hertz restitution below 1."""
        return self.normal_damping > 0.0 or (self.hertz and self.restitution < 1.0)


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
class LoadClass(Ramp):
    """The loads of one ramp time, summed per ball: `vector` ((k, 3), N) holds the total force
    on each ball of `balls` ((k,) ids, in the order the class's loads first name them), its
    loads' vectors added in the case's order from zero; a ball a load names twice carries it
    once. Every code applies the loads as these totals (Case.load_classes)."""

    balls: np.ndarray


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
    equilibrium_force_relative: float = 1e-6  # contact forces vs the exact equilibrium's, per mean force
    force_relative: float = 1e-6        # each contact force (and shear force) vs the native solver's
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
class Statistics:
    """A case judged by bulk measures (scarab.bulk) instead of ball by ball: the measures
    (names of STATISTICS_MEASURES), the measurement region ((2, 3) low and high corners, m;
    None: no packing fraction), the native ensemble's size and perturbation (a key of
    PERTURBATIONS), the z-score limit of scalars and the significance of the distributions'
    two-sample test. Measured at the end of the run."""

    measures: tuple
    region: np.ndarray = None
    ensemble: int = 6
    perturbation: str = "positions"
    z: float = 3.0
    significance: float = 0.01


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
    bounce: int = None    # the contact (1, 2, ...) after which a bounce_height is measured

    def describe(self):
        if self.ball is None and self.pair is None:
            return self.quantity.replace("_", " ")
        target = f"ball {self.ball}" if self.ball is not None else f"contact {self.pair[0]}-{self.pair[1]}"
        return f"{self.quantity} of {target}" + (f" after bounce {self.bounce}" if self.bounce is not None else "")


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
    vtk_every: int = None  # steps between ParaView frames of a native run (scarab.paraview); None: no frames
    statistics: Statistics = None  # judged by bulk measures against a native ensemble; None: ball by ball

    @property
    def n_balls(self):
        return len(self.ids)

    @property
    def n_steps(self):
        """Number of steps to reach end_time."""
        return int(round(self.end_time / self.dt))

    @property
    def ramp_end(self):
        """Time (s) after which gravity, all loads and the walls' velocities are constant."""
        return max([self.gravity.ramp_time] + [load.ramp_time for load in self.loads]
                   + [float(w.motion.times[-1]) for w in self.moving_walls])

    @property
    def moving_walls(self):
        """The walls that move (a tuple of Wall)."""
        return tuple(w for w in self.walls if w.motion is not None)

    @functools.cached_property
    def load_classes(self):
        """The loads per ramp time (LoadClass), in the order of each ramp time's first load."""
        classes = {}
        for load in self.loads:
            totals = classes.setdefault(load.ramp_time, {})
            for ball in dict.fromkeys(int(b) for b in load.balls):
                totals[ball] = totals[ball] + load.vector if ball in totals else 0.0 + load.vector
        out = []
        for ramp_time, totals in classes.items():
            vector = np.array(list(totals.values()), dtype=float).reshape(-1, 3)
            balls = np.array(list(totals), dtype=np.int64)
            vector.setflags(write=False)
            balls.setflags(write=False)  # shared by every code's input: read-only, as the case's arrays
            out.append(LoadClass(vector, ramp_time, balls))
        return tuple(out)

    @functools.cached_property
    def _ids_ascending(self):
        return np.argsort(self.ids, kind="stable")

    @property
    def hertz(self):
        """Whether some contact the case can have follows Hertz's law: a ball pair (two balls
        or more) or a ball-wall contact (a wall)."""
        return (self.n_balls > 1 and self.ball_ball.hertz) or (bool(self.walls) and self.ball_wall.hertz)

    @property
    def mindlin(self):
        """Whether some contact the case can have has Mindlin's shear springs (Hertz with friction)."""
        return (self.n_balls > 1 and self.ball_ball.mindlin) or (bool(self.walls) and self.ball_wall.mindlin)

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
