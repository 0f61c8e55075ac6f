"""Scarab's YADE driver: runs one case in YADE 2023.02a and writes its results in Scarab's
common form.

    yade -jN -n -x script.py OUTDIR CASE.json [--no-energy]

The adapter (scarab.adapters.yade) copies this module into the run folder as script.py and
writes CASE.json beside it: the case's validated numbers and names, and the steps of its
schedule computed once by scarab.schedule.schedule_of. Nothing in that file is code. The
driver writes positions.csv, contacts.csv, energy.csv, trace.csv and wall_forces.csv (t, wall
name, the force the wall takes from the balls, at the ledger's steps) into OUTDIR at YADE's
precision, and prints `YADE_STEP n` (flushed) as it runs, at most every STEP_REPORT_S s of wall
time and at the last step, for the adapter's progress; a case whose `mode` is "bare" runs the same scene for a number of steps with none
of the harness's bookkeeping and writes only the final positions (the benchmarks' anchor).

It runs under Debian's /usr/bin/python3.11 inside `yade`, where the YADE namespace is the
module `yade`; every use of it goes through that module, passed in, so that the pure helpers
import and run anywhere (the tests give them stand-ins for Vector3 and Matrix3).

Model: ViscElMat + Ip2_ViscElMat_ViscElMat_ViscElPhys + Law2_ScGeom_ViscElPhys_Basic.
  fn = kn overlap + cn v_approach, clamped at fn >= 0 (Law2 sets normalForce = 0 when
  negative). Ip2 combines the two materials in series, k = k1 k2 / (k1 + k2), for kn, cn and
  ks alike, also for ball-wall contacts; a material value 0 is ignored (k = the other value).
  The adapter chooses material values whose combinations are the case's per-contact values;
  the driver checks phys.kn, cn, ks and tangensOfFrictionAngle of every contact it samples.

Hertz contacts (the case file's `hertz`; scarab.hertz), frictionless: FrictMat +
  Ip2_FrictMat_FrictMat_MindlinPhys + Law2_ScGeom_MindlinPhys_Mindlin, friction angle 0 and
  betas 0 (no tangential force). fn = kno overlap^(3/2) + cn v_approach, clamped at fn >= 0,
  kno = 4/3 E* sqrt(R*) with the native combination of the materials, cn = 2 betan sqrt(m*
  kn), kn = 3/2 kno sqrt(overlap) (the tangent stiffness S_n), m* the ball's mass at a wall.
  The adapter gives betan = sqrt(5/6) beta(e), which makes cn the native dashpot, and wall
  and facet materials that make up for the R* YADE takes at a wall (R/2 at a utils.wall, 2R/3
  at a facet; natively R). The driver checks kno of every contact it samples.

Frame: walls off the case's axes but mutually parallel or perpendicular (a rotated box, an
  incline) are built in the frame of their normals (`frame`, when not None), where they are
  utils.wall planes or facets flat along an axis: a tilted facet's bounding box holds every
  ball, and the collider then keeps every ball-facet pair as a potential interaction that
  InteractionLoop evaluates each step. Every output is turned back into the case's
  coordinates (`to_case`).

Shear springs (where the case has them; ks = 0 otherwise), cs = 0:
  Law2 keeps the shear force itself, F_s = rotate(F_s) + ks dt v_t, v_t the tangential part of
  the velocity of the contact point on id1 relative to id2 (velocities and spins at n-1/2,
  levers geom.contactPoint - centre), then caps |F_s| <= tan(phi) |normalForce| (the total,
  clamped normal force) by scaling it back: the native recurrence with F_s = -kt xi.
  tan(phi) per contact type from a MatchMaker, each angle the double whose tan is the case's
  mu exactly. One coefficient only (a case with static_friction != friction is refused).
  Walls: with shear springs every wall is a facet. Ig2_Facet_Sphere_ScGeom puts the contact
  point at R - overlap/2 from the centre, as the native solver; Ig2_Wall_Sphere_ScGeom puts
  it on the wall plane (lever R - overlap), which on the sliding ball alone makes the
  velocities differ from the native ones by 9e-6 m/s.
  Iteration 0: Law2 adds ks dt v_t(0) to each fresh contact, where the native start takes
  no increment (no time has passed); the hook takes that force and its moments back out
  (left in, it shifts the sliding ball's velocities by mu g dt/2).
  What differs and cannot be switched off: ScGeom::rotate turns the stored force with the
  normal, F -= F x (n_prev x n), and also twists it about the normal, F -= F x (dt/2 n_prev.(w1 +
  w2)) n_prev, where the native solver only projects onto the new tangent plane. The twist
  vanishes where no ball spins about a contact normal (a ball on a plane); in a packing it
  is the whole difference (the native recurrence with the twist added reproduces YADE's
  trace of paper_50_balls_friction to round-off), hence that case's [tolerances.yade].

Time stepping (YADE iteration n starts with O.iter == n, positions x_n, velocities v_{n-1/2}):
  ForceResetter, collider, InteractionLoop (contact forces at x_n; the dashpot uses v_{n-1/2}),
  PyRunner hook (gravity and loads of whole step n, at t_n = n dt; all whole-step outputs),
  NewtonIntegrator(damping=0): v_{n+1/2} = v_{n-1/2} + a_n dt, x_{n+1} = x_n + v_{n+1/2} dt.
  Loads: before the schedule's `ramps_end` newton.gravity and one-step forces (addF) take
  their ramped values every step; from `ramps_end` on they are final, newton.gravity and
  permanent forces (setPermF, kept by ForceResetter, included in O.forces.f), the same values.
  The hook runs only at the iterations it has work at (it sets its own iterPeriod): every step
  while the loads ramp, a relaxation averages or the ledger sums; otherwise at the trace,
  energy and equilibrium samples, the first step of an averaging window and the last step.
  Whole-step velocity v_n = v_{n-1/2} + a_n dt/2 (= mean of the two half steps).
  Initial velocity v_0 is a whole-step value: the iteration-0 forces use v_0, then the hook
  sets state.vel = v_0 - a_0 dt/2 so that Newton gives v_{1/2} = v_0 + a_0 dt/2.
  Spins likewise (balls are spheres: w_{n+1/2} = w_{n-1/2} + M_n dt/I): w_{-1/2} = w_0 - M_0 dt/(2I),
  whole-step spin w_n = w_{n-1/2} + M_n dt/(2I); a relaxation reset sets w_n = 0.
  Relaxation resets and equilibrium checks happen at the schedule's steps (`windows`,
  `checks`); the equilibrium criterion is scarab.schedule.unbalanced_ratio's: max |net force
  on a ball| over the mean elastic normal force kn overlap (Hertz: kno overlap^(3/2)) of the
  contacts that overlap.

Moving walls (a plane's or facet's `motion`: knots of a piecewise-linear velocity): fixed
  bodies that NewtonIntegrator moves at their state.vel, which the hook sets at every
  iteration n to the wall's mean velocity over the step to n + 1 (wall_step_velocity), so that
  at each whole step the wall is where the native solver puts it; the contact forces of
  iteration n see the velocity it moved with over the step to n, as natively, and iteration 0
  its velocity at t = 0. The ledger's work_walls is minus the trapezoid 1/2 (F_(n-1) + F_n) .
  (p_n - p_(n-1)) of the force each moving wall takes (O.forces.f), per step; the dashpots'
  work is on the relative motion already (Law2's velocities are relative).

Energy ledger: the driver writes the measured terms, the columns `ledger_columns` of the case
file (scarab.energy.ledger_columns without balance_error); the adapter computes the balance
from them with scarab.energy.with_balance, as for every code.
  kinetic            1/2 sum m v_n^2 with the whole-step v_n, at the sample steps only.
  elastic_ball_*     1/2 sum kn overlap^2 over active contacts, at the sample steps only;
                     Hertz: 2/5 sum kno overlap^(5/2) (the case's elastic_share).
  work_gravity       from YADE's O.trackEnergy 'gravWork' (C++, per step, uses the half-step
                     velocity before the update: sum_k m g_k . (x_k - x_{k-1})), corrected for
                     the pending step, the iteration-0 term, velocity edits at resets, and
                     turned into a trapezoid rule over the linear gravity ramp.
  work_loads         per step for the loaded balls only: trapezoid rule
                     sum_k F (f_{k-1}+f_k)/2 . v_{k-1/2} dt (v_{k-1/2} dt = x_k - x_{k-1}).
  dissipated_damping per step over the contacts: sum_k sum_c Fv_eff * v_n,c dt,
                     v_n,c = Fv/cn the approach speed at k-1/2 used by the dashpot,
                     Fv_eff = Fv, or -kn overlap where the clamp acts (force 0: the spring
                     energy then vanishes without doing work). Midpoint rule in time.
                     Hertz (whose cn changes with the overlap, so that the midpoint rule would be
                     first order): the native trapezoid, minus 1/2 (D_(k-1) + D_k) . v_(k-1/2) dt
                     summed over the bodies, D the dashpot part of a body's contact forces,
                     |Fn| - kno overlap^(3/2) per contact (`trapezoid_work`).
  removed_by_relaxation  (kinetic + elastic + potential of gravity and loads held at t) just
                     before minus just after each reset; the jump's work is booked in work_*.
  With shear springs also
  kinetic_rotational 1/2 sum I w_n^2 with the whole-step w_n, at the sample steps only.
  elastic_shear      sum |F_s|^2/(2 ks) over the contacts, at the sample steps only.
  dissipated_friction per step over the contacts (`friction_increment`): the trial force Law2
                     capped is rebuilt from its inputs (F_s and normal of the last step,
                     geom.shearInc, the spins), the slip of the step is (|F_trial| - |F_s|)/ks
                     and the loss 1/2 (|F_s,prev| + |F_s|) times it, as the native ledger does.
                     Only a contact at the Coulomb limit can have slipped, so only those are
                     rebuilt each step; at the energy samples every contact is, and a sticking
                     one must give F_trial == F_s: the rebuild checks itself.
  No term is derived from the others, so the balance measures the time discretisation
  (O(dt^2)) plus bookkeeping errors; it is not zero by construction.
  YADE sums no dashpot work (Law2_ScGeom_ViscElPhys_Basic tracks no energy), so the ledger
  needs a Python loop over the contacts every step; --no-energy switches it off (the work and
  dissipation terms are then NaN) and the hook then runs only at the sample steps and while
  loads ramp or a relaxation averages.
"""

import json
import math
import os
import sys
import time

try:  # YADE's higher-precision builds hand out mpmath numbers
    import mpmath
except ImportError:
    mpmath = None

CASE_FORMAT = "scarab-yade-case 2"  # the `format` of the case files this driver reads (2: loads per ramp class)
HOOK = "RUN.step()"  # PyRunner commands run in __main__'s namespace: this module's under `yade -x`
RUN = None  # the running Harness or BareRun, which the hook calls
SLIP_RELATIVE = 1e-9  # a shear force within this fraction of its Coulomb limit counts as at the limit
STICK_RELATIVE = 1e-9  # a rebuilt trial force within this fraction of Law2's force means the contact stuck
PHYS_RELATIVE = 1e-12  # how far a contact's kn, cn, ks, tan(phi) may be from the case's value
STEP_REPORT_S = 0.5  # s of wall time between two `YADE_STEP n` lines


# ---------------------------------------------------------------- pure helpers
def ramp(t, ramp_time):
    """Fraction of a ramped load's full value at time t (s): min(t / ramp_time, 1), 1 for a
    ramp time <= 0 (scarab.case.Ramp.factor)."""
    if ramp_time <= 0.0:
        return 1.0
    return min(t / ramp_time, 1.0)


def full_precision(x):
    """A number as text with every digit it has: repr for a double (17 significant digits,
    reads back exactly), all digits of an mpmath number (long double, float128 builds)."""
    if isinstance(x, int):
        return repr(x)
    if isinstance(x, float):
        return repr(float(x))  # float(): a float subclass (numpy's) reads back from its own repr only
    if mpmath is not None and isinstance(x, mpmath.mpf):
        return mpmath.nstr(x, mpmath.mp.dps, min_fixed=1, max_fixed=0)
    return repr(float(x))


def csv_text(header, rows):
    """CSV text: the header, then each row, strings as they are and numbers at full precision."""
    lines = [",".join(header)]
    lines += [",".join(c if isinstance(c, str) else full_precision(c) for c in row) for row in rows]
    return "\n".join(lines) + "\n"


def turned(frame, v):
    """The vector v of the scene's frame in the case's coordinates: frame * v (a Matrix3 whose
    columns are the frame's axes in the case's coordinates), or v itself without a frame."""
    return v if frame is None else frame * v


def equilibrium_ratio(largest_net_force, elastic_normal_forces):
    """scarab.schedule.unbalanced_ratio: the largest net force on a ball (N) over the mean
    elastic normal force kn overlap (N) of the contacts that overlap; inf without any."""
    if not elastic_normal_forces:
        return math.inf
    return largest_net_force / (sum(elastic_normal_forces) / len(elastic_normal_forces))


def kinetic(masses, velocities):
    """1/2 sum m |v|^2 (J)."""
    return sum(0.5 * m * v.squaredNorm() for m, v in zip(masses, velocities))


def rotational(inertias, spins):
    """1/2 sum I |w|^2 (J) of spheres."""
    return sum(0.5 * i * w.squaredNorm() for i, w in zip(inertias, spins))


def load_work(loads, t_prev, t, dt):
    """Work (J) of ramped loads over the step from t_prev to t, the trapezoid rule in the ramp
    factor: sum F (f(t_prev) + f(t))/2 . v_{n-1/2} dt. `loads`: per ramp class, (ramp time,
    [(state of a loaded ball, its total force)]); a state's vel is v_{n-1/2}, the step's
    displacement over dt."""
    w = 0.0
    for ramp_time, balls in loads:
        mean = 0.5 * (ramp(t_prev, ramp_time) + ramp(t, ramp_time))
        for st, force in balls:
            w += (force * mean).dot(st.vel)
    return w * dt


def gravity_ramp_correction(dt, ramp_time, gravity, masses, positions, starts):
    """What turns the gravity work YADE sums, sum_k m g_k . (x_k - x_{k-1}), into the
    trapezoid rule over a linear ramp, 1/2 sum_k (g_k - g_{k-1}) m . (x_k - x_{k-1}) summed
    by parts (Abel): (dt / ramp_time) sum m g . (x - x_0) at the ramp's end (J)."""
    return (dt / ramp_time) * sum(m * gravity.dot(x - x0) for m, x, x0 in zip(masses, positions, starts))


def dashpot_work(interactions, dt, cn_pairs, cn_walls):
    """Work (J) the dashpots took out over the step that ended at x_n, per contact Fv_eff Fv/cn
    dt (midpoint rule): Fv/cn is the approach speed at n-1/2 the dashpot used, and Fv_eff =
    Fv, or -Fn where the clamp acts (fn + Fv < 0: the force is 0 and the spring energy
    vanishes without doing work)."""
    s = 0.0
    if cn_pairs == cn_walls:  # one cn for all contacts: two or three attribute reads per contact
        if cn_pairs == 0.0:
            return 0.0
        for I in interactions:
            p = I.phys
            Fv = p.Fv
            if Fv < 0.0:  # the dashpot pulls: only here can the clamp act (Fn >= 0)
                Fn = p.Fn
                if Fn + Fv < 0.0:
                    s -= Fn * Fv
                    continue
            s += Fv * Fv
        return s * (dt / cn_pairs)
    for I in interactions:
        p = I.phys
        cn = p.cn
        if cn == 0.0:
            continue
        Fv = p.Fv
        Fn = p.Fn
        Fv_eff = Fv if Fn + Fv >= 0.0 else -Fn
        s += Fv_eff * Fv / cn
    return s * dt


def trapezoid_work(before, after, velocities, dt):
    """Work (J) the dashpots took out over a step of dt (s), the native ledger's trapezoid,
    minus the sum over bodies of 1/2 (D0 + D1) . v dt with D0, D1 a body's dashpot forces at
    the step's two ends and v its velocity over the step: per contact (a, b) minus 1/2 (f0 +
    f1) . (v_b - v_a) dt, f0 and f1 (N) the dashpot's force on b in `before` and `after`
    ({(a, b): vector}, a contact absent counting 0) and `velocities` (m/s) by body id."""
    work = 0.0
    for key in before.keys() | after.keys():
        f0, f1 = before.get(key), after.get(key)
        mean = f0 if f1 is None else f1 if f0 is None else f0 + f1
        work -= mean.dot(velocities[key[1]] - velocities[key[0]])
    return 0.5 * work * dt


class StepReport:
    """Prints `YADE_STEP n` (flushed: the adapter reads stdout.log while YADE runs) for a
    step n at most every `every` s of wall time, or always with `last`."""

    def __init__(self, every=STEP_REPORT_S, clock=time.time):
        self.every, self.clock, self.due = every, clock, clock()

    def __call__(self, n, last=False):
        now = self.clock()
        if last or now >= self.due:
            print('YADE_STEP %d' % n, flush=True)
            self.due = now + self.every


def contact_order(row):
    """Sort key of an output contact row (a, b, ...): by ball a, ball-ball contacts (b a ball
    id) before ball-wall ones (b a wall name), then by b."""
    return (row[0], 0 if isinstance(row[1], int) else 1, row[1])


def next_call(n, per_step, end, every, next_window):
    """The next iteration after n the hook has work at: n + 1 where it works every step
    (`per_step`: the ledger sums, loads ramp, or a relaxation averages at n + 1); else the
    first of the last step `end`, the next multiple of each interval of `every` (trace,
    energy, equilibrium checks) and the first step of the next averaging window (None: none)."""
    m = n + 1
    if per_step:
        return m
    upcoming = [end] + [m + (-m) % k for k in every]
    if next_window is not None:
        upcoming.append(next_window)
    return min(upcoming)


def wall_displacement(motion, t):
    """The displacement (m, [x, y, z]) from t = 0 to t (s) of a wall whose velocity is
    piecewise linear between the knots of `motion` (times, s; velocities, m/s, held after the
    last): the exact integral, as scarab.case.WallMotion.displacement gives it."""
    times, velocities = motion["times"], motion["velocities"]
    moved = [0.0, 0.0, 0.0]
    for k, start in enumerate(times):
        if t <= start:
            break
        last = k + 1 == len(times)
        end = t if last else min(t, times[k + 1])
        v0 = velocities[k]
        v1 = v0 if last else [a + (b - a) * (end - start) / (times[k + 1] - start) for a, b in zip(v0, velocities[k + 1])]
        moved = [m + (end - start) * 0.5 * (a + b) for m, a, b in zip(moved, v0, v1)]
    return moved


def wall_step_velocity(motion, n, dt):
    """The mean velocity (m/s) of a moving wall over the step from n dt to (n + 1) dt: what it
    moves at so that at every whole step it is where the native solver puts it."""
    before, after = wall_displacement(motion, n * dt), wall_displacement(motion, (n + 1) * dt)
    return [(b - a) / dt for a, b in zip(before, after)]


class Relaxation:
    """The paper's relaxation as the schedule gives it: averaging windows (first, reset) of
    whole steps, the positions summed over each window and their mean taken at its reset."""

    def __init__(self, windows, copy):
        self.windows = [tuple(w) for w in windows]
        self.copy = copy  # a vector's copy (yade.Vector3)
        self.i, self.sum, self.count = 0, None, 0

    def in_window(self, n):
        """Whether whole step n belongs to the averaging window of the next reset."""
        return self.i < len(self.windows) and self.windows[self.i][0] <= n <= self.windows[self.i][1]

    def next_start(self):
        """The first step of the next reset's window, None after the last reset."""
        return self.windows[self.i][0] if self.i < len(self.windows) else None

    def done(self):
        return self.i == len(self.windows)

    def average(self, n, states):
        """Adds the positions (m) of the balls' `states` at whole step n to the next reset's
        mean if n is in its window; returns whether that reset is due at n."""
        if not self.in_window(n):
            return False
        if self.sum is None:
            self.sum = [self.copy(st.pos) for st in states]
        else:
            total = self.sum
            for b, st in enumerate(states):
                total[b] = total[b] + st.pos
        self.count += 1
        return n == self.windows[self.i][1]

    def take_mean(self):
        """The mean positions (m) over the window that just ended; the next window starts empty."""
        mean = [p / self.count for p in self.sum]
        self.i, self.sum, self.count = self.i + 1, None, 0
        return mean


def arguments(argv):
    """(output folder, case file, whether to keep the ledger) from the command line
    OUTDIR CASE.json [--no-energy]."""
    energy = "--no-energy" not in argv
    positional = [a for a in argv if a != "--no-energy"]
    if len(positional) != 2:
        raise SystemExit("usage: yade -n -x script.py OUTDIR CASE.json [--no-energy]")
    return positional[0], positional[1], energy


def read_case(path):
    """The case file's data; ValueError if it is not of the format this driver reads."""
    with open(path) as f:
        case = json.load(f)
    if case.get("format") != CASE_FORMAT:
        raise ValueError("%s is not a %r file" % (path, CASE_FORMAT))
    return case


# ---------------------------------------------------------------- the scene in YADE
class YadeScene:
    """The case's bodies, materials and engines in YADE, and the loads of each whole step.
    YADE body ids 0..NB-1 are the balls in the case file's order; the walls follow."""

    def __init__(self, case, yade):
        self.yade, O, V = yade, yade.O, yade.Vector3
        self.O, self.dt = O, case["dt"]
        frame = case["frame"]
        self.frame = None if frame is None else yade.Matrix3(*[c for row in frame for c in row])
        O.reset()
        self.hertz = case.get("hertz")  # None: linear springs
        materials = self.materials(case)
        balls = case["balls"]
        self.ids = [self.add_ball(b, materials[0]) for b in balls]
        self.wall_ids = self.add_walls(case, *materials[1:])
        self.nb = len(balls)
        self.case_ids = [b["id"] for b in balls]
        if self.ids != list(range(self.nb)):
            raise RuntimeError("YADE numbered the balls %r, not 0..%d" % (self.ids[:5], self.nb - 1))
        self.yid = {b["id"]: bid for b, bid in zip(balls, self.ids)}  # case ball id -> YADE body id
        self.states = [O.bodies[bid].state for bid in self.ids]  # live references
        self.masses = [b["mass"] for b in balls]
        self.radii = [b["radius"] for b in balls]
        self.inertias = [b["inertia"] for b in balls]
        gravity = case["gravity"]
        self.gravity, self.gravity_ramp = V(*gravity["vector"]), gravity["ramp_time"]
        # per ramp class: (ramp time, [(body id, the ball's total force of the class)])
        self.loads = [(c["ramp_time"], [(self.yid[b["id"]], V(*b["force"])) for b in c["balls"]])
                      for c in case["loads"]]
        self.ramps_end = case["steps"]["ramps_end"]
        self.ramping = True  # False once gravity and loads have their final values
        # (body id, motion) of each moving wall, which starts at its velocity at t = 0
        self.moving = [(bid, w["motion"]) for bid, w in zip(self.wall_ids, case["planes"] + case["facets"])
                       if w.get("motion") is not None]
        for bid, motion in self.moving:
            O.bodies[bid].state.vel = V(*motion["velocities"][0])
        self.engines(yade, materials, case["friction_angle"])

    def move_walls(self, n):
        """Each moving wall's velocity over the step after whole step n (NewtonIntegrator moves
        the fixed bodies at their velocity): its mean velocity then."""
        for bid, motion in self.moving:
            self.O.bodies[bid].state.vel = self.yade.Vector3(*wall_step_velocity(motion, n, self.dt))

    def materials(self, case):
        """The ids of the ball, plane-wall and facet materials: ViscElMat with the given kn, cn,
        ks (series partners of the case's per-contact values) and friction angles (rad), the
        walls and facets one; with Hertz contacts FrictMat of the given Young's moduli (Pa) and
        Poisson's ratios, frictionless. Density is irrelevant, masses are set outright."""
        append, yade = self.O.materials.append, self.yade
        if self.hertz is not None:
            return [append(yade.FrictMat(young=m["young"], poisson=m["poisson"], frictionAngle=0.0, density=1000.0,
                                         label=label))
                    for m, label in zip((self.hertz["materials"][k] for k in ("ball", "wall", "facet")),
                                        ('balls', 'walls', 'facets'))]
        angles, values = case["friction_angle"], case["materials"]
        ball, wall = [append(yade.ViscElMat(kn=v["kn"], cn=v["cn"], ks=v["ks"], cs=0.0, frictionAngle=angles[kind],
                                            density=1000.0, label=label))
                      for v, kind, label in ((values["ball"], "ball_ball", 'balls'), (values["wall"], "ball_wall", 'walls'))]
        return [ball, wall, wall]

    def add_ball(self, ball, material):
        """A sphere with the ball's position (m), radius (m), mass (kg), inertia (kg m^2),
        velocity (m/s) and spin (rad/s); returns its body id."""
        V = self.yade.Vector3
        bid = self.O.bodies.append(self.yade.utils.sphere(V(*ball["position"]), ball["radius"], material=material))
        st = self.O.bodies[bid].state
        st.mass = ball["mass"]  # explicit mass and inertia, not from density
        st.inertia = V(ball["inertia"], ball["inertia"], ball["inertia"])
        st.vel = V(*ball["velocity"])  # v_0 (whole step); the harness turns it into v_{-1/2} at iteration 0
        st.angVel = V(*ball["spin"])  # w_0 likewise
        return bid

    def add_walls(self, case, plane_material, facet_material):
        """The planes (utils.wall normal to an axis), then the facets; returns their body ids."""
        O, utils, V = self.O, self.yade.utils, self.yade.Vector3
        planes = [O.bodies.append(utils.wall(w["position"], axis=w["axis"], sense=w["sense"], material=plane_material))
                  for w in case["planes"]]
        return planes + [O.bodies.append(utils.facet([V(*v) for v in f["vertices"]], material=facet_material,
                                                     fixed=True))
                         for f in case["facets"]]

    def engines(self, yade, materials, angles):
        """The engines of every step (O.engines is set by the run) and O.dt."""
        self.newton = yade.NewtonIntegrator(damping=0.0, gravity=yade.Vector3(0, 0, 0), label='newton')
        self.force_reset = yade.ForceResetter()
        self.collider = yade.InsertionSortCollider([yade.Bo1_Sphere_Aabb(), yade.Bo1_Wall_Aabb(),
                                                    yade.Bo1_Facet_Aabb()])
        ball, wall, facet = materials
        if self.hertz is None:
            # avoidGranularRatcheting=False: geom.shearInc is then the contact-point velocity Law2 itself uses
            # (Law2 ignores shearInc; the friction ledger reads it). The MatchMaker gives each contact type its angle.
            matches = ((ball, ball, angles["ball_ball"]), (ball, wall, angles["ball_wall"]))
            ip2 = yade.Ip2_ViscElMat_ViscElMat_ViscElPhys(frictAngle=yade.MatchMaker(matches=matches))
            self.law = yade.Law2_ScGeom_ViscElPhys_Basic()
        else:  # each contact type's betan (the normal dashpot, 0: none); no tangential dashpot (betas)
            b = self.hertz["betan"]
            pairs = ((ball, ball, "ball_ball"), (ball, wall, "ball_wall"), (ball, facet, "ball_wall"))
            ip2 = yade.Ip2_FrictMat_FrictMat_MindlinPhys(
                betan=yade.MatchMaker(matches=[(m1, m2, b[kind]) for m1, m2, kind in pairs]),
                betas=yade.MatchMaker(matches=[(m1, m2, 0.0) for m1, m2, _ in pairs]))
            self.law = yade.Law2_ScGeom_MindlinPhys_Mindlin()
        self.iloop = yade.InteractionLoop(
            [yade.Ig2_Sphere_Sphere_ScGeom(avoidGranularRatcheting=False), yade.Ig2_Wall_Sphere_ScGeom(),
             yade.Ig2_Facet_Sphere_ScGeom()], [ip2], [self.law])
        self.O.dt = self.dt

    def start_engines(self, hook):
        """O.engines: forces reset, collisions, contact forces, the Python `hook`, integration."""
        self.O.engines = [self.force_reset, self.collider, self.iloop, hook, self.newton]

    def to_case(self, v):
        """A vector of the scene's frame in the case's coordinates."""
        return turned(self.frame, v)

    def apply_loads(self, n):
        """Gravity and loads of whole step n, at t_n = n dt. Before the schedule's ramps_end:
        newton.gravity and a one-step force (addF) on each loaded ball, so call it every step.
        From ramps_end on their final values for good: newton.gravity, and permanent forces
        (setPermF), which every ForceResetter keeps."""
        if not self.ramping:
            return
        t = n * self.dt
        if n >= self.ramps_end:
            self.newton.gravity = self.gravity
            final = {}  # body id -> the sum of its classes' forces (setPermF replaces, it does not add)
            for T, balls in self.loads:
                for i, F in balls:
                    final[i] = final[i] + F if i in final else F
            for i, F in final.items():
                self.O.forces.setPermF(i, F)
            self.ramping = False
            return
        self.newton.gravity = self.gravity * ramp(t, self.gravity_ramp)
        for T, balls in self.loads:
            f = ramp(t, T)
            for i, F in balls:
                self.O.forces.addF(i, F * f)

    def net_force(self, bid):
        """Net force at the whole step (N): contact + loads (force container) + gravity.
        sync=True: after addF inside the same iteration an unsynced f() can be stale (after
        the relaxation's recomputation f() returned only the last addF)."""
        return self.O.forces.f(bid, True) + self.newton.gravity * self.masses[bid]

    def net_torque(self, bid):
        """Net moment at the whole step (N m; contacts only: gravity and loads act at the centre)."""
        return self.O.forces.t(bid, True)

    def body_velocities(self):
        """Every body's velocity (m/s) by body id, over the step that ended at this whole step:
        a ball's v(n-1/2), a moving wall's over that step (move_walls), a fixed wall's 0."""
        return [st.vel for st in self.states] + [self.O.bodies[w].state.vel for w in self.wall_ids]

    def whole_step_velocity(self, bid):
        """v_n = v_{n-1/2} + a_n dt/2 (m/s; the forces of this step must be complete)."""
        return self.states[bid].vel + self.net_force(bid) * (0.5 * self.dt / self.masses[bid])

    def whole_step_velocities(self):
        """Every ball's v_n, as whole_step_velocity (its arithmetic inlined: this runs at every sample)."""
        force, g, half = self.O.forces.f, self.newton.gravity, 0.5 * self.dt
        return [st.vel + (force(bid, True) + g * m) * (half / m)
                for bid, st, m in zip(range(self.nb), self.states, self.masses)]

    def whole_step_spins(self):
        """w_n = w_{n-1/2} + M_n dt/(2I) (rad/s; the moments of this step must be complete)."""
        return [self.states[bid].angVel + self.net_torque(bid) * (0.5 * self.dt / self.inertias[bid])
                for bid in range(self.nb)]

    def largest_net_force(self):
        """max |net force| over the balls (N), net_force's arithmetic inlined."""
        force, g = self.O.forces.f, self.newton.gravity
        return max((force(b, True) + g * m).norm() for b, m in zip(range(self.nb), self.masses))

    def recompute_forces(self, n):
        """Forces at the current (edited) positions, inside iteration n. Calling the
        ForceResetter engine again in the same iteration does not clear the container (the
        new forces land on top of the old ones); O.forces.reset does, once the container is
        synced: on an unsynced container it leaves the per-thread sums of the contact forces,
        which the next sync brings back. The check below makes sure it cleared."""
        forces = self.O.forces
        forces.f(0, True)  # sync
        forces.reset(False)  # False: keep the permanent forces (the final loads)
        for bid in range(self.nb):
            if forces.f(bid, True) != forces.permF(bid) or forces.t(bid, True) != forces.permT(bid):
                raise RuntimeError('force container not cleared by O.forces.reset')
        self.collider()
        self.iloop()
        self.apply_loads(n)

    def reset_to(self, positions):
        """Every ball at `positions` (m), at rest."""
        still = self.yade.Vector3(0, 0, 0)
        for st, x in zip(self.states, positions):
            st.pos = x
            st.vel = still
            st.angVel = still

    def at_rest_at_whole_step(self):
        """After a reset to rest (positions set, velocities zero, forces recomputed): v_{n-1/2} :=
        -a_n dt/2 and w_{n-1/2} := -M_n dt/(2I), so that Newton gives v_{n+1/2} = a_n dt/2 and the
        whole-step velocity and spin at the reset are zero."""
        for bid, st in enumerate(self.states):
            st.vel = self.net_force(bid) * (-0.5 * self.dt / self.masses[bid])
            st.angVel = self.net_torque(bid) * (-0.5 * self.dt / self.inertias[bid])


# ---------------------------------------------------------------- the bare run
class BareRun:
    """The scene as a YADE user would run it for the case's `bare_steps`: each step while
    the loads ramp or a relaxation averages, the loads of the step, and at a reset every ball
    put at rest (at the whole step) at its mean position over the window. The initial
    velocities and spins are taken as half-step ones and Law2's iteration-0 shear increment
    stays, as a user would leave them. No ledger, trace, check or contact output."""

    def __init__(self, case, yade):
        self.scene = YadeScene(case, yade)
        self.relaxation = Relaxation(case["steps"]["windows"], yade.Vector3)
        self.steps = case["bare_steps"]
        self.runner = yade.PyRunner(command=HOOK, iterPeriod=1, initRun=True, label='runner')
        self.scene.start_engines(self.runner)

    def step(self):
        scene = self.scene
        n = scene.O.iter
        scene.apply_loads(n)
        if self.relaxation.average(n, scene.states):
            scene.reset_to(self.relaxation.take_mean())
            scene.recompute_forces(n)
            scene.at_rest_at_whole_step()
        scene.move_walls(n)
        if not scene.ramping and self.relaxation.done() and not scene.moving:
            self.runner.dead = True

    def run(self, out, started):
        """Run the steps; write the final positions (m, case coordinates) to OUTDIR/positions.csv
        and the line YADE_BARE n=... loop_s=... script_s=..."""
        scene = self.scene
        loop = time.time()
        scene.O.run(self.steps, True)
        loop = time.time() - loop
        rows = []
        for cid, st in zip(scene.case_ids, scene.states):
            p = scene.to_case(st.pos)
            rows.append('%d,%r,%r,%r\n' % (cid, p[0], p[1], p[2]))
        with open(os.path.join(out, 'positions.csv'), 'w') as f:
            f.write('id,x,y,z\n' + ''.join(rows))
        print('YADE_BARE n=%d loop_s=%.3f script_s=%.3f' % (scene.O.iter, loop, time.time() - started))


# ---------------------------------------------------------------- contacts
class Contacts:
    """What the harness reads from the interactions: the output rows, the spring energies
    and the checks that each contact has the case's per-contact values."""

    def __init__(self, case, scene):
        self.scene, self.interactions = scene, scene.O.interactions
        names = [w["name"] for w in case["planes"]] + [f["name"] for f in case["facets"]]
        self.kind = {bid: ('ball', b["id"]) for b, bid in zip(case["balls"], scene.ids)}  # YADE id -> body
        self.kind.update((wid, ('wall', name)) for wid, name in zip(scene.wall_ids, names))
        laws = case["contact_laws"]
        self.expected = {kind: tuple(laws[name][k] for k in ("kn", "cn", "ks", "mu"))
                         for kind, name in (('bb', "ball_ball"), ('bw', "ball_wall"))}
        self.hertz = hertz = case.get("hertz")
        if hertz is not None:
            self.kh = {'bb': hertz["kh"]["ball_ball"], 'bw': hertz["kh"]["ball_wall"]}

    def hertz_factor(self, I, kind):
        """K = kh sqrt(R*) (N/m^1.5) of a Hertz contact, as the native solver has it: kh = 4/3 E*
        of the contact's kind, R* = R1 R2 / (R1 + R2) of two balls, the ball's R at a wall."""
        r = self.scene.radii
        if kind == 'bb':
            radius = r[I.id1] * r[I.id2] / (r[I.id1] + r[I.id2])
        else:
            radius = r[min(I.id1, I.id2)]  # the ball: ball ids come first
        return self.kh[kind] * math.sqrt(radius)

    def check_phys(self, a, b, I, kind):
        """kn, cn, ks and tan(friction angle) of a contact must be the case's per-contact values;
        of a Hertz contact kno (YADE's K) and tan(friction angle) = 0."""
        p = I.phys
        if self.hertz is None:
            checks = zip(('kn', 'cn', 'ks', 'tangensOfFrictionAngle'),
                         (p.kn, p.cn, p.ks, p.tangensOfFrictionAngle), self.expected[kind])
        else:
            checks = (self.stiffness(I, kind), ('tangensOfFrictionAngle', p.tangensOfFrictionAngle, 0.0))
        for name, value, expected in checks:
            if abs(value - expected) > PHYS_RELATIVE * max(abs(expected), 1e-300):
                raise RuntimeError('contact %s-%s has %s=%r, expected %r' % (a, b, name, value, expected))

    def rows(self):
        """Active contacts: (a, b, fn, overlap, n a->b, shear force on a, kind) with the case's
        conventions and coordinates; checks each contact's parameters."""
        rows = []
        to_case = self.scene.to_case
        for I in self.interactions:
            if not I.isReal:
                continue
            g, p = I.geom, I.phys
            pen = g.penetrationDepth
            fn = p.normalForce.norm()
            if not (fn > 0 or pen > 0):
                continue
            k1, k2 = self.kind[I.id1], self.kind[I.id2]
            nrm = self.scene.yade.Vector3(g.normal)  # copy: from id1 to id2
            ft = self.scene.yade.Vector3(p.shearForce)  # Law2 puts +shearForce on id2, -shearForce on id1
            if k1[0] == 'wall' or k2[0] == 'wall':
                if k1[0] == 'wall':  # Ig2_Wall/Facet_Sphere: id1 = wall, normal wall -> ball
                    a, b, nrm = k2[1], k1[1], -nrm
                else:
                    a, b, ft = k1[1], k2[1], -ft
                kind = 'bw'
            else:
                a, b, ft = k1[1], k2[1], -ft
                if a > b:
                    a, b, nrm, ft = b, a, -nrm, -ft
                kind = 'bb'
            self.check_phys(a, b, I, kind)
            rows.append((a, b, fn, pen, to_case(nrm), to_case(ft), kind))
        return rows

    def elastic(self):
        """(ball-ball, ball-wall) elastic energy 1/2 kn overlap^2 (J), or Hertz's 2/5 kno
        overlap^(5/2) (2/5: the case's elastic_share, scarab.hertz.ELASTIC_SHARE); checks kn
        (kno) of every contact."""
        ebb = ebw = 0.0
        nb = self.scene.nb
        hertz = self.hertz is not None
        share = self.hertz["elastic_share"] if hertz else 0.5
        for I in self.interactions.all(True):
            bb = I.id1 < nb and I.id2 < nb
            name, k, expected = self.stiffness(I, 'bb' if bb else 'bw')
            if k != expected and abs(k - expected) > PHYS_RELATIVE * abs(expected):
                raise RuntimeError('contact %d-%d has %s=%r, expected %r' % (I.id1, I.id2, name, k, expected))
            pen = I.geom.penetrationDepth
            if pen > 0.0:
                energy = share * k * pen * pen
                if hertz:
                    energy *= math.sqrt(pen)
                if bb:
                    ebb += energy
                else:
                    ebw += energy
        return ebb, ebw

    def stiffness(self, I, kind):
        """(name, value, the case's value) of a contact's spring factor: kn (N/m), or a Hertz
        contact's kno (N/m^1.5, hertz_factor)."""
        if self.hertz is None:
            return 'kn', I.phys.kn, self.expected[kind][0]
        return 'kno', I.phys.kno, self.hertz_factor(I, kind)

    def shear_energy(self):
        """Energy of the shear springs, sum |F_s|^2 / (2 ks) over the contacts that have them (J)."""
        return sum(0.5 * I.phys.shearForce.squaredNorm() / I.phys.ks
                   for I in self.interactions.all(True) if I.phys.ks > 0.0)

    def dashpots(self):
        """{(id1, id2): the Hertz dashpot's force on id2 (N)} of the contacts that overlap: the
        normal force less its spring's, (|Fn| - kno overlap^(3/2)) n (n from id1 to id2; with
        the clamp's share, as natively; minus that on id1)."""
        out = {}
        for I in self.interactions.all(True):
            g = I.geom
            pen = g.penetrationDepth
            if pen > 0.0:
                p = I.phys
                out[I.id1, I.id2] = g.normal * (p.normalForce.norm() - p.kno * pen * math.sqrt(pen))
        return out

    def elastic_normal_forces(self):
        """kn overlap (N) of every contact that overlaps: Law2's phys.Fn, which it computes as
        phys.kn * geom.penetrationDepth; Hertz's kno overlap^(3/2)."""
        if self.hertz is not None:
            return [I.phys.kno * pen * math.sqrt(pen) for I in self.interactions.all(True)
                    for pen in (I.geom.penetrationDepth,) if pen > 0.0]
        return [I.phys.Fn for I in self.interactions.all(True) if I.geom.penetrationDepth > 0.0]

    def drop_initial_shear_increment(self):
        """Iteration 0: Law2 has already added ks dt v_t(0) to every (fresh) contact, but at the
        start no time has passed (the native solver takes no increment there). Take that shear
        force and its moments out of the force container and store zero."""
        O, V = self.scene.O, self.scene.yade.Vector3
        for I in self.interactions.all(True):
            Fs = V(I.phys.shearForce)
            if Fs.squaredNorm() == 0.0:
                continue
            c = I.geom.contactPoint
            O.forces.addF(I.id1, Fs)
            O.forces.addF(I.id2, -Fs)
            O.forces.addT(I.id1, (c - O.bodies[I.id1].state.pos).cross(Fs))
            O.forces.addT(I.id2, -(c - O.bodies[I.id2].state.pos).cross(Fs))
            I.phys.shearForce = V(0, 0, 0)


# ---------------------------------------------------------------- the ledger
class Ledger:
    """The ledger's running sums (J) and its rows (see the module docstring)."""

    def __init__(self, case, scene, contacts, energy):
        self.scene, self.contacts, self.energy = scene, contacts, energy
        self.shear, self.energy_every = case["shear"], case["energy_every"]
        self.columns = case["ledger_columns"]
        unknown = [c for c in self.columns if c not in self.TERMS]
        if unknown:
            raise ValueError("the driver does not measure ledger terms %r" % unknown)
        laws = case["contact_laws"]
        self.cn_pairs, self.cn_walls = laws["ball_ball"]["cn"], laws["ball_wall"]["cn"]
        self.work_loads = self.dissipated = self.friction = self.removed = self.work_walls = 0.0
        self.dashpots = {}  # Hertz contacts at the last step: (id1, id2) -> (dashpot force, overlap)
        self.walls_before = None  # the moving walls' (force on them, position) at the last step
        self.gw0 = self.gw_corr = 0.0  # gravWork at iteration 1; corrections to YADE's gravity work
        self.grav_abel = None  # gravity_ramp_correction at the ramp's end
        self.starts = None  # positions at t = 0
        self.shear_prev = {}  # (id1, id2) -> (shear force, normal) at the last evaluation, for the slip
        self.loads = [(T, [(scene.states[i], F) for i, F in balls]) for T, balls in scene.loads]

    TERMS = ("t", "kinetic", "elastic_ball_ball", "elastic_ball_wall", "work_gravity", "work_loads",
             "dissipated_damping", "removed_by_relaxation", "kinetic_rotational", "elastic_shear",
             "dissipated_friction", "work_walls")

    def grav_work_yade(self):
        """YADE's own gravity work sum (negative where gravity puts energy in), J."""
        energy = self.scene.O.energy
        return energy['gravWork'] if 'gravWork' in energy.keys() else 0.0

    def start(self):
        self.starts = [self.scene.yade.Vector3(st.pos) for st in self.scene.states]
        self.walls_before = self.moving_walls()
        if self.scene.hertz is not None:
            self.dashpots = self.contacts.dashpots()

    def moving_walls(self):
        """(force on it from the balls, position) of each moving wall now (copies)."""
        O, V = self.scene.O, self.scene.yade.Vector3
        return [(V(O.forces.f(bid)), V(O.bodies[bid].state.pos)) for bid, _ in self.scene.moving]

    def wall_work(self):
        """The moving walls' work on the balls over the step just made: minus the trapezoid
        1/2 (F_(n-1) + F_n) . (p_n - p_(n-1)) of the force each takes from them (J)."""
        now = self.moving_walls()
        work = -sum(0.5 * (f0 + f1).dot(p1 - p0) for (f0, p0), (f1, p1) in zip(self.walls_before, now))
        self.walls_before = now
        return work

    def stored(self, vs, ws):
        """Kinetic plus elastic energy (J); with shear springs also rotational and shear spring
        energy (the ledger has those columns only then)."""
        scene = self.scene
        energy = kinetic(scene.masses, vs) + sum(self.contacts.elastic())
        if self.shear:
            energy += rotational(scene.inertias, ws) + self.contacts.shear_energy()
        return energy

    def step(self, n):
        """The ledger's per-step sums over the step x_{n-1} -> x_n (n >= 1)."""
        scene = self.scene
        t = n * scene.dt
        if n == 1:
            self.gw0 = self.grav_work_yade()
        self.work_loads += load_work(self.loads, (n - 1) * scene.dt, t, scene.dt)
        if scene.hertz is None:
            self.dissipated += dashpot_work(self.contacts.interactions.all(True), scene.dt, self.cn_pairs, self.cn_walls)
        else:
            now = self.contacts.dashpots()
            self.dissipated += trapezoid_work(self.dashpots, now, scene.body_velocities(), scene.dt)
            self.dashpots = now
        if scene.moving:
            self.work_walls += self.wall_work()
        if self.shear:
            self.friction += self.friction_increment(n % self.energy_every == 0)
        if scene.gravity_ramp > 0 and self.grav_abel is None and t >= scene.gravity_ramp:
            self.grav_abel = self.abel_sum(last=n)

    def abel_sum(self, last=None):
        """gravity_ramp_correction at the current step; at the ramp's `last` step K, where the
        factor rose by 1 - ramp((K-1) dt) and not by dt / T (a ramp time that is no whole
        number of steps), that step's displacement v_{K-1/2} dt at its own rise."""
        scene = self.scene
        total = gravity_ramp_correction(scene.dt, scene.gravity_ramp, scene.gravity, scene.masses,
                                        [st.pos for st in scene.states], self.starts)
        if last is not None:
            rise = 1.0 - ramp((last - 1) * scene.dt, scene.gravity_ramp) - scene.dt / scene.gravity_ramp
            total += rise * scene.dt * sum(m * scene.gravity.dot(st.vel) for m, st in zip(scene.masses, scene.states))
        return total

    def gravity_work(self, n):
        """Work of gravity on the balls from t=0 to whole step n (J, trapezoid rule)."""
        if n == 0:
            return 0.0
        scene = self.scene
        w_end = -(self.grav_work_yade() - self.gw0) + self.gw_corr
        g = scene.newton.gravity
        w_end += sum(m * g.dot(st.vel) for m, st in zip(scene.masses, scene.states)) * scene.dt  # pending step n
        if scene.gravity_ramp > 0:
            w_end -= 0.5 * (self.grav_abel if self.grav_abel is not None else self.abel_sum())
        return w_end

    def row(self, n, vs, ws):
        """The ledger row of whole step n, the case's ledger columns in order (NaN for the
        work and dissipation sums without the ledger)."""
        nan = float('nan')
        ebb, ebw = self.contacts.elastic()
        terms = {"t": n * self.scene.dt, "kinetic": kinetic(self.scene.masses, vs),
                 "elastic_ball_ball": ebb, "elastic_ball_wall": ebw}
        if self.shear:
            terms.update(kinetic_rotational=rotational(self.scene.inertias, ws),
                         elastic_shear=self.contacts.shear_energy())
        energy = self.energy
        terms.update(work_gravity=self.gravity_work(n) if energy else nan,
                     work_loads=self.work_loads if energy else nan,
                     dissipated_damping=self.dissipated if energy else nan,
                     removed_by_relaxation=self.removed if energy else nan,
                     dissipated_friction=self.friction if energy else nan,
                     work_walls=self.work_walls if energy else nan)
        return [terms[c] for c in self.columns]

    def friction_increment(self, check):
        """Energy Coulomb slip took out in the evaluation Law2 just made (J), measured per contact:
        the trial force Law2 capped is rebuilt from its own inputs, F_trial = rotate(F_prev) -
        ks shearInc (ScGeom::rotate: F -= F x (n_prev x n), then F -= F x (dt/2 n_prev.(w1 + w2)) n_prev;
        zero for a fresh contact), the slip of the step is (|F_trial| - |F_s|)/ks and the loss
        the mean friction force over the step times it, 1/2 (|F_prev| + |F_s|) slip (as natively).
        Law2 caps a trial force above tan(phi) fn down to exactly that, so a contact below it
        stuck: only contacts at the limit are rebuilt, and with `check` every contact, where a
        sticking one must give Law2's force: a check of the rebuild."""
        scene = self.scene
        V, states, nb, dt = scene.yade.Vector3, scene.states, scene.nb, scene.dt
        loss = 0.0
        now = {}
        iteration, still = scene.O.iter, V(0, 0, 0)
        for I in self.contacts.interactions.all(True):
            p = I.phys
            ks = p.ks
            if ks == 0.0:
                continue
            g = I.geom
            key = i1, i2 = I.id1, I.id2
            F, n = V(p.shearForce), V(g.normal)
            now[key] = (F, n)
            capped = F.norm()
            limit = p.normalForce.norm() * p.tangensOfFrictionAngle
            if not check and capped < limit * (1.0 - SLIP_RELATIVE):
                continue  # below the limit: Law2 kept the trial force, no slip
            old = self.shear_prev.get(key)
            if old is None or I.iterMadeReal == iteration:
                before, trial = 0.0, V(0, 0, 0)
            else:
                F0, n0 = old
                before = F0.norm()
                trial = F0 - F0.cross(n0.cross(n))
                spin = (states[i1].angVel if i1 < nb else still) + (states[i2].angVel if i2 < nb else still)  # walls do not turn
                trial = trial - trial.cross((0.5 * dt * n0.dot(spin)) * n0)
            trial = trial - ks * g.shearInc
            size = trial.norm()
            if (trial - F).norm() <= STICK_RELATIVE * (size + capped) + 1e-300:
                continue  # sticks: no slip
            if (abs(size * capped - trial.dot(F)) > STICK_RELATIVE * size * capped
                    or abs(capped - limit) > STICK_RELATIVE * size):
                raise RuntimeError('contact %d-%d: Law2 shear force %r is not the capped trial force %r'
                                   % (I.id1, I.id2, F, trial))
            loss += 0.5 * (before + capped) * (size - capped) / ks
        self.shear_prev.clear()
        self.shear_prev.update(now)
        return loss

    def reset(self, n, relaxation):
        """The relaxation reset at whole step n: every ball to its mean position over the window,
        at rest; books the energy taken out (stored energy and the potential of gravity and
        loads, held at t_n, before minus after the jump) and the jump's work."""
        scene = self.scene
        V, dt = scene.yade.Vector3, scene.dt
        e_before = self.stored(scene.whole_step_velocities(), scene.whole_step_spins() if self.shear else None)
        mean = relaxation.take_mean()
        g = scene.newton.gravity
        t = n * dt
        jump_work = 0.0  # work of gravity and loads (held at t) over the jump to the mean
        jumps = {}
        for bid in range(scene.nb):
            st = scene.states[bid]
            m = scene.masses[bid]
            v_old = V(st.vel)
            jump = mean[bid] - st.pos
            jumps[bid] = V(jump)
            self.gw_corr += m * g.dot(jump)
            jump_work += m * g.dot(jump)
            st.pos = mean[bid]
            st.vel = V(0, 0, 0)
            st.angVel = V(0, 0, 0)
            # gravWork of this iteration will see the edited velocity; the real x_n - x_{n-1} used v_old
            self.gw_corr += m * g.dot(v_old) * dt
        scene.recompute_forces(n)  # dashpots see v = 0 (whole-step velocity zero at t_r); Law2 turns the shear forces
        if scene.hertz is not None:  # the next step's dashpot work starts from the state after the reset
            self.dashpots = self.contacts.dashpots()
        if self.energy and self.shear:
            self.friction += self.friction_increment(True)
        for T, balls in scene.loads:
            for i, F in balls:
                w = (F * ramp(t, T)).dot(jumps[i])
                self.work_loads += w
                jump_work += w
        e_after = sum(self.contacts.elastic()) + self.contacts.shear_energy()
        self.removed += e_before - e_after + jump_work
        scene.at_rest_at_whole_step()
        for m, st in zip(scene.masses, scene.states):
            self.gw_corr -= m * g.dot(st.vel) * dt


# ---------------------------------------------------------------- the harness's run
class Harness:
    """The case run by the schedule's steps, with Scarab's bookkeeping: the whole-step
    initial state, the ledger, the trace, the relaxation resets, the equilibrium checks and
    the final snapshot."""

    def __init__(self, case, yade, energy):
        self.scene = scene = YadeScene(case, yade)
        self.contacts = Contacts(case, scene)
        self.ledger = Ledger(case, scene, self.contacts, energy)
        self.energy_every = case["energy_every"]
        self.relaxation = Relaxation(case["steps"]["windows"], yade.Vector3)
        self.energy, self.shear, self.end = energy, case["shear"], case["steps"]["end"]
        checks = case["steps"]["checks"]
        self.first_check, self.check_every = (checks["first"], checks["every"]) if checks else (None, 0)
        self.tolerance = case["equilibrium_tolerance"]
        self.trace_every, self.trace = case["trace"]["every"], [(cid, scene.yid[cid]) for cid in case["trace"]["balls"]]
        self.velocities = [yade.Vector3(*b["velocity"]) for b in case["balls"]]  # v_0 and w_0
        self.spins = [yade.Vector3(*b["spin"]) for b in case["balls"]]
        self.trace_rows, self.energy_rows, self.wall_rows, self.final = [], [], [], {}
        self.wall_names = [w["name"] for w in case["planes"]] + [f["name"] for f in case["facets"]]
        self.stop_reason = self.n_final = self.ratio = None
        self.hook = yade.PyRunner(command=HOOK, iterPeriod=1, initRun=True, label='hook')
        self.report = StepReport()
        scene.start_engines(self.hook)
        scene.O.trackEnergy = energy

    def is_check(self, n):
        """Whether the schedule checks the equilibrium at whole step n."""
        return self.first_check is not None and n >= self.first_check and n % self.check_every == 0

    def start(self):
        """Iteration 0: the initial state's checks, and the whole-step initial velocities and
        spins turned into the half-step ones leapfrog starts from."""
        scene = self.scene
        self.ledger.start()
        self.contacts.drop_initial_shear_increment()
        self.contacts.rows()  # checks the parameters of the initial contacts
        for b in range(scene.nb):  # v_{-1/2} = v_0 - a_0 dt/2, w_{-1/2} = w_0 - M_0 dt/(2I)
            scene.states[b].vel = self.velocities[b] - scene.net_force(b) * (0.5 * scene.dt / scene.masses[b])
            scene.states[b].angVel = self.spins[b] - scene.net_torque(b) * (0.5 * scene.dt / scene.inertias[b])

    def unbalanced_ratio(self):
        """The equilibrium criterion at this whole step (scarab.schedule.unbalanced_ratio)."""
        return equilibrium_ratio(self.scene.largest_net_force(), self.contacts.elastic_normal_forces())

    def outputs(self, n):
        """The whole-step outputs of step n (equilibrium check, trace, ledger row, final state);
        returns whether the run ends at n."""
        scene = self.scene
        t = n * scene.dt
        final = n >= self.end
        if self.is_check(n):
            self.ratio = self.unbalanced_ratio()
            if self.ratio < self.tolerance:
                final = True
                self.stop_reason = 'equilibrium'
        if final and self.stop_reason is None:
            self.stop_reason = 'end_time'
            if self.tolerance is not None:  # the criterion where the run ends, as the native solver reports it
                self.ratio = self.unbalanced_ratio()
        if n % self.trace_every == 0:
            for cid, b in self.trace:
                p, v = scene.to_case(scene.states[b].pos), scene.to_case(scene.whole_step_velocity(b))
                F = scene.to_case(scene.net_force(b))
                self.trace_rows.append((t, cid, p[0], p[1], p[2], v[0], v[1], v[2], F[0], F[1], F[2]))
        if n % self.energy_every == 0 or final:
            vs, ws = scene.whole_step_velocities(), scene.whole_step_spins() if self.shear else None
            self.energy_rows.append(self.ledger.row(n, vs, ws))
            for name, bid in zip(self.wall_names, scene.wall_ids):  # the force each wall takes from the balls
                F = scene.to_case(scene.yade.Vector3(scene.O.forces.f(bid)))
                self.wall_rows.append((t, name, F[0], F[1], F[2]))
        if final:
            self.final['positions'] = [(cid, scene.to_case(scene.yade.Vector3(scene.states[bid].pos)),
                                        scene.to_case(vs[bid]), scene.to_case(ws[bid]) if self.shear else None)
                                       for bid, cid in enumerate(scene.case_ids)]
            self.final['contacts'] = self.contacts.rows()
        return final

    def per_step(self, n):
        """Whether the hook has work at every step after n: the ledger sums, the loads ramp or
        step n + 1 is in a relaxation's averaging window."""
        return self.energy or self.scene.ramping or bool(self.scene.moving) or self.relaxation.in_window(n + 1)

    def step(self):
        """The hook of iteration n: loads, the start or the ledger's sums, the relaxation, the
        outputs; it pauses YADE at the last step and sets when it runs next."""
        scene = self.scene
        n = scene.O.iter
        scene.apply_loads(n)
        if n == 0:
            self.start()
        elif self.energy:
            self.ledger.step(n)
        if self.relaxation.average(n, scene.states):
            self.ledger.reset(n, self.relaxation)
        scene.move_walls(n)
        if self.outputs(n):
            self.n_final = n
            scene.newton.dead = True  # do not advance past the whole step n that was written
            scene.O.pause()
        self.report(n, last=self.n_final is not None)
        every = [self.trace_every, self.energy_every] + ([self.check_every] if self.check_every else [])
        self.hook.iterPeriod = next_call(n, self.per_step(n), self.end, every, self.relaxation.next_start()) - n

    def run(self, out, started):
        """Run to the last step or the equilibrium; write the four files into `out` and the line
        YADE_RESULT stop=... n=... t=... ratio=... loop_s=... script_s=... energy=..."""
        O = self.scene.O
        loop = time.time()
        O.run(self.end + 1, True)
        O.wait()
        loop = time.time() - loop
        if self.n_final is None:
            raise RuntimeError('run ended at iteration %d without the final snapshot' % O.iter)
        self.write(out)
        print('YADE_RESULT stop=%s n=%d t=%s ratio=%s loop_s=%.3f script_s=%.3f energy=%s' % (
            self.stop_reason, self.n_final, full_precision(self.n_final * self.scene.dt), self.ratio, loop,
            time.time() - started, self.energy))

    def write(self, out):
        """positions.csv, contacts.csv, energy.csv and trace.csv (Scarab's common form) in `out`."""
        spin = ['wx', 'wy', 'wz'] if self.shear else []
        files = {
            'positions.csv': (['id', 'x', 'y', 'z', 'vx', 'vy', 'vz'] + spin,
                              [(cid, p[0], p[1], p[2], v[0], v[1], v[2]) + ((w[0], w[1], w[2]) if self.shear else ())
                               for cid, p, v, w in self.final['positions']]),
            'contacts.csv': (['a', 'b', 'fn', 'overlap', 'nx', 'ny', 'nz'] + (['ft', 'ftx', 'fty', 'ftz'] if self.shear else []),
                             [self.contact_line(r) for r in sorted(self.final['contacts'], key=contact_order)]),
            'energy.csv': (self.ledger.columns, self.energy_rows),
            'trace.csv': (['t', 'id', 'x', 'y', 'z', 'vx', 'vy', 'vz', 'fx', 'fy', 'fz'], self.trace_rows),
            'wall_forces.csv': (['t', 'wall', 'fx', 'fy', 'fz'], self.wall_rows),
        }
        for name, (header, rows) in files.items():
            with open(os.path.join(out, name), 'w') as f:
                f.write(csv_text(header, rows))

    def contact_line(self, r):
        """A contacts.csv row of a contact row: +0.0 turns -0.0 into 0.0."""
        n, ft = r[4], r[5]
        line = (r[0], r[1], r[2], r[3], n[0] + 0.0, n[1] + 0.0, n[2] + 0.0)
        return line + ((ft.norm(), ft[0] + 0.0, ft[1] + 0.0, ft[2] + 0.0) if self.shear else ())


def main(argv):
    """Run the case file named on the command line (see the module docstring)."""
    global RUN
    started = time.time()
    out, path, energy = arguments(argv)
    case = read_case(path)
    import yade
    import yade.utils  # noqa: F401 (yade.utils.sphere, wall, facet)
    RUN = BareRun(case, yade) if case["mode"] == "bare" else Harness(case, yade, energy)
    RUN.run(out, started)


if __name__ == "__main__":
    main(sys.argv[1:])
