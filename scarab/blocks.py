"""Matrices of a contact network (3 degrees of freedom a ball) made from one 3 x 3 block a
contact: a ball pair (i, j) with block B adds B to the diagonal blocks (i, i) and (j, j)
and -B to (i, j) and (j, i); a ball-wall contact adds its block to its ball's diagonal
block. The stiffness of linear springs, the damping of dashpots and the Hessian of the
contact potential all have this form."""

import numpy as np


def projector_blocks(along, across, u):
    """The blocks along u u^T + across (1 - u u^T) of contacts with unit normals u ((m, 3)),
    `along` and `across` scalars or one value a contact ((m,))."""
    projector = u[:, :, None] * u[:, None, :]
    along, across = np.asarray(along)[..., None, None], np.asarray(across)[..., None, None]
    return along * projector + across * (np.eye(3) - projector)


def block_entries(i, j, pair_blocks, wall_ball, wall_blocks):
    """The matrix as COO (rows, cols, values) over 3 degrees of freedom a ball, duplicates
    to be summed: the pairs' diagonal blocks, the walls', then the pairs' off-diagonal ones."""
    p, q = np.meshgrid(np.arange(3), np.arange(3), indexing="ij")
    rows, cols, values = [], [], []
    for a, b, blocks, sign in ((i, i, pair_blocks, 1.0), (j, j, pair_blocks, 1.0),
                               (wall_ball, wall_ball, wall_blocks, 1.0),
                               (i, j, pair_blocks, -1.0), (j, i, pair_blocks, -1.0)):
        rows.append((3 * a[:, None, None] + p).ravel())
        cols.append((3 * b[:, None, None] + q).ravel())
        values.append(sign * blocks.ravel())
    return np.concatenate(rows), np.concatenate(cols), np.concatenate(values)
