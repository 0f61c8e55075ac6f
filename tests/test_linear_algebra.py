"""The exact solver's linear algebra: the dense and sparse forms of a contact network's
matrix are the same matrix, and their factors tell definiteness and solve alike."""

import numpy as np
import pytest

from scarab.blocks import block_matrix, dense_block_matrix
from scarab.equilibrium import DenseFactors, Factors


def _network(seed, n, m):
    """Symmetric diagonal blocks (n, 3, 3) and m distinct pairs with symmetric blocks."""
    rng = np.random.default_rng(seed)
    diagonal = rng.normal(size=(n, 3, 3))
    diagonal += diagonal.transpose(0, 2, 1)
    upper = np.stack(np.triu_indices(n, 1))
    chosen = upper[:, rng.choice(upper.shape[1], size=min(m, upper.shape[1]), replace=False)]
    swap = rng.random(chosen.shape[1]) < 0.5  # either ball first
    i, j = np.where(swap, chosen[1], chosen[0]), np.where(swap, chosen[0], chosen[1])
    off = rng.normal(size=(len(i), 3, 3))
    return diagonal, i, j, off + off.transpose(0, 2, 1)


@pytest.mark.parametrize("seed, n, m", [(0, 1, 0), (1, 5, 0), (2, 6, 8), (3, 40, 200), (4, 90, 400)])
def test_the_dense_and_sparse_matrices_are_the_same(seed, n, m):
    diagonal, i, j, off = _network(seed, n, m)
    sparse = block_matrix(diagonal, i, j, off).toarray()
    assert np.array_equal(dense_block_matrix(diagonal, i, j, off), sparse)
    assert np.array_equal(sparse, sparse.T)


@pytest.mark.parametrize("shift", [50.0, -3.0])
def test_dense_and_sparse_factors_agree_on_definiteness_and_solve(shift):
    """A shifted network matrix, positive definite (shift 50) or not (shift -3): both factors
    say which, and both solve A x = r to round-off."""
    import scipy.sparse

    diagonal, i, j, off = _network(5, 30, 120)
    matrix = dense_block_matrix(diagonal, i, j, off) + shift * np.eye(90)
    assert (np.linalg.eigvalsh(matrix).min() > 0.0) == (shift > 0.0)
    residual = np.random.default_rng(6).normal(size=(3, 30))
    for factors in (DenseFactors(matrix), Factors(scipy.sparse.csr_matrix(matrix))):
        assert factors.definite == (shift > 0.0)
        x = factors.solve(residual)
        assert np.abs(matrix @ x.T.ravel() - residual.T.ravel()).max() < 1e-9 * np.abs(matrix).max() * np.abs(x).max()


@pytest.mark.parametrize("counts", [(0, 0), (7, 0), (0, 5), (40, 12)])
def test_the_per_ball_block_sums_are_those_of_adding_each_block_in_turn(counts):
    """summed_blocks against np.add.at, block by block, over terms that may be empty (a
    scene with no pairs or no walls)."""
    from scarab.blocks import summed_blocks

    rng, n = np.random.default_rng(7), 9
    terms = [(rng.integers(0, n, k), rng.normal(size=(k, 3, 3))) for k in counts]
    expected = np.zeros((n, 3, 3))
    for balls, blocks in terms:
        np.add.at(expected, balls, blocks)
    total = summed_blocks(n, *terms)
    assert total.dtype == float and total.shape == (n, 3, 3)
    assert np.allclose(total, expected, rtol=1e-14, atol=1e-14)
