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


def summed_blocks(n, *terms):
    """(n, 3, 3): per ball, the sum of the blocks of each term (balls (k,), blocks (k, 3, 3))."""
    total = np.zeros(9 * n)
    for balls, blocks in terms:  # one bincount a term over its nine entries a ball, the sums in
        bins = (9 * balls[:, None] + np.arange(9)).ravel()  # the order of nine bincounts a term
        total += np.bincount(bins, blocks.reshape(-1, 9).ravel(), minlength=9 * n)
    return total.reshape(n, 3, 3)


def block_matrix(diagonal, i, j, off):
    """The CSR matrix (3n x 3n) with diagonal blocks `diagonal` ((n, 3, 3)) and the symmetric
    block off[k] ((m, 3, 3)) at (i[k], j[k]) and (j[k], i[k]), pairs distinct: built as 3 x 3
    blocks, one a ball and one a pair each way, so no entry is sorted or summed as COO
    (a tenth of the time at 1e5 balls, a fifth at 400)."""
    import scipy.sparse  # here: importing SciPy costs more than a small run needs of it

    n = len(diagonal)
    rows, cols = np.concatenate([np.arange(n), i, j]), np.concatenate([np.arange(n), j, i])
    data = np.concatenate([diagonal, off, off])
    order = np.argsort(rows * n + cols, kind="stable")
    starts = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=n))])
    return scipy.sparse.bsr_matrix((data[order], cols[order], starts), shape=(3 * n, 3 * n)).tocsr()


def dense_block_matrix(diagonal, i, j, off):
    """block_matrix(diagonal, i, j, off) as a dense ndarray (3n x 3n)."""
    n = len(diagonal)
    full = np.zeros((n, 3, n, 3))  # (ball, axis, ball, axis): its reshape is the matrix, not a copy
    balls = np.arange(n)
    full[balls, :, balls, :] = diagonal
    full[i, :, j, :] = off
    full[j, :, i, :] = off
    return full.reshape(3 * n, 3 * n)
