"""Parallel analysis: exact Wishart shortcut vs brute force, planted counts, reference reuse."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import stats

from biomotion import compare_with_random, null_spectra, parallel_analysis, random_spectra


def _brute_force_spectra(rng, n, p, n_iter, method):
    """Plain reference: random normal data of shape (n, p), PCA by SVD / corrcoef."""
    out = []
    for _ in range(n_iter):
        X = rng.standard_normal((n, p))
        if method == "covariance":
            s = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
            out.append(s**2 / np.sum(s**2))
        else:
            out.append(np.sort(np.linalg.eigvalsh(np.corrcoef(X, rowvar=False)))[::-1])
    return np.array(out)[:, : min(n - 1, p)]


def _brute_force_pa(data, n_iter, quantile, seed, method):
    X = data[:, np.ptp(data, axis=0) > 0]
    n, p = X.shape
    if method == "covariance":
        s = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
        observed = s**2 / np.sum(s**2)
    else:
        observed = np.sort(np.linalg.eigvalsh(np.corrcoef(X, rowvar=False)))[::-1]
    observed = observed[: min(n - 1, p)]
    rand = np.quantile(_brute_force_spectra(np.random.default_rng(seed), n, p, n_iter, method),
                       quantile, axis=0)
    above = observed > rand
    return (len(above) if above.all() else int(np.argmin(above))), observed, rand


def _planted(rng, n=60, p=300, k=4, noise=1.0):
    """k strong factors + unit noise; two constant (unobserved) columns."""
    F = rng.standard_normal((n, k)) * np.linspace(8, 4, k)
    X = F @ rng.standard_normal((k, p)) + rng.normal(0, noise, (n, p))
    X[:, :2] = 0.0
    return X


@pytest.mark.parametrize("n,p", [(20, 50), (40, 15)])
def test_wishart_shortcut_matches_brute_force_distribution(n, p):
    n_iter = 3000
    fast = random_spectra(n, p, n_iter=n_iter, random_state=1)
    slow = _brute_force_spectra(np.random.default_rng(2), n, p, n_iter, "covariance")
    assert fast.shape == slow.shape == (n_iter, min(n - 1, p))
    se = np.sqrt(fast.var(axis=0) / n_iter + slow.var(axis=0) / n_iter)
    assert np.all(np.abs(fast.mean(axis=0) - slow.mean(axis=0)) < 4.5 * se)
    for j in (0, 1, fast.shape[1] // 2, fast.shape[1] - 1):
        assert stats.ks_2samp(fast[:, j], slow[:, j]).pvalue > 1e-3
    assert_allclose(np.quantile(fast, 0.95, axis=0), np.quantile(slow, 0.95, axis=0),
                    rtol=0.03)


def test_shortcut_detects_a_wrong_shape():
    """The comparison above has power: n vs n - 1 in the Wishart is rejected."""
    n, p, n_iter = 20, 50, 3000
    wrong = random_spectra(n + 1, p, n_iter=n_iter, random_state=1)[:, 0]
    slow = _brute_force_spectra(np.random.default_rng(2), n, p, n_iter, "covariance")[:, 0]
    assert stats.ks_2samp(wrong, slow).pvalue < 1e-3


def test_bisection_for_leading_eigenvalues_equals_full_solver():
    """Large d uses vectorised Sturm bisection for the leading values only."""
    full = random_spectra(60, 200, n_iter=50, random_state=3)
    top = random_spectra(60, 200, n_iter=50, random_state=3, n_top=8)
    assert top.shape == (50, 8)
    assert_allclose(top, full[:, :8], rtol=1e-8)


def test_correlation_spectra_match_brute_force():
    fast = random_spectra(25, 40, n_iter=1500, random_state=3, method="correlation")
    slow = _brute_force_spectra(np.random.default_rng(4), 25, 40, 1500, "correlation")
    se = np.sqrt(fast.var(axis=0) / 1500 + slow.var(axis=0) / 1500)
    assert np.all(np.abs(fast.mean(axis=0) - slow.mean(axis=0)) < 4.5 * se)
    assert_allclose(fast.sum(axis=1), 40.0, rtol=1e-10)  # trace of a correlation matrix


@pytest.mark.parametrize("method", ["covariance", "correlation"])
def test_planted_factors_are_retained_and_agree_with_reference(rng, method):
    X = _planted(rng, n=40, p=150)
    X_before = X.copy()
    n_iter = 200 if method == "covariance" else 100  # the correlation reference is slow
    res = parallel_analysis(X, n_iter=n_iter, random_state=5, method=method)
    assert res.n_retained == 4
    ref_k, ref_obs, ref_rand = _brute_force_pa(X, n_iter, 0.95, 6, method)
    assert ref_k == 4
    assert_allclose(res.observed, ref_obs, rtol=1e-8, atol=1e-12)
    assert_allclose(res.random, ref_rand, rtol=0.05)
    assert res.n_variables == 148 and res.n_observations == 40
    assert_allclose(X, X_before)


def test_pure_noise_retains_nothing(rng):
    res = parallel_analysis(rng.standard_normal((50, 80)), n_iter=300, random_state=0)
    assert res.n_retained == 0


def test_frame_reference_reuse_and_errors(rng):
    X = _planted(rng, n=30, p=120, k=3)
    res = parallel_analysis(X, n_iter=200, random_state=0)
    df = res.to_frame()
    assert list(df.columns) == ["component", "observed", "random_quantile", "random_mean",
                                "retained"]
    assert df.retained.sum() == res.n_retained == 3
    assert "retained components: 3" in res.summary()
    X2 = X.copy()
    X2[:, 2:] += rng.normal(0, 0.01, (30, 118))  # same shape, constant columns kept
    again = parallel_analysis(X2, n_iter=200, random_state=0, reference=res)
    assert again.random is res.random  # reused, not recomputed
    other = parallel_analysis(X2, n_iter=150, random_state=0, reference=res)
    assert other.random is not res.random
    with pytest.raises(ValueError, match="quantile=1.5"):
        parallel_analysis(X, quantile=1.5)
    with pytest.raises(ValueError, match="method='kaiser'"):
        parallel_analysis(X, method="kaiser")


def test_accepts_observation_cubes(rng):
    X = _planted(rng, n=30, p=144, k=2)
    cube = parallel_analysis(X.reshape(30, 2, 72), n_iter=100)
    flat = parallel_analysis(X, n_iter=100)
    assert_allclose(cube.observed, flat.observed)
    assert cube.n_retained == flat.n_retained == 2


def test_progress_is_reported_up_to_the_end(rng):
    from biomotion import parallel_analysis

    X = rng.standard_normal((30, 200))
    calls = []
    result = parallel_analysis(X, n_iter=250, progress=lambda done, total: calls.append(
        (done, total)))
    assert calls[-1] == (250, 250) and calls[0] == (100, 250)
    assert [d for d, _ in calls] == sorted(d for d, _ in calls)
    again = parallel_analysis(X, n_iter=250)  # the callback changes nothing
    np.testing.assert_allclose(result.random, again.random)
    corr = []
    parallel_analysis(X, n_iter=20, method="correlation",
                      progress=lambda done, total: corr.append(done))
    assert corr[-1] == 20


# --------------------------------------------------------------------------- data-dependent nulls

def _brute_variances(rng, sd, n, n_iter):
    """Reference: normal data with column SDs ``sd``, PCA of the centred data by SVD."""
    out = []
    for _ in range(n_iter):
        X = rng.standard_normal((n, len(sd))) * sd
        s = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
        out.append(s**2 / np.sum(s**2))
    return np.array(out)[:, : min(n - 1, len(sd))]


def _brute_permutation(rng, X, n_iter, method):
    """Reference: each column permuted with its own np.random permutation, then SVD / corrcoef."""
    n, p = X.shape
    out = []
    for _ in range(n_iter):
        Y = np.column_stack([rng.permutation(X[:, j]) for j in range(p)])
        if method == "covariance":
            s = np.linalg.svd(Y - Y.mean(axis=0), compute_uv=False)
            out.append(s**2 / np.sum(s**2))
        else:
            out.append(np.sort(np.linalg.eigvalsh(np.corrcoef(Y, rowvar=False)))[::-1])
    return np.array(out)[:, : min(n - 1, p)]


def _same_distribution(fast, slow, ranks):
    n_iter = len(fast)
    se = np.sqrt(fast.var(axis=0) / n_iter + slow.var(axis=0) / len(slow))
    assert np.all(np.abs(fast.mean(axis=0) - slow.mean(axis=0)) < 4.5 * se)
    for j in ranks:
        assert stats.ks_2samp(fast[:, j], slow[:, j]).pvalue > 1e-3, j


@pytest.mark.parametrize("n,p", [(20, 60), (40, 8)])  # Gram (n - 1 < p) and Bartlett paths
def test_variances_null_matches_brute_force(rng, n, p):
    X = rng.standard_normal((n, p)) * np.geomspace(4, 0.2, p)  # very unequal variances
    sd = X.std(axis=0, ddof=1)
    fast = null_spectra(X, n_iter=3000, random_state=1, null="variances")
    slow = _brute_variances(np.random.default_rng(2), sd, n, 3000)
    assert fast.shape == slow.shape
    _same_distribution(fast, slow, (0, 1, fast.shape[1] // 2, fast.shape[1] - 1))
    # power: the identity null (equal variances) is a different distribution here
    iid = random_spectra(n, p, n_iter=3000, random_state=1)
    assert stats.ks_2samp(iid[:, 0], slow[:, 0]).pvalue < 1e-6


@pytest.mark.parametrize("method", ["covariance", "correlation"])
def test_permutation_null_matches_brute_force(rng, method):
    X = _planted(rng, n=20, p=50, k=2)[:, 2:]
    X[:, :5] **= 3  # skewed columns: permutation keeps their distribution
    fast = null_spectra(X, n_iter=2000, random_state=3, method=method, null="permutation")
    slow = _brute_permutation(np.random.default_rng(4), X, 2000, method)
    assert fast.shape == slow.shape == (2000, 19)
    _same_distribution(fast, slow, (0, 1, 9, 18))


def test_nulls_on_unequal_variances_retain_fewer_and_are_not_reused(rng):
    """Two strong factors among many variables of very unequal variance.

    The identity null (equal variances) is beaten by the big-variance columns
    alone; the nulls that keep the column variances are not.
    """
    n, p = 40, 200
    sd = np.geomspace(20, 0.1, p)
    X = rng.standard_normal((n, p)) * sd
    X[:, :100] += np.outer(rng.standard_normal(n), rng.standard_normal(100)) * 6
    counts = {null: parallel_analysis(X, n_iter=300, random_state=0, null=null).n_retained
              for null in ("identity", "variances", "permutation")}
    assert counts["variances"] == counts["permutation"] == 1
    assert counts["identity"] > 1
    first = parallel_analysis(X, n_iter=100, null="variances")
    assert first.null == "variances" and "observed column variances" in first.summary()
    other = parallel_analysis(X * np.linspace(1, 2, p), n_iter=100, null="variances",
                              reference=first)
    assert not np.allclose(other.random, first.random)  # simulated again, never reused


def test_null_argument_errors(rng):
    X = rng.standard_normal((10, 30))
    with pytest.raises(ValueError, match="null='kaiser'"):
        parallel_analysis(X, null="kaiser")
    with pytest.raises(ValueError, match="identity null; use null='identity'"):
        parallel_analysis(X, method="correlation", null="variances")
    with pytest.raises(ValueError, match="pass data="):
        compare_with_random(np.ones(9), 10, 30, null="permutation")
