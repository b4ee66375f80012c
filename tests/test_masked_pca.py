"""MaskedPCA (EM-PCA): the plain PCA without missing cells, recovery of a low-rank matrix."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from sklearn.decomposition import PCA

from biomotion import MaskedPCA


def _low_rank(rng, n=40, p=60, k=3, noise=0.0):
    scores = rng.normal(size=(n, k)) * [5.0, 3.0, 2.0][:k]
    V = np.linalg.qr(rng.normal(size=(p, k)))[0].T
    return 10 + scores @ V + noise * rng.normal(size=(n, p))


def test_without_missing_cells_it_is_the_pca(rng):
    X = _low_rank(rng, noise=0.5)
    ours = MaskedPCA(4).fit(X)
    ref = PCA(4, svd_solver="full").fit(X)
    signs = np.sign((ours.components_ * ref.components_).sum(1))
    assert_allclose(ours.components_, ref.components_ * signs[:, None], atol=1e-10)
    assert_allclose(ours.explained_variance_, ref.explained_variance_, rtol=1e-10)
    assert_allclose(ours.scores_, ref.transform(X) * signs, atol=1e-9)
    assert ours.n_iter_ == 0 and ours.converged_


def test_recovers_cohort_blocks_of_a_low_rank_matrix(rng):
    """Two 'cohorts': the second measures only the first 20 of 60 columns."""
    X = _low_rank(rng, n=60)
    mask = np.ones(X.shape, bool)
    mask[30:, 20:] = False
    pca = MaskedPCA(3).fit(np.where(mask, X, np.nan))
    assert pca.converged_
    assert_allclose(pca.completed_[mask], X[mask])  # observed cells never change
    assert_allclose(pca.completed_[~mask], X[~mask], atol=1e-3)
    scores = pca.transform(np.where(mask, X, np.nan)[30:])  # from 20 columns each
    assert_allclose(pca.inverse_transform(scores), X[30:], atol=1e-3)


def test_errors(rng):
    X = _low_rank(rng, n=10)
    with pytest.raises(ValueError, match="1 <= k < n"):
        MaskedPCA(10).fit(X)
    X[:, 5] = np.nan
    with pytest.raises(ValueError, match="no observed cell"):
        MaskedPCA(2).fit(X)
