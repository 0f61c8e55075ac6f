"""Steppers: one leapfrog step of a scene, as NumPy array work or as one compiled call.

Both keep the state of a run, x (positions at step n), vh (v(n-1/2)) and forces
(the net force F_n), by component, shape (3, n), and the ledger's running sums
of the work of gravity, of the loads and of the dashpots (trapezoidal rule).
`NumpyStepper` is the readable reference. `CompiledStepper` does the same
arithmetic in `scarab/_kernel.c` (built with the package), one call per step,
because NumPy's fixed cost per call, some 40 calls a step, dominates small
scenes; tests hold the two to round-off agreement.
"""

import ctypes
import time

import numpy as np

from . import hertz
from .bonds import bond_forces, glue
from .compiled import LIBRARY, check_layout, struct_layout
from .errors import UsageError
from .forces import ContactState, hertz_dashpot, normal_contacts, spring_force, wall_forces
from .rolling import rolling_torques
from .tangential import carry, shear_springs, shear_stiffness


class NumpyStepper:
    """Leapfrog steps as NumPy array work over all balls and candidate contacts.

    The step is assembled from the pieces the scene uses (normal contacts always; shear
    springs, rolling resistance, bonds only where the case has them). Each piece
    returns forces on the balls, moments where it turns them, and the part of those
    that dissipates (dashpots, rolling torques), whose work the ledger sums by the
    trapezoidal rule over the step's displacement and rotation.
    """

    name = "numpy"
    friction_loss = 0.0  # J, friction dissipation since t = 0 (scenes with shear springs)
    shear_energy = 0.0   # J, energy in the shear springs now
    rolling_loss = 0.0   # J, work taken out by rolling resistance since t = 0
    stiffening = 0.0     # J, energy the Mindlin springs' stiffening put in since t = 0 (scarab.tangential)
    neighbour_s = 0.0    # s, wall time spent rebuilding contact lists

    work_walls = 0.0        # J, work the moving walls did on the balls since t = 0
    walls_dissipated = 0.0  # J, the dashpots' work on the moving walls' motion (part of their dissipation)

    def __init__(self, case, scene):
        self.case, self.scene = case, scene
        self.dt_over_m = case.dt / scene.masses
        self.x = np.array(case.positions.T, order="C")
        self.walls = scene.walls_at(0.0) if scene.moving_walls else None  # WallPlace now
        self.contacts = scene.contacts_at(self.x, self.walls)
        self.rebuilds = 0
        self.work_gravity = self.work_loads = self.dissipated = 0.0
        self.dissipative = self.rolling_moments = self.last_motion = None
        if scene.rotation:
            self.dt_over_inertia = case.dt / case.inertias
        if scene.shear:
            self.history = np.zeros((3, len(self.contacts.keys)))
            self.sliding = np.zeros(len(self.contacts.keys), dtype=bool)
        if scene.mindlin:  # each contact's overlap at the last evaluation: Mindlin's k_t before a step
            self.overlap = np.zeros(len(self.contacts.keys))
        if case.bonds is not None:
            self.bond_links, self.bond_state = glue(case.bonds, case.walls, self.x)
            self.bond_broken_at = np.full(case.bonds.count, np.nan)  # s
            self.bond_load_at_break = np.full((case.bonds.count, 2), np.nan)  # tension, shear force, N
            self.bond_energy = self.bond_released = 0.0

    def extra_ledger(self):
        """The ledger terms of the effects this scene has beyond normal contacts (J)."""
        extra = {}
        if self.scene.rotation:
            extra.update(zip(("kinetic_rotational", "elastic_shear", "dissipated_friction"), self.rotation_ledger()))
        if self.scene.rolling:
            extra["dissipated_rolling"] = self.rolling_loss
        if self.case.bonds is not None:
            extra.update(elastic_bonds=self.bond_energy, released_by_bonds=self.bond_released)
        if self.scene.moving_walls:
            extra["work_walls"] = self.work_walls
        if self.scene.mindlin:
            extra["shear_stiffening"] = self.stiffening
        return extra

    def wall_forces(self):
        """(all, dashpot part) of the forces (N, (walls, 3)) each wall takes from the balls now."""
        state, shear = self.state, self.wall_shear() if self.scene.shear else None
        return wall_forces(self.contacts, state.fn, state.elastic_fn, shear, len(self.case.walls))

    def wall_shear(self):
        """The shear force (N, (3, m_walls)) on the ball of each ball-wall contact now."""
        return self.shear_per_contact[:, self.contacts.n_pairs:]

    def move_walls(self, t_prev, t):
        """Put the moving walls where they are at t (the step's end), moving over the step at
        their mean velocity then (so that a wall and balls moving together stay together);
        the contacts' rebuild test counts the walls' move (scarab.neighbours)."""
        self.walls_before, self.walls = self.walls, self.scene.walls_at(t, self.walls, t_prev)
        self._place_walls()

    def _place_walls(self):
        """Hand the walls' places and velocities now to the contacts."""
        self.contacts.place_walls(self.walls.offsets, self.walls.velocities)

    def book_walls(self):
        """The work of the step (trapezoidal, like the balls') the walls' forces do on their
        displacement: on the balls, and through the dashpots (which dissipate on the balls'
        motion relative to the walls, not on theirs alone)."""
        taken, dashpots = self.wall_forces()
        moved = self.walls.points - self.walls_before.points
        before, dashpots_before = self.walls_taken
        self.work_walls -= 0.5 * float(np.vdot(before + taken, moved))
        self.walls_dissipated -= 0.5 * float(np.vdot(dashpots_before + dashpots, moved))
        self.walls_taken = taken, dashpots

    def bond_report(self):
        """run.json entries of the bonds: how many broke, and which, when (s) and under what
        tension and shear force (N)."""
        if self.case.bonds is None:
            return {}
        broken = np.flatnonzero(~np.isnan(self.bond_broken_at))
        ids, names, links = self.case.ids, self.case.wall_names(), self.bond_links
        ends = [(int(ids[a]), int(ids[b])) for a, b in zip(links.i, links.j)]
        ends += [(int(ids[b]), names[w]) for b, w in self.case.bonds.walls]
        return {
            "bonds": self.case.bonds.count,
            "bonds_broken": int(broken.size),
            "bond_breaks": [[float(self.bond_broken_at[k]), *ends[k], *map(float, self.bond_load_at_break[k])]
                            for k in broken[np.argsort(self.bond_broken_at[broken], kind="stable")]],
        }

    def refresh_contacts(self):
        """A new contact list where some ball moved more than half the skin; its cost
        (search and bookkeeping) is summed in `neighbour_s`."""
        started = time.perf_counter()
        fresh = self.scene.refresh(self.contacts, self.x, self.walls)
        if fresh is not self.contacts:
            self.rebuilds += 1
            if self.scene.shear:
                self.history, self.sliding, overlap = self.carried(fresh)
                if overlap is not None:
                    self.overlap = overlap
        self.contacts = fresh
        self.neighbour_s += time.perf_counter() - started

    def carried(self, fresh):
        """(shear stretches, sliding flags, overlaps at the last evaluation or None without
        Mindlin springs) of the contacts of `fresh`, carried over from the current list
        (tangential.carry)."""
        if self.scene.mindlin:
            return tuple(carry(self.contacts, fresh, self.history, self.sliding, self.overlap))
        return (*carry(self.contacts, fresh, self.history, self.sliding), None)

    def _evaluate(self, v, w, t, advance):
        """Forces (and moments) at x for the velocities v and spins w the contacts see."""
        scene, case = self.scene, self.case
        self.state = normal_contacts(self.x, v, self.contacts, scene.damped, case.damping_may_pull)
        forces = self.state.on_balls + scene.external_forces(t)
        moments = np.zeros_like(forces) if scene.rotation else None
        lost_f = self.state.damping_on_balls  # dissipative forces and moments
        lost_m = None
        if scene.shear:
            shear = shear_springs(v, w, scene.radii, self.contacts, self.state, self.history, self.sliding,
                                  case.dt, advance, self.overlap if scene.mindlin else None)
            self.history, self.sliding, self.shear_per_contact = shear.history, shear.sliding, shear.per_contact
            self.shear_energy = shear.energy
            forces += shear.forces
            moments += shear.moments
            self.friction_loss += shear.slip_loss
            if scene.mindlin:
                self.stiffening += shear.stiffening
                self.overlap = self.state.overlap
            lost_f, lost_m = _add(lost_f, shear.damping_forces), shear.damping_moments
        if scene.rolling:
            self.rolling_moments = rolling_torques(w, scene.radii, self.contacts, self.state)
            moments += self.rolling_moments
        if case.bonds is not None:
            bond = bond_forces(case.bonds, self.bond_links, self.bond_state, scene.radii, self.x, v,
                               w if case.bonds.turning else None, case.dt, advance)
            self._book_breaks(bond, t)
            forces += bond.forces
            if bond.moments is not None:
                moments += bond.moments
            lost_f = _add(lost_f, bond.damping_forces)
        self.forces, self.moments = forces, moments
        self.dissipative = (lost_f, lost_m)

    def _book_breaks(self, bond, t):
        self.bond_state, self.bond_energy = bond.state, bond.energy
        if bond.breaking.any():
            self.bond_released += bond.released
            if self.last_motion is not None:  # the half of the last work the kick will miss
                dx, turn = self.last_motion
                self.bond_released += 0.5 * float(np.vdot(bond.breaking_forces, dx))
                if bond.breaking_moments is not None:
                    self.bond_released += 0.5 * float(np.vdot(bond.breaking_moments, turn))
            self.bond_broken_at[bond.breaking] = t
            self.bond_load_at_break[bond.breaking] = np.stack([bond.tension, bond.shear_force], 1)[bond.breaking]

    def start(self, v_whole, t, w_whole=None):
        """Forces at x with the dashpots on the whole-step velocity v_whole, and
        v(n-1/2) = v_whole - F dt / (2 m); likewise w(n-1/2) from w_whole and the moments."""
        if self.scene.rotation:
            w_whole = np.zeros_like(v_whole) if w_whole is None else w_whole
        self._evaluate(v_whole, w_whole, t, advance=False)
        self.vh = v_whole - 0.5 * self.forces * self.dt_over_m
        if self.scene.rotation:
            self.wh = w_whole - 0.5 * self.moments * self.dt_over_inertia
        if self.scene.moving_walls:
            self.walls_taken = self.wall_forces()

    def step(self, t_prev, t):
        """Kick, drift, refresh the contacts, forces at t, work of the step."""
        self.vh += self.forces * self.dt_over_m
        dx = self.vh * self.case.dt
        turn = None
        if self.scene.rotation:
            self.wh += self.moments * self.dt_over_inertia
            turn = self.wh * self.case.dt
        self.x += dx
        self.last_motion = (dx, turn)
        if self.scene.moving_walls:
            self.move_walls(t_prev, t)
        self.refresh_contacts()
        previous, previous_rolling = self.dissipative, self.rolling_moments
        self._evaluate(self.vh, self.wh if self.scene.rotation else None, t, advance=True)
        self.add_work(*self.scene.external_work(t_prev, t, dx))
        for before, now, motion in zip(previous, self.dissipative, (dx, turn)):
            if now is not None:
                self.dissipated -= 0.5 * float(np.vdot(before + now, motion))
        if self.scene.rolling:
            self.rolling_loss -= 0.5 * float(np.vdot(previous_rolling + self.rolling_moments, turn))
        if self.scene.moving_walls:
            self.book_walls()

    def whole_step_spin(self):
        """w_n = w(n-1/2) + M_n dt / (2 I), rad/s; None in a scene without rotation."""
        return self.wh + 0.5 * self.moments * self.dt_over_inertia if self.scene.rotation else None

    def rotation_ledger(self):
        """(rotational kinetic energy, shear spring energy, friction dissipation), J."""
        spin = self.whole_step_spin()
        return 0.5 * float(np.add.reduce(spin * spin, 0) @ self.case.inertias), self.shear_energy, self.friction_loss

    def add_work(self, gravity, loads):
        """Book work (J) of gravity and loads done outside a step (a reset's jump)."""
        self.work_gravity += gravity
        self.work_loads += loads

    def totals(self):
        """Work of gravity, work of the loads, dashpot dissipation since t = 0 (J)."""
        return self.work_gravity, self.work_loads, self.dissipated + self.walls_dissipated

    def move(self, dx):
        """Displace all balls by dx (a relaxation reset); call `start` next."""
        self.x += dx
        self.refresh_contacts()

    def whole_step_velocity(self):
        return self.vh + 0.5 * self.forces * self.dt_over_m


def _add(a, b):
    """a + b where either may be None (nothing)."""
    return b if a is None else a if b is None else a + b



_P = ctypes.POINTER(ctypes.c_double)
_I = ctypes.POINTER(ctypes.c_int32)
MAX_THREADS = 64  # the kernel's most threads (MAX_THREADS in _kernel.c)
RECORD = 10       # doubles a record of a second ball's share from another thread takes (Record)


class KernelState(ctypes.Structure):
    """Mirror of the C struct `KernelState` in _kernel.c (same order, same types)."""

    _fields_ = [
        ("n", ctypes.c_int64), ("m_pairs", ctypes.c_int64), ("m_walls", ctypes.c_int64),
        ("n_groups", ctypes.c_int64), ("dt", ctypes.c_double),
        ("damped", ctypes.c_int64), ("may_pull", ctypes.c_int64),
        ("x", _P), ("vh", _P), ("dx", _P), ("dt_over_m", _P), ("mass", _P), ("radii", _P),
        ("pi", _I), ("pj", _I), ("wb", _I),
        ("wn", _P), ("woff", _P), ("wall_of", _I), ("wall_now", _P), ("wall_sums", _P), ("n_walls", ctypes.c_int64),
        ("stiffness", ctypes.c_double * 2), ("damping", ctypes.c_double * 2),
        ("hertz", ctypes.c_int64 * 2), ("hertz_force", ctypes.c_double * 2), ("hertz_damping", ctypes.c_double * 2),
        ("hertz_shear", ctypes.c_double * 2),
        ("forces", _P), ("damp", _P), ("damp_prev", _P),
        ("fn", _P), ("overlap", _P), ("dir", _P),
        ("gravity", ctypes.c_double * 3), ("gravity_ramp", ctypes.c_double), ("has_gravity", ctypes.c_int64),
        ("load_full", _P), ("load_ramp", _P),
        ("built_at", _P), ("quarter_skin_sq", ctypes.c_double),
        ("work_gravity", ctypes.c_double), ("work_loads", ctypes.c_double), ("dissipated", ctypes.c_double),
        ("rotation", ctypes.c_int64),
        ("wh", _P), ("dt_over_inertia", _P), ("moments", _P),
        ("history", _P), ("sliding", ctypes.POINTER(ctypes.c_uint16)),
        ("shear_stiffness", ctypes.c_double * 2), ("friction", ctypes.c_double * 2),
        ("static_friction", ctypes.c_double * 2),
        ("shear_energy", ctypes.c_double), ("friction_loss", ctypes.c_double), ("stiffening", ctypes.c_double),
        ("threads", ctypes.c_int64), ("team", ctypes.c_int64),
        ("ball_split", ctypes.c_int64 * (MAX_THREADS + 1)), ("pair_split", ctypes.c_int64 * (MAX_THREADS + 1)),
        ("wall_split", ctypes.c_int64 * (MAX_THREADS + 1)), ("record_split", ctypes.c_int64 * (MAX_THREADS + 1)),
        ("records", _P), ("cleared", ctypes.c_int64),
    ]


if LIBRARY is not None:
    check_layout(KernelState, struct_layout(LIBRARY.scarab_scene_layout), "KernelState of scarab/_kernel.c")


def _ptr(array, kind=_P):
    return array.ctypes.data_as(kind)


class CompiledStepper(NumpyStepper):
    """The same steps as NumpyStepper, each one compiled call (scarab/_kernel.c)."""

    name = "compiled"

    def __init__(self, case, scene, threads=1):
        if LIBRARY is None:
            raise RuntimeError("the compiled kernel scarab._kernel is not built")
        super().__init__(case, scene)
        self._state = None  # the current step's ContactState, made on first use (`state`)
        n = case.n_balls
        if n >= 2**31:
            raise UsageError(f"the compiled kernel numbers balls with 32 bits: {n} balls are too many")
        self.vh, self.dx = np.zeros((3, n)), np.zeros((3, n))
        self.forces, self.damp, self.damp_prev = np.zeros((3, n)), np.zeros((3, n)), np.zeros((3, n))
        self.mass = np.ascontiguousarray(scene.masses)
        self.load_full = np.ascontiguousarray(np.array([full for _, full in scene.load_groups]).reshape(-1, 3, n))
        self.load_ramp = np.array([load.ramp_time for load, _ in scene.load_groups], dtype=float)
        s = self.c = KernelState()
        s.n, s.n_groups, s.dt = n, len(scene.load_groups), case.dt
        s.damped, s.may_pull = int(scene.damped), int(case.damping_may_pull)
        s.x, s.vh, s.dx = _ptr(self.x), _ptr(self.vh), _ptr(self.dx)
        s.dt_over_m, s.mass = _ptr(self.dt_over_m), _ptr(self.mass)
        s.forces, s.damp, s.damp_prev = _ptr(self.forces), _ptr(self.damp), _ptr(self.damp_prev)
        s.gravity[:] = [float(g) for g in scene.gravity.vector]
        s.gravity_ramp, s.has_gravity = scene.gravity.ramp_time, int(scene.weights_full is not None)
        s.load_full, s.load_ramp = _ptr(self.load_full), _ptr(self.load_ramp)
        s.quarter_skin_sq = 0.25 * scene.skin * scene.skin
        laws = (scene.ball_ball, scene.ball_wall)  # every contact has one of the two (neighbours.build)
        s.stiffness[:] = [law.normal_stiffness for law in laws]
        s.damping[:] = [law.normal_damping for law in laws]
        s.hertz[:] = [int(law.hertz) for law in laws]
        # K / sqrt(R*) and D / (sqrt(m*) R*^(1/4)) of each Hertz law (scarab.hertz.factors at R* = m* = 1)
        s.hertz_force[:], s.hertz_damping[:] = zip(*[[float(f) for f in hertz.factors(law, 1.0, 1.0)] for law in laws])
        s.hertz_shear[:] = [float(hertz.shear_factors(law, 1.0)) for law in laws]  # 8 G* of each Mindlin law
        s.shear_stiffness[:] = [law.shear_stiffness for law in laws]
        s.friction[:] = [law.friction for law in laws]
        s.static_friction[:] = [law.static_limit for law in laws]
        s.threads = min(threads, MAX_THREADS)
        self.radii = np.ascontiguousarray(scene.radii)
        s.radii = _ptr(self.radii)
        if scene.rotation:
            s.rotation = 1
            self.wh, self.moments = np.zeros((3, n)), np.zeros((3, n))
            s.wh, s.moments = _ptr(self.wh), _ptr(self.moments)
            s.dt_over_inertia = _ptr(self.dt_over_inertia)
            self.sliding = self.sliding.astype(np.uint16)
        if scene.moving_walls:  # the walls' places and velocities in, their force sums out, each step
            self.wall_now = np.zeros((len(case.walls), 4))
            self.wall_sums = np.zeros((MAX_THREADS, len(case.walls), 6))
            s.wall_now, s.wall_sums, s.n_walls = _ptr(self.wall_now), _ptr(self.wall_sums), len(case.walls)
            self._place_walls()
        self._ref = ctypes.byref(s)
        self._bind_contacts()

    def _bind_contacts(self):
        """Point the C scene at the arrays of the current contact list."""
        cl, s = self.contacts, self.c
        m = cl.n_pairs + len(cl.wall_ball)
        self._held = [np.ascontiguousarray(a, dtype=np.int32) for a in (cl.i, cl.j, cl.wall_ball)]
        self._held += [np.ascontiguousarray(a, dtype=float) for a in (cl.wall_normal, cl.wall_offset, cl.built_at)]
        pi, pj, wb, wn, woff, built = self._held
        self.fn, self.dir = np.zeros(m), np.zeros((3, m))
        if not self.scene.mindlin:  # (Mindlin's springs need the last overlaps: refresh_contacts carried them)
            self.overlap = np.zeros(m)
        s.m_pairs, s.m_walls = cl.n_pairs, len(cl.wall_ball)
        s.pi, s.pj, s.wb = _ptr(pi, _I), _ptr(pj, _I), _ptr(wb, _I)
        s.wn, s.woff = _ptr(wn), _ptr(woff)
        if self.scene.moving_walls:  # the kernel reads each contact's wall's place and velocity in wall_now
            self._held.append(np.ascontiguousarray(cl.wall, dtype=np.int32))
            s.wall_of = _ptr(self._held[-1], _I)
        s.built_at = _ptr(built)
        s.fn, s.overlap, s.dir = _ptr(self.fn), _ptr(self.overlap), _ptr(self.dir)
        if self.scene.rotation:  # the stored displacements were carried over by refresh_contacts
            self.history = np.ascontiguousarray(self.history)
            s.history = _ptr(self.history)
            s.sliding = self.sliding.ctypes.data_as(ctypes.POINTER(ctypes.c_uint16))
        self.records = np.zeros(max(LIBRARY.scarab_partition(self._ref), 1) * RECORD)  # the threads' split
        s.records = _ptr(self.records)

    def carried(self, fresh):
        """The same as NumpyStepper.carried, in one walk through both key lists (scarab_carry)."""
        old, m = self.contacts.keys, len(fresh.keys)
        history, sliding = np.empty((3, m)), np.empty(m, dtype=np.uint16)
        overlap = np.empty(m) if self.scene.mindlin else None
        LIBRARY.scarab_carry(old.ctypes.data, len(old), self.history.ctypes.data, self.sliding.ctypes.data,
                             None if overlap is None else self.overlap.ctypes.data, fresh.keys.ctypes.data, m,
                             history.ctypes.data, sliding.ctypes.data, None if overlap is None else overlap.ctypes.data)
        return history, sliding, overlap

    def refresh_contacts(self):
        before = self.contacts
        super().refresh_contacts()
        self._state = None
        if self.contacts is not before:
            started = time.perf_counter()
            self._bind_contacts()
            self.neighbour_s += time.perf_counter() - started

    @property
    def state(self):
        """The contacts of the current step (on_balls is not kept: see `forces`); the
        kernel's steps keep neither the contact normals nor the spring part of fn, so they
        are computed here (the normals with the step's own arithmetic), once a step: the
        equilibrium check, the ledger and the stability check of one step share them."""
        if self._state is None:
            LIBRARY.scarab_directions(self._ref)
            self._state = self._contact_state()
        return self._state

    def _contact_state(self):
        elastic, share = spring_force(self.overlap, self.contacts.stiffness), 0.5
        if self.scene.hertz:
            elastic, _, share = hertz_dashpot(self.overlap, None, self.contacts, self.case.damping_may_pull)
        return ContactState(
            fn=self.fn, elastic_fn=elastic, overlap=self.overlap, direction=self.dir,
            on_balls=None, damping_on_balls=self.damp if self.scene.damped else None,
            n_pairs=self.contacts.n_pairs, energy_share=share,
        )

    def start(self, v_whole, t, w_whole=None):
        self.vh[:] = v_whole
        if self.scene.rotation:
            self.wh[:] = 0.0 if w_whole is None else w_whole
        LIBRARY.scarab_forces(self._ref, t, t, 0)
        self._state = None
        self.vh[:] = v_whole - 0.5 * self.forces * self.dt_over_m
        if self.scene.rotation:
            self.wh -= 0.5 * self.moments * self.dt_over_inertia
        if self.scene.moving_walls:
            self.walls_taken = self.wall_forces()

    @property
    def shear_per_contact(self):
        """Shear force on each contact's second body, -k_t xi (N, (3, m))."""
        return -shear_stiffness(self.contacts, self.overlap) * self.history

    def wall_shear(self):
        mp = self.contacts.n_pairs
        return -shear_stiffness(self.contacts, self.overlap)[mp:] * self.history[:, mp:]

    def _place_walls(self):
        """The kernel reads them per wall (wall_now), and its rebuild test counts their move."""
        self.wall_now[:, 0] = self.walls.offsets
        self.wall_now[:, 1:] = self.walls.velocities.T
        reach = self.contacts.reach(self.scene.skin, self.walls.offsets)
        self.c.quarter_skin_sq = reach * reach if reach > 0.0 else -1.0  # the kernel's rebuild test, squared

    def wall_forces(self):
        if not self.scene.moving_walls:
            return super().wall_forces()
        summed = self.wall_sums[: self.c.team].sum(axis=0)  # the walls' forces on the balls, as the kernel went
        return -summed[:, :3], -summed[:, 3:]

    shear_energy = property(lambda self: self.c.shear_energy)
    friction_loss = property(lambda self: self.c.friction_loss)
    stiffening = property(lambda self: self.c.stiffening)

    def step(self, t_prev, t):
        self._state = None
        if self.scene.moving_walls:
            self.move_walls(t_prev, t)
        if LIBRARY.scarab_step(self._ref, t_prev, t):
            self.refresh_contacts()
            LIBRARY.scarab_forces(self._ref, t_prev, t, 1)
        if self.scene.moving_walls:
            self.book_walls()

    def add_work(self, gravity, loads):
        self.c.work_gravity += gravity
        self.c.work_loads += loads

    def totals(self):
        return self.c.work_gravity, self.c.work_loads, self.c.dissipated + self.walls_dissipated


def compiled_lacks(case, scene):
    """None if the compiled kernel has every effect of the scene, else what it lacks."""
    missing = [name for name, used in (("bonds", case.bonds is not None), ("rolling resistance", scene.rolling),
                                       ("tangential dashpots", scene.tangential_damping)) if used]
    return ", ".join(missing) or None


def stepper_for(case, scene, kernel="auto", threads=1):
    """A stepper: "numpy", "compiled", or "auto" (compiled where it is built and has every
    effect of the scene; bonds, rolling resistance and tangential dashpots are NumPy only).
    `threads`: OpenMP threads of the compiled kernel (scenes of 4096 contacts or more)."""
    if kernel not in ("numpy", "compiled", "auto"):
        raise UsageError(f"unknown kernel {kernel!r}: use numpy, compiled or auto")
    lacking = compiled_lacks(case, scene)
    if kernel == "auto":
        kernel = "compiled" if LIBRARY is not None and lacking is None else "numpy"
    if kernel == "compiled" and lacking is not None:
        raise UsageError(f"the compiled kernel has no {lacking} yet: use --kernel numpy (or auto)")
    if kernel == "compiled" and LIBRARY is None:
        raise UsageError("the compiled kernel scarab._kernel is not built: use --kernel numpy (or auto)")
    if threads < 1:
        raise UsageError(f"threads must be at least 1, got {threads}")
    if threads > 1 and kernel == "numpy":
        raise UsageError(f"the NumPy kernel runs on one thread: --procs {threads} needs the compiled kernel, "
                         f"which this case {'cannot use: it has ' + lacking if lacking else 'can use (--kernel auto)'}")
    return CompiledStepper(case, scene, threads) if kernel == "compiled" else NumpyStepper(case, scene)
