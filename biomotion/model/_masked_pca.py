"""PCA of cycles with missing variables, by EM: pooling cohorts that measured different things.

Beyond the paper.  Hamner & Delp (2013) measured the whole body, BMC-RIC only
the right leg.  Pooled, their observation matrix W has blocks of unobserved
cells.  EM-PCA (Roweis 1998, "EM algorithms for PCA and SPCA", NIPS 10; Ilin &
Raiko 2010, "Practical approaches to principal component analysis in the
presence of missing values", JMLR 11:1957, section 3.1) fills them in turn by
the rank-``k`` reconstruction of the current PCA and refits the PCA, until the
filled values settle.  The observed cells are never changed; each
observation's scores are the least-squares fit of the components to its
observed cells alone.  With nothing missing it is the plain PCA
(:class:`biomotion.model.MotionPCA`).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ._pca import _check_fitted

__all__ = ["MaskedPCA"]


class MaskedPCA:
    """Rank-``k`` PCA of an (n, p) matrix whose cells may be unobserved.

    Parameters
    ----------
    n_components : int
        ``k`` >= 1 (less than the number of observations).
    max_iter : int
        EM iterations at most.
    tol : float
        Stop when the filled cells change by less than ``tol`` times the RMS
        of the observed centred cells (relative RMS change).

    Attributes
    ----------
    mean_ : ndarray, shape (p,)
    components_ : ndarray, shape (k, p)
        Orthonormal rows, signs as :class:`MotionPCA` (largest |loading| positive).
    explained_variance_ : ndarray, shape (k,)
        Variance of the completed data's scores (ddof 1).
    scores_ : ndarray, shape (n, k)
        Of the training rows.
    completed_ : ndarray, shape (n, p)
        Observed cells as given, the others filled.
    n_iter_ : int
    converged_ : bool
    """

    def __init__(self, n_components: int, max_iter: int = 500, tol: float = 1e-6):
        self.n_components = n_components
        self.max_iter = max_iter
        self.tol = tol

    def fit(self, X, mask=None) -> "MaskedPCA":
        """Fit on ``X`` (n, p); ``mask`` (n, p) bool marks observed cells (default: finite cells)."""
        X = np.array(X, dtype=float)
        mask = np.isfinite(X) if mask is None else np.asarray(mask, dtype=bool).copy()
        if X.ndim != 2 or mask.shape != X.shape:
            raise ValueError(f"X {X.shape} and mask {mask.shape}; expected one (n, p) shape")
        mask &= np.isfinite(X)
        n, p = X.shape
        k = int(self.n_components)
        if not 1 <= k < n:
            raise ValueError(f"n_components={self.n_components!r}; expected 1 <= k < n = {n}")
        seen = mask.any(axis=0)
        if not seen.all():
            raise ValueError(f"{int((~seen).sum())} column(s) have no observed cell (first: "
                             f"{int(np.flatnonzero(~seen)[0])}); drop them before the PCA")
        col_mean = np.where(mask, X, 0.0).sum(0) / mask.sum(0)
        filled = np.where(mask, X, col_mean)
        missing = ~mask
        ref = np.sqrt(np.mean((X[mask] - col_mean[np.nonzero(mask)[1]]) ** 2)) or 1.0
        self.converged_ = not missing.any()
        self.n_iter_ = 0
        while True:
            mean = filled.mean(axis=0)
            U, s, Vt = scipy.linalg.svd(filled - mean, full_matrices=False, check_finite=False)
            if self.converged_ or self.n_iter_ >= self.max_iter:
                break
            recon = mean + (U[:, :k] * s[:k]) @ Vt[:k]
            change = np.sqrt(np.mean((recon[missing] - filled[missing]) ** 2)) / ref
            filled[missing] = recon[missing]
            self.n_iter_ += 1
            self.converged_ = change < self.tol
        Vt = Vt[:k]
        flip = np.sign(Vt[np.arange(k), np.abs(Vt).argmax(axis=1)])
        flip[flip == 0] = 1.0
        self.mean_ = mean
        self.components_ = Vt * flip[:, None]
        self.scores_ = (U[:, :k] * s[:k]) * flip
        self.explained_variance_ = s[:k] ** 2 / (n - 1)
        self.completed_ = filled
        return self

    def transform(self, X, mask=None) -> np.ndarray:
        """Scores (m, k): least squares of each row's observed cells on the components."""
        _check_fitted(self, "components_")
        X = np.array(X, dtype=float, ndmin=2)
        mask = np.isfinite(X) if mask is None else np.asarray(mask, dtype=bool) & np.isfinite(X)
        out = np.empty((len(X), self.components_.shape[0]))
        for i, (x, m) in enumerate(zip(X, mask)):
            V = self.components_[:, m]
            out[i] = np.linalg.lstsq(V.T, x[m] - self.mean_[m], rcond=None)[0]
        return out

    def inverse_transform(self, scores) -> np.ndarray:
        """Rows (m, p) from scores (m, k)."""
        _check_fitted(self, "components_")
        return self.mean_ + np.asarray(scores, dtype=float) @ self.components_
