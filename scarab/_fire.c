/* Compiled FIRE energy minimisation on linear normal springs (scarab/fire.py): the same
 * steps as its NumPy reference (scarab/fire.py numpy_steps), many steps a C call, because
 * at a few hundred balls NumPy's fixed cost per call, some 30 calls a step, is most of a
 * step. Built into the _kernel libraries with scarab/_kernel.c (setup.py), loaded through
 * ctypes (scarab/compiled.py).
 *
 * Layout as scarab/_kernel.c: vectors by component, x[c * n + i] for ball i, normals
 * wn[c * m_walls + k] for ball-wall contact k; contacts are ball pairs first, then ball-wall
 * contacts. A call runs on one candidate list: it returns FIRE_REBUILD as soon as a ball has
 * moved more than half of `reach` from where the list was built, and the caller builds the
 * list again and calls once more with FIRE's state carried over.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "_layout.h"

enum { FIRE_CONVERGED = 0, FIRE_REBUILD = 1, FIRE_ESCAPED = 2, FIRE_OUT_OF_STEPS = 3 };

/* One FIRE run's scene and state; mirrored field by field by scarab/fire.py's FireRecord (FIRE_FIELDS). */
typedef struct {
    int64_t n, m_pairs, m_walls, max_steps;
    const int64_t *pi, *pj, *wb;                /* balls of each pair, ball of each wall contact */
    const double *radius_sum, *wall_reach;      /* R_i + R_j; R + p . n of each wall contact (m) */
    const double *wn, *stiffness, *external;    /* (3, m_walls) inward normals; k_n (N/m); (3, n) N */
    const double *built, *start;                /* (3, n) m: where the list was built; where the run began */
    double reach, size, target, metric_floor;   /* m, m, N, N/m (the least damping metric) */
    double dt_max, mixing_start;                /* fictitious time; velocity mixing */
    int64_t reweigh, escape_every;              /* steps between weighings; between escape checks */
    double *x, *velocity, *force, *metric;      /* (3, n): positions, FIRE velocity, net force, scratch */
    uint8_t *touching;                          /* per contact: overlapping when the inertia was weighed */
    double dt, mixing, inertia;                 /* FIRE's state across calls */
    int64_t calm, age, step;                    /* steps since power turned positive; since weighed (reweigh:
                                                 * due, as on a new list); done */
} Fire;

static double largest_length(const double *v, const double *from, int64_t n)
{
    double largest = 0.0;
    for (int64_t b = 0; b < n; b++) {
        double d[3];
        for (int c = 0; c < 3; c++)
            d[c] = from ? v[c * n + b] - from[c * n + b] : v[c * n + b];
        double l = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        if (!(l <= largest))  /* a NaN is the largest, as NumPy's max has it */
            largest = l;
    }
    return largest;
}

/* Overlap (m) of ball pair k; l the branch vector x_j - x_i and *d its length. */
static double pair_overlap(const Fire *f, int64_t k, double *l, double *d)
{
    const int64_t n = f->n, i = f->pi[k], j = f->pj[k];
    for (int c = 0; c < 3; c++)
        l[c] = f->x[c * n + j] - f->x[c * n + i];
    *d = sqrt(l[0] * l[0] + l[1] * l[1] + l[2] * l[2]);
    return f->radius_sum[k] - *d;
}

/* Overlap (m) of ball-wall contact k: R + p . n - x . n. */
static double wall_overlap(const Fire *f, int64_t k)
{
    const int64_t n = f->n, mw = f->m_walls, b = f->wb[k];
    const double *x = f->x, *nk = f->wn;
    return f->wall_reach[k] - (x[b] * nk[k] + x[n + b] * nk[mw + k] + x[2 * n + b] * nk[2 * mw + k]);
}

/* Net force on every ball (springs of the contacts that overlap, plus the external forces);
 * returns 1 where a contact's touching differs from when the inertia was weighed. */
static int64_t spring_forces(Fire *f)
{
    const int64_t n = f->n, mp = f->m_pairs, mw = f->m_walls;
    double *F = f->force;
    int64_t changed = 0;
    memset(F, 0, 3 * (size_t)n * sizeof(double));
    for (int64_t k = 0; k < mp; k++) {
        const int64_t i = f->pi[k], j = f->pj[k];
        double l[3], d;
        const double overlap = pair_overlap(f, k, l, &d);
        const uint8_t touch = overlap > 0.0;
        changed |= touch != f->touching[k];
        if (touch) {
            const double fn = f->stiffness[k] * overlap;
            for (int c = 0; c < 3; c++) {
                const double push = fn * (l[c] / d);
                F[c * n + i] -= push;
                F[c * n + j] += push;
            }
        }
    }
    for (int64_t k = 0; k < mw; k++) {
        const int64_t b = f->wb[k];
        const double *nk = f->wn;
        const double overlap = wall_overlap(f, k);
        const uint8_t touch = overlap > 0.0;
        changed |= touch != f->touching[mp + k];
        if (touch) {
            const double fn = f->stiffness[mp + k] * overlap;
            for (int c = 0; c < 3; c++)
                F[c * n + b] += fn * nk[c * mw + k];
        }
    }
    for (int64_t q = 0; q < 3 * n; q++)
        F[q] += f->external[q];
    return changed;
}

/* The fictitious inertia: twice the largest damping metric, the diagonal of k e e^T over the
 * contacts that overlap (floored at metric_floor); records which contacts overlap. */
static void weigh(Fire *f)
{
    const int64_t n = f->n, mp = f->m_pairs, mw = f->m_walls;
    double *D = f->metric, largest = f->metric_floor;
    memset(D, 0, 3 * (size_t)n * sizeof(double));
    for (int64_t k = 0; k < mp; k++) {
        const int64_t i = f->pi[k], j = f->pj[k];
        double l[3], d;
        f->touching[k] = pair_overlap(f, k, l, &d) > 0.0;
        if (f->touching[k])
            for (int c = 0; c < 3; c++) {
                const double e = l[c] / d, w = f->stiffness[k] * e * e;
                D[c * n + i] += w;
                D[c * n + j] += w;
            }
    }
    for (int64_t k = 0; k < mw; k++) {
        const int64_t b = f->wb[k];
        const double *nk = f->wn;
        f->touching[mp + k] = wall_overlap(f, k) > 0.0;
        if (f->touching[mp + k])
            for (int c = 0; c < 3; c++)
                D[c * n + b] += f->stiffness[mp + k] * nk[c * mw + k] * nk[c * mw + k];
    }
    for (int64_t q = 0; q < 3 * n; q++)
        if (!(D[q] <= largest))
            largest = D[q];
    f->inertia = 2.0 * largest;
    f->age = 0;
}

/* FIRE steps (Bitzek et al. 2006) until the largest net force on a ball is at most `target`
 * (FIRE_CONVERGED), a ball has moved half of `reach` since the list was built (FIRE_REBUILD),
 * a ball is farther than `size` from `start` (FIRE_ESCAPED, checked every `escape_every` steps) or
 * max_steps steps are done (FIRE_OUT_OF_STEPS). */
int64_t scarab_fire(Fire *f)
{
    const int64_t n = f->n, q3 = 3 * n;
    double *x = f->x, *v = f->velocity, *F = f->force;
    while (f->step < f->max_steps) {
        if (largest_length(x, f->built, n) > 0.5 * f->reach)
            return FIRE_REBUILD;
        const int64_t changed = spring_forces(f);
        if (largest_length(F, NULL, n) <= f->target)
            return FIRE_CONVERGED;
        if (f->age >= f->reweigh || changed)
            weigh(f);
        f->age++;
        double power = 0.0;
        for (int64_t q = 0; q < q3; q++)
            power += F[q] * v[q];
        if (power > 0.0) {
            double speed = 0.0, pull = 0.0;
            for (int64_t q = 0; q < q3; q++) {
                speed += v[q] * v[q];
                pull += F[q] * F[q];
            }
            const double turn = f->mixing * sqrt(speed), norm = sqrt(pull);
            for (int64_t q = 0; q < q3; q++)
                v[q] = (1.0 - f->mixing) * v[q] + turn * F[q] / norm;
            if (++f->calm > 5) {
                f->dt = fmin(1.1 * f->dt, f->dt_max);
                f->mixing *= 0.99;
            }
        } else {
            memset(v, 0, (size_t)q3 * sizeof(double));
            f->dt *= 0.5;
            f->mixing = f->mixing_start;
            f->calm = 0;
        }
        const double dt = f->dt, most = 0.25 * f->reach;
        for (int64_t q = 0; q < q3; q++)
            v[q] += F[q] / f->inertia * dt;
        for (int64_t b = 0; b < n; b++) {
            double move[3];
            for (int c = 0; c < 3; c++)
                move[c] = v[c * n + b] * dt;
            const double moved = sqrt(move[0] * move[0] + move[1] * move[1] + move[2] * move[2]);
            const double scale = moved > most ? most / moved : 1.0;
            for (int c = 0; c < 3; c++)
                x[c * n + b] += move[c] * scale;
        }
        if (f->step++ % f->escape_every == 0 && largest_length(x, f->start, n) > f->size)
            return FIRE_ESCAPED;
    }
    return FIRE_OUT_OF_STEPS;
}

/* Every field of Fire, in order, and its layout for scarab/fire.py's ctypes mirror (scarab/_layout.h). */
#define FIRE_FIELDS(X) \
    X(n) X(m_pairs) X(m_walls) X(max_steps) X(pi) X(pj) X(wb) X(radius_sum) X(wall_reach) X(wn) X(stiffness) \
    X(external) X(built) X(start) X(reach) X(size) X(target) X(metric_floor) X(dt_max) X(mixing_start) \
    X(reweigh) X(escape_every) X(x) X(velocity) X(force) X(metric) X(touching) X(dt) X(mixing) X(inertia) X(calm) X(age) \
    X(step)
#define FIRE_FIELD(name) LAYOUT_FIELD(Fire, name)
STRUCT_LAYOUT(scarab_fire_layout, Fire, FIRE_FIELDS(FIRE_FIELD))
