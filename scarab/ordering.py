"""Numbering balls along a space-filling curve, so that balls in contact sit close together
in memory.

A contact reads and writes the data of both its balls. In a case numbered in some
arbitrary order, the second ball of a contact is anywhere in the arrays, and once the
balls' data outgrow the processor's cache (about 1e5 balls here) each such access waits
for memory. Numbered along a Morton (Z-order) curve, the balls of a contact sit close in
the arrays (the gain at scale: `benchmarks/scale.py`, README.md's "Choices"). The native
solver numbers big cases that way for the run and gives every result back in the case's
own order (`scarab.solver.run`).
"""

import numpy as np

ORDER_MIN = 4096  # balls: smaller cases keep their own numbering (their data stay in cache)
BITS = 21         # bits per axis of the Morton code (3 x 21 = 63 bits)


def spread_bits(q):
    """Put the BITS low bits of each non-negative int64 in q three bits apart (bit b to 3 b)."""
    out = np.zeros_like(q)
    for b in range(BITS):
        out |= ((q >> b) & 1) << (3 * b)
    return out


def morton_order(positions, cell):
    """Ball indices ((n,)) in Morton order of the cells of size `cell` (m) holding their
    centres (positions: (n, 3), m); balls of one cell keep their relative order."""
    low = positions.min(axis=0)
    q = np.floor((positions - low) / cell).astype(np.int64)
    q = np.minimum(q, (1 << BITS) - 1)  # a cloud wider than 2e6 cells shares its outer cells
    code = spread_bits(q[:, 0]) | (spread_bits(q[:, 1]) << 1) | (spread_bits(q[:, 2]) << 2)
    return np.argsort(code, kind="stable")


def numbering_for(case):
    """The order (internal index -> the case's index) the native solver runs `case` in:
    Morton order of cells one largest diameter wide from ORDER_MIN balls up, else None
    (the case's own order)."""
    if case.n_balls < ORDER_MIN:
        return None
    return morton_order(case.positions, 2.0 * float(case.radii.max()))
