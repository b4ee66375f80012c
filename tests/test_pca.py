"""MotionPCA: exact reconstruction, agreement with scikit-learn, errors."""

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose
from sklearn.decomposition import PCA

from biomotion import MotionPCA, NotFittedError, Observations
from biomotion.core._motion import META_COLUMNS


def _W(rng, n=30, N=10, rank=5):
    """Observations (n, N, 72) of known rank plus small noise; last 12 variables unobserved."""
    W = (rng.standard_normal((n, rank)) * np.arange(rank, 0, -1) * 5) @ rng.standard_normal(
        (rank, N * 72))
    W = W.reshape(n, N, 72) + rng.normal(0, 0.1, (n, N, 72)) + 40.0
    W[:, :, 60:] = 0.0  # unobserved: neutral pose, no variance
    return W


def test_reconstruction_exact_with_all_components_and_error_decreases(rng):
    W = _W(rng)
    W_before = W.copy()
    pca = MotionPCA().fit(W)
    assert pca.n_components_ == len(W) - 1
    assert_allclose(pca.reconstruct(W), W, atol=1e-9)
    errors = [np.sum((pca.reconstruct(W, n_components=k) - W) ** 2)
              for k in range(pca.n_components_ + 1)]
    assert np.all(np.diff(errors) <= 1e-9 * errors[0])
    # k = 0 leaves the mean cycle w0; the residual is the total sum of squares.
    assert_allclose(errors[0], np.sum((W - W.mean(axis=0)) ** 2), rtol=1e-10)
    assert_allclose(pca.mean_, W.mean(axis=0), atol=1e-12)
    assert_allclose(W, W_before)


def test_matches_sklearn_up_to_sign(rng):
    W = _W(rng)
    X = W.reshape(len(W), -1)
    ours = MotionPCA(n_components=6).fit(W)
    ref = PCA(n_components=6, svd_solver="full").fit(X)
    sign = np.sign(np.sum(ours.components_ * ref.components_, axis=1))
    assert_allclose(ours.components_, ref.components_ * sign[:, None], atol=1e-8)
    assert_allclose(ours.explained_variance_, ref.explained_variance_, rtol=1e-10)
    assert_allclose(ours.explained_variance_ratio_, ref.explained_variance_ratio_, rtol=1e-10)
    assert_allclose(ours.transform(W), ref.transform(X) * sign, atol=1e-8)
    assert_allclose(ours.fit_transform(W), ref.transform(X) * sign, atol=1e-8)
    # Unobserved variables get zero loadings.
    assert_allclose(ours.components_.reshape(6, 10, 72)[:, :, 60:], 0.0, atol=1e-12)


def test_tall_cohorts_more_observations_than_columns(rng):
    W = _W(rng, n=200, N=1, rank=4)  # p = 72 < n: the p x p eigen-decomposition path
    ours = MotionPCA().fit(W)
    assert ours.n_components_ == 60  # 12 unobserved columns carry no component
    ref = PCA(svd_solver="full").fit(W.reshape(200, -1))
    sign = np.sign(np.sum(ours.components_[:4] * ref.components_[:4], axis=1))
    assert_allclose(ours.components_[:4], ref.components_[:4] * sign[:, None], atol=1e-8)
    assert_allclose(ours.explained_variance_, ref.explained_variance_[:60], rtol=1e-8)
    assert_allclose(ours.reconstruct(W), W, atol=1e-8)


def test_inverse_transform_is_eq2_and_accepts_observations(rng):
    W = _W(rng, n=12)
    meta = pd.DataFrame({c: [0] * len(W) for c in META_COLUMNS})
    pca = MotionPCA(n_components=3).fit(Observations(W, meta))
    scores = rng.standard_normal((4, 3))
    expected = pca.mean_.ravel() + scores @ pca.components_
    assert_allclose(pca.inverse_transform(scores), expected.reshape(4, 10, 72), atol=1e-12)
    assert_allclose(pca.reconstruct(scores[:, :2]),
                    (pca.mean_.ravel() + scores[:, :2] @ pca.components_[:2]).reshape(4, 10, 72))
    assert pca.truncated(1).components_.shape == (1, 720)
    assert pca.truncated(0).inverse_transform(np.zeros((1, 0))).shape == (1, 10, 72)


def test_errors(rng):
    with pytest.raises(NotFittedError, match=r"call MotionPCA\.fit"):
        MotionPCA().transform(np.zeros((2, 10, 72)))
    W = _W(rng, n=8)
    with pytest.raises(ValueError, match="n_components=50; expected an integer from 1 to 7"):
        MotionPCA(n_components=50).fit(W)
    with pytest.raises(ValueError, match=r"expected \(n, N, 72\)"):
        MotionPCA().fit(np.zeros((8, 72)))
    pca = MotionPCA(n_components=2).fit(W)
    with pytest.raises(ValueError, match="N=10"):
        pca.transform(np.zeros((1, 20, 72)))
    bad = W.copy()
    bad[3, 0, 0] = np.nan
    with pytest.raises(ValueError, match="observation 3"):
        MotionPCA().fit(bad)


def test_score_correlations_find_the_planted_driver(rng):
    from biomotion import score_correlations

    n, N = 40, 10
    speed = rng.uniform(2, 5, n)
    pattern = rng.standard_normal((N, 72))
    W = 30 * (speed - 3.5)[:, None, None] * pattern + rng.normal(0, 0.5, (n, N, 72))
    meta = pd.DataFrame({"subject": [f"S{i}" for i in range(n)], "trial": "t",
                         "sex": (["M", "F", np.nan, "F"] * 10), "age": rng.uniform(20, 50, n),
                         "height_m": rng.normal(1.7, 0.08, n), "weight_kg": 70.0,
                         "speed_m_s": speed, "stride_duration_s": 0.7})
    obs = Observations(W, meta)
    table = score_correlations(MotionPCA().fit(obs), obs, n_components=3)
    assert list(table.index) == ["PC1", "PC2", "PC3"]
    assert abs(table.loc["PC1", "speed_m_s"]) > 0.99  # PC1 is the speed pattern
    assert table["weight_kg"].isna().all()  # constant input: no correlation
    sex = np.where(meta["sex"] == "F", 1.0, 0.0)[meta["sex"].notna().to_numpy()]
    alpha = MotionPCA().fit(obs).transform(obs)[meta["sex"].notna().to_numpy(), 0]
    assert_allclose(table.loc["PC1", "sex (1 = woman)"], np.corrcoef(alpha, sex)[0, 1],
                    atol=1e-12)  # unknown sexes left out, not counted as men


def test_gram_solver_agrees_with_the_svd_down_to_small_components(rng):
    """The n x n Gram path (the default for n <= p) against LAPACK's SVD.

    Squaring costs digits in proportion to (s_1 / s_k)^2: components down to 1e-3 s_1
    (variance ratio 1e-6) agree to 1e-9, and even the last (1e-5 s_1) to 1e-5."""
    n, p = 40, 600
    scales = np.geomspace(100, 0.1, n)  # singular values spanning 3 decades
    X = (rng.standard_normal((n, n)) * scales) @ np.linalg.qr(rng.standard_normal((p, n)))[0].T
    W = (X + 30.0).reshape(n, 10, 60)
    W = np.concatenate([W, np.zeros((n, 10, 12))], axis=2)
    svd = MotionPCA(solver="svd").fit(W)
    gram = MotionPCA(solver="gram").fit(W)
    assert svd.n_components_ == gram.n_components_ == n - 1
    big = svd.singular_values_ > 1e-3 * svd.singular_values_[0]
    assert big.sum() > 30
    assert_allclose(gram.singular_values_[big], svd.singular_values_[big], rtol=1e-9)
    assert_allclose(gram.singular_values_, svd.singular_values_, rtol=1e-5)
    cos = np.abs(np.sum(gram.components_ * svd.components_, axis=1))
    assert_allclose(cos[big], 1.0, atol=1e-9)
    assert_allclose(gram.components_[big], svd.components_[big], atol=1e-8)  # same signs
    assert_allclose(gram.transform(W)[:, big], svd.transform(W)[:, big], atol=1e-7)
    # A Gram matrix handed in (as validation folds do) gives the same fit.
    Xc = W.reshape(n, -1) - W.reshape(n, -1).mean(axis=0)
    given = MotionPCA()._finish(MotionPCA()._decompose(W, gram=Xc @ Xc.T), 5)
    assert_allclose(given.components_, svd.components_[:5], atol=1e-10)
    with pytest.raises(ValueError, match="solver='qr'"):
        MotionPCA(solver="qr").fit(W)


def test_standardised_pca_is_the_correlation_pca(rng):
    W = _W(rng)
    W[:, :, 5] *= 100.0  # one variable in other units
    pca = MotionPCA(scale=True).fit(W)
    X = W.reshape(len(W), -1)
    keep = X.std(axis=0) > 0
    ref = PCA(svd_solver="full").fit((X[:, keep] - X[:, keep].mean(0)) / X[:, keep].std(0, ddof=1))
    assert_allclose(pca.explained_variance_[:5], ref.explained_variance_[:5], rtol=1e-10)
    assert_allclose(pca.total_variance_, keep.sum(), rtol=1e-12)  # a correlation matrix's trace
    assert_allclose(pca.reconstruct(W), W, atol=1e-8)
    assert_allclose(pca.inverse_transform(pca.transform(W)), W, atol=1e-8)
    assert_allclose(pca.loadings_, pca.components_ * pca.scale_.ravel())
