"""A seeded family of valid cases that have a static equilibrium: packings nobody wrote.

Each seed gives one frictionless, bond-free case (`generated_case(seed)`), drawn from:
- a square box, open-topped or (`Family.closed`) closed by a lid that squeezes the balls,
  turned to a random orientation and moved (every wall off-axis);
- 10 to 2000 balls (log-uniform), radii uniform over a range of ratio up to 3, masses
  spread log-uniformly over up to three decades, independently of the radii;
- linear normal stiffness 1e4 to 1e10 N/m (ball-wall within a factor of 3 of ball-ball);
- gravity only, loads only, or both; every ball of the top layer then carries its own
  load (uneven magnitudes, up to a tenth of it sideways).
The largest weight or load squeezes a contact by 1e-5 to 5e-3 of the smallest radius.

The packing the case starts from: glass balls poured from a loose lattice (each in its own
cell, as `[[balls.random]]` does) onto the floor in a native dynamic run on soft contacts;
then, under the case's own masses, gravity and loads, energy minimisation (FIRE) lets them
rearrange where the new loads ask it, and exact equilibria on contacts stiffened a
hundredfold at a time bring the overlaps down to PREP_STRAIN: the balls start touching, at
rest, in a geometry their loads hold, and a dynamic run loads them through ramps. In a
closed box the lid is lowered onto the poured balls until they overlap by SQUEEZE_STRAIN
of the smallest radius (by its height, or where no height does, by the force pressing it),
and they start at rest under the lid alone (`_squeezed`): an open
frictionless packing's free surface carries no pressure, so it is only marginally stable
there (its slowest modes vanish with the pressure), and large open members creep for as
long as anyone has run them; a lid presses on every ball.

Every case also carries what a dynamic run needs to settle: critical dashpots for a pair
of the heaviest balls, ramps over ten contact periods of the heaviest ball, an
equilibrium stop (tight enough for the position tolerance it delivers to resolve the
contacts' overlaps) and a step of half the estimated critical one; and the position and
contact-force tolerances that stop delivers (`delivered_tolerances`). Cases are returned as
`Case` objects and written as case files (`scarab generate`), so every code reads them
like any other case.
"""

import dataclasses
import math
import tempfile
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from .case import Case, ContactLaw, EquilibriumStop, Load, Ramp, StabilityLimits, Tolerances, Wall, load_case
from .casefile import write_case
from .errors import ScarabError
from .forces import magnitudes

GRAVITY = 9.80665  # m/s^2
PREP_STRAIN = 1e-7  # overlap per smallest radius of all the case's loads on one contact: where it starts
SETTLE_STRAIN = 1e-2  # overlap per smallest radius of a column's load, where the balls rearrange
SQUEEZE_STRAIN = 1e-3  # a closed box's lid: the mean overlap per smallest radius it leaves without the loads
SQUEEZE_ROUNDS = 40    # heights of the lid one search tries after its first before a closed box is given up
SQUEEZE_SETTLINGS = 4  # searches, each after the loads packed the balls out of the lid's reach
SQUEEZE_SPREAD = 2.0   # where no height squeezes within 1.3 of SQUEEZE_STRAIN, the nearest within this factor
PRESS_ROUNDS = 12      # lid forces tried where no lid height squeezes the balls as asked
# The equilibrium stop of a dynamic run, max |F_unbalanced| / mean contact force: well above
# the criterion's round-off, so that turning, relabelling or rescaling a member, or running
# it in another code, stops it at the same step (at 1e-9, seed 3 of the small family stopped
# at step 15040, turned at 18900, in YADE turned at 16940, in LIGGGHTS at 17560); and low
# enough that a slow creep's lull does not pass for rest (at 1e-7, seed 53 of the closed
# 10-2000 family stopped at step 46060 in a creep, 1.26 position tolerances from its
# equilibrium; at 5e-8 it stops at 47520, settled, 0.25 tolerances away)
DYNAMIC_TOLERANCE = 5e-8
# A position check must resolve a member's contacts: where the stop at DYNAMIC_TOLERANCE would
# deliver a position tolerance above this part of the mean overlap (a packing with a soft mode:
# seed 1 of the small closed family, 0.27), the member's stop is made as much tighter, but not
# below STOP_FLOOR (a fifth of it; at 1e-9 the codes no longer stopped at the same step, above).
# Its tolerance shrinks with the stop, as stop_tolerances has it (proportional): measured only
# on that member so far, whose run at a stop of 3.65e-8 ends 0.035 of its tolerance away
RESOLVED_OVERLAP = 0.2
STOP_FLOOR = 1e-8
# The peers' ledgers sum the dashpot work by the midpoint rule (first order in dt); the
# generated cases' dashpots are critical for the heaviest balls, so the peers' balance
# errors are larger than in the reference cases (YADE 1.3e-5 on seed 3 of the small family).
PEER_ENERGY_BALANCE = 1e-4
# Every code's trace of a member's first, middle and last ball against the native run's, every
# TRACE_EVERY steps: the codes follow one trajectory (their ends 5e-11 m apart at worst on the
# first six members of 10-300 balls, YADE on one still rearranging; 4e-17 m on seed 3 of the
# small closed family), far closer than the position tolerance against the exact
# equilibrium, which the stop sets: a peer's error between the two shows here
PEER_TRACE = 1e-9  # m
TRACE_EVERY = 1000
MEMBER_TOLERANCES = Tolerances(peer_energy_balance_relative=PEER_ENERGY_BALANCE, trace=PEER_TRACE)


@dataclasses.dataclass(frozen=True)
class Family:
    """The ranges a generated case is drawn from."""

    balls: tuple = (10, 2000)           # number of balls, log-uniform
    radius: tuple = (3e-3, 3e-2)        # smallest radius, m, log-uniform
    radius_ratio: tuple = (1.0, 3.0)    # largest / smallest radius
    mass_decades: float = 3.0           # masses spread over up to this many decades
    stiffness: tuple = (1e4, 1e10)      # ball-ball k_n, N/m, log-uniform
    strain: tuple = (1e-5, 5e-3)        # overlap / smallest radius of the largest weight or load
    loadings: tuple = ("gravity", "loads", "both")
    closed: bool = False                # a lid squeezes the packing (SQUEEZE_STRAIN); else open-topped


def _box_walls(side):
    """Floor z = 0 and four side walls of an open-topped box of side `side` (m), normals inward."""
    return [
        Wall("floor", np.zeros(3), np.array([0.0, 0.0, 1.0])),
        Wall("x_min", np.zeros(3), np.array([1.0, 0.0, 0.0])),
        Wall("x_max", np.array([side, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0])),
        Wall("y_min", np.zeros(3), np.array([0.0, 1.0, 0.0])),
        Wall("y_max", np.array([0.0, side, 0.0]), np.array([0.0, -1.0, 0.0])),
    ]


def _loose_lattice(rng, count, radii, side):
    """Centres of `count` balls, each at a random place in its own cell of a lattice of
    spacing 2.2 R_max over the box's floor and up, filled from the bottom."""
    cell = 2.2 * radii.max()
    across = max(1, int(side // cell))
    layers = math.ceil(count / across**2) + 1
    cells = np.sort(rng.choice(across * across * layers, size=count, replace=False))
    ix, iy, iz = cells % across, (cells // across) % across, cells // (across * across)
    slack = 0.5 * cell - radii
    jitter = rng.uniform(-1.0, 1.0, (count, 3)) * slack[:, None]
    centres = (np.column_stack([ix, iy, iz]) + 0.5) * cell + jitter
    centres[:, :2] += 0.5 * (side - across * cell)  # centred on the floor
    return centres


def _poured(case):
    """Positions of the case's balls poured from its loose lattice onto the floor: a native
    dynamic run of glass balls under gravity on soft, damped contacts (the weight of a
    column squeezes one by SETTLE_STRAIN of the smallest radius), until at rest or for
    three fall times and 400 contact periods."""
    from .solver import run
    from .timestep import critical_time_step

    masses = 4.0 / 3.0 * math.pi * case.radii**3 * 2500.0  # kg
    column = 2.0 * GRAVITY * float(masses.sum()) / case.n_balls ** (2 / 3)
    soft = column / (SETTLE_STRAIN * float(case.radii.min()))
    law = ContactLaw(soft, _heavy_critical(soft, masses))
    pouring = dataclasses.replace(
        case, masses=masses, inertias=0.4 * masses * case.radii**2, ball_ball=law, ball_wall=law,
        gravity=Ramp(np.array([0.0, 0.0, -GRAVITY]), 0.0), loads=(), equilibrium=EquilibriumStop(1e-3, 50),
        energy_every=10**9,
    )
    period = 2.0 * math.pi * math.sqrt(float(masses.max()) / soft)  # s
    fall = math.sqrt(2.0 * float(case.positions[:, 2].max()) / GRAVITY)  # s
    pouring = dataclasses.replace(pouring, dt=0.5 * critical_time_step(pouring), end_time=3.0 * fall + 400.0 * period)
    return run(pouring).positions


def _relaxed(case, positions):
    """Positions where the case's own loads (its masses, gravity, loads) hold the packing:
    energy minimisation (FIRE) from `positions` on soft contacts, to a residual of 1e-4 of
    the largest external force; the balls rearrange where the new loads ask it."""
    from .equilibrium import Search, Statics, relax

    law = ContactLaw(_column_load(case) / (SETTLE_STRAIN * float(case.radii.min())), 0.0)
    soft = Statics(dataclasses.replace(case, ball_ball=law, ball_wall=law))
    x = np.array(positions.T, order="C")
    return relax(soft, x, x.copy(), math.inf, Search(), tolerance=1e-4).T.copy()


def _stiffened(case, positions):
    """The exact equilibrium of `case` reached from `positions` (a packing at rest on soft
    contacts) on contacts stiffened a hundredfold at a time, until a column's load squeezes
    one by PREP_STRAIN of the smallest radius: each stage moves the balls only as much as
    the overlaps shrink. Returns the positions and the largest overlap (m)."""
    from .equilibrium import solve_equilibrium

    column = _column_load(case)
    stiffness = column / (SETTLE_STRAIN * float(case.radii.min()))
    while True:
        law = ContactLaw(stiffness, 0.0)
        settled = solve_equilibrium(dataclasses.replace(case, positions=positions, ball_ball=law, ball_wall=law))
        positions = settled.positions
        if stiffness >= column / (PREP_STRAIN * float(case.radii.min())):
            return positions, float(settled.contacts.overlap.max(initial=0.0))
        stiffness *= 100.0


def _squeezed(case, positions, side):
    """The poured packing in a box closed by a lid: the lid lowered until the balls, jammed
    without gravity and loads, overlap by SQUEEZE_STRAIN of the smallest radius on average
    (energy minimisation, FIRE, at each height; the heights by regula falsi, halving where the
    lid barely squeezes, lowered 3 % at a time until it does; the balls pack closer each time
    the lid moves, so the squeeze a height gives can jump, and where no height gives 1.3 of
    the target the nearest within SQUEEZE_SPREAD is kept; where none is, the lid becomes a
    degree of freedom pressed by a force, scaled until it squeezes as asked); then the
    case's gravity and loads settle them (FIRE, then the exact equilibrium), and the start
    is the exact equilibrium under the lid alone from there: every ball the lid holds is
    pressed, and those it leaves free (rattlers) already rest where the loads take them.
    Where the loads packed the balls so much closer that the lid no longer squeezes them,
    the lid is lowered again from there.
    Returns the case with its lid, the start ((n, 3), m) and its largest overlap (m)."""
    from .equilibrium import FIRE_STEPS, Search, Statics, relax, solve_equilibrium

    smallest = float(case.radii.min())
    unloaded = dict(gravity=Ramp(np.zeros(3), 0.0), loads=())

    def lidded(height):
        lid = Wall("lid", np.array([0.0, 0.0, height]), np.array([0.0, 0.0, -1.0]))
        return dataclasses.replace(case, walls=case.walls + (lid,), max_initial_overlap=math.inf)

    def unloaded_at(height):
        return Statics(dataclasses.replace(lidded(height), **unloaded))

    def mean_squeeze(statics, x):
        """The mean overlap of the contacts that overlap at x, per smallest radius."""
        overlap = statics.forces(x, statics.candidates(x))[0].overlap
        return float(overlap[overlap > 0.0].mean()) / smallest if np.any(overlap > 0.0) else 0.0

    def squeeze(height, x):
        statics = unloaded_at(height)
        state = statics.forces(x, statics.candidates(x))[0]
        scale = float(state.fn[state.fn > 0.0].mean()) if np.any(state.fn > 0.0) else 1.0  # N
        x = relax(statics, x, x.copy(), math.inf, Search(), max_steps=5 * FIRE_STEPS, tolerance=1e-6, force_scale=scale)
        return x, mean_squeeze(statics, x)

    def lid_height(x, height, loose):
        """The lid's height (m) between `height` and the loose top, and the balls squeezed there."""
        x, strain = squeeze(height, x)
        over, under = None, (loose, 0.0)  # (height, strain) of the lid above and below the target strain
        closest = (math.inf, None)  # (how far from the target strain, by the log of their ratio; (height, x))
        for tried in range(SQUEEZE_ROUNDS + 1):
            off = abs(math.log(max(strain, 1e-300) / SQUEEZE_STRAIN))
            if off < math.log(1.3):
                return height, x
            closest = min(closest, (off, (height, x.copy())), key=lambda c: c[0])
            if tried == SQUEEZE_ROUNDS:
                if closest[0] < math.log(SQUEEZE_SPREAD):  # the squeeze jumps as the balls rearrange:
                    return closest[1]  # the nearest one the search found
                break
            if strain > SQUEEZE_STRAIN:
                over = (height, strain)
            else:  # where nothing touches, a lid on the highest ball squeezes no more
                under = (height if strain > 0.0 else min(height, float(np.max(x[2] + case.radii))), strain)
            if over is None:  # not squeezed yet: lower the lid
                new = 0.97 * under[0]
            else:  # regula falsi between the two, kept inside them; halving where the lid barely
                (h_over, s_over), (h_under, s_under) = over, under  # squeezes (the balls just rearrange)
                new = h_over + (s_over - SQUEEZE_STRAIN) / (s_over - s_under) * (h_under - h_over)
                if s_under < 0.1 * SQUEEZE_STRAIN or not (
                        h_over + 0.05 * (h_under - h_over) < new < h_under - 0.05 * (h_under - h_over)):
                    new = 0.5 * (h_over + h_under)
            x[2] *= new / height
            height = new
            x, strain = squeeze(height, x)
        return pressed(x, height)

    def pressed(x, height):
        """Where no height squeezes as asked: the lid pressed by a force instead (_PressedLid),
        the force scaled by the target over the squeeze it gave (linear springs)."""
        force = SQUEEZE_STRAIN * smallest * min(case.ball_ball.normal_stiffness, case.ball_wall.normal_stiffness)
        scale, force = force, force * (side / (2.0 * float(case.radii.mean()))) ** 2  # N: a contact's, a layer's
        for _ in range(PRESS_ROUNDS):
            lid = _PressedLid(unloaded_at, force)
            start = lid.joined(x, height)
            moved = relax(lid, start, start.copy(), math.inf, Search(), max_steps=5 * FIRE_STEPS, tolerance=1e-6,
                          force_scale=scale)
            x, height = np.ascontiguousarray(moved[:, :-1]), float(moved[2, -1])
            squeezed = mean_squeeze(unloaded_at(height), x)
            if abs(math.log(max(squeezed, 1e-300) / SQUEEZE_STRAIN)) < math.log(1.3):
                return height, x
            force *= SQUEEZE_STRAIN / max(squeezed, 0.01 * SQUEEZE_STRAIN)
        raise ScarabError(f"a closed box: neither {SQUEEZE_ROUNDS + 1} lid heights (within a factor {SQUEEZE_SPREAD:g}) "
                          f"nor {PRESS_ROUNDS} lid forces (within 1.3) squeeze the balls by {SQUEEZE_STRAIN:g} of the "
                          f"smallest radius (last {squeezed:.3g})")

    volume = float(np.sum(4.0 / 3.0 * math.pi * case.radii**3))  # m^3
    loose = float(np.max(positions[:, 2] + case.radii))  # m, the pour's top
    height = max(volume / (side * side * 0.66), 2.2 * float(case.radii.max()))  # about as dense as jammed
    x = np.array(positions.T, order="C")
    x[2] *= height / loose
    for _ in range(SQUEEZE_SETTLINGS):
        height, x = lid_height(x, height, loose)
        closed = lidded(height)
        x = relax(Statics(closed), x, x.copy(), math.inf, Search(), max_steps=5 * FIRE_STEPS, tolerance=1e-2)
        settled = solve_equilibrium(dataclasses.replace(closed, positions=x.T.copy()))
        start = solve_equilibrium(dataclasses.replace(closed, positions=settled.positions, **unloaded))
        overlap = start.contacts.overlap
        if overlap.size and float(overlap.mean()) >= SQUEEZE_STRAIN / 3.0 * smallest:
            return closed, start.positions, float(overlap.max())
        x, loose = np.array(start.positions.T, order="C"), height  # the loads packed the balls closer: again
    raise ScarabError(f"a closed box: the loads pack the balls out of the lid's reach {SQUEEZE_SETTLINGS} times")


class _PressedLid:
    """The statics of balls under a lid that is one more degree of freedom: x has a last
    column, the lid's point (0, 0, h), and the lid carries `force` (N) down against the
    balls' push up, so that energy minimisation (equilibrium.relax, on this object as on a
    Statics) finds the balls and the lid in balance: the lid presses with `force` at the
    height that takes. `statics_at(h)`: the Statics of the box with its lid (the last wall,
    normal -z) at height h, built again where the contacts are. The lid's residual is
    divided by the number of balls it touches, so that it moves at about a ball's pace
    under FIRE's one inertia (the balance it finds is the same)."""

    def __init__(self, statics_at, force):
        self.statics_at, self.force = statics_at, force
        self.statics = None

    def joined(self, x, height):
        """(3, n + 1): the balls' positions x ((3, n), m) and the lid's point at `height` (m)."""
        return np.concatenate([x, [[0.0], [0.0], [height]]], axis=1)

    def candidates(self, x):
        self.statics = self.statics_at(float(x[2, -1]))
        self.reach, self.lid = self.statics.reach, len(self.statics.case.walls) - 1
        return self.statics.candidates(x[:, :-1])

    def forces(self, x, contacts):
        on_lid = contacts.wall == self.lid
        at_lid = dataclasses.replace(contacts, wall_offset=np.where(on_lid, -x[2, -1], contacts.wall_offset))
        state, force = self.statics.forces(x[:, :-1], at_lid)
        pushed = state.fn[contacts.n_pairs:][on_lid]
        lid = (float(pushed.sum()) - self.force) / max(1, int(np.count_nonzero(pushed)))
        return state, np.concatenate([force, [[0.0], [0.0], [lid]]], axis=1)

    def damping_metric(self, contacts, state):
        """The balls' metric (Statics.damping_metric), and the lid's: the stiffness of one
        wall contact (its residual is per ball it touches), also while it touches none, so
        that FIRE's inertia never lets it fall faster than a ball on a wall would move."""
        lid = np.full(3, self.statics.laws[1].normal_stiffness)
        return np.concatenate([self.statics.damping_metric(contacts, state), lid])


def _column_load(case):
    """N: the external load a column of balls carries, the whole load over the balls of a layer."""
    from .equilibrium import Statics

    return 2.0 * float(np.sum(magnitudes(Statics(case).external))) / case.n_balls ** (2 / 3)


def _heavy_critical(stiffness, masses):
    """N s/m: the critical dashpot of a pair of the heaviest balls; the lighter ones are then
    overdamped, which settles a packing of masses over decades in the fewest steps."""
    return 2.0 * math.sqrt(stiffness * float(masses.max()) / 2.0)


def _log_uniform(rng, low, high):
    return float(math.exp(rng.uniform(math.log(low), math.log(high))))


def generated_case(seed, family=Family(), folder=None):
    """The case of `seed` drawn from `family` (see the module docstring), written to
    folder/<its name>.toml and read back from there: as every code will read it (a wall is
    its three points). Without a folder, a temporary one, removed once the case is read
    (the case's path then names the file it was read from, which no longer exists)."""
    if folder is not None:
        return load_case(write_generated(seed, folder, family))
    with tempfile.TemporaryDirectory(prefix="scarab_generated_") as temporary:
        return load_case(write_generated(seed, temporary, family))


def _drawn(seed, family, path):
    """The case of `seed` as drawn, before it is written (see the module docstring)."""
    from .equilibrium import solve_equilibrium
    from .timestep import critical_time_step
    from .transform import moved

    rng = np.random.default_rng(seed)
    count = int(round(_log_uniform(rng, *family.balls)))
    smallest = _log_uniform(rng, *family.radius)
    radii = smallest * rng.uniform(1.0, rng.uniform(*family.radius_ratio), count)
    across = max(2, math.ceil(math.sqrt(count / rng.uniform(2.0, 6.0))))  # balls along a side: 2-6 layers
    side = across * 2.0 * float(radii.mean()) * 1.05 + 2.0 * float(radii.max())

    stiffness = _log_uniform(rng, *family.stiffness)
    wall_stiffness = stiffness * _log_uniform(rng, 1.0 / 3.0, 3.0)
    force = _log_uniform(rng, *family.strain) * min(stiffness, wall_stiffness) * smallest  # N, largest weight or load
    loading = family.loadings[int(rng.integers(len(family.loadings)))]
    decades = rng.uniform(0.0, family.mass_decades)
    spread = 10.0 ** rng.uniform(0.0, decades, count)  # masses log-uniform over `decades`
    heaviest = force / GRAVITY if loading != "loads" else force / (GRAVITY * 10.0 ** family.mass_decades)
    masses = heaviest * spread / spread.max()  # kg; with loads only, the weights they would have are small
    case = dataclasses.replace(
        _template(path, seed, family, np.arange(1, count + 1), _box_walls(side)),
        positions=_loose_lattice(rng, count, radii, side), radii=radii, masses=masses,
        inertias=0.4 * masses * radii**2, gravity=Ramp(np.array([0.0, 0.0, -GRAVITY if loading != "loads" else 0.0]), 0.0),
        ball_ball=ContactLaw(stiffness, 0.0), ball_wall=ContactLaw(wall_stiffness, 0.0),
    )
    positions = _poured(case)
    if loading != "gravity":
        tops = positions[:, 2] + radii
        top = case.ids[tops > tops.max() - 2.0 * radii.max()]
        case = dataclasses.replace(case, loads=tuple(_uneven_load(rng, force, int(b)) for b in top))
    if family.closed:
        case, positions, overlap = _squeezed(case, positions, side)
    else:
        positions, overlap = _stiffened(case, _relaxed(case, positions))

    heavy_period = 2.0 * math.pi * math.sqrt(float(masses.max()) / stiffness)  # s, a heavy ball on one contact
    ramp = 10.0 * heavy_period
    damping = _heavy_critical(stiffness, masses)
    case = dataclasses.replace(
        case, positions=positions, ball_ball=ContactLaw(stiffness, damping),
        ball_wall=ContactLaw(wall_stiffness, damping), gravity=Ramp(case.gravity.vector, ramp),
        loads=tuple(dataclasses.replace(load, ramp_time=ramp) for load in case.loads),
        max_initial_overlap=2.0 * overlap,
    )
    case = dataclasses.replace(case, dt=0.5 * critical_time_step(case), end_time=ramp + 20000.0 * heavy_period,
                               equilibrium=EquilibriumStop(DYNAMIC_TOLERANCE, 20), energy_every=1000,
                               trace_balls=tuple(int(b) for b in case.ids[[0, case.n_balls // 2, -1]]),
                               trace_every=TRACE_EVERY)
    case = _resolving_stop(case, solve_equilibrium(case))
    rotation = Rotation.random(random_state=rng).as_matrix()
    return moved(case, rotation, rng.uniform(-1.0, 1.0, 3) * side)


def delivered_tolerances(case, exact):
    """A member's tolerances (MEMBER_TOLERANCES, whatever `case` holds) with its position and
    contact-force tolerances against the exact equilibrium widened to what its equilibrium
    stop delivers (scarab.equilibrium.stop_tolerances, at its exact equilibrium `exact`),
    where that is larger than the default: the stop (DYNAMIC_TOLERANCE, or tighter:
    _resolving_stop) leaves the balls that part of the mean contact force from balance,
    farther than 1e-10 m in a packing with soft modes, and forces up to a few 1e-3 of the
    mean apart where the slowest mode changes overlaps."""
    from .equilibrium import stop_tolerances

    return _member_tolerances(*stop_tolerances(case, exact))


def _member_tolerances(position, force):
    base = MEMBER_TOLERANCES
    return dataclasses.replace(base, position=max(base.position, position),
                               equilibrium_force_relative=max(base.equilibrium_force_relative, force))


def _resolving_stop(case, exact):
    """The member with its delivered tolerances, its stop made tighter (down to STOP_FLOOR)
    where DYNAMIC_TOLERANCE would deliver a position tolerance above RESOLVED_OVERLAP of the
    mean overlap at its exact equilibrium `exact`: both tolerances the stop delivers are
    proportional to its own."""
    from .equilibrium import stop_tolerances

    position, force = stop_tolerances(case, exact)
    resolved = RESOLVED_OVERLAP * float(np.mean(exact.contacts.overlap)) if len(exact.contacts.overlap) else math.inf
    stop = case.equilibrium.tolerance
    tighter = min(1.0, max(STOP_FLOOR / stop, resolved / position)) if position > 0.0 else 1.0
    return dataclasses.replace(case, equilibrium=dataclasses.replace(case.equilibrium, tolerance=tighter * stop),
                               tolerances=_member_tolerances(tighter * position, tighter * force))


def _uneven_load(rng, force, ball):
    """A load on one ball: down, |F| in [0.2, 1] of `force` (N), up to a tenth of it sideways."""
    sideways = rng.uniform(-0.1, 0.1, 2)
    return Load(force * rng.uniform(0.2, 1.0) * np.array([sideways[0], sideways[1], -1.0]), 0.0, (ball,))


def _template(path, seed, family, ids, walls):
    """A Case of the family's fixed parts, its balls and laws to be filled in."""
    count = len(ids)
    zeros = np.zeros((count, 3))
    return Case(
        name=member_name(seed, family),
        description=f"scarab.generate seed {seed}: {count} balls in a turned {'closed' if family.closed else 'open'} box",
        path=path, sha256="", ids=ids, positions=zeros, velocities=zeros, radii=np.ones(count), masses=np.ones(count),
        inertias=np.ones(count), angular_velocities=zeros, walls=tuple(walls), ball_ball=ContactLaw(1.0, 0.0),
        ball_wall=ContactLaw(1.0, 0.0),
        damping_may_pull=False, gravity=Ramp(np.zeros(3), 0.0), loads=(), dt=1.0, end_time=1.0,
        max_initial_overlap=1.0, relaxation=None, equilibrium=None, bonds=None, trace_balls=(), trace_every=1,
        energy_every=10, references=(),
        tolerances=MEMBER_TOLERANCES,
        stability=StabilityLimits(), sweep=None,
    )


def member_name(seed, family):
    """generated_<seed>, or generated_<seed>_closed in a closed box (another case, as drawn)."""
    return f"generated_{seed}" + ("_closed" if family.closed else "")


def write_generated(seed, folder, family=Family()):
    """Write the case of `seed` to folder/<its name>.toml (member_name); return the path."""
    path = Path(folder) / f"{member_name(seed, family)}.toml"
    header = f"Generated by scarab.generate: seed {seed}, {family}."
    return write_case(_drawn(seed, family, path), path, header=header)
