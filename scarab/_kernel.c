/* Compiled leapfrog step of the Scarab solver: the same arithmetic as the NumPy
 * reference (scarab/forces.py, scarab/stepping.py NumpyStepper), one C call per step.
 *
 * Layout: vectors by component, x[c * n + i] for ball i, dir[c * m + k] for contact k,
 * contacts = ball pairs first (m_pairs, sorted by their first ball i, then j), then
 * ball-wall contacts (m_walls, sorted by ball). From some 1e5 balls on, a step is bound by
 * memory traffic, so a contact keeps only what the next step needs or the ledger cannot
 * rebuild: its balls (32-bit), fn, overlap, the shear stretch and sliding flag; the two
 * contact laws are numbers, radii sums and wall radii come from the balls' radii, the
 * normals are computed when asked (scarab_directions), the spring part of fn and the shear
 * force in Python. Ball vectors are stored by component, (3, n), as in NumPy (README.md's
 * "Choices" says why not ball by ball). Loaded through ctypes (scarab/stepping.py); the Python module below is
 * empty and only makes this file an ordinary extension that setuptools builds and installs.
 *
 * A step is three passes: over the balls (kick, drift, and clearing the force sums), over
 * the contacts (each run of pairs that share their first ball sums that ball's force,
 * dashpot force and moment in registers, in the order the contacts come, so the sums are
 * those of adding each contact to memory in turn), and over the balls again (gravity,
 * loads, the ledger's sums). Built for AVX-512 (setup.py's scarab._kernel_v4), the contact
 * pass evaluates the pairs a block at a time in SIMD lanes and then adds them in the same
 * order (pairs_loop_blocked); the baseline build evaluates and adds each pair in turn.
 *
 * Threads (OpenMP, `threads` > 1, from PARALLEL_MIN contacts or balls on): the balls are cut
 * into one range per thread (scarab_partition, at each new contact list), each with about
 * as many pairs; a thread owns its balls: it moves them, evaluates the contacts whose first
 * ball is its own and adds to its own balls directly, while a contact whose second ball
 * belongs to a later thread leaves that ball's share in a record, which the owner adds
 * after a barrier, in the order of the records. The ledger's sums are summed per thread
 * and then in thread order. So a run is reproducible for a given thread count (other
 * counts differ from it by round-off in the order of the sums).
 */
#include <Python.h>
#include "_layout.h"
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#ifdef _OPENMP
#include <omp.h>
#endif

#define PARALLEL_MIN 4096
#define MAX_THREADS 64
/* the pieces of the contact loops: inlined into each specialised loop (see CONTACT_LOOPS) */
#define INLINE static inline __attribute__((always_inline))

typedef struct {
    int64_t n, m_pairs, m_walls, n_groups;
    double dt;
    int64_t damped, may_pull;
    double *x, *vh, *dx, *dt_over_m, *mass, *radii;         /* (3, n), (3, n), (3, n), (n), (n), (n) */
    int32_t *pi, *pj, *wb;                                  /* contact index arrays (32 bits: less to read) */
    double *wn, *woff;                                      /* per ball-wall contact: inward normal (3, m_walls), p . n */
    /* moving walls (NULL: every wall at rest, and woff per contact): the wall of each ball-wall
     * contact, each wall's p . n and velocity now (n_walls, 4), and per thread of the team each
     * wall's force on the balls and its dashpot part (team, n_walls, 6), summed as the walls go */
    int32_t *wall_of;
    double *wall_now, *wall_sums;
    int64_t n_walls;
    double stiffness[2], damping[2];                        /* k_n, c_n of ball pairs [0] and ball-wall contacts [1] */
    /* Hertz contacts (scarab/hertz.py), per kind: f_el = hertz_force sqrt(R*) d^1.5, c = hertz_damping
     * sqrt(m*) R*^(1/4) d^(1/4), i.e. 4/3 E* and 2 sqrt(5/6) beta sqrt(2 E*); hertz: the kind has them;
     * with rotation, Mindlin's k_t = hertz_shear sqrt(R*) d^(1/2), hertz_shear = 8 G* (0: frictionless) */
    int64_t hertz[2];
    double hertz_force[2], hertz_damping[2], hertz_shear[2];
    double *forces, *damp, *damp_prev;                      /* (3, n): net force, dashpot part (now, last step) */
    double *fn, *overlap, *dir;                             /* per contact; dir (3, m) */
    double gravity[3];
    double gravity_ramp;
    int64_t has_gravity;
    double *load_full, *load_ramp;                          /* (groups, 3, n), (groups) */
    double *built_at;                                       /* (3, n) */
    double quarter_skin_sq;
    double work_gravity, work_loads, dissipated;
    /* shear springs and rotation (rotation != 0 only): see scarab/tangential.py */
    int64_t rotation;
    double *wh, *dt_over_inertia, *moments;                 /* (3, n), (n), (3, n) */
    double *history;                                        /* (3, m): xi, the shear spring's stretch */
    uint16_t *sliding;                                      /* (m), 0 or 1; 16 bits: a character type's stores
                                                             * may alias anything, which keeps the compiler
                                                             * reloading every pointer */
    double shear_stiffness[2], friction[2], static_friction[2];  /* of ball pairs [0], ball-wall contacts [1] */
    double shear_energy, friction_loss;
    double stiffening;                                      /* what Mindlin k_t's change at fixed xi stored, J */
    int64_t threads;                                        /* OpenMP threads asked for */
    /* set by scarab_partition for the bound contact list: the threads used, where each
     * one's balls, pairs, wall contacts and records begin (entries 0 .. team) */
    int64_t team;
    int64_t ball_split[MAX_THREADS + 1], pair_split[MAX_THREADS + 1], wall_split[MAX_THREADS + 1];
    int64_t record_split[MAX_THREADS + 1];
    double *records;                                        /* (record_split[team], 10): see Record */
    int64_t cleared;                                        /* the kick pass has cleared the force sums */
} KernelState;

/* Every field of KernelState, in order (for scarab_scene_layout). */
#define SCENE_FIELDS(X) \
    X(n) X(m_pairs) X(m_walls) X(n_groups) X(dt) X(damped) X(may_pull) X(x) \
    X(vh) X(dx) X(dt_over_m) X(mass) X(radii) X(pi) X(pj) X(wb) \
    X(wn) X(woff) X(wall_of) X(wall_now) X(wall_sums) X(n_walls) X(stiffness) X(damping) X(hertz) X(hertz_force) X(hertz_damping) X(hertz_shear) X(forces) X(damp) X(damp_prev) X(fn) \
    X(overlap) X(dir) X(gravity) X(gravity_ramp) X(has_gravity) X(load_full) X(load_ramp) X(built_at) \
    X(quarter_skin_sq) X(work_gravity) X(work_loads) X(dissipated) X(rotation) X(wh) X(dt_over_inertia) X(moments) \
    X(history) X(sliding) X(shear_stiffness) X(friction) X(static_friction) X(shear_energy) X(friction_loss) X(stiffening) X(threads) \
    X(team) X(ball_split) X(pair_split) X(wall_split) X(record_split) X(records) X(cleared)

/* The layout of KernelState, for scarab/stepping.py's ctypes mirror (scarab/_layout.h). */
#define SCENE_FIELD(name) LAYOUT_FIELD(KernelState, name)
STRUCT_LAYOUT(scarab_scene_layout, KernelState, SCENE_FIELDS(SCENE_FIELD))

/* A vector of three components, passed by value: the compiler keeps its parts in
 * registers (arrays of three in structures it kept on the stack). */
typedef struct {
    double x, y, z;
} V3;

INLINE V3 v3(double x, double y, double z) { return (V3){x, y, z}; }
INLINE V3 plus(V3 a, V3 b) { return v3(a.x + b.x, a.y + b.y, a.z + b.z); }
INLINE V3 minus(V3 a, V3 b) { return v3(a.x - b.x, a.y - b.y, a.z - b.z); }
INLINE V3 times(V3 a, double f) { return v3(a.x * f, a.y * f, a.z * f); }
INLINE double dot(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
INLINE V3 cross(V3 a, V3 b) { return v3(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x); }
INLINE V3 load(const double *a, int64_t n, int64_t i) { return v3(a[i], a[n + i], a[2 * n + i]); }
INLINE void store(double *a, int64_t n, int64_t i, V3 v) { a[i] = v.x; a[n + i] = v.y; a[2 * n + i] = v.z; }

/* The share of a pair contact's second ball that belongs to a later thread: its ball, and
 * what it adds to that ball's force, dashpot force and moment. 10 doubles. */
typedef struct {
    int64_t ball;
    V3 force, damp, moment;
} Record;

/* One ball's position, velocity, spin, radius and (Hertz contacts only) mass. */
typedef struct {
    V3 x, v, w;
    double r, m;
} Body;

/* What contacts add to one ball: force, dashpot force, moment. */
typedef struct {
    V3 force, damp, moment;
} Sums;

/* What one contact gives: the normal force fn along the normal and its dashpot part, the
 * shear force (on the second body) and its cross product u x F_t, which the lever arms of
 * the two bodies turn into their moments. */
typedef struct {
    V3 normal, dashpot, shear, turn;
    double lever_a, lever_b;
} Push;

/* The contact laws of one kind of contact, and the step's constants, as locals. */
typedef struct {
    double kn, cn, kt, mu, mu_s, dt, hertz_force, hertz_damping, hertz_shear;
    int damped, may_pull, rotation, advance, hertz;
} Law;

static double ramp(double t, double ramp_time)
{
    if (ramp_time <= 0.0) return 1.0;
    double f = t / ramp_time;
    return f < 1.0 ? f : 1.0;
}

/* The law of one kind of contact; damped, rotation, advance and hertz are given (constants
 * of the loop that is specialised for them, see CONTACT_LOOPS). */
INLINE Law law_of(const KernelState *s, int kind, int damped, int rotation, int advance, int hertz)
{
    return (Law){s->stiffness[kind], s->damping[kind], s->shear_stiffness[kind], s->friction[kind],
                 s->static_friction[kind], s->dt, s->hertz_force[kind], s->hertz_damping[kind], s->hertz_shear[kind],
                 damped, (int)s->may_pull, rotation, advance, hertz};
}

INLINE Body body_at(const KernelState *s, const double *w, int64_t i, const Law *law)
{
    const int64_t n = s->n;
    return (Body){load(s->x, n, i), load(s->vh, n, i), law->rotation ? load(w, n, i) : v3(0.0, 0.0, 0.0), s->radii[i],
                  law->hertz ? s->mass[i] : 0.0};
}

/* The arrays contacts add to: forces, dashpot forces, moments ((3, n) each). */
typedef struct {
    double *force, *damp, *moment;
} Totals;

INLINE Sums sums_at(Totals t, int64_t n, int64_t i, const Law *law)
{
    const V3 zero = v3(0.0, 0.0, 0.0);
    return (Sums){load(t.force, n, i), law->damped ? load(t.damp, n, i) : zero,
                  law->rotation ? load(t.moment, n, i) : zero};
}

INLINE void store_sums(Totals t, int64_t n, int64_t i, Sums o, const Law *law)
{
    store(t.force, n, i, o.force);
    if (law->damped) store(t.damp, n, i, o.damp);
    if (law->rotation) store(t.moment, n, i, o.moment);
}

/* A contact's share of one of its bodies: the second body (side +1) gets +F and
 * -lever_b turn, the first (side -1) -F and -lever_a turn (normal then shear force: the
 * order of adding them to memory; adding -F is subtracting F, to the bit). */
INLINE Sums push(Sums o, const Push *p, const Law *law, double side)
{
    o.force = plus(o.force, times(p->normal, side));
    if (law->damped) o.damp = plus(o.damp, times(p->dashpot, side));
    if (law->rotation) {
        o.force = plus(o.force, times(p->shear, side));
        o.moment = minus(o.moment, times(p->turn, side > 0.0 ? p->lever_b : p->lever_a));
    }
    return o;
}

/* Normal force of a touching contact (overlap ov > 0) along the unit normal e, its dashpot
 * on the approach speed, clamped at 0 unless it may pull; returns fn. A Hertz contact's
 * spring and dashpot (scarab/hertz.py) come from its reduced radius and mass, the second
 * body's alone where the first is a wall (a = NULL). */
INLINE double normal_push(Push *p, const Law *law, double ov, double approach, V3 e, const Body *a, const Body *b)
{
    double el = law->kn * ov, cn = law->cn;
    if (law->hertz) {
        const double radius = a != NULL ? a->r * b->r / (a->r + b->r) : b->r;
        const double mass = a != NULL ? a->m * b->m / (a->m + b->m) : b->m;
        const double root = sqrt(ov), quarter = sqrt(sqrt(radius));
        el = law->hertz_force * sqrt(radius) * ov * root;
        cn = law->hertz_damping * sqrt(mass) * quarter * sqrt(root);
    }
    double total = el;
    if (law->damped) {
        total = el + cn * approach;
        if (!law->may_pull && total < 0.0) total = 0.0;
    }
    p->normal = times(e, total);
    p->dashpot = times(e, total - el);
    return total;
}

/* Incremental shear spring with Coulomb slip of a touching contact (see
 * scarab/tangential.py): the stretch xi (updated in place) grows by the contact points'
 * relative velocity `rel` times dt where the step advances, is turned onto the tangent plane
 * of the unit normal u and capped at the friction limit of fn; the shear force on the
 * second body is -kt xi, kt the stiffness now and kt_old at the step's start (Mindlin's
 * vary). Adds the slip's friction loss to *loss and, where the step advances, the
 * stiffening 1/2 (kt - kt_old) xi_old . xi to *stiffening; returns 1/2 kt |xi|^2. */
INLINE double shear_push(Push *p, const Law *law, V3 *stretch, V3 u, V3 rel, double fn, uint16_t *sliding,
                         double kt, double kt_old, double *loss, double *stiffening)
{
    V3 xi = *stretch;
    const V3 old = xi;
    const double old2 = dot(xi, xi);
    if (law->advance) xi = plus(xi, times(rel, law->dt));
    xi = minus(xi, times(u, dot(xi, u)));
    V3 f = times(xi, -kt);
    double size = sqrt(dot(f, f)), pushing = fn > 0.0 ? fn : 0.0;
    double limit = law->mu * pushing;
    double threshold = *sliding ? limit : law->mu_s * pushing;
    int slipping = size > threshold;
    double scale = 1.0;
    if (slipping) {  /* the slip |xi_trial - xi| at the mean of the force before and after */
        scale = limit / (size > 0.0 ? size : 1.0);
        *loss += 0.5 * (kt_old * sqrt(old2) + limit) * sqrt(dot(xi, xi)) * (1.0 - scale);
    }
    *sliding = (uint16_t)slipping;
    xi = times(xi, scale);
    p->shear = times(f, scale);
    p->turn = cross(u, p->shear);
    *stretch = xi;
    if (law->hertz && law->advance) *stiffening += 0.5 * (kt - kt_old) * dot(old, xi);
    return 0.5 * kt * dot(xi, xi);
}

/* Velocity of the second body's contact point (lever lb along -u) relative to the first
 * body's (lever la along u); a = NULL: the first body is a wall, at rest (a moving wall's
 * contacts are seen from the wall: b's velocity less the wall's). */
INLINE V3 moving_point(const Body *body, V3 arm)
{
    const V3 v = body->v, w = body->w;  /* v + w x arm, summed in this order */
    return v3(v.x + w.y * arm.z - w.z * arm.y, v.y + w.z * arm.x - w.x * arm.z, v.z + w.x * arm.y - w.y * arm.x);
}

INLINE V3 point_velocity(const Body *a, const Body *b, V3 u, double la, double lb)
{
    V3 rel = moving_point(b, v3(-u.x * lb, -u.y * lb, -u.z * lb));
    return a != NULL ? minus(rel, moving_point(a, times(u, la))) : rel;
}

/* Where a thread's contacts go: its sums of shear energy and friction loss, its records of
 * later threads' balls, and the first ball that is not its own. */
typedef struct {
    double shear_energy, friction_loss, stiffening;
    Record *records;
    int64_t n_records, own_end;
    double *walls;  /* this thread's wall sums (KernelState.wall_sums), NULL without moving walls */
} Sink;

/* The per-contact arrays a step writes, and their running sums, as locals of one loop. */
typedef struct {
    double *fn, *overlap, *history;
    uint16_t *sliding;
    int64_t m;
    double shear_energy, friction_loss, stiffening;
} Kept;

static Kept kept_of(const KernelState *s, const Sink *o)
{
    return (Kept){s->fn, s->overlap, s->history, s->sliding, s->m_pairs + s->m_walls, o->shear_energy,
                  o->friction_loss, o->stiffening};
}

static void keep_sums(Sink *o, const Kept *kept)
{
    o->shear_energy = kept->shear_energy;
    o->friction_loss = kept->friction_loss;
    o->stiffening = kept->stiffening;
}

/* Contact k is open (no overlap): no force, and its shear spring is gone. Exactly what the
 * full arithmetic gives there (zero forces and moments), at a fraction of the cost. */
INLINE void open_contact(Kept *kept, const Law *law, int64_t k, double ov)
{
    kept->fn[k] = 0.0;
    kept->overlap[k] = ov;
    if (law->rotation) {
        store(kept->history, kept->m, k, v3(0.0, 0.0, 0.0));
        kept->sliding[k] = 0;
    }
}

/* One touching contact k: its normal force and shear spring; a = NULL: a wall, whose
 * normal e points from the wall to b. */
INLINE Push contact_push(Kept *kept, const Law *law, int64_t k, double ov, V3 e, const Body *a, const Body *b)
{
    Push p;
    V3 closing = a != NULL ? minus(b->v, a->v) : b->v;
    double approach = 0.0 - closing.x * e.x - closing.y * e.y - closing.z * e.z;
    double fn = normal_push(&p, law, ov, approach, e, a, b);
    const double before = kept->overlap[k];  /* the overlap of the last evaluation */
    kept->fn[k] = fn;
    kept->overlap[k] = ov;
    if (law->rotation) {
        p.lever_b = b->r - 0.5 * ov;
        p.lever_a = a != NULL ? a->r - 0.5 * ov : 0.0;
        V3 rel = law->advance ? point_velocity(a, b, e, p.lever_a, p.lever_b) : v3(0.0, 0.0, 0.0);
        V3 xi = load(kept->history, kept->m, k);
        double kt = law->kt, kt_old = law->kt;
        if (law->hertz) {  /* Mindlin's k_t = 8 G* sqrt(R*) sqrt(d), now and at the last evaluation */
            const double factor = law->hertz_shear * sqrt(a != NULL ? a->r * b->r / (a->r + b->r) : b->r);
            kt = factor * sqrt(ov);
            kt_old = factor * sqrt(before > 0.0 ? before : 0.0);
        }
        kept->shear_energy += shear_push(&p, law, &xi, e, rel, fn, &kept->sliding[k], kt, kt_old,
                                         &kept->friction_loss, &kept->stiffening);
        store(kept->history, kept->m, k, xi);
    }
    return p;
}

/* Pairs evaluated in blocks of PAIR_BLOCK (the AVX-512 build): first every pair of the block
 * on its own (pair_shares: no sums onto balls, no branches, so the compiler runs it in SIMD
 * lanes, 8 pairs an instruction, with gathers, and the long chains of square roots and
 * divisions of several pairs overlap), into the block's shares (SHARES doubles a pair, in
 * L1); then the shares of the touching pairs are added to the balls in the pairs' order, as
 * the one-pass loop adds them (the balls' sums are the same to the bit). The shear energy and friction loss are summed lane by lane, so they differ from
 * one pass by round-off. pair_shares is contact_push's arithmetic (normal_push,
 * point_velocity, shear_push) written out with selects for branches and without the
 * address of any local: either keeps GCC from vectorizing the loop. */
#define PAIR_BLOCK 128
enum { S_NORMAL = 0, S_DASHPOT = 3, S_SHEAR = 6, S_TURN = 9, S_LEVER_A = 12, S_LEVER_B = 13, SHARES = 14 };

INLINE void pair_shares(const KernelState *s, const Law *law, int64_t k0, int64_t count,
                        double (*restrict sh)[PAIR_BLOCK], double *energy, double *loss, const int damped,
                        const int rotation, const int advance)
{
    const int64_t n = s->n, m = s->m_pairs + s->m_walls;
    const double *restrict x = s->x, *restrict v = s->vh, *restrict w = s->wh, *restrict radii = s->radii;
    const int32_t *restrict pi = s->pi + k0, *restrict pj = s->pj + k0;
    double *restrict fn_out = s->fn + k0, *restrict ov_out = s->overlap + k0;
    double *restrict history = s->history;
    uint16_t *restrict sliding = s->sliding;
    const double kn = law->kn, cn = law->cn, kt = law->kt, mu = law->mu, mu_s = law->mu_s, dt = law->dt;
    const int may_pull = law->may_pull;
    double energy_sum = 0.0, loss_sum = 0.0;
#pragma omp simd reduction(+ : energy_sum, loss_sum)
    for (int64_t q = 0; q < count; q++) {
        const int64_t i = pi[q], j = pj[q], k = k0 + q;
        const V3 xa = load(x, n, i), xb = load(x, n, j), va = load(v, n, i), vb = load(v, n, j);
        const double ra = radii[i], rb = radii[j];
        const V3 l = minus(xb, xa);
        const double dist = sqrt(dot(l, l)), ov = (ra + rb) - dist;
        const int touching = ov > 0.0;
        const V3 e = v3(l.x / dist, l.y / dist, l.z / dist);
        const V3 closing = minus(vb, va);
        const double approach = 0.0 - closing.x * e.x - closing.y * e.y - closing.z * e.z;
        /* normal_push */
        const double el = kn * ov;
        double fn = el;
        if (damped) {
            const double total = el + cn * approach;
            fn = !may_pull && total < 0.0 ? 0.0 : total;
        }
        const V3 normal = times(e, fn), dashpot = times(e, fn - el);
        fn_out[q] = touching ? fn : 0.0;
        ov_out[q] = ov;
        sh[S_NORMAL][q] = touching ? normal.x : 0.0;
        sh[S_NORMAL + 1][q] = touching ? normal.y : 0.0;
        sh[S_NORMAL + 2][q] = touching ? normal.z : 0.0;
        if (damped) {
            sh[S_DASHPOT][q] = touching ? dashpot.x : 0.0;
            sh[S_DASHPOT + 1][q] = touching ? dashpot.y : 0.0;
            sh[S_DASHPOT + 2][q] = touching ? dashpot.z : 0.0;
        }
        if (rotation) {
            const V3 wa = load(w, n, i), wb = load(w, n, j);
            const double lever_b = rb - 0.5 * ov, lever_a = ra - 0.5 * ov;
            /* shear_push, without branches */
            V3 xi = load(history, m, k);
            const double old2 = dot(xi, xi);
            if (advance) {  /* point_velocity */
                const V3 arm_b = v3(-e.x * lever_b, -e.y * lever_b, -e.z * lever_b), arm_a = times(e, lever_a);
                const V3 pb = v3(vb.x + wb.y * arm_b.z - wb.z * arm_b.y, vb.y + wb.z * arm_b.x - wb.x * arm_b.z,
                                 vb.z + wb.x * arm_b.y - wb.y * arm_b.x);
                const V3 pa = v3(va.x + wa.y * arm_a.z - wa.z * arm_a.y, va.y + wa.z * arm_a.x - wa.x * arm_a.z,
                                 va.z + wa.x * arm_a.y - wa.y * arm_a.x);
                xi = plus(xi, times(minus(pb, pa), dt));
            }
            xi = minus(xi, times(e, dot(xi, e)));
            const V3 f = times(xi, -kt);
            const double size = sqrt(dot(f, f)), pushing = fn > 0.0 ? fn : 0.0;
            const double limit = mu * pushing;
            const double threshold = sliding[k] ? limit : mu_s * pushing;
            const int slipping = size > threshold;
            const double scale = slipping ? limit / (size > 0.0 ? size : 1.0) : 1.0;
            const double lost = 0.5 * (kt * sqrt(old2) + limit) * sqrt(dot(xi, xi)) * (1.0 - scale);
            xi = times(xi, scale);
            const V3 shear = times(f, scale), turn = cross(e, shear);
            sliding[k] = touching && slipping;
            history[k] = touching ? xi.x : 0.0;
            history[m + k] = touching ? xi.y : 0.0;
            history[2 * m + k] = touching ? xi.z : 0.0;
            energy_sum += touching ? 0.5 * kt * dot(xi, xi) : 0.0;
            loss_sum += touching && slipping ? lost : 0.0;
            sh[S_SHEAR][q] = touching ? shear.x : 0.0;
            sh[S_SHEAR + 1][q] = touching ? shear.y : 0.0;
            sh[S_SHEAR + 2][q] = touching ? shear.z : 0.0;
            sh[S_TURN][q] = touching ? turn.x : 0.0;
            sh[S_TURN + 1][q] = touching ? turn.y : 0.0;
            sh[S_TURN + 2][q] = touching ? turn.z : 0.0;
            sh[S_LEVER_A][q] = lever_a;
            sh[S_LEVER_B][q] = lever_b;
        }
    }
    *energy += energy_sum;
    *loss += loss_sum;
}

/* The shares of pair q of a block, as pair_shares left them. */
INLINE Push share_of(double (*sh)[PAIR_BLOCK], int64_t q, const Law *law)
{
    Push p;
    p.normal = v3(sh[S_NORMAL][q], sh[S_NORMAL + 1][q], sh[S_NORMAL + 2][q]);
    p.dashpot = law->damped ? v3(sh[S_DASHPOT][q], sh[S_DASHPOT + 1][q], sh[S_DASHPOT + 2][q]) : v3(0.0, 0.0, 0.0);
    if (law->rotation) {
        p.shear = v3(sh[S_SHEAR][q], sh[S_SHEAR + 1][q], sh[S_SHEAR + 2][q]);
        p.turn = v3(sh[S_TURN][q], sh[S_TURN + 1][q], sh[S_TURN + 2][q]);
        p.lever_a = sh[S_LEVER_A][q];
        p.lever_b = sh[S_LEVER_B][q];
    }
    return p;
}

/* Pairs first <= k < last, all with a first ball of this thread: each run of pairs of one
 * first ball sums it in registers; a second ball from o->own_end on gets a record. The
 * pair's normal is e = l / |l|, l = x_j - x_i (as in scarab_directions). One pass: each pair
 * evaluated and added in turn (the baseline build's loop; see pairs_loop_blocked). */
INLINE void pairs_loop(const KernelState *s, Sink *o, int64_t first, int64_t last, int damped, int rotation, int advance,
                       int hertz)
{
    const int64_t n = s->n, own_end = o->own_end;
    const double *x = s->x, *w = s->wh, *radii = s->radii;
    const Totals totals = {s->forces, s->damp, s->moments};
    const int32_t *pi = s->pi, *pj = s->pj;
    const Law law = law_of(s, 0, damped, rotation, advance, hertz);
    Kept kept = kept_of(s, o);
    Record *records = o->records + o->n_records;
    for (int64_t k = first; k < last;) {
        const int64_t i = pi[k];
        const Body a = body_at(s, w, i, &law);
        Sums own = sums_at(totals, n, i, &law);
        for (; k < last && pi[k] == i; k++) {
            const int64_t j = pj[k];
            const V3 l = minus(load(x, n, j), a.x);
            const double dist = sqrt(dot(l, l)), ov = (a.r + radii[j]) - dist;
            if (!(ov > 0.0)) {
                open_contact(&kept, &law, k, ov);
                continue;
            }
            const Body b = body_at(s, w, j, &law);
            const Push p = contact_push(&kept, &law, k, ov, v3(l.x / dist, l.y / dist, l.z / dist), &a, &b);
            own = push(own, &p, &law, -1.0);
            if (j < own_end) {
                store_sums(totals, n, j, push(sums_at(totals, n, j, &law), &p, &law, 1.0), &law);
            } else {
                const Sums share = push((Sums){{0.0, 0.0, 0.0}, {0.0, 0.0, 0.0}, {0.0, 0.0, 0.0}}, &p, &law, 1.0);
                *records++ = (Record){j, share.force, share.damp, share.moment};
            }
        }
        store_sums(totals, n, i, own, &law);
    }
    o->n_records = records - o->records;
    keep_sums(o, &kept);
}

/* The same as pairs_loop, the pairs evaluated a block at a time (pair_shares) and then added
 * in the same order. */
INLINE void pairs_loop_blocked(const KernelState *s, Sink *o, int64_t first, int64_t last, int damped, int rotation,
                               int advance, int linear_only)
{
    (void)linear_only;  /* 0: CONTACT_LOOPS gives Hertz pairs to pairs_loop */
    const int64_t n = s->n, own_end = o->own_end;
    const Totals totals = {s->forces, s->damp, s->moments};
    const int32_t *pi = s->pi, *pj = s->pj;
    const Law law = law_of(s, 0, damped, rotation, advance, 0);
    Kept kept = kept_of(s, o);
    Record *records = o->records + o->n_records;
    double sh[SHARES][PAIR_BLOCK];
    int64_t i = -1;
    Sums own = {{0.0, 0.0, 0.0}, {0.0, 0.0, 0.0}, {0.0, 0.0, 0.0}};
    for (int64_t k0 = first; k0 < last; k0 += PAIR_BLOCK) {
        const int64_t count = last - k0 < PAIR_BLOCK ? last - k0 : PAIR_BLOCK;
        pair_shares(s, &law, k0, count, sh, &kept.shear_energy, &kept.friction_loss, damped, rotation, advance);
        int touching[PAIR_BLOCK], live = 0;  /* the touching pairs of the block (an open one adds nothing) */
        for (int q = 0; q < count; q++) {
            touching[live] = q;
            live += s->overlap[k0 + q] > 0.0;
        }
        for (int u = 0; u < live; u++) {
            const int q = touching[u];
            const int64_t k = k0 + q, j = pj[k];
            if (pi[k] != i) {
                if (i >= 0) store_sums(totals, n, i, own, &law);
                i = pi[k];
                own = sums_at(totals, n, i, &law);
            }
            const Push p = share_of(sh, q, &law);
            own = push(own, &p, &law, -1.0);
            if (j < own_end) {
                store_sums(totals, n, j, push(sums_at(totals, n, j, &law), &p, &law, 1.0), &law);
            } else {
                const Sums share = push((Sums){{0.0, 0.0, 0.0}, {0.0, 0.0, 0.0}, {0.0, 0.0, 0.0}}, &p, &law, 1.0);
                *records++ = (Record){j, share.force, share.damp, share.moment};
            }
        }
    }
    if (i >= 0) store_sums(totals, n, i, own, &law);
    o->n_records = records - o->records;
    keep_sums(o, &kept);
}

/* Ball-wall contacts first <= w < last (sorted by ball; each ball's run summed in registers). */
INLINE void walls_loop(const KernelState *s, Sink *o, int64_t first, int64_t last, int damped, int rotation, int advance,
                       int hertz)
{
    const int64_t n = s->n, mp = s->m_pairs, mw = s->m_walls;
    const double *wh = s->wh, *wn = s->wn, *woff = s->woff, *now = s->wall_now;
    const int32_t *wall_of = s->wall_of;
    double *walls = o->walls;
    const Totals totals = {s->forces, s->damp, s->moments};
    const int32_t *wb = s->wb;
    const Law law = law_of(s, 1, damped, rotation, advance, hertz);
    Kept kept = kept_of(s, o);
    for (int64_t w = first; w < last;) {
        const int64_t i = wb[w];
        const Body b = body_at(s, wh, i, &law);
        Sums own = sums_at(totals, n, i, &law);
        for (; w < last && wb[w] == i; w++) {
            const V3 e = load(wn, mw, w);
            const double *wall = wall_of != NULL ? now + 4 * wall_of[w] : NULL;  /* a moving wall's p . n, v */
            double ov = b.r + (wall != NULL ? wall[0] : woff[w]) - (0.0 + b.x.x * e.x + b.x.y * e.y + b.x.z * e.z);
            if (!(ov > 0.0)) {
                open_contact(&kept, &law, mp + w, ov);
                continue;
            }
            const Body *seen = &b;  /* a moving wall: the ball as seen from the wall, v less the wall's */
            Body relative;
            if (wall != NULL) {
                relative = b;
                relative.v = minus(b.v, v3(wall[1], wall[2], wall[3]));
                seen = &relative;
            }
            const Push p = contact_push(&kept, &law, mp + w, ov, e, NULL, seen);
            own = push(own, &p, &law, 1.0);
            if (wall != NULL) {  /* the wall's force on the ball and its dashpot part */
                double *sum = walls + 6 * wall_of[w];
                const V3 f = law.rotation ? plus(p.normal, p.shear) : p.normal;
                sum[0] += f.x, sum[1] += f.y, sum[2] += f.z;
                if (law.damped) sum[3] += p.dashpot.x, sum[4] += p.dashpot.y, sum[5] += p.dashpot.z;
            }
        }
        store_sums(totals, n, i, own, &law);
    }
    keep_sums(o, &kept);
}

/* The contact loops compiled once for each combination of dashpots, rotation and advancing
 * the shear springs, for linear and for Hertz contacts, so that each has no tests of them and
 * no arithmetic it does not use. `loop` takes the linear combinations, `hertz_loop` the Hertz
 * ones, with shear springs where the kind has Mindlin's (hertz_shear > 0; a frictionless Hertz
 * kind in a scene whose balls turn has no shear force or moment); `kind`: 0 ball pairs, 1
 * ball-wall contacts. */
#define CONTACT_LOOPS(name, loop, hertz_loop, kind)                                                   \
    static void name(const KernelState *s, Sink *o, int64_t first, int64_t last, int64_t advance)     \
    {                                                                                                 \
        const int damped = s->damped != 0, rotation = s->rotation != 0;                               \
        const int mindlin = s->hertz[kind] && rotation && s->hertz_shear[kind] > 0.0;                  \
        if (mindlin && damped && advance) hertz_loop(s, o, first, last, 1, 1, 1, 1);                  \
        else if (mindlin && damped) hertz_loop(s, o, first, last, 1, 1, 0, 1);                        \
        else if (mindlin && advance) hertz_loop(s, o, first, last, 0, 1, 1, 1);                       \
        else if (mindlin) hertz_loop(s, o, first, last, 0, 1, 0, 1);                                  \
        else if (s->hertz[kind] && damped) hertz_loop(s, o, first, last, 1, 0, 0, 1);                 \
        else if (s->hertz[kind]) hertz_loop(s, o, first, last, 0, 0, 0, 1);                           \
        else if (damped && rotation && advance) loop(s, o, first, last, 1, 1, 1, 0);                  \
        else if (damped && rotation) loop(s, o, first, last, 1, 1, 0, 0);                             \
        else if (rotation && advance) loop(s, o, first, last, 0, 1, 1, 0);                            \
        else if (rotation) loop(s, o, first, last, 0, 1, 0, 0);                                       \
        else if (damped) loop(s, o, first, last, 1, 0, 0, 0);                                         \
        else loop(s, o, first, last, 0, 0, 0, 0);                                                     \
    }
/* The blocked pair loop where the compiler has AVX-512 (scarab._kernel_v4: its SIMD lanes,
 * masks and gathers make it 1.7 times as fast as one pass on a 1e4-ball frictional packing);
 * SSE2's two lanes and lane-by-lane loads make it slower than one pass. Hertz pairs take the
 * one pass in every build (pair_shares has no Hertz law). */
#ifdef __AVX512F__
CONTACT_LOOPS(pairs_range, pairs_loop_blocked, pairs_loop, 0)
#else
CONTACT_LOOPS(pairs_range, pairs_loop, pairs_loop, 0)
#endif
CONTACT_LOOPS(walls_range, walls_loop, walls_loop, 1)

/* Add the records of threads before `team_member` whose balls are its own. */
static void add_records(KernelState *s, const int64_t *counts, int64_t team_member)
{
    const int64_t n = s->n, lo = s->ball_split[team_member], hi = s->ball_split[team_member + 1];
    const Record *records = (const Record *)s->records;
    for (int64_t t = 0; t < team_member; t++)
        for (int64_t q = s->record_split[t]; q < s->record_split[t] + counts[t]; q++) {
            const Record *r = &records[q];
            if (r->ball < lo || r->ball >= hi) continue;
            store(s->forces, n, r->ball, plus(load(s->forces, n, r->ball), r->force));
            if (s->damped) store(s->damp, n, r->ball, plus(load(s->damp, n, r->ball), r->damp));
            if (s->rotation) store(s->moments, n, r->ball, plus(load(s->moments, n, r->ball), r->moment));
        }
}

/* Clear the sums the contacts add to, of balls lo <= i < hi; the dashpot forces of the
 * last step are kept for the ledger. */
static void clear_sums(KernelState *s, int64_t lo, int64_t hi)
{
    const int64_t n = s->n;
    for (int c = 0; c < 3; c++) {
        const int64_t from = c * n + lo, count = hi - lo;
        if (s->damped) {
            memcpy(s->damp_prev + from, s->damp + from, (size_t)count * sizeof(double));
            memset(s->damp + from, 0, (size_t)count * sizeof(double));
        }
        memset(s->forces + from, 0, (size_t)count * sizeof(double));
        if (s->rotation) memset(s->moments + from, 0, (size_t)count * sizeof(double));
    }
}

/* Kick and drift of balls lo <= i < hi: v(n+1/2) = v(n-1/2) + F dt/m, x += v(n+1/2) dt,
 * likewise the spins; then their force sums are cleared. Returns the largest squared
 * distance a ball has moved since the contact list was built. */
static double kick_drift(KernelState *s, int64_t lo, int64_t hi)
{
    const int64_t n = s->n;
    const double dt = s->dt;
    double *restrict vh = s->vh, *restrict dx = s->dx, *restrict x = s->x;
    const double *restrict forces = s->forces, *restrict dt_over_m = s->dt_over_m, *restrict built = s->built_at;
    double worst = 0.0;
    for (int64_t i = lo; i < hi; i++) {
        double moved2 = 0.0;
        for (int c = 0; c < 3; c++) {
            const int64_t q = c * n + i;
            vh[q] += forces[q] * dt_over_m[i];
            dx[q] = vh[q] * dt;
            x[q] += dx[q];
            double d = x[q] - built[q];
            moved2 += d * d;
        }
        worst = moved2 > worst ? moved2 : worst;
    }
    if (s->rotation) {
        double *restrict wh = s->wh;
        const double *restrict moments = s->moments, *restrict dt_over_inertia = s->dt_over_inertia;
        for (int c = 0; c < 3; c++)
            for (int64_t i = lo; i < hi; i++) wh[c * n + i] += moments[c * n + i] * dt_over_inertia[i];
    }
    clear_sums(s, lo, hi);
    return worst;
}

#define LANES 8

/* sum a[i] (b[i] + c[i]) over lo <= i < hi (c NULL: sum a[i] b[i]) in LANES partial sums of
 * every LANES-th ball, added up at the end: they run in SIMD lanes, where one chain of
 * additions waits on each addition (some 25 us a step at 1e4 balls). For a given thread
 * count the order is fixed. */
static double lane_sum(const double *restrict a, const double *restrict b, const double *restrict c, int64_t lo,
                       int64_t hi)
{
    double part[LANES] = {0.0};
    int64_t i = lo;
    for (; i + LANES <= hi; i += LANES)
        for (int u = 0; u < LANES; u++) part[u] += a[i + u] * (c != NULL ? b[i + u] + c[i + u] : b[i + u]);
    for (; i < hi; i++) part[0] += a[i] * (c != NULL ? b[i] + c[i] : b[i]);
    double total = 0.0;
    for (int u = 0; u < LANES; u++) total += part[u];
    return total;
}

/* Gravity and loads at time t onto balls lo <= i < hi; with `accumulate`, this range's
 * sums for the ledger: sum m dx per component (sums[0..2]) and the dashpots' trapezoid
 * sum (F_d(n-1) + F_d(n)) . dx (sums[3]), each by lane_sum. */
static void finish_balls(KernelState *s, int64_t lo, int64_t hi, double t, int64_t accumulate, double *sums)
{
    const int64_t n = s->n;
    double *restrict forces = s->forces;
    const double *restrict mass = s->mass, *restrict dx = s->dx;
    const double fg = ramp(t, s->gravity_ramp);
    if (s->has_gravity)
        for (int c = 0; c < 3; c++) {
            const double weight = fg * s->gravity[c];
            for (int64_t i = lo; i < hi; i++) forces[c * n + i] += weight * mass[i];
        }
    for (int64_t g = 0; g < s->n_groups; g++) {
        const double f = ramp(t, s->load_ramp[g]);
        const double *restrict full = s->load_full + g * 3 * n;
        for (int c = 0; c < 3; c++)
            for (int64_t i = lo; i < hi; i++) forces[c * n + i] += f * full[c * n + i];
    }
    for (int c = 0; c < 4; c++) sums[c] = 0.0;
    if (!accumulate) return;
    if (s->has_gravity)
        for (int c = 0; c < 3; c++) sums[c] = lane_sum(dx + c * n, mass, NULL, lo, hi);
    if (s->damped)
        for (int c = 0; c < 3; c++) sums[3] += lane_sum(dx + c * n, s->damp_prev + c * n, s->damp + c * n, lo, hi);
}

/* The contacts and balls of thread `t` of the team: its pairs and wall contacts, then
 * (after every thread's contacts) the records of its balls, then its balls' external
 * forces and ledger sums (into sums[4 t ..]). */
static void forces_of_member(KernelState *s, Sink *sinks, int64_t *counts, double *sums, int64_t t, double time,
                             int64_t accumulate)
{
    Sink *o = &sinks[t];
    pairs_range(s, o, s->pair_split[t], s->pair_split[t + 1], accumulate);
    walls_range(s, o, s->wall_split[t], s->wall_split[t + 1], accumulate);
    counts[t] = o->n_records;
    if (s->team > 1) {
#pragma omp barrier
        add_records(s, counts, t);
    }
    finish_balls(s, s->ball_split[t], s->ball_split[t + 1], time, accumulate, sums + 4 * t);
}

/* After every member's forces: the step's shear energy, friction loss and the ledger's
 * work sums (the members' sums added in thread order; the loads' work over all balls). */
static void book_forces(KernelState *s, const Sink *sinks, const double *sums, double t_prev, double t, int64_t accumulate)
{
    const int64_t n = s->n;
    double shear_energy = 0.0, friction_loss = 0.0, stiffening = 0.0, mdx[3] = {0.0, 0.0, 0.0}, damped = 0.0;
    for (int64_t u = 0; u < s->team; u++) {
        shear_energy += sinks[u].shear_energy;
        friction_loss += sinks[u].friction_loss;
        stiffening += sinks[u].stiffening;
        for (int c = 0; c < 3; c++) mdx[c] += sums[4 * u + c];
        damped += sums[4 * u + 3];
    }
    s->shear_energy = shear_energy;
    s->friction_loss += friction_loss;
    s->stiffening += stiffening;
    if (!accumulate) return;
    if (s->has_gravity) {
        double mean = 0.5 * (ramp(t_prev, s->gravity_ramp) + ramp(t, s->gravity_ramp)), w = 0.0;
        for (int c = 0; c < 3; c++) w += mean * s->gravity[c] * mdx[c];
        s->work_gravity += w;
    }
    for (int64_t g = 0; g < s->n_groups; g++) {
        double mean = 0.5 * (ramp(t_prev, s->load_ramp[g]) + ramp(t, s->load_ramp[g])), w = 0.0;
        const double *full = s->load_full + g * 3 * n;
        for (int64_t q = 0; q < 3 * n; q++) w += full[q] * s->dx[q];
        s->work_loads += mean * w;
    }
    if (s->damped) s->dissipated -= 0.5 * damped;
}

static void init_sinks(const KernelState *s, Sink *sinks)
{
    for (int64_t t = 0; t < s->team; t++) {
        double *walls = s->wall_of != NULL ? s->wall_sums + 6 * s->n_walls * t : NULL;
        if (walls != NULL) memset(walls, 0, sizeof(double) * 6 * s->n_walls);
        sinks[t] = (Sink){0.0, 0.0, 0.0, (Record *)s->records + s->record_split[t], 0, s->ball_split[t + 1], walls};
    }
}

/* Forces at the current x, dashpots on vh, external forces at time t. With
 * accumulate, adds the trapezoidal work of the step t_prev -> t over dx. */
void scarab_forces(KernelState *s, double t_prev, double t, int64_t accumulate)
{
    const int64_t team = s->team;
    Sink sinks[MAX_THREADS];
    int64_t counts[MAX_THREADS];
    double sums[4 * MAX_THREADS];
    init_sinks(s, sinks);
    if (!s->cleared) clear_sums(s, 0, s->n);
    s->cleared = 0;
    if (team <= 1) {
        forces_of_member(s, sinks, counts, sums, 0, t, accumulate);
    } else {
#pragma omp parallel num_threads(team)
        forces_of_member(s, sinks, counts, sums, omp_get_thread_num(), t, accumulate);
    }
    book_forces(s, sinks, sums, t_prev, t, accumulate);
}

/* Kick and drift, then the forces of the new step (in one parallel region where the team
 * has more than one thread). Returns 1 if some ball moved more than half the skin since
 * the contact list was built: the caller rebuilds it and then calls scarab_forces (the
 * sums are cleared already); else 0. */
int64_t scarab_step(KernelState *s, double t_prev, double t)
{
    const int64_t team = s->team;
    if (team <= 1) {
        s->cleared = 1;
        if (kick_drift(s, 0, s->n) > s->quarter_skin_sq) return 1;
        scarab_forces(s, t_prev, t, 1);
        return 0;
    }
    Sink sinks[MAX_THREADS];
    int64_t counts[MAX_THREADS], rebuild = 0;
    double sums[4 * MAX_THREADS], worst[MAX_THREADS];
    init_sinks(s, sinks);
#pragma omp parallel num_threads(team)
    {
        const int64_t u = omp_get_thread_num();
        worst[u] = kick_drift(s, s->ball_split[u], s->ball_split[u + 1]);
#pragma omp barrier
#pragma omp single
        for (int64_t v = 0; v < team; v++) rebuild |= worst[v] > s->quarter_skin_sq;
        if (!rebuild) forces_of_member(s, sinks, counts, sums, u, t, 1);
    }
    s->cleared = rebuild;
    if (rebuild) return 1;
    book_forces(s, sinks, sums, t_prev, t, 1);
    return 0;
}

/* The threads for a contact list of m contacts and n balls: s->threads from PARALLEL_MIN
 * contacts or balls on, else 1 (waking threads costs more than a small loop's work). */
static int64_t team_size(const KernelState *s)
{
#ifdef _OPENMP
    int64_t count = s->m_pairs + s->m_walls > s->n ? s->m_pairs + s->m_walls : s->n;
    int64_t threads = s->threads < MAX_THREADS ? s->threads : MAX_THREADS;
    return threads > 1 && count >= PARALLEL_MIN && s->n >= threads ? threads : 1;
#else
    (void)s;
    return 1;
#endif
}

/* First index from lo on of the sorted ball indices `balls` (count) that is at least `ball`. */
static int64_t first_from(const int32_t *balls, int64_t count, int64_t ball)
{
    int64_t lo = 0, hi = count;
    while (lo < hi) {
        int64_t mid = lo + (hi - lo) / 2;
        if (balls[mid] < ball) lo = mid + 1; else hi = mid;
    }
    return lo;
}

/* Cut the bound contact list among the team: ball ranges with about as many pairs each,
 * their pairs and wall contacts, and room for the records of each thread's pairs whose
 * second ball is a later thread's. Returns the records needed (the caller provides
 * `records` for that many before the next step). */
int64_t scarab_partition(KernelState *s)
{
    const int64_t team = team_size(s), mp = s->m_pairs;
    s->team = team;
    s->ball_split[0] = 0;
    for (int64_t t = 1; t < team; t++) {
        int64_t at = t * mp / team, ball = at < mp ? s->pi[at] : s->n;
        s->ball_split[t] = ball > s->ball_split[t - 1] ? ball : s->ball_split[t - 1];
    }
    s->ball_split[team] = s->n;
    s->record_split[0] = 0;
    for (int64_t t = 0; t <= team; t++) {
        s->pair_split[t] = first_from(s->pi, mp, s->ball_split[t]);
        s->wall_split[t] = first_from(s->wb, s->m_walls, s->ball_split[t]);
    }
    for (int64_t t = 0; t < team; t++) {
        int64_t crossing = 0;
        for (int64_t k = s->pair_split[t]; k < s->pair_split[t + 1]; k++) crossing += s->pj[k] >= s->ball_split[t + 1];
        s->record_split[t + 1] = s->record_split[t] + crossing;
    }
    return s->record_split[team];
}

/* The unit normal of every contact into dir ((3, m)): e = l / |l| of ball pairs, as the
 * step computes it (it keeps none: a step's memory traffic is the cost at scale), and the
 * walls' normals. */
void scarab_directions(KernelState *s)
{
    const int64_t n = s->n, mp = s->m_pairs, mw = s->m_walls, m = mp + mw;
    for (int64_t k = 0; k < mp; k++) {
        const V3 l = minus(load(s->x, n, s->pj[k]), load(s->x, n, s->pi[k]));
        const double dist = sqrt(dot(l, l));
        store(s->dir, m, k, v3(l.x / dist, l.y / dist, l.z / dist));
    }
    for (int64_t w = 0; w < mw; w++) store(s->dir, m, mp + w, load(s->wn, mw, w));
}

/* The shear stretches ((3, m) each), sliding flags and (where old_overlap is not NULL: Mindlin's
 * springs, whose k_t at a step's start needs them) overlaps of a rebuilt contact list: a contact
 * of the old list (its key in old_keys) keeps its values, a new one starts at zero. Both key
 * lists ascend (scarab/neighbours.py), so one walk through both finds every match. */
void scarab_carry(const int64_t *old_keys, int64_t m_old, const double *old_history, const uint16_t *old_sliding,
                  const double *old_overlap, const int64_t *new_keys, int64_t m_new, double *new_history,
                  uint16_t *new_sliding, double *new_overlap)
{
    int64_t at = 0;
    for (int64_t k = 0; k < m_new; k++) {
        while (at < m_old && old_keys[at] < new_keys[k]) at++;
        const int kept = at < m_old && old_keys[at] == new_keys[k];
        for (int c = 0; c < 3; c++) new_history[c * m_new + k] = kept ? old_history[c * m_old + at] : 0.0;
        new_sliding[k] = kept ? old_sliding[at] : 0;
        if (old_overlap != NULL) new_overlap[k] = kept ? old_overlap[at] : 0.0;
    }
}

/* Index pairs (i < j) of the n points x (row-major (n, 3), m) with
 * |x_j - x_i| < reach_i + reach_j + pad (m), sorted by i then j, by a cell list of cells at
 * least 2 max(reach) + pad wide: each pair of neighbouring cells is searched once, then
 * the pairs are counting-sorted by i (and by j within each i). Writes up to capacity
 * pairs into out ((capacity, 2)) and returns how many there are: more than capacity means
 * the caller must call again with more room (-1: out of memory). At most 4 n + 64 cells
 * (wider ones where the points spread further). */
int64_t scarab_pairs(const double *x, const double *reach, double pad, int64_t n, int64_t *out, int64_t capacity)
{
    const int64_t n_cells_max = 4 * n + 64;
    double lo[3], hi[3], widest = 0.0;
    for (int c = 0; c < 3; c++) { lo[c] = x[c]; hi[c] = x[c]; }
    for (int64_t i = 0; i < n; i++) {
        for (int c = 0; c < 3; c++) {
            double v = x[3 * i + c];
            if (v < lo[c]) lo[c] = v;
            if (v > hi[c]) hi[c] = v;
        }
        if (reach[i] > widest) widest = reach[i];
    }
    double size = 2.0 * widest + pad;
    int64_t dim[3], total;
    for (;;) {  /* cells no smaller than the widest reach, and no more of them than the scratch holds */
        total = 1;
        for (int c = 0; c < 3; c++) { dim[c] = (int64_t)((hi[c] - lo[c]) / size) + 1; total *= dim[c]; }
        if (total <= n_cells_max) break;
        size *= 1.25;
    }
    /* points by cell (order), each point's cell (home), the first point of each cell (start),
     * per point how many pairs it leads (lead), x and reach in cell order (sorted: read in
     * sequence), the pairs as found (found_pairs) */
    int64_t *order = malloc((size_t)n * sizeof(int64_t)), *home = malloc((size_t)n * sizeof(int64_t));
    int64_t *start = calloc((size_t)(total + 1), sizeof(int64_t)), *lead = calloc((size_t)(n + 1), sizeof(int64_t));
    double *sorted = malloc((size_t)(4 * n) * sizeof(double));
    int64_t *found_pairs = malloc((size_t)(2 * capacity + 2) * sizeof(int64_t));
    if (order == NULL || home == NULL || start == NULL || lead == NULL || sorted == NULL || found_pairs == NULL) {
        free(order); free(home); free(start); free(lead); free(sorted); free(found_pairs);
        return -1;
    }
    for (int64_t i = 0; i < n; i++) {
        int64_t q[3];
        for (int c = 0; c < 3; c++) q[c] = (int64_t)((x[3 * i + c] - lo[c]) / size);
        home[i] = (q[2] * dim[1] + q[1]) * dim[0] + q[0];
        start[home[i] + 1]++;
    }
    for (int64_t k = 0; k < total; k++) start[k + 1] += start[k];
    for (int64_t i = 0; i < n; i++) order[start[home[i]]++] = i;
    for (int64_t k = total; k > 0; k--) start[k] = start[k - 1];
    start[0] = 0;
    for (int64_t b = 0; b < n; b++) {
        for (int c = 0; c < 3; c++) sorted[4 * b + c] = x[3 * order[b] + c];
        sorted[4 * b + 3] = reach[order[b]];
    }
    int64_t found = 0;
    for (int64_t cz = 0; cz < dim[2]; cz++)
    for (int64_t cy = 0; cy < dim[1]; cy++)
    for (int64_t cx = 0; cx < dim[0]; cx++) {
        int64_t here = (cz * dim[1] + cy) * dim[0] + cx;
        for (int64_t dz = -1; dz <= 1; dz++)
        for (int64_t dy = -1; dy <= 1; dy++)
        for (int64_t dx = -1; dx <= 1; dx++) {
            int64_t nz = cz + dz, ny = cy + dy, nx = cx + dx;
            if (nz < 0 || ny < 0 || nx < 0 || nz >= dim[2] || ny >= dim[1] || nx >= dim[0]) continue;
            int64_t there = (nz * dim[1] + ny) * dim[0] + nx;
            if (there < here) continue;  /* each pair of cells once */
            for (int64_t a = start[here]; a < start[here + 1]; a++) {
                const double *p = sorted + 4 * a;
                for (int64_t b = there == here ? a + 1 : start[there]; b < start[there + 1]; b++) {
                    const double *q = sorted + 4 * b;
                    double d0 = q[0] - p[0], d1 = q[1] - p[1], d2 = q[2] - p[2], within = p[3] + q[3] + pad;
                    if (d0 * d0 + d1 * d1 + d2 * d2 < within * within) {
                        if (found < capacity) {
                            int64_t i = order[a], j = order[b];
                            found_pairs[2 * found] = i < j ? i : j;
                            found_pairs[2 * found + 1] = i < j ? j : i;
                            lead[found_pairs[2 * found]]++;
                        }
                        found++;
                    }
                }
            }
        }
    }
    if (found <= capacity) {
        int64_t offset = 0;  /* lead -> where each point's run of pairs begins */
        for (int64_t i = 0; i < n; i++) { int64_t count = lead[i]; lead[i] = offset; offset += count; }
        for (int64_t k = 0; k < found; k++) {
            int64_t i = found_pairs[2 * k], at = lead[i]++;
            out[2 * at] = i;
            out[2 * at + 1] = found_pairs[2 * k + 1];
        }
        for (int64_t k = 1; k < found; k++) {  /* short runs: insertion sort by j within each i */
            int64_t i = out[2 * k], j = out[2 * k + 1], at = k;
            while (at > 0 && out[2 * at - 2] == i && out[2 * at - 1] > j) {
                out[2 * at + 1] = out[2 * at - 1];
                at--;
            }
            out[2 * at + 1] = j;
        }
    }
    free(order); free(home); free(start); free(lead); free(sorted); free(found_pairs);
    return found;
}

/* 1 where this processor runs the library built for x86-64-v4 (AVX-512: scarab._kernel_v4,
 * see setup.py), else 0; scarab/compiled.py asks the baseline library. */
int64_t scarab_runs_v4(void)
{
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && __GNUC__ >= 12
    __builtin_cpu_init();
    return __builtin_cpu_supports("x86-64-v4") != 0;
#else
    return 0;
#endif
}

/* The module's name: _kernel, or the name setup.py gives a build of this file for another
 * instruction set (-DKERNEL_MODULE=_kernel_v4). */
#ifndef KERNEL_MODULE
#define KERNEL_MODULE _kernel
#endif
#define PASTE(a, b) a##b
#define INIT_OF(name) PASTE(PyInit_, name)
#define TEXT(name) #name
#define NAME_OF(name) TEXT(name)

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, NAME_OF(KERNEL_MODULE),
                                    "Compiled Scarab step (used via ctypes).", -1, NULL};

PyMODINIT_FUNC INIT_OF(KERNEL_MODULE)(void) { return PyModule_Create(&module); }
