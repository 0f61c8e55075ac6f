"""The native Scarab solver: leapfrog time integration of a case.

Velocities live at half steps (v(n-1/2), v(n+1/2)), positions, forces and
accelerations at whole steps n, as in the paper's "modified Euler" scheme:

    v(n+1/2) = v(n-1/2) + F_n dt / m
    x(n+1)   = x(n) + v(n+1/2) dt

A state given at rest or with whole-step velocities v_n (the initial state, a
relaxation reset) starts with v(n-1/2) = v_n - F_n dt / (2 m), so that free
flight follows the exact parabola. Each step is array work over all balls and
candidate contacts; the only Python-level work per step is bookkeeping.
"""

import functools
import time
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from .version import __version__
from .columns import TRACE_COLUMNS, ledger_columns
from .energy import STORED, Ledger, kinetic_energy
from .limits import RowTable
from .neighbours import build
from .ordering import numbering_for
from .results import WALL_COLUMNS, RunResult, add_wall_rows, attach_contact_points, contacts_in_touch, wall_table
from .stepping import stepper_for
from .interrupts import Interrupted, deferred
from .schedule import schedule_of, unbalanced_ratio
from .stability import CHECK_EVERY, InstabilityError, energy_problem, ledger_problem, state_problem, suggested_step
from .timestep import time_step_limit


@dataclass(frozen=True)
class WallPlace:
    """The walls at one time: their points (m, (walls, 3)), p . n (m, (walls,)), velocities
    (m/s, (3, walls)) and displacements since t = 0 (m, (walls, 3))."""

    points: np.ndarray
    offsets: np.ndarray
    velocities: np.ndarray
    shifts: np.ndarray


@dataclass(frozen=True)
class Setup:
    """The arrays set up once from a case, and the effects it uses (what a step assembles)."""

    masses: np.ndarray
    radii: np.ndarray
    wall_points: np.ndarray
    wall_normals: np.ndarray
    gravity: object           # the gravity Ramp
    weights_full: np.ndarray  # m g at full gravity, N, (3, n); None without gravity
    load_groups: tuple        # per ramp time: (its LoadClass, the full force (3, n) N of its loads)
    skin: float               # Verlet skin, m
    ball_ball: object         # ContactLaw of ball pairs
    ball_wall: object         # ContactLaw of ball-wall contacts
    damped: bool              # any normal dashpot in the scene
    hertz: bool               # some contacts follow Hertz's law
    shear: bool               # contacts have shear springs (history, friction)
    mindlin: bool             # some shear springs are Mindlin's (Hertz with friction): k_t varies
    tangential_damping: bool  # contacts have tangential dashpots
    rolling: bool             # contacts have rolling resistance
    rotation: bool            # anything exerts moments (shear springs, turning bonds), so balls turn
    effects: tuple            # names of the active effects
    walls: tuple = ()         # the case's walls (Wall)
    moving_walls: bool = False  # some walls move (Wall.motion)

    @classmethod
    def of(cls, case):
        walls = case.walls
        gravity = bool(np.any(case.gravity.vector != 0.0))
        groups = []  # per ramp time: (its LoadClass, the full force of its loads on every ball)
        for load_class in case.load_classes:
            full = np.zeros((3, case.n_balls))
            full[:, case.index_of(load_class.balls)] = load_class.vector.T
            groups.append((load_class, full))
        damped = case.ball_ball.dashpot or (walls and case.ball_wall.dashpot)
        laws = [case.ball_ball] + ([case.ball_wall] if walls else [])
        shear = any(law.shear_spring for law in laws)
        mindlin = case.mindlin
        tangential_damping = any(law.tangential_damping > 0.0 for law in laws)
        rolling = any(law.rolling_friction > 0.0 for law in laws)
        bonds = case.bonds
        rotation = shear or (bonds is not None and bonds.turning)
        named = [
            ("normal_spring", True), ("hertz", case.hertz), ("normal_damping", damped), ("shear_spring", shear),
            ("mindlin", mindlin),
            ("friction", shear), ("tangential_damping", tangential_damping), ("rolling_resistance", rolling),
            ("rotation", rotation), ("bonds", bonds is not None), ("gravity", gravity),
            ("external_loads", bool(groups)), ("moving_walls", bool(case.moving_walls)),
        ]
        effects = [name for name, active in named if active]
        return cls(
            masses=case.masses,
            radii=case.radii,
            wall_points=np.array([w.point for w in walls]).reshape(-1, 3),
            wall_normals=np.array([w.normal for w in walls]).reshape(-1, 3),
            gravity=case.gravity,
            weights_full=case.gravity.vector[:, None] * case.masses if gravity else None,
            load_groups=tuple(groups),
            skin=0.1 * float(case.radii.min()),
            ball_ball=case.ball_ball,
            ball_wall=case.ball_wall,
            damped=bool(damped),
            hertz=case.hertz,
            shear=shear,
            mindlin=mindlin,
            tangential_damping=tangential_damping,
            rolling=rolling,
            rotation=rotation,
            effects=tuple(effects),
            walls=walls,
            moving_walls=bool(case.moving_walls),
        )

    @functools.cached_property
    def _wall_offsets(self):
        """p . n (m) of each wall at t = 0, and the (index, WallMotion) of each moving wall."""
        moving = [(k, w.motion) for k, w in enumerate(self.walls) if w.motion is not None]
        return np.einsum("wk,wk->w", self.wall_points, self.wall_normals), moving

    def walls_at(self, t, before=None, t_before=None):
        """Where the walls are at time t (s): their WallPlace, with the mean velocity since
        they were at `before` (a WallPlace, at t_before), or without it their velocity at t.
        Only the moving walls are computed (a step of a scene with moving walls does this)."""
        offsets, moving = self._wall_offsets
        offsets, shifts = offsets.copy(), np.zeros_like(self.wall_points)
        velocities = np.zeros((3, len(self.walls)))
        for k, motion in moving:
            shift = shifts[k] = motion.displacement(t)
            offsets[k] += float(shift @ self.wall_normals[k])
            # from the displacements, not the points: no cancellation far from the origin
            velocities[:, k] = motion.velocity(t) if before is None else (shift - before.shifts[k]) / (t - t_before)
        return WallPlace(self.wall_points + shifts, offsets, velocities, shifts)

    def contacts_at(self, x, walls=None):
        """A new candidate contact list for positions x ((3, n), m), with the walls at their
        place `walls` (a WallPlace; None: the fixed walls' points)."""
        if walls is None:
            return build(x, self.radii, self.masses, self.wall_points, self.wall_normals, self.skin, self.ball_ball,
                         self.ball_wall)
        return build(x, self.radii, self.masses, walls.points, self.wall_normals, self.skin, self.ball_ball,
                     self.ball_wall, walls.velocities, walls.offsets)

    def refresh(self, contacts, x, walls=None):
        """`contacts`, or a rebuilt list if some ball moved more than half the skin (with
        moving walls, some ball and wall together: ContactList.needs_rebuild)."""
        offsets = None if walls is None else walls.offsets
        return self.contacts_at(x, walls) if contacts.needs_rebuild(x, self.skin, offsets) else contacts

    def external_forces(self, t):
        """Gravity plus loads on every ball at time t, N, (3, n)."""
        if self.weights_full is not None:
            forces = self.gravity.factor(t) * self.weights_full
        else:
            forces = np.zeros((3, len(self.masses)))
        for load, full in self.load_groups:
            forces = forces + load.factor(t) * full
        return forces

    def external_work(self, t0, t1, dx):
        """Trapezoidal work (J) of gravity and of the loads over a displacement dx
        ((3, n), m) made between times t0 and t1."""
        gravity = 0.0
        if self.weights_full is not None:
            mean_g = 0.5 * (self.gravity.factor(t0) + self.gravity.factor(t1)) * self.gravity.vector
            gravity = float(mean_g @ (dx @ self.masses))
        loads = 0.0
        for load, full in self.load_groups:
            loads += 0.5 * (load.factor(t0) + load.factor(t1)) * float(np.vdot(full, dx))
        return gravity, loads


def active_effects(case):
    """The names of the effects `case` uses (normal springs, dashpots, shear springs, ...):
    what every code must model for it, and all the native solver computes."""
    return Setup.of(case).effects


class StabilityWatch:
    """The native run's instability checks (see scarab.stability) on the current state."""

    def __init__(self, case, stepper, ledger):
        self.case, self.stepper, self.ledger = case, stepper, ledger
        self.inverse_masses, self.inverse_inertias = 1.0 / case.masses, 1.0 / case.inertias

    def _contact_name(self, k):
        c, ids = self.stepper.contacts, self.case.ids
        if k < c.n_pairs:
            return f"{ids[c.i[k]]}-{ids[c.j[k]]}"
        w = k - c.n_pairs
        return f"{ids[c.wall_ball[w]]}-{self.case.walls[c.wall[w]].name}"

    def problem(self, t):
        """The first sign of instability now (t, s), as text, or None."""
        s, c, radii = self.stepper, self.stepper.contacts, self.case.radii
        smaller = np.concatenate([np.minimum(radii[c.i], radii[c.j]), radii[c.wall_ball]])
        found = state_problem(self.case, s.x.T, s.whole_step_velocity().T, s.state.overlap / smaller,
                              self._contact_name, self.case.stability, t)
        ends, dt = self.ledger.ends(), self.case.dt
        half_kick = 0.125 * dt * dt * float(np.add.reduce(s.forces * s.forces, 0) @ self.inverse_masses)
        if s.scene.rotation:
            half_kick += 0.125 * dt * dt * float(np.add.reduce(s.moments * s.moments, 0) @ self.inverse_inertias)
        return found or ledger_problem(ends) or energy_problem(ends, self.case.stability, half_kick)


class Trace:
    """Positions, velocities and net forces of the traced balls over time."""

    def __init__(self, case):
        self.index = case.index_of(case.trace_balls)
        self.ids = np.asarray(case.trace_balls, dtype=float)
        self.rows = RowTable(len(TRACE_COLUMNS))

    def record(self, t, x, v, forces):
        block = np.empty((len(self.index), 11))
        block[:, 0], block[:, 1] = t, self.ids
        block[:, 2:5], block[:, 5:8] = x[:, self.index].T, v[:, self.index].T
        block[:, 8:11] = forces[:, self.index].T
        self.rows.append(block)

    def table(self):
        """Every row, (rows, 11): in memory, or a memory map where they outgrew the buffer."""
        rows = self.rows.array()
        return rows if self.rows.spilled else rows.copy()


class Relaxation:
    """The paper's relaxation as it runs: running sums of positions over each averaging
    window of the case's Schedule, and the mean to reset the balls to at each reset."""

    def __init__(self, schedule, shape):
        self.windows = schedule.windows()
        self.sum, self.count = np.zeros(shape), 0

    def due(self, n, x):
        """Add x (positions at step n) to the window; True if step n is a reset."""
        if not self.windows:
            return False
        first, reset = self.windows[0]
        if n >= first:
            self.sum += x
            self.count += 1
        return n == reset

    def take_mean(self):
        """The window's mean positions; the next window starts now."""
        mean = self.sum / self.count
        self.sum[:], self.count = 0.0, 0
        self.windows.pop(0)
        return mean


def equilibrium_ratio(stepper):
    """The equilibrium criterion (scarab.schedule.unbalanced_ratio) of the stepper's state."""
    state = stepper.state
    return unbalanced_ratio(stepper.forces, state.elastic_fn, state.overlap)


def _relaxation_reset(scene, stepper, ledger, mean, t):
    """The paper's reset at time t (s): every ball to its mean position `mean` ((3, n), m),
    velocities to zero. The energy taken out is kinetic + elastic + potential of the
    external forces (held at their value at t), before minus after the jump."""
    before = kinetic_energy(scene.masses, stepper.whole_step_velocity()) + sum(stepper.state.elastic_energy())
    before += sum(v for k, v in stepper.extra_ledger().items() if k in STORED)
    jump = mean - stepper.x
    stepper.move(jump)
    stepper.start(np.zeros_like(jump), t)
    jump_gravity, jump_loads = scene.external_work(t, t, jump)
    stepper.add_work(jump_gravity, jump_loads)
    after = sum(stepper.state.elastic_energy())
    after += sum(v for k, v in stepper.extra_ledger().items() if k in STORED)
    ledger.remove(before - after + jump_gravity + jump_loads)


def _loop(case, scene, stepper, ledger, record, watch, resets, progress, interrupt, schedule, every_frame):
    """The time loop of `_run`, to the end time, the equilibrium stop, the first sign of
    instability or an interrupt (`interrupt.requested`, read once a step); returns the last
    step, the last unbalanced ratio, whether equilibrium was reached and the problem found.
    `every_frame`: steps between ParaView frames, 0 for none."""
    dt, n_steps, stop = case.dt, case.n_steps, case.equilibrium
    step, every_energy, every_trace = stepper.step, case.energy_every, case.trace_every
    ratio, reached, problem, n = np.inf, False, None, 0
    last_report = -np.inf  # the first report at step 256, then at most every 0.5 s
    for n in range(1, n_steps + 1):
        t = n * dt
        step(t - dt, t)
        if resets.windows and resets.due(n, stepper.x):
            _relaxation_reset(scene, stepper, ledger, resets.take_mean(), t)
        if schedule.is_check(n):
            ratio = equilibrium_ratio(stepper)
            reached = ratio < stop.tolerance
        final = reached or n == n_steps
        if final or n % every_energy == 0 or n % every_trace == 0 or (every_frame and n % every_frame == 0):
            record(t, n, final)
        problem = watch.problem(t) if final or n % CHECK_EVERY == 0 else None
        if problem is not None:
            record(t, n, True)  # the state it was found in ends the files
            break
        if reached:
            break
        if interrupt.requested:
            record(t, n, True)  # the files end at this whole step
            break
        if progress is not None and n % 256 == 0:
            now = time.perf_counter()
            if now - last_report > 0.5:
                progress(n, n_steps, t)
                last_report = now
    if progress is not None:
        progress(n, n_steps, n * dt)  # where it ended
    return n, ratio, reached, problem


def run(case, progress=None, unsafe_dt=False, kernel="auto", threads=1, frames=None):
    """Integrate `case` to its end time or to equilibrium; return a RunResult.

    progress(step, n_steps, t) is called at step 256, then about twice a second of wall
    time, and with the step the run ended at.
    unsafe_dt skips the critical time step guard (for stability studies).
    kernel: "numpy" (the reference), "compiled" or "auto" (compiled where built);
    threads: OpenMP threads of the compiled kernel, and the most NumPy's BLAS may use
    (its idle threads would otherwise spin on the other cores between calls).
    frames: a scarab.paraview.Frames that gets the state every `frames.every` steps and the
    last one (ParaView output), or None.
    """
    # a value that overflows is not warned about: the instability checks report the
    # non-finite state or ledger it leads to, in one message
    quiet = np.errstate(over="ignore", invalid="ignore", divide="ignore")
    with threadpool_limits(limits=threads, user_api="blas"), quiet:
        return _run(case, progress, unsafe_dt, kernel, threads, frames)


def _run(case, progress, unsafe_dt, kernel, threads, frames):
    started = time.perf_counter()
    original, order = case, numbering_for(case)
    if order is not None:  # big cases run numbered along a space-filling curve (scarab.ordering)
        case = case.renumbered(order)
    back = slice(None) if order is None else np.argsort(order)  # the case's balls in the run's numbering
    dt_limit = time_step_limit(case, unsafe_dt)
    scene = Setup.of(case)
    stepper = stepper_for(case, scene, kernel, threads)
    stepper.start(np.array(case.velocities.T, order="C"), 0.0, np.array(case.angular_velocities.T, order="C"))
    ledger = Ledger(ledger_columns(scene.rotation, scene.rolling, case.bonds is not None, scene.moving_walls,
                                   scene.mindlin))
    trace = Trace(case)

    recorded = {"energy": -1, "trace": -1, "frame": -1}  # the last step written to each
    walls = {name: [] for name in WALL_COLUMNS} if case.walls else None  # walls.csv, at the ledger's steps


    def frame(t, n):
        spins = stepper.whole_step_spin().T[back] if scene.rotation else None
        contacts = contacts_in_touch(case, stepper.contacts, stepper.state,
                                     stepper.shear_per_contact if scene.shear else None)
        frames.write(n, t, original.ids, stepper.x.T[back], original.radii, stepper.whole_step_velocity().T[back],
                     spins, contacts, case.wall_names())

    def record(t, n, final):
        if (n % case.energy_every == 0 or final) and recorded["energy"] < n:
            kinetic = kinetic_energy(scene.masses, stepper.whole_step_velocity())
            ledger.record(t, kinetic, *stepper.state.elastic_energy(), *stepper.totals(), stepper.extra_ledger())
            if walls is not None:
                add_wall_rows(walls, t, case.walls, stepper.wall_forces()[0])
            recorded["energy"] = n
        # (a case without traced balls skips the whole-step velocities they would need)
        if (n % case.trace_every == 0 or final) and recorded["trace"] < n and len(trace.index):
            trace.record(t, stepper.x, stepper.whole_step_velocity(), stepper.forces)
            recorded["trace"] = n
        if frames is not None and (n % frames.every == 0 or final) and recorded["frame"] < n:
            frame(t, n)
            recorded["frame"] = n
        if frames is not None and final:
            frames.close()

    record(0.0, 0, False)
    schedule = schedule_of(case)
    resets = Relaxation(schedule, stepper.x.shape)
    loop_started = time.perf_counter()
    watch = StabilityWatch(case, stepper, ledger)
    with deferred() as interrupt:
        outcome = _loop(case, scene, stepper, ledger, record, watch, resets, progress, interrupt, schedule,
                        0 if frames is None else frames.every)
    return _finish(case, original, back, scene, stepper, ledger, trace, walls, started,
                   time.perf_counter() - loop_started, dt_limit, threads, outcome, interrupt)


def _finish(case, original, back, scene, stepper, ledger, trace, walls, started, loop_seconds, dt_limit, threads,
            outcome, interrupt):
    """The RunResult of a run that ended as `outcome` (last step, ratio, reached, problem)
    says; InstabilityError or Interrupted, carrying it, where the run did not end well."""
    n, ratio, reached, problem = outcome
    dt, stop = case.dt, case.equilibrium
    if stop is not None and not reached:
        ratio = equilibrium_ratio(stepper)
    unstable = None
    if problem is not None:
        unstable = {"step": n, "t": n * dt, "problem": problem, "suggested_dt": suggested_step(case, dt_limit)}
    info = {
        "code": "scarab",
        "version": __version__,
        "case": case.name,
        "case_file": str(case.path),
        "case_sha256": case.sha256,
        "dt": dt,
        "critical_dt_estimate": float(dt_limit),
        "critical_dt_method": dt_limit.method,
        "steps": n,
        "simulated_time": n * dt,
        "wall_clock_s": time.perf_counter() - started,
        "loop_s": loop_seconds,
        "equilibrium_stop": stop is not None,
        "equilibrium_reached": bool(reached),
        "unbalanced_ratio": ratio if np.isfinite(ratio) else None,
        "neighbour_rebuilds": stepper.rebuilds,
        "neighbour_s": stepper.neighbour_s,
        **stepper.bond_report(),
        "kernel": stepper.name,
        "threads": threads if stepper.name == "compiled" else 1,
        "active_effects": list(scene.effects),
        "n_balls": case.n_balls,
        **({"unstable": unstable} if unstable else {}),
        **({"interrupted": {"step": n, "t": n * dt, "signal": interrupt.signal_name}} if interrupt.requested else {}),
    }
    result = attach_contact_points(original, RunResult(
        ids=original.ids.copy(),
        positions=stepper.x.T[back].copy(),
        velocities=stepper.whole_step_velocity().T[back].copy(),
        spins=None if not scene.rotation else stepper.whole_step_spin().T[back].copy(),
        contacts=contacts_in_touch(case, stepper.contacts, stepper.state,
                                   stepper.shear_per_contact if scene.shear else None),
        energy=ledger.table(),
        trace=trace.table(),
        info=info,
        walls=None if walls is None else wall_table(walls),
    ))
    if unstable:
        raise InstabilityError(
            f"{case.path}: the run became unstable at step {n} (t = {n * dt:.6g} s): {problem}. "
            f"dt = {dt:.4g} s, estimated critical step {dt_limit:.4g} s: try dt <= {unstable['suggested_dt']:.3g} s",
            result,
        )
    if interrupt.requested:
        raise Interrupted(f"{case.path}: interrupted by {interrupt.signal_name} at step {n} (t = {n * dt:.6g} s)",
                          result, n)
    return result
