"""What a table of (time step, cost, error) says: the observed order of convergence, the
Pareto front of error against cost, and the cheapest setting that meets an accuracy.

Pure functions of arrays (SI: dt in s, cost in s of wall clock, errors in their units).
"""

import numpy as np


def observed_order(dt, error, floor=0.0):
    """Least-squares slope p of log(error) against log(dt) (error ~ C dt^p) over the points
    whose error is finite and above `floor` (round-off); None with fewer than two distinct
    steps left."""
    dt, error = np.asarray(dt, dtype=float), np.asarray(error, dtype=float)
    keep = np.isfinite(error) & (error > floor) & np.isfinite(dt) & (dt > 0.0)
    if np.unique(dt[keep]).size < 2:
        return None
    slope, _ = np.polyfit(np.log(dt[keep]), np.log(error[keep]), 1)
    return float(slope)


def pareto_front(cost, error):
    """Boolean mask of the points no other point beats: none is at most as costly and at
    most as wrong and better in one of the two. Points with a NaN are never on it."""
    cost, error = np.asarray(cost, dtype=float), np.asarray(error, dtype=float)
    valid = np.isfinite(cost) & np.isfinite(error)
    no_worse = (cost[None, :] <= cost[:, None]) & (error[None, :] <= error[:, None])
    better = (cost[None, :] < cost[:, None]) | (error[None, :] < error[:, None])
    dominated = (no_worse & better & valid[None, :]).any(axis=1)
    return valid & ~dominated


def cheapest(cost, error, accuracy):
    """Index of the least costly point whose error is at most `accuracy`, or None."""
    if accuracy is None:
        return None
    cost, error = np.asarray(cost, dtype=float), np.asarray(error, dtype=float)
    meets = np.flatnonzero(np.isfinite(cost) & (error <= accuracy))
    if meets.size == 0:
        return None
    return int(meets[np.argmin(cost[meets])])
