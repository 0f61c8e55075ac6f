/* Compiled leapfrog step of the Scarab solver: the same arithmetic as the NumPy
 * reference (scarab/forces.py, scarab/stepping.py NumpyStepper), one C call per step.
 *
 * Layout: vectors by component, x[c * n + i] for ball i, dir[c * m + k] for contact k,
 * contacts = ball pairs first (m_pairs), then ball-wall contacts (m_walls). From some
 * 1e5 balls on, a step is bound by memory traffic, so a contact keeps only what the next
 * step needs or the ledger cannot rebuild: its balls (32-bit), fn, overlap, the shear
 * stretch and sliding flag; the two contact laws are numbers, the normals are computed
 * when asked (scarab_directions), the spring part of fn and the shear force in Python.
 * (Ball vectors stored ball by ball, (n, 3), were measured slower here at 1e4 and 1e5.)
 * Loaded through ctypes (scarab/stepping.py); the Python module below is empty and
 * only makes this file an ordinary extension that setuptools builds and installs.
 *
 * Threads (OpenMP, `threads` > 1, loops of at least PARALLEL_MIN contacts or balls): the
 * contacts are split in fixed chunks; each thread sums its forces into a buffer of its
 * own, and the buffers are added in thread order; the kick and drift and the external
 * forces are split by ball; the ledger's sums over balls stay serial. So a run is
 * reproducible for a given thread count (other counts differ from it by round-off in the
 * order of the sums).
 */
#include <Python.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#ifdef _OPENMP
#include <omp.h>
#endif

#define PARALLEL_MIN 4096

typedef struct {
    int64_t n, m_pairs, m_walls, n_groups;
    double dt;
    int64_t damped, may_pull;
    double *x, *vh, *dx, *dt_over_m, *mass;                 /* (3, n), (3, n), (3, n), (n), (n) */
    int32_t *pi, *pj, *wb;                                  /* contact index arrays (32 bits: less to read) */
    double *rsum, *wn, *woff, *wrad;                        /* per contact */
    double stiffness[2], damping[2];                        /* k_n, c_n of ball pairs [0] and ball-wall contacts [1] */
    double *forces, *damp, *damp_prev;                      /* (3, n): net force, dashpot part */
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
    double *wh, *dt_over_inertia, *moments, *radii;          /* (3, n), (n), (3, n), (n) */
    double *history;                                        /* (3, m): xi, the shear spring's stretch */
    unsigned char *sliding;                                 /* (m) */
    double shear_stiffness[2], friction[2], static_friction[2];  /* of ball pairs [0], ball-wall contacts [1] */
    double shear_energy, friction_loss;
    int64_t threads;                                        /* OpenMP threads for the contacts and balls */
    double *thread_buffer;                                  /* (threads - 1, 9 n): their sums */
} Scene;

/* Every field of Scene, in order (for scarab_scene_layout). */
#define SCENE_FIELDS(X) \
    X(n) X(m_pairs) X(m_walls) X(n_groups) X(dt) X(damped) X(may_pull) X(x) \
    X(vh) X(dx) X(dt_over_m) X(mass) X(pi) X(pj) X(wb) X(rsum) \
    X(wn) X(woff) X(wrad) X(stiffness) X(damping) X(forces) X(damp) X(damp_prev) \
    X(fn) X(overlap) X(dir) X(gravity) X(gravity_ramp) X(has_gravity) X(load_full) X(load_ramp) \
    X(built_at) X(quarter_skin_sq) X(work_gravity) X(work_loads) X(dissipated) X(rotation) X(wh) X(dt_over_inertia) \
    X(moments) X(radii) X(history) X(sliding) X(shear_stiffness) X(friction) X(static_friction) X(shear_energy) \
    X(friction_loss) X(threads) X(thread_buffer)

/* The layout of Scene as this compiler lays it out: sizeof(Scene), then the name, offset
 * and size of every field in declaration order. scarab/stepping.py checks its ctypes
 * mirror against it when the library loads (a field added on one side only would
 * otherwise shift every later one and corrupt memory silently). */
#define SCENE_FIELD(name) {#name, offsetof(Scene, name), sizeof(((Scene *)0)->name)},
static const struct { const char *name; size_t offset, size; } scene_fields[] = {SCENE_FIELDS(SCENE_FIELD)};

/* Writes up to `capacity` field names, offsets and sizes (offsets and sizes interleaved);
 * returns sizeof(Scene), and the field count in *count. */
int64_t scarab_scene_layout(const char **names, int64_t *offsets_sizes, int64_t capacity, int64_t *count)
{
    const int64_t fields = (int64_t)(sizeof(scene_fields) / sizeof(scene_fields[0]));
    for (int64_t f = 0; f < fields && f < capacity; f++) {
        names[f] = scene_fields[f].name;
        offsets_sizes[2 * f] = (int64_t)scene_fields[f].offset;
        offsets_sizes[2 * f + 1] = (int64_t)scene_fields[f].size;
    }
    *count = fields;
    return (int64_t)sizeof(Scene);
}

/* Where one thread adds its contacts' forces, dashpot forces and moments ((3, n) each),
 * and its sums of shear energy and friction loss. */
typedef struct {
    double *forces, *damp, *moments;
    double shear_energy, friction_loss;
} Sink;

static double ramp(double t, double ramp_time)
{
    if (ramp_time <= 0.0) return 1.0;
    double f = t / ramp_time;
    return f < 1.0 ? f : 1.0;
}

static void shear_spring(Scene *s, Sink *o, int64_t k, double ov, double *u, int64_t a, int64_t b, int64_t advance)
{
    /* incremental shear spring with Coulomb slip of contact k (a < 0: a wall); its force
     * on b is -k_t xi (scarab/stepping.py reads it from the history) */
    const int kind = a < 0;
    const int64_t n = s->n, m = s->m_pairs + s->m_walls;
    const double *v = s->vh, *w = s->wh;
    double lb = s->radii[b] - 0.5 * ov, la = a >= 0 ? s->radii[a] - 0.5 * ov : 0.0;
    double xi[3], old2 = 0.0;
    for (int c = 0; c < 3; c++) { xi[c] = s->history[c * m + k]; old2 += xi[c] * xi[c]; }
    double kt = s->shear_stiffness[kind];
    if (advance) {
        double wb[3] = {w[b], w[n + b], w[2 * n + b]};
        double rb[3] = {-u[0] * lb, -u[1] * lb, -u[2] * lb};
        double rel[3] = {
            v[b] + wb[1] * rb[2] - wb[2] * rb[1],
            v[n + b] + wb[2] * rb[0] - wb[0] * rb[2],
            v[2 * n + b] + wb[0] * rb[1] - wb[1] * rb[0],
        };
        if (a >= 0) {
            double wa[3] = {w[a], w[n + a], w[2 * n + a]};
            double ra[3] = {u[0] * la, u[1] * la, u[2] * la};
            rel[0] -= v[a] + wa[1] * ra[2] - wa[2] * ra[1];
            rel[1] -= v[n + a] + wa[2] * ra[0] - wa[0] * ra[2];
            rel[2] -= v[2 * n + a] + wa[0] * ra[1] - wa[1] * ra[0];
        }
        for (int c = 0; c < 3; c++) xi[c] += rel[c] * s->dt;
    }
    double along = xi[0] * u[0] + xi[1] * u[1] + xi[2] * u[2];
    for (int c = 0; c < 3; c++) xi[c] = ov > 0.0 ? xi[c] - along * u[c] : 0.0;
    double f[3], size2 = 0.0;
    for (int c = 0; c < 3; c++) { f[c] = -kt * xi[c]; size2 += f[c] * f[c]; }
    double size = sqrt(size2), fn = s->fn[k] > 0.0 ? s->fn[k] : 0.0;
    double limit = s->friction[kind] * fn;
    double threshold = s->sliding[k] ? limit : s->static_friction[kind] * fn;
    int slipping = size > threshold;
    double scale = 1.0;
    if (slipping) {  /* the slip |xi_trial - xi| at the mean of the force before and after */
        scale = limit / (size > 0.0 ? size : 1.0);
        double xi_size = sqrt(xi[0] * xi[0] + xi[1] * xi[1] + xi[2] * xi[2]);
        o->friction_loss += 0.5 * (kt * sqrt(old2) + limit) * xi_size * (1.0 - scale);
    }
    s->sliding[k] = (unsigned char)slipping;
    double kept2 = 0.0;
    for (int c = 0; c < 3; c++) {
        xi[c] *= scale; f[c] *= scale; kept2 += xi[c] * xi[c];
        s->history[c * m + k] = xi[c];
        o->forces[c * n + b] += f[c];
        if (a >= 0) o->forces[c * n + a] -= f[c];
    }
    o->shear_energy += 0.5 * kt * kept2;
    double turn[3] = {u[1] * f[2] - u[2] * f[1], u[2] * f[0] - u[0] * f[2], u[0] * f[1] - u[1] * f[0]};
    for (int c = 0; c < 3; c++) {
        o->moments[c * n + b] -= lb * turn[c];
        if (a >= 0) o->moments[c * n + a] -= la * turn[c];
    }
}

static void contact(Scene *s, Sink *o, int64_t k, double ov, double approach, double *e, int64_t a, int64_t b)
{
    /* normal force of contact k; pushes b along e (+), a against it (a < 0: a wall) */
    const int64_t n = s->n;
    const int kind = a < 0;
    double el = ov > 0.0 ? s->stiffness[kind] * ov : 0.0;
    double total = el;
    if (s->damped) {
        total = ov > 0.0 ? el + s->damping[kind] * approach : 0.0;
        if (!s->may_pull && total < 0.0) total = 0.0;
    }
    s->fn[k] = total;
    s->overlap[k] = ov;
    for (int c = 0; c < 3; c++) {
        double f = total * e[c];
        o->forces[c * n + b] += f;
        if (a >= 0) o->forces[c * n + a] -= f;
        if (s->damped) {
            double d = (total - el) * e[c];
            o->damp[c * n + b] += d;
            if (a >= 0) o->damp[c * n + a] -= d;
        }
    }
}

/* Contact k is open (no overlap): no force, and its shear spring is gone. Exactly what
 * the full arithmetic gives there (zero forces and moments), at a fraction of the cost. */
static void open_contact(Scene *s, int64_t k, double ov)
{
    const int64_t m = s->m_pairs + s->m_walls;
    s->fn[k] = 0.0;
    s->overlap[k] = ov;
    if (s->rotation) {
        for (int c = 0; c < 3; c++) s->history[c * m + k] = 0.0;
        s->sliding[k] = 0;
    }
}

/* Unit normal e = l / |l| (l = x_j - x_i) of ball pair k; returns |l| (m). The one
 * formula of the step and of scarab_directions, so both give the same bits. */
static double pair_normal(const Scene *s, int64_t k, double *e)
{
    const int64_t n = s->n, i = s->pi[k], j = s->pj[k];
    double l[3], dist2 = 0.0;
    for (int c = 0; c < 3; c++) { l[c] = s->x[c * n + j] - s->x[c * n + i]; dist2 += l[c] * l[c]; }
    double dist = sqrt(dist2);
    for (int c = 0; c < 3; c++) e[c] = l[c] / dist;
    return dist;
}

/* Normal forces and shear springs of contacts first <= k < last, into the sink out
 * (its sums kept in a local copy meanwhile: threads must not share a cache line). */
static void contacts_range(Scene *s, Sink *out, int64_t first, int64_t last, int64_t accumulate)
{
    const int64_t n = s->n, mp = s->m_pairs, mw = s->m_walls;
    const double *x = s->x, *v = s->vh;
    Sink local = *out, *o = &local;
    for (int64_t k = first; k < last && k < mp; k++) {
        int64_t i = s->pi[k], j = s->pj[k];
        double e[3], approach = 0.0, ov = s->rsum[k] - pair_normal(s, k, e);
        if (!(ov > 0.0)) {
            open_contact(s, k, ov);
            continue;
        }
        for (int c = 0; c < 3; c++) approach -= (v[c * n + j] - v[c * n + i]) * e[c];
        contact(s, o, k, ov, approach, e, i, j);
        if (s->rotation) shear_spring(s, o, k, ov, e, i, j, accumulate);
    }
    for (int64_t k = first > mp ? first : mp; k < last; k++) {
        int64_t w = k - mp, i = s->wb[w];
        double e[3], along = 0.0, approach = 0.0;
        for (int c = 0; c < 3; c++) {
            e[c] = s->wn[c * mw + w];
            along += x[c * n + i] * e[c];
        }
        double ov = s->wrad[w] + s->woff[w] - along;
        if (!(ov > 0.0)) {
            open_contact(s, k, ov);
            continue;
        }
        for (int c = 0; c < 3; c++) approach -= v[c * n + i] * e[c];
        contact(s, o, k, ov, approach, e, -1, i);
        if (s->rotation) shear_spring(s, o, k, ov, e, -1, i, accumulate);
    }
    *out = local;
}

/* Threads for a loop over `count` items (balls or contacts): s->threads from
 * PARALLEL_MIN items up, else 1 (waking threads costs more than a small loop's work). */
static int threads_for(const Scene *s, int64_t count)
{
#ifdef _OPENMP
    return s->threads > 1 && count >= PARALLEL_MIN ? (int)s->threads : 1;
#else
    (void)s; (void)count;
    return 1;
#endif
}

/* All contacts: in this thread, or split over s->threads threads with a buffer each. */
static void contacts_all(Scene *s, int64_t accumulate)
{
    const int64_t n = s->n, m = s->m_pairs + s->m_walls;
    Sink main = {s->forces, s->damp, s->moments, 0.0, 0.0};
    int64_t threads = threads_for(s, m);
    if (threads <= 1) {
        contacts_range(s, &main, 0, m, accumulate);
    } else {
        double *buffer = s->thread_buffer;
        Sink sinks[threads];
        sinks[0] = main;
        for (int64_t t = 1; t < threads; t++) {
            double *base = buffer + (t - 1) * 9 * n;
            sinks[t] = (Sink){base, base + 3 * n, base + 6 * n, 0.0, 0.0};
        }
        int64_t chunk = (m + threads - 1) / threads;
        /* one parallel region a call (waking threads costs more than a light step's work):
         * each thread clears its buffer and sums its chunk; then all add the buffers */
#pragma omp parallel num_threads(threads)
        {
            int64_t t = omp_get_thread_num();
            if (t > 0) {  /* only the sums this scene has */
                memset(sinks[t].forces, 0, 3 * n * sizeof(double));
                if (s->damped) memset(sinks[t].damp, 0, 3 * n * sizeof(double));
                if (s->rotation) memset(sinks[t].moments, 0, 3 * n * sizeof(double));
            }
            contacts_range(s, &sinks[t], t * chunk, (t + 1) * chunk < m ? (t + 1) * chunk : m, accumulate);
#pragma omp barrier
#pragma omp for schedule(static)
            for (int64_t q = 0; q < 3 * n; q++) {
                for (int64_t u = 1; u < threads; u++) {
                    s->forces[q] += sinks[u].forces[q];
                    if (s->damped) s->damp[q] += sinks[u].damp[q];
                    if (s->rotation) s->moments[q] += sinks[u].moments[q];
                }
            }
        }
        for (int64_t t = 1; t < threads; t++) {
            main.shear_energy += sinks[t].shear_energy;
            main.friction_loss += sinks[t].friction_loss;
        }
        main.shear_energy += sinks[0].shear_energy;
        main.friction_loss += sinks[0].friction_loss;
    }
    s->shear_energy += main.shear_energy;
    s->friction_loss += main.friction_loss;
}

/* The unit normal of every contact into dir ((3, m)): e = l / |l| of ball pairs, as the
 * step computes it (it keeps none: a step's memory traffic is the cost at scale), and the
 * walls' normals. */
void scarab_directions(Scene *s)
{
    const int64_t mp = s->m_pairs, mw = s->m_walls, m = mp + mw;
    for (int64_t k = 0; k < mp; k++) {
        double e[3];
        pair_normal(s, k, e);
        for (int c = 0; c < 3; c++) s->dir[c * m + k] = e[c];
    }
    for (int64_t w = 0; w < mw; w++)
        for (int c = 0; c < 3; c++) s->dir[c * m + mp + w] = s->wn[c * mw + w];
}

/* Forces at the current x, dashpots on vh, external forces at time t. With
 * accumulate, adds the trapezoidal work of the step t_prev -> t over dx. */
void scarab_forces(Scene *s, double t_prev, double t, int64_t accumulate)
{
    const int64_t n = s->n;
    if (s->damped) {
        memcpy(s->damp_prev, s->damp, 3 * n * sizeof(double));
        memset(s->damp, 0, 3 * n * sizeof(double));
    }
    memset(s->forces, 0, 3 * n * sizeof(double));
    if (s->rotation) {
        memset(s->moments, 0, 3 * n * sizeof(double));
        s->shear_energy = 0.0;
    }
    contacts_all(s, accumulate);
    const int team = threads_for(s, n);
    double fg = ramp(t, s->gravity_ramp);
    if (s->has_gravity)
        for (int c = 0; c < 3; c++) {
            const double weight = fg * s->gravity[c];
            double *f = s->forces + c * n;
#pragma omp parallel for schedule(static) num_threads(team) if(team > 1)
            for (int64_t i = 0; i < n; i++) f[i] += weight * s->mass[i];
        }
    for (int64_t g = 0; g < s->n_groups; g++) {
        double f = ramp(t, s->load_ramp[g]);
        const double *full = s->load_full + g * 3 * n;
#pragma omp parallel for schedule(static) num_threads(team) if(team > 1)
        for (int64_t q = 0; q < 3 * n; q++) s->forces[q] += f * full[q];
    }
    if (!accumulate) return;
    if (s->has_gravity) {
        double mean = 0.5 * (ramp(t_prev, s->gravity_ramp) + fg), w = 0.0;
        for (int c = 0; c < 3; c++) {
            double mdx = 0.0;
            const double *d = s->dx + c * n;
            for (int64_t i = 0; i < n; i++) mdx += d[i] * s->mass[i];
            w += mean * s->gravity[c] * mdx;
        }
        s->work_gravity += w;
    }
    for (int64_t g = 0; g < s->n_groups; g++) {
        double mean = 0.5 * (ramp(t_prev, s->load_ramp[g]) + ramp(t, s->load_ramp[g])), w = 0.0;
        const double *full = s->load_full + g * 3 * n;
        for (int64_t q = 0; q < 3 * n; q++) w += full[q] * s->dx[q];
        s->work_loads += mean * w;
    }
    if (s->damped) {
        double w = 0.0;
        for (int64_t q = 0; q < 3 * n; q++) w += (s->damp_prev[q] + s->damp[q]) * s->dx[q];
        s->dissipated -= 0.5 * w;
    }
}

/* Kick and drift: v(n+1/2) = v(n-1/2) + F dt/m, x += v(n+1/2) dt. Returns 1 if some ball
 * moved more than half the skin since the contact list was built (the caller rebuilds it
 * and then calls scarab_forces), else computes the forces of the new step and returns 0. */
int64_t scarab_step(Scene *s, double t_prev, double t)
{
    const int64_t n = s->n;
    const int team = threads_for(s, n);
    double worst = 0.0;
#pragma omp parallel for schedule(static) reduction(max:worst) num_threads(team) if(team > 1)
    for (int64_t i = 0; i < n; i++) {
        double moved2 = 0.0;
        for (int c = 0; c < 3; c++) {
            int64_t q = c * n + i;
            s->vh[q] += s->forces[q] * s->dt_over_m[i];
            s->dx[q] = s->vh[q] * s->dt;
            s->x[q] += s->dx[q];
            if (s->rotation) s->wh[q] += s->moments[q] * s->dt_over_inertia[i];
            double d = s->x[q] - s->built_at[q];
            moved2 += d * d;
        }
        if (moved2 > worst) worst = moved2;
    }
    if (worst > s->quarter_skin_sq) return 1;
    scarab_forces(s, t_prev, t, 1);
    return 0;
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

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernel", "Compiled Scarab step (used via ctypes).", -1, NULL};

PyMODINIT_FUNC PyInit__kernel(void) { return PyModule_Create(&module); }
