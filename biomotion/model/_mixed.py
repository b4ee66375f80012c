"""A mixed model of cycles on the inputs: speed effects within runners, runner inputs shrunk.

Beyond the paper.  With few runners, height, weight, age and sex are
runner-level inputs: each runner has one value, so a least-squares fit on
them identifies the runner and then fails on a new one (docs/validation.md).
Speed varies within runners, and its effect can be measured within each
runner, free of who they are.  The model, for runner ``i`` and trial ``j``::

    y_ij = c + f(v_ij) beta + z_i gamma + u_i + e_ij

``f(v)`` are the within-runner inputs (speed, optionally its square, centred
and scaled on the training rows), ``z_i`` the standardised runner-level inputs,
``u_i`` the runner's own style (a random intercept) and ``e_ij`` the trial's
noise.  ``beta`` is the within-runner (fixed-effects) estimate: inputs and
outputs centred on each runner's means.  The runner intercepts
``r_i = mean_j(y_ij - f(v_ij) beta)`` are regressed on ``z_i`` by ridge,
``gamma = (Z'Z + lambda I)^-1 Z'(r - c)``, each runner weighing the same: the
penalty is the prior ``gamma ~ N(0, sigma_u^2 / lambda)`` of a random-effects
model.  ``lambda``, the degree of ``f`` and, optionally, a transform of the
training outputs (e.g. :func:`biomotion.model.symmetrise`) are chosen by
leave-one-runner-out cross-validation on the training runners, so an input
that does not generalise to new runners is shrunk towards zero.

Every step is linear in ``y``, so predictions are linear combinations of the
training rows: the cross-validation works in their row space (at most a few
hundred coordinates instead of 3600 outputs per cycle), and the whole ridge
path costs one small eigendecomposition per fold.
"""

from __future__ import annotations

from typing import Callable, Mapping

import numpy as np
import scipy.linalg
import scipy.sparse

from ._pca import _check_fitted

__all__ = ["MixedEffectsRegression"]

#: Ridge penalties tried by default (in units of runners; inf drops the runner inputs).
DEFAULT_PENALTIES: tuple[float, ...] = (0.0, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0, np.inf)
_TINY = 1e-12


def runner_level(X: np.ndarray, groups) -> np.ndarray:
    """Which columns of ``X`` (n, q) are constant within every group, shape (q,) bool.

    NaN counts as the same value as NaN (an unknown age stays unknown).
    """
    X = np.asarray(X, dtype=float)
    codes = np.unique(np.asarray(groups), return_inverse=True)[1]
    out = np.ones(X.shape[1], bool)
    for g in np.unique(codes):
        rows = X[codes == g]
        same = np.isclose(rows, rows[:1], rtol=0, atol=_TINY) | (np.isnan(rows) & np.isnan(rows[:1]))
        out &= same.all(axis=0)
    return out


class _Design:
    """One training set's inputs: within-runner features, runners, standardised runner inputs."""

    def __init__(self, Xw: np.ndarray, Zb: np.ndarray, codes: np.ndarray):
        self.codes = codes
        self.n_groups = int(codes.max()) + 1
        n = len(codes)
        counts = np.bincount(codes, minlength=self.n_groups).astype(float)
        # group-average operator, sparse: runners can be many
        self.Gm = scipy.sparse.csr_matrix((1.0 / counts[codes], (codes, np.arange(n))),
                                          shape=(self.n_groups, n))
        self.centre = Xw.mean(axis=0)
        sd = Xw.std(axis=0)
        self.scale = np.where(sd > _TINY, sd, 1.0)
        self.Xw = Xw
        Z = self.Gm @ Zb
        self.z_mean = Z.mean(axis=0)
        zsd = Z.std(axis=0)
        self.z_keep = zsd > _TINY
        self.z_scale = np.where(self.z_keep, zsd, 1.0)
        self.Zs = self.z(Z)
        # the whole ridge path from one eigendecomposition of Zs'Zs (q x q, q <= 5)
        self.z_eig, self.z_vec = np.linalg.eigh(self.Zs.T @ self.Zs)

    def features(self, Xw: np.ndarray, degree: int) -> np.ndarray:
        t = (Xw - self.centre) / self.scale
        return np.column_stack([t**d for d in range(1, degree + 1)]) if t.shape[1] else t

    def z(self, Zb: np.ndarray) -> np.ndarray:
        return ((Zb - self.z_mean) / self.z_scale) * self.z_keep

    def fit(self, Y: np.ndarray, degree: int, penalties) -> list:
        """(c, beta, gamma) of each penalty, for outputs ``Y`` (n, m)."""
        F = self.features(self.Xw, degree)
        if F.shape[1]:
            Fd = F - (self.Gm @ F)[self.codes]
            Yd = Y - (self.Gm @ Y)[self.codes]
            beta = np.linalg.pinv(Fd, rcond=1e-10) @ Yd
        else:
            beta = np.zeros((0, Y.shape[1]))
        r = self.Gm @ (Y - F @ beta)  # runner intercepts (n_groups, m)
        c = r.mean(axis=0)
        b = self.z_vec.T @ (self.Zs.T @ (r - c))
        out = []
        for p in penalties:
            if not np.isfinite(p) or not self.z_keep.any():
                gamma = np.zeros((self.Zs.shape[1], Y.shape[1]))
            else:
                d = self.z_eig + p
                inv = np.divide(1.0, d, out=np.zeros_like(d), where=d > 1e-10 * max(d.max(), 1))
                gamma = self.z_vec @ (inv[:, None] * b)
            out.append((c, beta, gamma))
        return out

    def predict(self, Xw_new, Zb_new, degree, coef) -> np.ndarray:
        c, beta, gamma = coef
        return c + self.features(Xw_new, degree) @ beta + self.z(Zb_new) @ gamma


def _fold_of_groups(n_groups: int, max_folds: int) -> np.ndarray:
    """Fold of each runner: one runner per fold, or runners dealt round-robin into max_folds."""
    return np.arange(n_groups) % max(1, min(n_groups, max_folds))


def _row_basis(Ys, max_rank: int) -> np.ndarray:
    """Orthonormal rows spanning the rows of every candidate output matrix, (r, m).

    Predictions are linear combinations of training rows, so CV in these
    coordinates equals CV on the full outputs; beyond ``max_rank`` directions
    the basis is the leading ``max_rank`` (randomized SVD) and CV approximates.
    """
    S = np.vstack(Ys)
    if min(S.shape) <= max_rank:
        U, s, Vt = scipy.linalg.svd(S, full_matrices=False, check_finite=False)
        return Vt[s > s.max() * 1e-12] if s.size and s.max() > 0 else Vt[:0]
    from sklearn.utils.extmath import randomized_svd

    return randomized_svd(S, max_rank, random_state=0)[2]


def _cv_errors(Xw, Zb, Y, Ys, mask, codes, folds, degrees, penalties, max_rank):
    """Cross-validated squared error over measured cells of every (transform, degree, penalty)."""
    full = mask.all()
    if full:
        # coordinates in the candidates' common row space: O(n r), not O(n m)
        V = _row_basis(Ys, max_rank)
        target = Y @ V.T
        outside = float((Y**2).sum() - (target**2).sum())  # the same for every choice
        coords = [Yt @ V.T for Yt in Ys]
    else:
        target, outside, coords = Y, 0.0, Ys
    sse = np.zeros((len(Ys), len(degrees), len(penalties)))
    for f in np.unique(folds):
        held = folds[codes] == f
        tr, te = np.flatnonzero(~held), np.flatnonzero(held)
        design = _Design(Xw[tr], Zb[tr], np.unique(codes[tr], return_inverse=True)[1])
        for a, Yt in enumerate(coords):
            for b, d in enumerate(degrees):
                for c, coef in enumerate(design.fit(Yt[tr], d, penalties)):
                    err = design.predict(Xw[te], Zb[te], d, coef) - target[te]
                    sse[a, b, c] += (err**2).sum() if full else (err[mask[te]] ** 2).sum()
    return sse + outside


class MixedEffectsRegression:
    """Outputs (cycles or PC scores) from inputs: within-runner trial effects, shrunk runner effects.

    Parameters
    ----------
    penalties : sequence of float
        Ridge penalties ``lambda`` on the standardised runner-level inputs
        tried by leave-one-runner-out CV (``inf``: no runner-level inputs).
    degrees : sequence of int
        Polynomial degrees of the within-runner inputs tried by the same CV.
    cv_min_groups : int
        Below this many runners there is no CV: the largest penalty and the
        lowest degree (the mean runner with a linear speed effect).
    max_folds : int
        Up to this many runners, one fold per runner (leave-one-runner-out);
        more runners are dealt into this many folds.
    max_rank : int
        The CV works in the row space of the training outputs (exact); beyond
        this many dimensions, in its leading ``max_rank`` directions.

    Attributes
    ----------
    within_ : ndarray of bool, shape (q,)
        Inputs varying within some runner (their effect is estimated within runners).
    degree_, penalty_, transform_ : int, float, str
        The cross-validation's choice (``transform_`` is ``"none"`` without transforms).
    cv_table_ : ndarray, shape (n_transforms, n_degrees, n_penalties)
        Cross-validated mean squared error of each choice (NaN without CV).
    cv_residuals_ : ndarray, shape (n, m) or None
        Cross-validated residuals ``Y - prediction`` of the chosen model (for
        prediction bands), NaN in unmeasured cells; None without CV.
    coef_within_ : ndarray, shape (q_w * degree_, m)
        On the centred and scaled within-runner inputs.
    coef_runner_ : ndarray, shape (q_b, m)
        On the standardised runner-level inputs.
    intercept_ : ndarray, shape (m,)
    n_groups_ : int
    """

    def __init__(self, penalties=DEFAULT_PENALTIES, degrees=(1,), cv_min_groups: int = 4,
                 max_folds: int = 60, max_rank: int = 400):
        self.penalties = penalties
        self.degrees = degrees
        self.cv_min_groups = cv_min_groups
        self.max_folds = max_folds
        self.max_rank = max_rank

    def _split(self, X: np.ndarray):
        return X[:, self.within_], X[:, ~self.within_]

    def _filled(self, X) -> np.ndarray:
        X = np.array(X, dtype=float, ndmin=2)
        bad = ~np.isfinite(X)
        X[bad] = np.broadcast_to(self.fill_, X.shape)[bad]
        return X

    def fit(self, X, Y, groups,
            transforms: Mapping[str, Callable[[np.ndarray], np.ndarray]] | None = None,
            mask=None) -> "MixedEffectsRegression":
        """Fit on inputs ``X`` (n, q), outputs ``Y`` (n, m) and runner labels ``groups`` (n,).

        Parameters
        ----------
        transforms : mapping of str to callable, optional
            Candidate transforms of the training outputs (``Y -> Y'``, same
            shape, applied once to all rows), chosen by the cross-validation
            beside ``"none"``; held-out rows are scored untransformed.
        mask : ndarray of bool, shape (n, m), optional
            Cells actually measured (pooled cohorts: the others were filled,
            e.g. by :class:`MaskedPCA`).  The cross-validation scores measured
            cells only, and ``cv_residuals_`` is NaN elsewhere.

        Missing (NaN) runner-level inputs are replaced by the mean over the
        runners that have them.
        """
        X = np.array(X, dtype=float)
        Y = np.asarray(Y, dtype=float)
        groups = np.asarray(groups)
        if X.ndim != 2 or Y.ndim != 2 or not (len(X) == len(Y) == len(groups)):
            raise ValueError(f"X {X.shape}, Y {Y.shape}, groups {groups.shape}; expected "
                             "(n, q), (n, m) and (n,) with one common n")
        mask = np.ones(Y.shape, bool) if mask is None else np.asarray(mask, dtype=bool)
        if mask.shape != Y.shape:
            raise ValueError(f"mask {mask.shape}; expected the shape of Y {Y.shape}")
        if not np.isfinite(Y).all():
            raise ValueError("Y has missing or infinite values; fill unmeasured cells (e.g. "
                             "MaskedPCA(...).completed_) and pass mask=")
        penalties = [float(p) for p in self.penalties]
        degrees = [int(d) for d in self.degrees]
        if not penalties or min(penalties) < 0 or not degrees or min(degrees) < 1:
            raise ValueError(f"penalties={self.penalties!r}, degrees={self.degrees!r}; expected "
                             "non-negative penalties and degrees >= 1 (at least one of each)")
        funcs = {"none": None, **dict(transforms or {})}
        codes = np.unique(groups, return_inverse=True)[1]
        self.n_groups_ = int(codes.max()) + 1
        self.within_ = ~runner_level(X, codes)
        if not np.isfinite(X[:, self.within_]).all():
            raise ValueError("a trial-level input (one that varies within a runner) is missing "
                             "or infinite; expected finite values")
        self.fill_ = np.zeros(X.shape[1])
        for j in np.flatnonzero(~self.within_):
            known = np.isfinite(X[:, j])
            self.fill_[j] = X[known, j].mean() if known.any() else 0.0
        X = self._filled(X)
        Xw, Zb = self._split(X)
        grid = (len(funcs), len(degrees), len(penalties))
        self.cv_table_ = np.full(grid, np.nan)
        self.cv_residuals_ = None
        choice = (0, 0, int(np.argmax(penalties)))
        # Transforms act row by row, so they are applied once to all rows;
        # held-out rows are always scored untransformed.
        Ys = [Y if f is None else f(Y) for f in funcs.values()]
        if self.n_groups_ >= self.cv_min_groups:
            folds = _fold_of_groups(self.n_groups_, self.max_folds)
            sse = _cv_errors(Xw, Zb, Y, Ys, mask, codes, folds, degrees, penalties,
                             self.max_rank)
            self.cv_table_ = sse / mask.sum()
            choice = np.unravel_index(np.argmin(self.cv_table_), grid)
            self.cv_residuals_ = np.full(Y.shape, np.nan)
            for f in np.unique(folds):
                held = folds[codes] == f
                design = _Design(Xw[~held], Zb[~held], np.unique(codes[~held],
                                                                 return_inverse=True)[1])
                d = degrees[choice[1]]
                coef = design.fit(Ys[choice[0]][~held], d, [penalties[choice[2]]])[0]
                self.cv_residuals_[held] = Y[held] - design.predict(Xw[held], Zb[held], d, coef)
            self.cv_residuals_[~mask] = np.nan
        self.transform_ = list(funcs)[choice[0]]
        self.degree_, self.penalty_ = degrees[choice[1]], penalties[choice[2]]
        self._design = _Design(Xw, Zb, codes)
        self.intercept_, self.coef_within_, self.coef_runner_ = self._design.fit(
            Ys[choice[0]], self.degree_, [self.penalty_])[0]
        return self

    def features(self, X) -> tuple[np.ndarray, np.ndarray]:
        """(within-runner features, standardised runner-level inputs) of ``X`` (m, q)."""
        _check_fitted(self, "coef_within_")
        Xw, Zb = self._split(self._filled(X))
        return self._design.features(Xw, self.degree_), self._design.z(Zb)

    def polynomial(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The fitted model in the raw inputs: ``Y = c + X @ L + (X ** 2) @ Q``.

        Returns
        -------
        c : ndarray, shape (m,)
        L, Q : ndarray, shape (q, m)
            Linear and square coefficients per input (``Q`` is zero for
            runner-level inputs and for degree 1).  Valid for finite inputs
            (the mean filling of missing runner inputs is not included).
        """
        _check_fitted(self, "coef_within_")
        d = self._design
        m = self.intercept_.shape[0]
        q = len(self.within_)
        c = self.intercept_.copy()
        L, Q = np.zeros((q, m)), np.zeros((q, m))
        within = np.flatnonzero(self.within_)
        for i, j in enumerate(within):
            centre, scale = d.centre[i], d.scale[i]
            b1 = self.coef_within_[i]
            b2 = self.coef_within_[len(within) + i] if self.degree_ >= 2 else 0.0
            if self.degree_ > 2:
                raise ValueError(f"degree {self.degree_}: the polynomial form is written for "
                                 "degrees 1 and 2")
            L[j] = b1 / scale - 2 * centre * b2 / scale**2
            Q[j] = b2 / scale**2
            c += -b1 * centre / scale + b2 * centre**2 / scale**2
        for i, j in enumerate(np.flatnonzero(~self.within_)):
            g = self.coef_runner_[i] * d.z_keep[i] / d.z_scale[i]
            L[j] = g
            c -= g * d.z_mean[i]
        return c, L, Q

    def predict(self, X) -> np.ndarray:
        """Outputs for inputs ``X`` (m, q), shape (m, n_outputs); NaN runner inputs -> mean."""
        F, Z = self.features(X)
        return self.intercept_ + F @ self.coef_within_ + Z @ self.coef_runner_
