"""Horn's (1965) parallel analysis: how many principal components to retain.

The paper (step 4; Hayton, Allen & Scarpello 2004) compares the explained
variance of each principal component of W with that of "randomized normal
variables" of the same shape, and keeps the leading components that beat the
random ones (its Fig. 2).  Which random data is the null, and which
decomposition it is compared with, are two choices:

``method``: the decomposition
    ``"covariance"`` (the paper's raw-unit PCA): explained-variance ratios
    ``lambda_j / sum(lambda)``; ``"correlation"`` (Horn's textbook form):
    eigenvalues of the correlation matrix.  A count is only meaningful for the
    decomposition it was computed on: the generator applies a correlation
    count to a correlation PCA (``MotionPCA(scale=True)``), never to the
    raw-unit one.
``null``: the random data
    ``"identity"``: i.i.d. N(0, 1), equal variances.  For ``"covariance"`` the
    centred Gram matrix is Wishart W_{n-1}(p, I), so its eigenvalues are drawn
    *exactly* from the tridiagonal Laguerre model of Dumitriu & Edelman
    (2002): O(n) random numbers and a tridiagonal eigensolve per iteration.
    That shortcut is exact for this null only.  For ``"correlation"`` it is
    the textbook null (simulated by brute force on the n x n Gram matrix).
    ``"variances"`` (covariance only): independent normal columns with the
    observed column variances, the null that matches a raw-unit PCA whose
    variables have very unequal variances (for a correlation PCA it is the
    identity null).  No shortcut is exact here: n x p normals per iteration.
    ``"permutation"``: each column of the data permuted independently (Buja &
    Eyuboglu 1992), keeping every column's distribution and destroying only
    the correlations; brute force as well.

The identity null depends only on (n, p), the iterations, quantile and seed,
so its curves can be reused (``reference=``); the other two depend on the
data and are simulated for every data set.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.linalg import lapack

from ._pca import as_matrix

__all__ = ["parallel_analysis", "clear_random_curves", "ParallelAnalysisResult",
           "random_spectra", "null_spectra", "compare_with_random", "PA_NULLS"]

_METHODS = ("covariance", "correlation")
#: Null models of :func:`parallel_analysis` (see the module docstring).
PA_NULLS: tuple[str, ...] = ("identity", "variances", "permutation")
# Block of random normals simulated at once by the brute-force nulls (values).
_BLOCK = 5_000_000
# Largest tridiagonal solved in full; above it only the leading eigenvalues
# (which decide the retained count) are computed, by bisection.
_FULL_SPECTRUM_MAX = 400
_TOP_DEFAULT = 20


@dataclass(frozen=True, eq=False)
class ParallelAnalysisResult:
    """Outcome of :func:`parallel_analysis` (the data of the paper's Fig. 2).

    Attributes
    ----------
    n_retained : int
        Leading components whose observed value exceeds the random quantile.
    observed : ndarray, shape (d,)
        Observed explained-variance ratios (covariance) or correlation
        eigenvalues (correlation), descending; d = min(n - 1, p).
    random : ndarray, shape (L,), L <= d
        The ``quantile`` of the random values, per component.
    random_mean : ndarray, shape (L,)
    quantile, n_iter, method : as passed.
    n_observations, n_variables : int
        n and the number of non-constant variables p used.
    random_state : int or None
    null : str
        The random data (one of :data:`PA_NULLS`).
    """

    n_retained: int
    observed: np.ndarray
    random: np.ndarray
    random_mean: np.ndarray
    quantile: float
    n_iter: int
    method: str
    n_observations: int
    n_variables: int
    random_state: int | None = None
    null: str = "identity"

    def to_frame(self) -> pd.DataFrame:
        """Tidy table for Fig. 2: component, observed, random_quantile, random_mean, retained."""
        L = len(self.random)
        return pd.DataFrame({
            "component": np.arange(1, L + 1),
            "observed": self.observed[:L],
            "random_quantile": self.random,
            "random_mean": self.random_mean,
            "retained": np.arange(L) < self.n_retained,
        })

    def summary(self) -> str:
        kind = "explained-variance ratio" if self.method == "covariance" else "eigenvalue"
        k = self.n_retained
        lines = [
            f"Parallel analysis ({self.method}, {kind}; null: {_NULL_TEXT[self.null]}): "
            f"{self.n_iter} iterations, "
            f"quantile {self.quantile:g}, n={self.n_observations}, p={self.n_variables}",
            f"  retained components: {k}",
        ]
        if self.method == "covariance" and k:
            lines.append(f"  variance explained by them: {100 * self.observed[:k].sum():.2f} %")
        return "\n".join(lines)


_NULL_TEXT = {"identity": "i.i.d. N(0, 1)", "variances": "normal, observed column variances",
              "permutation": "columns permuted"}


def _laguerre_tridiagonal(rng, m: int, p: int, n_iter: int):
    """Diagonal, off-diagonal of tridiagonal matrices with Wishart W_d(df, I) eigenvalues.

    For G (m x p) i.i.d. N(0, 1) the nonzero eigenvalues of G G^T are those of
    B B^T, B lower bidiagonal with diagonal chi_{df}, chi_{df-1}, ...,
    chi_{df-d+1} and sub-diagonal chi_{d-1}, ..., chi_1, d = min(m, p),
    df = max(m, p) (Dumitriu & Edelman 2002, Theorem 3.4, beta = 1).
    """
    d, df = min(m, p), max(m, p)
    b2 = rng.chisquare(df - np.arange(d), size=(n_iter, d))
    c2 = rng.chisquare(np.arange(d - 1, 0, -1), size=(n_iter, d - 1)) if d > 1 \
        else np.zeros((n_iter, 0))
    diag = b2.copy()
    diag[:, 1:] += c2
    off = np.sqrt(b2[:, :-1] * c2)
    return diag, off


def random_spectra(n_observations: int, n_variables: int, n_iter: int = 1000,
                   random_state=0, method: str = "covariance",
                   n_top: int | None = None, progress=None) -> np.ndarray:
    """Descending random spectra of i.i.d. normal data of shape (n, p).

    Parameters
    ----------
    n_observations, n_variables : int
        n and p of the data.
    n_iter : int
        Monte-Carlo iterations.
    random_state : int, Generator or None
    method : {"covariance", "correlation"}
        Explained-variance ratios of the centred data, or eigenvalues of the
        correlation matrix.
    n_top : int, optional
        Leading values to compute (default: all when d <= 400, else 20).
    progress : callable, optional
        ``progress(done, n_iter)``, called as iterations complete (for a
        progress bar).

    Returns
    -------
    ndarray, shape (n_iter, L)
    """
    report = progress or (lambda done, total: None)
    _check_method(method)
    n, p = int(n_observations), int(n_variables)
    if n < 3 or p < 1:
        raise ValueError(f"parallel analysis needs n >= 3 observations and p >= 1 "
                         f"varying variables; got n={n}, p={p}")
    rng = np.random.default_rng(random_state)
    d = min(n - 1, p)
    L = d if n_top is None and d <= _FULL_SPECTRUM_MAX else min(d, n_top or _TOP_DEFAULT)
    if method == "correlation":
        return _correlation_spectra(rng, n, p, n_iter, L, report)
    diag, off = _laguerre_tridiagonal(rng, n - 1, p, n_iter)
    # The trace of the tridiagonal is the sum of all eigenvalues, so ratios need
    # only the leading eigenvalues.
    trace = diag.sum(axis=1)
    if L == d and d <= _FULL_SPECTRUM_MAX:
        out = np.empty((n_iter, L))
        for i in range(n_iter):
            out[i] = np.sort(lapack.dsterf(diag[i], off[i])[0])[::-1]
            if (i + 1) % 100 == 0:
                report(i + 1, n_iter)
    else:
        out = _top_eigenvalues(diag, off, L)
    report(n_iter, n_iter)
    return out / trace[:, None]


def _top_eigenvalues(diag: np.ndarray, off: np.ndarray, L: int, rtol: float = 1e-9):
    """The L largest eigenvalues of many symmetric tridiagonal matrices, by bisection.

    Sturm counts (the signs of the LDL^T pivots of T - x I) vectorised over all
    matrices and all L eigenvalues at once: O(d) numpy operations per
    bisection step, each on n_iter * L lanes.  Exact to ``rtol``.

    Parameters
    ----------
    diag : ndarray, shape (m, d)
    off : ndarray, shape (m, d - 1)
    L : int

    Returns
    -------
    ndarray, shape (m, L), descending
    """
    m, d = diag.shape
    a = np.ascontiguousarray(diag.T)[:, :, None]  # (d, m, 1): row k for all matrices
    e2 = np.ascontiguousarray((off**2).T)[:, :, None]
    absoff = np.zeros((m, d))
    absoff[:, 1:] += np.abs(off)
    absoff[:, :-1] += np.abs(off)
    hi = np.repeat((diag + absoff).max(axis=1)[:, None], L, axis=1)  # Gershgorin bound
    lo = np.zeros((m, L))  # B B^T is positive semi-definite
    rank = np.arange(1, L + 1)[None, :]  # want the rank-th largest
    n_steps = int(np.ceil(np.log2(1.0 / rtol))) + 2
    q = np.empty((m, L))
    tmp = np.empty((m, L))
    below = np.empty((m, L), dtype=np.int32)
    with np.errstate(divide="ignore", invalid="ignore"):
        # A zero pivot has probability zero for these continuous random
        # matrices, so no guard is spent on it in the inner loop.
        for _ in range(n_steps):
            x = 0.5 * (lo + hi)
            np.subtract(a[0], x, out=q)
            np.less(q, 0, out=below, casting="unsafe")
            for k in range(1, d):
                np.divide(e2[k - 1], q, out=tmp)
                np.subtract(a[k], x, out=q)
                q -= tmp
                below += q < 0
            go_up = (d - below) >= rank  # at least `rank` eigenvalues >= x
            lo = np.where(go_up, x, lo)
            hi = np.where(go_up, hi, x)
    return 0.5 * (lo + hi)


def _correlation_spectra(rng, n: int, p: int, n_iter: int, L: int, report) -> np.ndarray:
    out = np.empty((n_iter, L))
    chunk = max(1, int(2e7 // (n * p)))  # keep each block of normals near 160 MB
    for start in range(0, n_iter, chunk):
        G = rng.standard_normal((min(chunk, n_iter - start), n, p))
        G -= G.mean(axis=1, keepdims=True)
        G /= np.sqrt((G**2).sum(axis=1, keepdims=True) / (n - 1))
        gram = G @ G.transpose(0, 2, 1) / (n - 1)
        ev = np.linalg.eigvalsh(gram)[:, ::-1]
        out[start:start + len(G)] = ev[:, :L]
        report(start + len(G), n_iter)
    return out


def _check_method(method: str, null: str = "identity") -> None:
    if method not in _METHODS:
        raise ValueError(f"method={method!r}; expected one of {_METHODS}")
    if null not in PA_NULLS:
        raise ValueError(f"null={null!r}; expected one of {PA_NULLS}")
    if null == "variances" and method == "correlation":
        raise ValueError("null='variances' with method='correlation': a correlation matrix "
                         "does not depend on the column variances, so this is the identity "
                         "null; use null='identity'")


def _observed(X: np.ndarray, method: str) -> np.ndarray:
    n = X.shape[0]
    Xc = X - X.mean(axis=0)
    if method == "correlation":
        Xc = Xc / Xc.std(axis=0, ddof=1)
    # The nonzero eigenvalues of the p x p covariance are those of the n x n
    # Gram matrix: use the smaller of the two.
    small = Xc @ Xc.T if n <= X.shape[1] else Xc.T @ Xc
    ev = np.linalg.eigvalsh(small / (n - 1))[::-1][: min(n - 1, X.shape[1])]
    ev = np.clip(ev, 0.0, None)
    return ev / ev.sum() if method == "covariance" else ev


def _varying_columns(X: np.ndarray) -> np.ndarray:
    """Columns that vary (unobserved or constant variables carry no information)."""
    spread = np.ptp(X, axis=0)
    return spread > 1e-10 * max(spread.max(initial=0.0), 1e-300)


def _data_matrix(data) -> np.ndarray:
    """W flattened sample-major (or an (n, p) array), constant columns dropped."""
    X = as_matrix(data)[0] if np.ndim(getattr(data, "W", data)) == 3 \
        else np.asarray(data, dtype=float)
    return X[:, _varying_columns(X)]


def _variance_spectra(rng, sd: np.ndarray, n: int, n_iter: int, report) -> np.ndarray:
    """Explained-variance ratios of centred normal data with column SDs ``sd``, (n_iter, d).

    Centring n rows leaves n - 1 i.i.d. rows in the orthogonal complement of
    the ones (Helmert), so the centred Gram matrix is ``Z D^2 Z^T`` with Z
    (n - 1) x p i.i.d. N(0, 1) and D = diag(sd): exact, by brute force.  When
    n - 1 > p, ``Z^T Z`` is Wishart W_p(n - 1, I) and is drawn by Bartlett's
    decomposition instead (p x p).
    """
    m, p = n - 1, len(sd)
    d = min(m, p)
    out = np.empty((n_iter, d))
    chunk = max(1, _BLOCK // (m * p) if m <= p else _BLOCK // (p * p))
    for start in range(0, n_iter, chunk):
        c = min(chunk, n_iter - start)
        if m <= p:
            Y = rng.standard_normal((c, m, p))
            Y *= sd
        else:
            # Bartlett: W = L L^T, L lower triangular, chi_{m-i} on the diagonal.
            Y = np.tril(rng.standard_normal((c, p, p)), -1)
            Y[:, np.arange(p), np.arange(p)] = np.sqrt(rng.chisquare(m - np.arange(p),
                                                                     size=(c, p)))
            Y *= sd[None, :, None]
        A = Y @ Y.transpose(0, 2, 1)
        ev = np.clip(np.linalg.eigvalsh(A)[:, ::-1][:, :d], 0.0, None)
        out[start:start + c] = ev / np.trace(A, axis1=1, axis2=2)[:, None]
        report(start + c, n_iter)
    return out


def _permutation_spectra(rng, X: np.ndarray, method: str, n_iter: int, report) -> np.ndarray:
    """Spectra of the data with each column permuted independently (Buja & Eyuboglu 1992).

    Permuting keeps each column's values (so its mean, variance and
    distribution) and destroys only the correlations between columns.
    Returns explained-variance ratios (covariance) or correlation eigenvalues,
    shape (n_iter, d).
    """
    n, p = X.shape
    Xc = X - X.mean(axis=0)
    if method == "correlation":
        Xc = Xc / Xc.std(axis=0, ddof=1)
    total = float((Xc**2).sum())
    d = min(n - 1, p)
    out = np.empty((n_iter, d))
    chunk = max(1, _BLOCK // (n * p))
    for start in range(0, n_iter, chunk):
        c = min(chunk, n_iter - start)
        Y = rng.permuted(np.broadcast_to(Xc, (c, n, p)), axis=1)
        A = Y @ Y.transpose(0, 2, 1) if n <= p else Y.transpose(0, 2, 1) @ Y
        ev = np.clip(np.linalg.eigvalsh(A)[:, ::-1][:, :d], 0.0, None)
        out[start:start + c] = ev / total if method == "covariance" else ev / (n - 1)
        report(start + c, n_iter)
    return out


def null_spectra(data, n_iter: int = 1000, random_state=0, method: str = "covariance",
                 null: str = "identity", progress=None) -> np.ndarray:
    """Descending random spectra under a null model for data of the shape of ``data``.

    Parameters
    ----------
    data : Observations, ndarray (n, N, 72) or ndarray (n, p)
        The data whose null is simulated (constant columns dropped).
    n_iter : int
    random_state : int, Generator or None
    method : {"covariance", "correlation"}
    null : {"identity", "variances", "permutation"}
        See the module docstring; ``"identity"`` uses only the shape of
        ``data`` (:func:`random_spectra`).
    progress : callable, optional
        ``progress(done, n_iter)``.

    Returns
    -------
    ndarray, shape (n_iter, L)
        Explained-variance ratios (covariance) or correlation eigenvalues.
    """
    _check_method(method, null)
    X = _data_matrix(data)
    n, p = X.shape
    if null == "identity":
        return random_spectra(n, p, n_iter, random_state, method, progress=progress)
    if n < 3 or p < 1:
        raise ValueError(f"parallel analysis needs n >= 3 observations and p >= 1 "
                         f"varying variables; got n={n}, p={p}")
    rng = np.random.default_rng(random_state)
    report = progress or (lambda done, total: None)
    if null == "variances":
        return _variance_spectra(rng, X.std(axis=0, ddof=1), n, int(n_iter), report)
    return _permutation_spectra(rng, X, method, int(n_iter), report)


def parallel_analysis(data, n_iter: int = 1000, quantile: float = 0.95, random_state=0,
                      method: str = "covariance",
                      reference: ParallelAnalysisResult | None = None,
                      progress=None, null: str = "identity") -> ParallelAnalysisResult:
    """Horn's parallel analysis of observations.

    Parameters
    ----------
    data : Observations, ndarray (n, N, 72) or ndarray (n, p)
        W; 3-D input is flattened sample-major.  Constant columns are dropped.
    n_iter : int
        Monte-Carlo iterations (random data sets).
    quantile : float
        Quantile of the random values a component must exceed (0.95 as
        Hayton et al. recommend; 0.5 approximates Horn's original mean).
    random_state : int, Generator or None
    method : {"covariance", "correlation"}
        The decomposition (see the module docstring).
    reference : ParallelAnalysisResult, optional
        A result for the same n, p, n_iter, quantile, method, seed and the
        identity null, whose random curves are reused (they do not depend on
        the data: leave-one-out refits need them only once).  Ignored when it
        does not match, and always for the data-dependent nulls.
    progress : callable, optional
        ``progress(done, n_iter)`` as the random data sets are analysed.
    null : {"identity", "variances", "permutation"}
        The random data (see the module docstring).

    Returns
    -------
    ParallelAnalysisResult
    """
    _check_method(method, null)
    X = _data_matrix(data)
    n, p = X.shape
    return compare_with_random(_observed(X, method), n, p, n_iter=n_iter, quantile=quantile,
                               random_state=random_state, method=method, reference=reference,
                               progress=progress, null=null, data=X)


_CURVES: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
_CURVES_MAX = 256  # a class of own seeds: 2 curves of ~100 floats each
_CURVES_LOCK = threading.Lock()  # validation folds run in threads


def clear_random_curves() -> None:
    """Forget the remembered random curves of the identity null (benchmarks of a cold start)."""
    with _CURVES_LOCK:
        _CURVES.clear()


def _identity_curves(n, p, n_iter, quantile, seed, method, n_top, progress):
    """Quantile and mean curves of the identity null, remembered per (n, p, ..., seed).

    They are a function of their arguments only (seeded), so a second fit or
    validation of a cohort of the same shape gets the same curves without
    simulating them again (a class refitting one cohort, loso folds).
    """
    key = (n, p, n_iter, quantile, seed, method, n_top)
    with _CURVES_LOCK:
        cached = _CURVES.get(key)
    if cached is None:
        spectra = random_spectra(n, p, n_iter, seed, method, n_top=n_top, progress=progress)
        cached = (np.quantile(spectra, quantile, axis=0), spectra.mean(axis=0))
        with _CURVES_LOCK:
            if len(_CURVES) >= _CURVES_MAX:
                _CURVES.pop(next(iter(_CURVES)))
            _CURVES[key] = cached
    elif progress is not None:
        progress(n_iter, n_iter)
    return cached[0].copy(), cached[1].copy()


def compare_with_random(observed, n_observations: int, n_variables: int, n_iter: int = 1000,
                        quantile: float = 0.95, random_state=0, method: str = "covariance",
                        reference: ParallelAnalysisResult | None = None,
                        progress=None, null: str = "identity",
                        data=None) -> ParallelAnalysisResult:
    """Parallel analysis of an already computed observed curve.

    Parameters
    ----------
    observed : ndarray, shape (d,)
        Descending explained-variance ratios (covariance) or correlation
        eigenvalues (correlation) of data with n observations and p
        non-constant variables, d = min(n - 1, p) (e.g. a fitted
        :class:`MotionPCA`'s ``explained_variance_ratio_``).
    n_observations, n_variables : int
    null : {"identity", "variances", "permutation"}
    data : ndarray (n, p) or Observations, optional
        The data ``observed`` was computed from; needed by the data-dependent
        nulls.
    Other parameters as :func:`parallel_analysis`.
    """
    _check_method(method, null)
    if not 0.0 < quantile < 1.0:
        raise ValueError(f"quantile={quantile!r}; expected a number strictly between 0 and 1")
    if int(n_iter) < 1:
        raise ValueError(f"n_iter={n_iter!r}; expected a positive number of iterations")
    if null != "identity" and data is None:
        raise ValueError(f"null={null!r} simulates from the data: pass data=")
    observed = np.asarray(observed, dtype=float)
    n, p = int(n_observations), int(n_variables)
    same = (null == "identity" and reference is not None and reference.null == "identity"
            and reference.n_observations == n
            and reference.n_variables == p and reference.n_iter == n_iter
            and reference.quantile == quantile and reference.method == method
            and reference.random_state == random_state)

    def curves(n_top=None):
        if null == "identity" and isinstance(random_state, (int, np.integer)):
            return _identity_curves(n, p, int(n_iter), float(quantile), int(random_state),
                                    method, n_top, progress)
        if null == "identity":
            spectra = random_spectra(n, p, n_iter, random_state, method, n_top=n_top,
                                     progress=progress)
        else:
            spectra = null_spectra(data, n_iter, random_state, method, null, progress=progress)
        return np.quantile(spectra, quantile, axis=0), spectra.mean(axis=0)

    q_curve, mean_curve = (reference.random, reference.random_mean) if same else curves()
    above = observed[: len(q_curve)] > q_curve
    n_retained = int(np.argmin(above)) if not above.all() else len(above)
    if n_retained == len(q_curve) and len(q_curve) < len(observed):
        # Every computed random value was beaten: extend the random curve.
        q_curve, mean_curve = curves(n_top=min(len(observed), 4 * len(q_curve)))
        above = observed[: len(q_curve)] > q_curve
        n_retained = int(np.argmin(above)) if not above.all() else len(above)
    return ParallelAnalysisResult(
        n_retained=n_retained, observed=observed, random=q_curve, random_mean=mean_curve,
        quantile=float(quantile), n_iter=int(n_iter), method=method, n_observations=n,
        n_variables=p, random_state=random_state if isinstance(random_state, int) else None,
        null=null,
    )
