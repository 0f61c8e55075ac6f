"""The geometry of a case's start: walls from their three points, balls inside every wall,
overlaps within the allowed initial overlap, what touches (for `glue = "touching"`), and
the balls' spread over the neighbour search's grid.

Each check takes `error(key, problem)`, which makes the CaseError of a dotted key.
"""

import math

import numpy as np


def wall_normal(points, error):
    """The unit normal (p2 - p1) x (p3 - p1) of a wall's three points ((3, 3), m), computed
    on the points' differences scaled by a power of two (exact), so that planes of any
    finite size neither overflow nor underflow and the normal has the same bits as
    unscaled; error("points", problem) refuses points that define no plane."""
    with np.errstate(over="ignore", invalid="ignore"):
        edges = points[1:] - points[0]
    span = float(np.abs(edges).max())
    if not math.isfinite(span):
        raise error("points", f"the points {points.tolist()} lie further apart than a float64 can hold")
    if span == 0.0:
        raise error("points", f"the three points {points.tolist()} coincide: they do not define a plane")
    edges = np.ldexp(edges, -math.frexp(span)[1])  # the largest component now in [0.5, 1)
    normal = np.cross(edges[0], edges[1])
    size = np.linalg.norm(normal)
    if size <= 1e-12 * max(np.linalg.norm(edges[0]), np.linalg.norm(edges[1])) ** 2:
        raise error("points", f"the three points {points.tolist()} are collinear: they do not define a plane")
    normal = normal / size
    normal[np.abs(normal) < 1e-15] = 0.0  # exact axis-aligned normals stay exact
    normal /= np.linalg.norm(normal)
    return normal


def check_spread(case, error):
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


def check_inside_walls(case, error):
    """Every ball starts inside every wall, overlapping it by at most max_initial_overlap."""
    tol = case.max_initial_overlap
    for wall in case.walls:
        gap = _wall_gaps(case, wall)
        worst = int(np.argmin(gap))
        if gap[worst] < -tol:
            raise error(
                "walls",
                f"ball {case.ids[worst]} overlaps wall {wall.name!r} by {-gap[worst]:.6g} m "
                f"(its centre is {'outside' if gap[worst] < -case.radii[worst] else 'too close'}); "
                f"the allowed initial overlap is control.max_initial_overlap = {tol:.6g} m",
            )


def check_initial_overlaps(case, error):
    """No two balls overlap by more than max_initial_overlap at the start."""
    from ..neighbours import close_pairs

    tol = case.max_initial_overlap
    pairs = close_pairs(case.positions, 2.0 * case.radii.max())
    if len(pairs):
        gap = _pair_gaps(case, pairs)
        worst = int(np.argmin(gap))
        if gap[worst] < -tol:
            a, b = case.ids[pairs[worst, 0]], case.ids[pairs[worst, 1]]
            raise error(
                "balls",
                f"balls {a} and {b} overlap by {-gap[worst]:.6g} m at the start; "
                f"the allowed initial overlap is control.max_initial_overlap = {tol:.6g} m",
            )


def touching(case):
    """(ball pairs (k, 2), ball-wall pairs (kw, 2)) of indices within max_initial_overlap
    of touching."""
    from ..neighbours import close_pairs

    tol = case.max_initial_overlap
    candidates = close_pairs(case.positions, 2.0 * case.radii.max() + tol)
    gap = _pair_gaps(case, candidates)
    walls = []
    for w, wall in enumerate(case.walls):
        walls += [(b, w) for b in np.flatnonzero(np.abs(_wall_gaps(case, wall)) <= tol)]
    return candidates[np.abs(gap) <= tol].reshape(-1, 2), np.array(walls, dtype=int).reshape(-1, 2)


def _pair_gaps(case, pairs):
    """Surface gaps (m, < 0 overlapping) of the ball index pairs `pairs` ((k, 2))."""
    i, j = pairs[:, 0], pairs[:, 1]
    return np.linalg.norm(case.positions[j] - case.positions[i], axis=1) - case.radii[i] - case.radii[j]


def _wall_gaps(case, wall):
    """Surface gap (m, < 0 overlapping) of every ball to `wall`."""
    return (case.positions - wall.point) @ wall.normal - case.radii
