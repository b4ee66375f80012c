"""Step 4 of the paper: principal component analysis of the observation matrix W.

Eq. (1) of Baydal-Bertomeu et al. (2016): ``W = W0 + alpha @ V``, with ``w0`` the
mean cycle, ``V`` the components (rows here, as scikit-learn stores them) and
``alpha`` the scores.  Eq. (2) truncates to the first ``c`` components.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import scipy.linalg
from sklearn.exceptions import NotFittedError

from ..core._design import design_matrix
from ..core._motion import Observations

__all__ = ["MotionPCA", "NotFittedError", "as_matrix", "score_correlations"]


@dataclass(frozen=True, eq=False)
class _Decomposition:
    """Centred (scaled) data and its singular values: MotionPCA's work before the components.

    ``Xc`` is the data itself, not centred, when ``centred`` is False (the
    Gram matrix was given).
    """

    Xc: np.ndarray
    centred: bool
    mean: np.ndarray
    sd: np.ndarray
    U: np.ndarray | None
    s: np.ndarray
    Vt: np.ndarray | None
    total: float
    rank: int
    n: int
    n_samples: int

    def explained_variance_ratio(self) -> np.ndarray:
        """Ratios of all ``rank`` components with variance (the observed curve of Fig. 2)."""
        var = self.s[:self.rank] ** 2 / (self.n - 1)
        return var / self.total if self.total > 0 else np.zeros(self.rank)


def _check_fitted(estimator, attribute: str) -> None:
    """Raise scikit-learn's NotFittedError naming the fix when ``attribute`` is unset."""
    if not hasattr(estimator, attribute):
        name = type(estimator).__name__
        raise NotFittedError(
            f"this {name} instance is not fitted yet; call {name}.fit(...) with the "
            "observations before using it"
        )


def as_matrix(W) -> tuple[np.ndarray, int]:
    """Flatten observations sample-major, as ``W.reshape(n, -1)``.

    Parameters
    ----------
    W : Observations or array_like, shape (n, N, 72)

    Returns
    -------
    X : ndarray, shape (n, N * 72)
    n_samples : int
        N, the samples per stride.
    """
    if isinstance(W, Observations):
        W = W.W
    W = np.asarray(W, dtype=float)
    if W.ndim != 3:
        raise ValueError(f"W has shape {W.shape}; expected (n, N, 72) observations")
    if not np.isfinite(W).all():
        i = int(np.argwhere(~np.isfinite(W))[0][0])
        raise ValueError(f"W has non-finite values in observation {i}; expected finite numbers")
    return W.reshape(W.shape[0], -1), W.shape[1]


class MotionPCA:
    """PCA of running cycles, in raw units (degrees and metres) as the paper, or standardised.

    Parameters
    ----------
    n_components : int or None
        Components kept (``c`` in eq. 2); ``None`` keeps all ``min(n - 1, p)``
        components with non-zero variance.
    scale : bool
        False (the paper): covariance PCA of W in its units.  True:
        correlation PCA, each of the N * 72 columns divided by its SD first
        (constant columns by 1), as Horn's textbook parallel analysis assumes.
    solver : {"auto", "gram", "svd"}
        ``"gram"``: eigen-decomposition of the n x n Gram matrix of the
        centred data, then ``V = U^T Xc / s``, O(n^2 p) with a small constant
        (about 10x faster than the SVD at the paper's 105 x 3600).  Squaring
        costs accuracy in proportion to ``(s_1 / s_k)^2``: components down to
        ``1e-3 s_1`` (variance ratio 1e-6) agree with the SVD to 1e-9 (tested),
        and on the simulated lab all 104 agree to 3e-13.  ``"svd"``: LAPACK
        ``gesvd`` of the centred n x p matrix.  ``"auto"``: Gram when n <= p,
        else the p x p cross-product.

    Attributes
    ----------
    mean_ : ndarray, shape (N, 72)
        The mean cycle ``w0``.
    scale_ : ndarray, shape (N, 72)
        Column SDs the data were divided by (ones unless ``scale``).
    components_ : ndarray, shape (k, N * 72)
        Rows of ``V`` (unit length, orthogonal), sample-major like ``W.reshape(n, -1)``,
        in standardised units when ``scale``.
    explained_variance_ : ndarray, shape (k,)
        Variance of each component's scores (``ddof=1``).
    explained_variance_ratio_ : ndarray, shape (k,)
        Fraction of the total variance of W (of the standardised W when ``scale``).
    singular_values_ : ndarray, shape (k,)
    total_variance_ : float
        Sum of the variances of all N * 72 (standardised) columns of W.
    n_samples_ : int
        N.
    n_observations_ : int
        n.
    """

    def __init__(self, n_components: int | None = None, scale: bool = False,
                 solver: str = "auto"):
        self.n_components = n_components
        self.scale = scale
        self.solver = solver

    def fit(self, W, y=None) -> "MotionPCA":
        """Fit on observations ``W`` (Observations or ndarray (n, N, 72)); returns self."""
        dec = self._decompose(W)
        k = dec.rank if self.n_components is None else int(self.n_components)
        if not 1 <= k <= max(dec.rank, 1):
            raise ValueError(
                f"n_components={self.n_components!r}; expected an integer from 1 to {dec.rank} "
                f"(the rank of the centred W, n={dec.n} observations) or None for all"
            )
        return self._finish(dec, k)

    def _decompose(self, W, gram: np.ndarray | None = None) -> "_Decomposition":
        """Centre (and scale) W and find its singular values; components come in _finish.

        ``gram``: the n x n Gram matrix ``Xc @ Xc.T`` of the centred data when
        the caller already has it (leave-one-out folds cut it out of the full
        cohort's); ignored unless the Gram solver is used.
        """
        if self.solver not in ("auto", "gram", "svd"):
            raise ValueError(f"solver={self.solver!r}; expected 'auto', 'gram' or 'svd'")
        X, n_samples = as_matrix(W)
        n = X.shape[0]
        if n < 2:
            raise ValueError(f"PCA needs at least 2 observations; got {n}")
        mean = X.mean(axis=0)
        sd = np.ones(X.shape[1])
        wide = n <= X.shape[1]
        if gram is not None and wide and self.solver != "svd" and not self.scale:
            # The components come from X itself in _finish: no centred copy.
            Xc = None
        else:
            Xc = X - mean
            if self.scale:
                sd = Xc.std(axis=0, ddof=1)
                sd[~(sd > 1e-12 * max(sd.max(initial=0.0), 1e-300))] = 1.0
                Xc /= sd
        U = Vt = None
        exact = False  # singular values accurate to eps (SVD) or sqrt(eps) (squared)
        if wide and self.solver == "svd":
            # SVD of the centred n x p matrix costs O(n^2 p) when p >> n (the
            # paper's 105 x 3600); 'gesvd' is the accurate LAPACK driver.
            U, s, Vt = scipy.linalg.svd(Xc, full_matrices=False, lapack_driver="gesvd",
                                        check_finite=False)
            total = float((s**2).sum()) / (n - 1)
            exact = True
        elif wide:
            # The n x n Gram matrix has the squared singular values; its
            # eigenvectors are the left singular vectors U, and V = U^T Xc / s
            # (computed in _finish for the components kept only).
            G = gram if Xc is None else Xc @ Xc.T
            total = float(np.trace(G)) / (n - 1)  # the sum of the column variances
            ev, U = np.linalg.eigh(G)
            U, s = U[:, ::-1], np.sqrt(np.clip(ev[::-1], 0.0, None))
        else:
            # Tall cohorts (n > p): eigenvectors of the p x p cross-product,
            # without the n x p matrix U.
            C = Xc.T @ Xc
            total = float(np.trace(C)) / (n - 1)
            ev, vec = scipy.linalg.eigh(C, check_finite=False)
            order = np.argsort(ev)[::-1]
            s = np.sqrt(np.clip(ev[order], 0.0, None))
            Vt = vec[:, order].T
        # Components beyond rank n - 1 (or of zero variance) carry no information.
        eps = max(X.shape) * np.finfo(float).eps
        # A squared matrix (Gram or cross-product) has small singular values
        # accurate only to sqrt(eps) relative to the largest.
        tol = (eps if exact else np.sqrt(eps)) * (s[0] if s.size else 0.0)
        rank = int((s > tol).sum())
        return _Decomposition(Xc=X if Xc is None else Xc, centred=Xc is not None, mean=mean,
                              sd=sd, U=U, s=s, Vt=Vt, total=total, rank=rank, n=n,
                              n_samples=n_samples)

    def _finish(self, dec: "_Decomposition", k: int) -> "MotionPCA":
        """Set the fitted attributes from a decomposition, keeping k components."""
        s = dec.s[:k]
        if dec.Vt is not None:
            Vt = dec.Vt[:k].copy()
        else:
            Uk = dec.U[:, :k]
            Vt = Uk.T @ dec.Xc
            if not dec.centred:  # Uk^T (X - 1 mean) without the centred copy
                Vt -= np.outer(Uk.sum(axis=0), dec.mean)
            Vt /= s[:, None]
        # Deterministic signs (largest-|loading| positive) so refits agree.
        flip = np.sign(Vt[np.arange(k), np.abs(Vt).argmax(axis=1)]) if k else np.ones(0)
        flip[flip == 0] = 1.0
        Vt *= flip[:, None]
        var = s**2 / (dec.n - 1)
        self.mean_ = dec.mean.reshape(dec.n_samples, -1)
        self.scale_ = dec.sd.reshape(dec.n_samples, -1)
        self.components_ = Vt
        self.singular_values_ = s.copy()
        self.explained_variance_ = var
        self.total_variance_ = dec.total
        self.explained_variance_ratio_ = var / dec.total if dec.total > 0 else np.zeros(k)
        self.n_samples_ = dec.n_samples
        self.n_observations_ = dec.n
        self.n_components_ = k
        if dec.U is not None:  # free with the decomposition; the tall path projects on demand
            self._scores = dec.U[:, :k] * (s * flip)
        return self

    @property
    def loadings_(self) -> np.ndarray:
        """``V`` in the data's units, shape (k, N * 72): ``components_ * scale_``.

        A cycle is ``w0 + alpha @ loadings_`` (eq. 2), whether or not the PCA
        was standardised.
        """
        _check_fitted(self, "components_")
        return self.components_ * self._scale_flat()

    def _scale_flat(self) -> np.ndarray:
        scale = getattr(self, "scale_", None)
        return np.ones(self.components_.shape[1]) if scale is None else scale.ravel()

    def fit_transform(self, W, y=None) -> np.ndarray:
        """Fit and return the scores ``alpha``, shape (n, k)."""
        self.fit(W)
        return self._scores.copy() if hasattr(self, "_scores") else self.transform(W)

    def transform(self, W) -> np.ndarray:
        """Scores ``alpha = (w - w0) @ V.T``, shape (n, k)."""
        _check_fitted(self, "components_")
        X, n_samples = as_matrix(W)
        self._check_samples(n_samples)
        return ((X - self.mean_.ravel()) / self._scale_flat()) @ self.components_.T

    def inverse_transform(self, scores) -> np.ndarray:
        """Cycles ``w0 + alpha @ V`` (eq. 2), shape (m, N, 72), from scores (m, j), j <= k."""
        _check_fitted(self, "components_")
        scores = np.atleast_2d(np.asarray(scores, dtype=float))
        j = scores.shape[1]
        if j > self.n_components_:
            raise ValueError(f"scores have {j} columns; the model has {self.n_components_} "
                             "components")
        flat = self.mean_.ravel() + scores @ (self.components_[:j] * self._scale_flat())
        return flat.reshape(len(scores), self.n_samples_, -1)

    def reconstruct(self, data, n_components: int | None = None) -> np.ndarray:
        """Cycles rebuilt from the first ``n_components`` components.

        Parameters
        ----------
        data : ndarray, shape (m, N, 72) (or Observations), or scores, shape (m, j)
            Three dimensions are observations (projected first); two are scores.
        n_components : int, optional
            Components used (default: all fitted).

        Returns
        -------
        ndarray, shape (m, N, 72)
        """
        _check_fitted(self, "components_")
        k = self.n_components_ if n_components is None else int(n_components)
        if not 0 <= k <= self.n_components_:
            raise ValueError(f"n_components={n_components!r}; expected 0 to "
                             f"{self.n_components_}")
        if isinstance(data, Observations) or np.ndim(data) == 3:
            scores = self.transform(data)
        else:
            scores = np.atleast_2d(np.asarray(data, dtype=float))
        return self.inverse_transform(scores[:, :k])

    def truncated(self, n_components: int) -> "MotionPCA":
        """A fitted copy keeping the first ``n_components`` (0 keeps only ``w0``)."""
        _check_fitted(self, "components_")
        k = int(n_components)
        if not 0 <= k <= self.n_components_:
            raise ValueError(f"n_components={n_components!r}; expected 0 to {self.n_components_}")
        new = MotionPCA(n_components=k, scale=self.scale, solver=self.solver)
        for name in ("mean_", "scale_", "total_variance_", "n_samples_", "n_observations_"):
            setattr(new, name, getattr(self, name, None))
        for name in ("components_", "singular_values_", "explained_variance_",
                     "explained_variance_ratio_"):
            setattr(new, name, getattr(self, name)[:k].copy())
        new.n_components_ = k
        return new

    def _check_samples(self, n_samples: int) -> None:
        if n_samples != self.n_samples_:
            raise ValueError(f"observations have {n_samples} samples per stride; the model "
                             f"was fitted with N={self.n_samples_}")


def score_correlations(pca: MotionPCA, obs: Observations,
                      n_components: int | None = None) -> pd.DataFrame:
    """What each PC goes with: Pearson r of its scores with the inputs.

    Parameters
    ----------
    pca : MotionPCA
        Fitted.
    obs : Observations
        Their scores alpha are correlated with ``age``, sex (1 = woman),
        ``height_m``, ``weight_kg`` and ``speed_m_s`` of ``obs.meta``.
    n_components : int, optional
        First PCs to report (default: all of ``pca``).

    Returns
    -------
    DataFrame
        One row per PC (``PC1``, ...), one column per input; NaN where an input
        is unknown for every observation or does not vary.  Observations with
        an unknown value (e.g. sex) are left out of that input's correlation.
    """
    scores = pca.transform(obs)
    if n_components is not None:
        scores = scores[:, :int(n_components)]
    X = design_matrix(obs.meta)
    inputs = pd.DataFrame({"age": X[:, 0], "sex (1 = woman)": X[:, 4], "height_m": X[:, 1],
                           "weight_kg": X[:, 2], "speed_m_s": X[:, 3]})
    rows = {}
    for k in range(scores.shape[1]):
        alpha = pd.Series(scores[:, k])
        rows[f"PC{k + 1}"] = {c: alpha.corr(inputs[c]) for c in inputs.columns}
    return pd.DataFrame(rows).T
