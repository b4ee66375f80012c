"""Step 5 of the paper: PC scores from the inputs, a PLS model per PC plus a gender model.

Eq. (4): ``alpha = B (X - X0) + E``, a PLS regression of each PC's scores on the
continuous inputs X (age, height, weight, speed), the number of PLS components
chosen per PC from its leave-one-out R^2 curve (the paper's Fig. 3).
Eq. (5): ``E_hat = a + b * gender`` (0 = man, 1 = woman) on the PLS residuals,
with a one-way ANOVA per PC (the paper's Table 2); ``a`` and ``b`` are zero
where the gender effect is not significant.  Eq. (6) predicts
``alpha_hat = [a - B X0] + [B b] [X gender]``.

Sex varies between runners, not between a runner's trials, so the paper's
trial-level ANOVA (n - 2 residual degrees of freedom) treats a runner's six
trials as six independent people.  :func:`gender_tests` puts beside it a test
that respects the design: the same ANOVA on the residuals averaged per runner
(R - 2 degrees of freedom for R runners; for a balanced design this is the
exact F test of the between-runner factor in a mixed model with a runner
random intercept), and optionally statsmodels' ``MixedLM`` itself.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

from ._pca import _check_fitted

__all__ = ["ScoreRegression", "loo_pls_r2", "grouped_pls_r2", "pls1_coefficients",
           "gender_anova", "gender_tests", "GENDER_TESTS"]

#: Tests that decide which PCs get gender terms (see :class:`ScoreRegression`).
GENDER_TESTS: tuple[str, ...] = ("trial", "runner", "mixed")


def pls1_coefficients(S: np.ndarray, s: np.ndarray, n_components: int) -> np.ndarray:
    """PLS1 coefficients for 1..K components from cross-products, batched.

    A univariate-response PLS (NIPALS, as scikit-learn) with k components is
    the least-squares fit restricted to the Krylov space
    ``span{s, S s, ..., S^(k-1) s}`` (Helland 1988), so it needs only the
    q x q matrix ``S = Z^T Z`` and ``s = Z^T y`` of the standardised inputs Z.

    Parameters
    ----------
    S : ndarray, shape (..., q, q)
    s : ndarray, shape (..., q)
    n_components : int
        K >= 1.

    Returns
    -------
    ndarray, shape (..., K, q)
        Coefficients on the standardised inputs for k = 1..K components.
    """
    K = int(n_components)
    q = S.shape[-1]
    vecs = []
    v = s
    for _ in range(K):
        norm = np.linalg.norm(v, axis=-1, keepdims=True)
        v = np.divide(v, norm, out=np.zeros_like(v), where=norm > 0)
        vecs.append(v)
        v = np.einsum("...ij,...j->...i", S, v)
    # Orthonormal basis of the Krylov space by modified Gram-Schmidt (twice, for
    # the K <= q <= a few vectors here; cheaper than a batched QR).
    Q = np.zeros(S.shape[:-2] + (q, K))
    diag = np.zeros(S.shape[:-2] + (K,))
    for k, v in enumerate(vecs):
        u = v.copy()
        for _ in range(2):
            for j in range(k):
                u -= np.einsum("...i,...i->...", Q[..., j], u)[..., None] * Q[..., j]
        d = np.linalg.norm(u, axis=-1)
        diag[..., k] = d
        Q[..., k] = np.divide(u, d[..., None], out=np.zeros_like(u), where=d[..., None] > 0)
    # Once a Krylov vector adds no new direction, later components add nothing
    # (scikit-learn stops deflating there too).
    scale = np.maximum(diag[..., :1], 1e-300)
    keep = np.cumprod(diag > 1e-10 * scale, axis=-1).astype(bool)
    Q = Q * keep[..., None, :]
    MK = np.swapaxes(Q, -1, -2) @ S @ Q  # (..., K, K)
    rK = np.einsum("...ik,...i->...k", Q, s)
    out = np.empty(S.shape[:-2] + (K, q))
    for k in range(1, K + 1):
        # S is positive definite on the Krylov space it generates from s, so M
        # is too on the kept directions; the dropped ones get an identity row
        # (and a zero right-hand side) so one batched solve does every fold.
        dead = ~keep[..., :k]
        M = MK[..., :k, :k] + dead[..., :, None] * np.eye(k)
        coef = np.linalg.solve(M, (rK[..., :k] * ~dead)[..., None])[..., 0]
        out[..., k - 1, :] = np.einsum("...ik,...k->...i", Q[..., :k], coef)
    return out


def _std(C_diag: np.ndarray, dof: int) -> np.ndarray:
    std = np.sqrt(np.clip(C_diag, 0.0, None) / dof)
    return np.where(std > 0, std, 1.0)  # scikit-learn's rule for constant inputs


def loo_pls_r2(X, Y, max_components: int, scale: bool = True) -> np.ndarray:
    """Leave-one-out R^2 (Q^2 = 1 - PRESS / SS) of PLS1 per response, 0..K components.

    Equivalent to scikit-learn's ``PLSRegression(k, scale=scale)`` refitted n
    times per response, but computed from rank-one downdates of the
    cross-product matrices (O(n q^2) instead of n PLS fits).

    Parameters
    ----------
    X : ndarray, shape (n, q)
    Y : ndarray, shape (n, c)
    max_components : int
        K; 0 components means predicting the training mean.
    scale : bool
        Standardise the inputs in each fold (scikit-learn's default) or only
        centre them (R's ``pls::plsr`` default).

    Returns
    -------
    ndarray, shape (c, K + 1)
    """
    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float)
    n, q = X.shape
    K = int(max_components)
    D = X - X.mean(axis=0)
    e = Y - Y.mean(axis=0)
    ss = (e**2).sum(axis=0)
    f = n / (n - 1)
    # k = 0: the training mean ybar_(-i) = ybar - e_i / (n - 1).
    press = [((e * f) ** 2).sum(axis=0)]
    if K > 0:
        C = D.T @ D
        Cxy = D.T @ e
        Ci = C[None] - f * np.einsum("ni,nj->nij", D, D)  # (n, q, q)
        Cxyi = Cxy[None] - f * np.einsum("ni,nc->nic", D, e)  # (n, q, c)
        std = (_std(np.diagonal(Ci, axis1=1, axis2=2), n - 2) if scale
               else np.ones((n, q)))  # (n, q)
        S = Ci / (std[:, :, None] * std[:, None, :])
        s = np.moveaxis(Cxyi / std[:, :, None], 2, 1)  # (n, c, q)
        beta = pls1_coefficients(np.broadcast_to(S[:, None], (n, Y.shape[1], q, q)), s, K)
        beta = beta / std[:, None, None, :]  # original units, (n, c, K, q)
        # x_i - mean_(-i) = f d_i;  y_i - ybar_(-i) = f e_i
        pred = np.einsum("nckq,nq->nck", beta, f * D)
        press += list(((f * e[:, :, None] - pred) ** 2).sum(axis=0).T)
    press = np.array(press).T  # (c, K + 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(ss[:, None] > 0, 1.0 - press / ss[:, None], 0.0)


def grouped_pls_r2(X, Y, groups, max_components: int, scale: bool = True) -> np.ndarray:
    """Leave-one-group-out R^2 of PLS1 per response, 0..K components.

    As :func:`loo_pls_r2`, but each fold leaves out every observation of one
    group (a runner), so that a runner's own other trials cannot vouch for a
    component that only recognises that runner (height and weight identify a
    runner in a small cohort).

    Parameters
    ----------
    X : ndarray, shape (n, q)
    Y : ndarray, shape (n, c)
    groups : array_like, shape (n,)
        Group label of each observation (at least 3 groups).
    max_components : int
    scale : bool
        As :func:`loo_pls_r2`.

    Returns
    -------
    ndarray, shape (c, K + 1)
    """
    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float)
    groups = np.asarray(groups)
    labels = np.unique(groups)
    if len(labels) < 3:
        raise ValueError(f"grouped cross-validation needs at least 3 groups; got {len(labels)}")
    K = int(max_components)
    c = Y.shape[1]
    press = np.zeros((c, K + 1))
    for label in labels:
        test = groups == label
        Xt, Yt = X[~test], Y[~test]
        xm, ym = Xt.mean(axis=0), Yt.mean(axis=0)
        press[:, 0] += ((Y[test] - ym) ** 2).sum(axis=0)
        if K == 0:
            continue
        std = (_std(((Xt - xm) ** 2).sum(axis=0), len(Xt) - 1) if scale
               else np.ones(X.shape[1]))
        Z = (Xt - xm) / std
        S = np.broadcast_to(Z.T @ Z, (c,) + (Z.shape[1],) * 2)
        beta = pls1_coefficients(S, (Z.T @ (Yt - ym)).T, K) / std  # (c, K, q)
        pred = ym[None, :, None] + np.einsum("ckq,mq->mck", beta, X[test] - xm)
        press[:, 1:] += ((Y[test][:, :, None] - pred) ** 2).sum(axis=0)
    ss = ((Y - Y.mean(axis=0)) ** 2).sum(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(ss[:, None] > 0, 1.0 - press / ss[:, None], 0.0)


def _choose(curve: np.ndarray, threshold: float) -> int:
    """Keep adding components while R^2 rises by more than ``threshold`` (Fig. 3)."""
    k = 0
    while k + 1 < len(curve) and curve[k + 1] - curve[k] > threshold:
        k += 1
    return k


def _anova_parts(E: np.ndarray, g: np.ndarray):
    """Between and within sums of squares of each column of E on a 0/1 factor g."""
    women = g == 1
    m_all = E.mean(axis=0)
    m0 = E[~women].mean(axis=0)
    m1 = E[women].mean(axis=0)
    ss_b = (~women).sum() * (m0 - m_all) ** 2 + women.sum() * (m1 - m_all) ** 2
    ss_w = ((E - np.where(women[:, None], m1, m0)) ** 2).sum(axis=0)
    df_w = len(E) - 2
    with np.errstate(divide="ignore", invalid="ignore"):
        F = ss_b / (ss_w / df_w)
    return m0, m1, ss_b, ss_w, df_w, F, stats.f.sf(F, 1, df_w)


def gender_anova(E, gender) -> pd.DataFrame:
    """One-way ANOVA of each column of E on gender (0/1), as ``ols('E ~ gender')`` + typ=1.

    Parameters
    ----------
    E : ndarray, shape (n, c)
    gender : ndarray, shape (n,), 0 = man, 1 = woman

    Returns
    -------
    DataFrame, 2 c rows: component (1-based), term ("gender"/"Residual"),
    df, sum_sq, mean_sq, F, PR(>F) (statsmodels' column names).
    """
    E = np.asarray(E, dtype=float)
    g = np.asarray(gender, dtype=float)
    c = E.shape[1]
    _, _, ss_b, ss_w, df_w, F, p = _anova_parts(E, g)
    nan = np.full(c, np.nan)
    # rows interleaved per PC: gender, Residual
    stack = lambda a, b: np.column_stack([a, b]).ravel()  # noqa: E731
    return pd.DataFrame({
        "component": np.repeat(np.arange(1, c + 1), 2),
        "term": np.tile(["gender", "Residual"], c),
        "df": stack(np.ones(c), np.full(c, float(df_w))),
        "sum_sq": stack(ss_b, ss_w),
        "mean_sq": stack(ss_b, ss_w / df_w),
        "F": stack(F, nan),
        "PR(>F)": stack(p, nan),
    })


def _runner_means(E: np.ndarray, g: np.ndarray, groups):
    """Residuals averaged per runner (R, c), each runner's gender (R,), trials per runner, codes."""
    labels, codes = np.unique(np.asarray(groups).astype(str), return_inverse=True)
    if len(codes) != len(E):
        raise ValueError(f"groups has {len(codes)} labels for {len(E)} observations")
    counts = np.bincount(codes)
    means = np.zeros((len(labels), E.shape[1]))
    np.add.at(means, codes, E)
    means /= counts[:, None]
    g_sum = np.bincount(codes, weights=g)
    mixed = (g_sum > 0) & (g_sum < counts)
    if mixed.any():
        raise ValueError(f"runner {labels[np.flatnonzero(mixed)[0]]!r} has trials of both sexes; "
                         "expected one sex per runner (check the cohort's sex column)")
    return means, g_sum / counts, counts, codes


def gender_tests(E, gender, groups, mixed: bool = False) -> pd.DataFrame:
    """The gender effect on each column of E, tested at trial level and at runner level.

    Parameters
    ----------
    E : ndarray, shape (n, c)
        PLS residuals of the PC scores (or any per-trial outcome).
    gender : ndarray, shape (n,)
        0 = man, 1 = woman; constant within a runner.
    groups : array_like, shape (n,)
        Runner of each trial.
    mixed : bool
        Also fit statsmodels' ``MixedLM`` (``E_j ~ gender``, random
        intercept per runner, REML) and report its Wald test (tens of ms per
        column).

    Returns
    -------
    DataFrame
        One row per column: ``component`` (1-based); ``b`` (women minus men,
        trial means, the paper's eq. 5), ``F_trial``, ``df_trial`` (n - 2),
        ``p_trial`` (the paper's Table 2); ``n_runners``, ``b_runner`` (women
        minus men, runner means), ``F_runner``, ``df_runner`` (R - 2),
        ``p_runner`` (one-way ANOVA of the runner means; NaN with fewer than 2
        runners of each sex); ``runner_icc`` (share of the residual variance
        between runners, ICC(1) of a one-way ANOVA on runner: near 1, a
        runner's trials are nearly copies and the trial-level test counts
        each runner several times); with ``mixed``, ``b_mixed``, ``z_mixed``,
        ``p_mixed``.
    """
    E = np.asarray(E, dtype=float)
    E = E.reshape(len(E), -1)
    g = np.asarray(gender, dtype=float).ravel()
    if len(g) != len(E):
        raise ValueError(f"gender has {len(g)} values for {len(E)} observations")
    if not np.isin(g, (0.0, 1.0)).all() or g.min() == g.max():
        raise ValueError("gender must be coded 0 (man) or 1 (woman), with both sexes present")
    out = pd.DataFrame(_gender_arrays(E, g, groups))
    if mixed:
        out = out.join(_mixed_tests(E, g, groups))
    return out


def _gender_arrays(E: np.ndarray, g: np.ndarray, groups) -> dict[str, np.ndarray]:
    """The columns of :func:`gender_tests` (without MixedLM) as arrays."""
    n, c = E.shape
    m0, m1, _, _, df_t, F_t, p_t = _anova_parts(E, g)
    means, g_r, counts, codes = _runner_means(E, g, groups)
    R = len(counts)
    nan = np.full(c, np.nan)
    b_r = F_r = p_r = nan
    if min(g_r.sum(), R - g_r.sum()) >= 2:
        r0, r1, _, _, _, F_r, p_r = _anova_parts(means, g_r)
        b_r = r1 - r0
    # ICC(1) with unequal group sizes (n0 of Shrout & Fleiss / Searle).
    ss_between = (counts[:, None] * (means - E.mean(axis=0)) ** 2).sum(axis=0)
    ss_within = ((E - means[codes]) ** 2).sum(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        msb, msw = ss_between / max(R - 1, 1), ss_within / max(n - R, 1)
        n0 = (n - (counts**2).sum() / n) / max(R - 1, 1)
        icc1 = (msb - msw) / (msb + (n0 - 1) * msw) if n > R else nan
    return {"component": np.arange(1, c + 1), "b": m1 - m0, "F_trial": F_t,
            "df_trial": np.full(c, df_t), "p_trial": p_t,
            "n_runners": np.full(c, R), "b_runner": b_r, "F_runner": F_r,
            "df_runner": np.full(c, max(R - 2, 0)), "p_runner": p_r,
            "runner_icc": icc1}


def _mixed_tests(E: np.ndarray, g: np.ndarray, groups) -> pd.DataFrame:
    """statsmodels MixedLM per column: gender fixed effect, runner random intercept."""
    import warnings

    from statsmodels.regression.mixed_linear_model import MixedLM

    exog = np.column_stack([np.ones(len(g)), g])
    labels = np.asarray(pd.Series(np.asarray(groups)).astype(str))
    rows = []
    for j in range(E.shape[1]):
        with warnings.catch_warnings():
            # a runner variance at the boundary (0) is a legitimate answer here
            warnings.simplefilter("ignore")
            res = MixedLM(E[:, j], exog, groups=labels).fit(reml=True)
        rows.append((res.fe_params[1], res.tvalues[1], res.pvalues[1]))
    return pd.DataFrame(rows, columns=["b_mixed", "z_mixed", "p_mixed"])


def _signif(p: float) -> str:
    if not np.isfinite(p):
        return ""
    return "***" if p < 0.001 else "**" if p < 0.01 else "*" if p < 0.05 else ""


class ScoreRegression:
    """PLS per PC score on the continuous inputs, then a gender model on the residuals.

    Parameters
    ----------
    max_pls_components : int or None
        Largest number of PLS components tried per PC (default: q, the number
        of inputs; never more than n - 2).
    r2_threshold : float
        A component is added while it raises the leave-one-out R^2 by more
        than this (the paper: "until the curve exhibits a decrease or a
        non-significant increase").
    alpha : float
        Significance level of the gender test; ``a`` and ``b`` are 0 where
        p >= alpha.
    cv : {"loo", "group"}
        How the R^2 curves are cross-validated: leave one observation out
        (the paper) or leave one group out (``groups`` passed to :meth:`fit`;
        see :func:`grouped_pls_r2`).
    select_inputs : bool
        Beyond the paper: also choose, per PC, which inputs enter its PLS
        model.  Every subset of the inputs is scored by its cross-validated
        R^2 at its chosen number of components; a larger subset replaces a
        smaller one only when it raises that R^2 by more than
        ``r2_threshold``.  Inputs left out get a zero coefficient.
    gender_test : {"trial", "runner", "mixed"}
        Which test decides the gender terms: the paper's trial-level ANOVA,
        the ANOVA of the residuals averaged per runner, or a MixedLM with a
        runner random intercept (see :func:`gender_tests`; the last two need
        ``groups``).
    scale : bool
        Standardise the inputs inside PLS (scikit-learn's default, and the
        ``paper`` preset's) or only centre them (R's ``pls::plsr`` default;
        the paper does not say which).

    Attributes
    ----------
    n_pls_components_ : ndarray of int, shape (c,)
    inputs_used_ : ndarray of bool, shape (c, q)
        Inputs in each PC's PLS model (all of them unless ``select_inputs``).
    r2_curves_ : ndarray, shape (c, K + 1)
        Cross-validated R^2 for 0..K PLS components (0 = predict the mean).
    B_ : ndarray, shape (c, q)
        PLS coefficients in the inputs' original units (eq. 4).
    x_mean_ : ndarray, shape (q,)
        X0.
    intercept_ : ndarray, shape (c,)
        Mean of the scores (0 for centred PCA scores; Y0 of eq. 3).
    a_, b_ : ndarray, shape (c,)
        Gender model (eq. 5), zero where not significant.
    anova_ : DataFrame
        Tidy trial-level ANOVA (see :func:`gender_anova`), the paper's Table 2;
        empty without a gender factor.
    gender_table_ : DataFrame
        :func:`gender_tests` (trial and runner level; MixedLM too when
        ``gender_test="mixed"``); empty without a gender factor or groups.
    gender_pvalues_ : ndarray, shape (c,)
        p-values of the test named by ``gender_test``; NaN without a gender
        factor.
    """

    def __init__(self, max_pls_components: int | None = None, r2_threshold: float = 0.01,
                 alpha: float = 0.05, cv: str = "loo", select_inputs: bool = False,
                 gender_test: str = "trial", scale: bool = True):
        self.max_pls_components = max_pls_components
        self.r2_threshold = r2_threshold
        self.alpha = alpha
        self.cv = cv
        self.select_inputs = select_inputs
        self.gender_test = gender_test
        self.scale = scale

    def fit(self, X, gender, scores, groups=None) -> "ScoreRegression":
        """Fit eq. (4)-(5).

        Parameters
        ----------
        X : ndarray, shape (n, q)
            Continuous inputs (q may be 0).
        gender : ndarray, shape (n,) of 0/1, or None
            None (or a single sex) fits no gender model.
        scores : ndarray, shape (n, c)
            PC scores alpha.
        groups : array_like, shape (n,), optional
            Group (runner) of each observation; needed when ``cv="group"`` or
            ``gender_test`` is ``"runner"`` or ``"mixed"``.
        """
        if self.cv not in ("loo", "group"):
            raise ValueError(f"cv={self.cv!r}; expected 'loo' (leave one observation out) "
                             "or 'group' (leave one group out)")
        if self.gender_test not in GENDER_TESTS:
            raise ValueError(f"gender_test={self.gender_test!r}; expected one of "
                             f"{GENDER_TESTS}")
        if groups is None and (self.cv == "group" or self.gender_test != "trial"):
            what = "cv='group'" if self.cv == "group" else f"gender_test={self.gender_test!r}"
            raise ValueError(f"{what} needs groups (e.g. the subject of each observation)")
        X = np.asarray(X, dtype=float).reshape(len(scores), -1)
        Y = np.asarray(scores, dtype=float)
        if Y.ndim != 2:
            raise ValueError(f"scores have shape {Y.shape}; expected (n, c)")
        n, q = X.shape
        if n < 4:
            raise ValueError(f"the regression needs at least 4 observations; got {n}")
        if not (np.isfinite(X).all() and np.isfinite(Y).all()):
            raise ValueError("X and scores must be finite (impute or drop missing inputs first)")
        K = q if self.max_pls_components is None else min(q, int(self.max_pls_components))
        K = max(0, min(K, n - 2))
        self.x_mean_ = X.mean(axis=0)
        self.intercept_ = Y.mean(axis=0)

        def curves(cols):
            k_max = min(K, int(cols.sum()))
            Xs = X[:, cols]
            out = np.full((Y.shape[1], K + 1), np.nan)
            out[:, :k_max + 1] = (loo_pls_r2(Xs, Y, k_max, self.scale) if self.cv == "loo"
                                  else grouped_pls_r2(Xs, Y, groups, k_max, self.scale))
            return out

        used = np.ones((Y.shape[1], q), bool)
        self.r2_curves_ = curves(np.ones(q, bool))
        if self.select_inputs and q > 1:
            used, self.r2_curves_ = self._select(curves, q, Y.shape[1])
        self.n_pls_components_ = np.array([_choose(r[np.isfinite(r)], self.r2_threshold)
                                           for r in self.r2_curves_], dtype=int)
        self.inputs_used_ = used & (self.n_pls_components_ > 0)[:, None]
        self.B_ = self._coefficients(X, Y, used)
        E = Y - self.intercept_ - (X - self.x_mean_) @ self.B_.T
        self._fit_gender(E, gender, groups)
        return self

    def _coefficients(self, X: np.ndarray, Y: np.ndarray, used: np.ndarray) -> np.ndarray:
        """B (c, q) of the chosen PLS1 models, in the inputs' units (Krylov form of NIPALS)."""
        B = np.zeros((Y.shape[1], X.shape[1]))
        fitted = np.flatnonzero(self.n_pls_components_ > 0)
        # PCs with the same inputs share one batched solve.
        for cols in np.unique(used[fitted], axis=0):
            js = fitted[(used[fitted] == cols).all(axis=1)]
            D = X[:, cols] - self.x_mean_[cols]
            std = _std((D**2).sum(axis=0), len(D) - 1) if self.scale else np.ones(cols.sum())
            Z = D / std
            e = Y[:, js] - self.intercept_[js]
            k = self.n_pls_components_[js]
            S = np.broadcast_to(Z.T @ Z, (len(js),) + (Z.shape[1],) * 2)
            coef = pls1_coefficients(S, (Z.T @ e).T, int(k.max()))  # (len(js), K, q')
            B[np.ix_(js, np.flatnonzero(cols))] = coef[np.arange(len(js)), k - 1] / std
        return B

    def _select(self, curves, q: int, c: int):
        """Per PC, the input subset of best cross-validated R^2 (smaller subsets first)."""
        subsets = sorted((np.array([(m >> i) & 1 for i in range(q)], bool)
                          for m in range(1, 2 ** q)), key=lambda cols: cols.sum())
        best_r2 = np.full(c, -np.inf)
        best_size = np.zeros(c, int)
        best_used = np.ones((c, q), bool)
        best_curves = curves(np.ones(q, bool))
        for cols in subsets:
            cur = curves(cols)
            for j in range(c):
                r = cur[j][np.isfinite(cur[j])]
                score = r[_choose(r, self.r2_threshold)]
                # a larger subset must earn its place by more than the threshold
                margin = self.r2_threshold if cols.sum() > best_size[j] > 0 else 0.0
                if score > best_r2[j] + margin:
                    best_r2[j], best_size[j] = score, cols.sum()
                    best_used[j], best_curves[j] = cols, cur[j]
        return best_used, best_curves

    def _fit_gender(self, E: np.ndarray, gender, groups) -> None:
        c = E.shape[1]
        self.a_ = np.zeros(c)
        self.b_ = np.zeros(c)
        self.gender_pvalues_ = np.full(c, np.nan)
        g = None if gender is None else np.asarray(gender, dtype=float).ravel()
        if g is not None and len(g) != len(E):
            raise ValueError(f"gender has {len(g)} values for {len(E)} observations")
        if g is not None and not np.isin(g, (0.0, 1.0)).all():
            raise ValueError("gender must be coded 0 (man) or 1 (woman)")
        if g is None or g.min() == g.max():
            self.anova_ = pd.DataFrame(columns=["component", "term", "df", "sum_sq", "mean_sq",
                                                "F", "PR(>F)"])
            self.gender_table_ = pd.DataFrame()
            return
        # The tables are built when first read: a validation refits hundreds
        # of models whose tables nobody reads.
        self._gender_data = (E, g, groups)
        self.__dict__.pop("_anova", None)
        self.__dict__.pop("_gender_table", None)
        if self.gender_test == "mixed":
            p = self.gender_table_["p_mixed"].to_numpy(dtype=float)
        elif groups is not None:
            p = _gender_arrays(E, g, groups)[f"p_{self.gender_test}"]
        else:
            p = _anova_parts(E, g)[-1]
        self.gender_pvalues_ = p
        sig = p < self.alpha  # NaN (too few runners) is never significant
        m0 = E[g == 0].mean(axis=0)
        m1 = E[g == 1].mean(axis=0)
        self.a_ = np.where(sig, m0, 0.0)
        self.b_ = np.where(sig, m1 - m0, 0.0)

    @property
    def anova_(self) -> pd.DataFrame:
        if "_anova" not in self.__dict__:
            if "_gender_data" not in self.__dict__:
                raise AttributeError("anova_")
            E, g, _ = self._gender_data
            self._anova = gender_anova(E, g)
        return self._anova

    @anova_.setter
    def anova_(self, value: pd.DataFrame) -> None:
        self._anova = value

    @property
    def gender_table_(self) -> pd.DataFrame:
        if "_gender_table" not in self.__dict__:
            if "_gender_data" not in self.__dict__:
                raise AttributeError("gender_table_")
            E, g, groups = self._gender_data
            if groups is not None:
                self._gender_table = gender_tests(E, g, groups,
                                                  mixed=self.gender_test == "mixed")
            else:
                self._gender_table = pd.DataFrame({"component": np.arange(1, E.shape[1] + 1),
                                                   "p_trial": _anova_parts(E, g)[-1]})
        return self._gender_table

    @gender_table_.setter
    def gender_table_(self, value: pd.DataFrame) -> None:
        self._gender_table = value

    def predict(self, X, gender=None) -> np.ndarray:
        """Scores by eq. (6): ``alpha_hat = Y0 + a - B X0 + B x + b gender``, shape (m, c)."""
        _check_fitted(self, "B_")
        X = np.asarray(X, dtype=float)
        X = X.reshape(len(X), -1) if X.ndim else X.reshape(1, -1)
        g = np.zeros(len(X)) if gender is None else np.asarray(gender, dtype=float).ravel()
        return (self.intercept_ + self.a_ - self.B_ @ self.x_mean_
                + X @ self.B_.T + g[:, None] * self.b_)

    def anova_table(self) -> pd.DataFrame:
        """The trial-level ANOVA in the layout of the paper's Table 2."""
        _check_fitted(self, "anova_")
        t = self.anova_
        return pd.DataFrame({
            "PC": [f"PC{c}" for c in t.component],
            "term": t.term.map({"gender": "Gender", "Residual": "Residuals"}).to_numpy(),
            "Df": t.df.astype(int).to_numpy(),
            "Sum Sq": t.sum_sq.to_numpy(),
            "Mean Sq": t.mean_sq.to_numpy(),
            "F value": t.F.to_numpy(),
            "Pr(>F)": t["PR(>F)"].to_numpy(),
            "signif": [_signif(p) for p in t["PR(>F)"]],
        })

    def summary(self) -> str:
        """Readable text: PLS components and R^2 per PC, gender p-values at both levels."""
        _check_fitted(self, "B_")
        table = getattr(self, "gender_table_", pd.DataFrame())
        p_trial = (table["p_trial"].to_numpy(dtype=float) if "p_trial" in table
                   else np.full(len(self.b_), np.nan))
        p_runner = (table["p_runner"].to_numpy(dtype=float) if "p_runner" in table
                    else np.full(len(self.b_), np.nan))
        lines = ["Score regression (PLS per PC + gender model on the residuals)",
                 f"  {'PC':>4} {'PLS':>4} {'LOO R2':>8} {'p trial':>10} {'p runner':>10} "
                 f"{'b':>10}"]

        def fmt(p):
            return "-" if not np.isfinite(p) else f"{p:.3g}{_signif(p)}"

        for j, k in enumerate(self.n_pls_components_):
            lines.append(f"  {j + 1:>4} {k:>4} {self.r2_curves_[j, k]:>8.3f} "
                         f"{fmt(p_trial[j]):>10} {fmt(p_runner[j]):>10} {self.b_[j]:>10.4g}")
        test = {"trial": "trial level (the paper's Table 2, n - 2 df)",
                "runner": "runner level (residuals averaged per runner, R - 2 df)",
                "mixed": "MixedLM (runner random intercept)"}[self.gender_test]
        lines.append(f"  codes: *** p<0.001, ** p<0.01, * p<0.05; b = 0 where the {test} "
                     f"test has p >= {self.alpha:g}")
        return "\n".join(lines)
