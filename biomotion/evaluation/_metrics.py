"""Agreement metrics as plain functions returning tidy tables (pingouin style).

Intraclass correlation (Shrout & Fleiss 1979, Psychol Bull 86:420-428; McGraw &
Wong 1996, Psychol Methods 1:30-46) from the two-way ANOVA of a (targets x
raters) table, and the standard error of measurement SEM = pooled SD x
sqrt(1 - ICC).  The paper's eq. (7) as printed, ``sigma_E^2 / (sigma_T^2 +
sigma_E^2)``, is 0.5 whenever the two curves have equal variances, so it
cannot produce its reported ICC of 0.91; we use the standard ICC(2,1)
(two-way random, absolute agreement, single measure) as the primary figure
and ICC(3,1) (consistency) beside it.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

__all__ = ["icc_table", "icc", "sem"]

_FORMS = (
    ("ICC1", "ICC(1,1): one-way random, single measure"),
    ("ICC2", "ICC(2,1) = ICC(A,1): two-way random, absolute agreement, single measure"),
    ("ICC3", "ICC(3,1) = ICC(C,1): two-way mixed, consistency, single measure"),
    ("ICC1k", "ICC(1,k): one-way random, mean of k raters"),
    ("ICC2k", "ICC(2,k) = ICC(A,k): two-way random, absolute agreement, mean of k raters"),
    ("ICC3k", "ICC(3,k) = ICC(C,k): two-way mixed, consistency, mean of k raters"),
)

# --------------------------------------------------------------------------- metrics

def _mean_squares(x: np.ndarray):
    """Two-way ANOVA mean squares of ratings ``x`` (..., n targets, k raters).

    Returns MSR (targets), MSC (raters), MSE (residual) and MSW (within
    targets, the one-way error), each of shape ``x.shape[:-2]``.
    """
    n, k = x.shape[-2:]
    if k == 2:
        return _mean_squares_two(x[..., 0], x[..., 1])
    grand = x.mean(axis=(-2, -1), keepdims=True)
    row = x.mean(axis=-1, keepdims=True)
    col = x.mean(axis=-2, keepdims=True)
    ss_r = k * ((row - grand) ** 2).sum(axis=(-2, -1))
    ss_c = n * ((col - grand) ** 2).sum(axis=(-2, -1))
    # The residual directly rather than SST - SSR - SSC: the subtraction loses
    # every digit when the two raters nearly agree, which is the usual case.
    ss_e = ((x - row - col + grand) ** 2).sum(axis=(-2, -1))
    ms_r = ss_r / (n - 1)
    ms_c = ss_c / (k - 1)
    ms_e = ss_e / ((n - 1) * (k - 1))
    ms_w = (ss_c + ss_e) / (n * (k - 1))
    return ms_r, ms_c, ms_e, ms_w


def _mean_squares_two(a: np.ndarray, b: np.ndarray):
    """:func:`_mean_squares` for two raters from their sum and difference (two passes).

    With ``d = a - b`` and ``t = a + b`` per target: SSR = sum (t - mean t)^2 / 2,
    SSC = n mean(d)^2 / 2 and SSE = sum (d - mean d)^2 / 2.
    """
    n = a.shape[-1]
    d = a - b
    t = a + b
    d_mean = d.mean(axis=-1, keepdims=True)
    ss_r = ((t - t.mean(axis=-1, keepdims=True)) ** 2).sum(axis=-1) / 2
    ss_e = ((d - d_mean) ** 2).sum(axis=-1) / 2
    ss_c = n * d_mean[..., 0] ** 2 / 2
    return ss_r / (n - 1), ss_c, ss_e / (n - 1), (ss_c + ss_e) / n


def _pair_stats(a: np.ndarray, b: np.ndarray, axis: int = -1) -> dict[str, np.ndarray]:
    """ICC(1,1), ICC(2,1), ICC(3,1), pooled SD and RMSE of two raters, targets along ``axis``.

    Everything comes from the sum ``t = a + b`` and difference ``d = a - b``
    (two passes, no stacked copy): SSR = SS(t) / 2, SSE = SS(d) / 2,
    SSC = n mean(d)^2 / 2; the pooled variance (var a + var b) / 2 is
    (SS(t) + SS(d)) / (4 (n - 1)) and the mean squared difference
    (SS(d) + n mean(d)^2) / n.  Equal to :func:`_icc_forms` and
    :func:`_pooled_sd` on the stacked ratings (tested).
    """
    n = a.shape[axis]
    d = a - b
    t = a + b
    d_mean = d.mean(axis=axis, keepdims=True)
    ss_t = ((t - t.mean(axis=axis, keepdims=True)) ** 2).sum(axis=axis)
    ss_d = ((d - d_mean) ** 2).sum(axis=axis)
    d_mean = np.squeeze(d_mean, axis=axis)
    ms_r = ss_t / 2 / (n - 1)
    ms_c = n * d_mean**2 / 2
    ms_e = ss_d / 2 / (n - 1)
    ms_w = (ms_c + ss_d / 2) / n
    with np.errstate(divide="ignore", invalid="ignore"):
        return {
            "ICC1": (ms_r - ms_w) / (ms_r + ms_w),
            "ICC2": (ms_r - ms_e) / (ms_r + ms_e + 2 * (ms_c - ms_e) / n),
            "ICC3": (ms_r - ms_e) / (ms_r + ms_e),
            "sd": np.sqrt((ss_t + ss_d) / (4 * (n - 1))),
            "rmse": np.sqrt((ss_d + n * d_mean**2) / n),
        }


def _icc_forms(x: np.ndarray) -> dict[str, np.ndarray]:
    """The six Shrout & Fleiss forms for ratings ``x`` (..., n, k), vectorised.

    Targets with no variance at all give NaN (0 / 0).
    """
    n, k = x.shape[-2:]
    ms_r, ms_c, ms_e, ms_w = _mean_squares(x)
    with np.errstate(divide="ignore", invalid="ignore"):
        return {
            "ICC1": (ms_r - ms_w) / (ms_r + (k - 1) * ms_w),
            "ICC2": (ms_r - ms_e) / (ms_r + (k - 1) * ms_e + k * (ms_c - ms_e) / n),
            "ICC3": (ms_r - ms_e) / (ms_r + (k - 1) * ms_e),
            "ICC1k": (ms_r - ms_w) / ms_r,
            "ICC2k": (ms_r - ms_e) / (ms_r + (ms_c - ms_e) / n),
            "ICC3k": (ms_r - ms_e) / ms_r,
        }


def _as_ratings(ratings) -> np.ndarray:
    x = np.asarray(ratings, dtype=float)
    if x.ndim != 2 or x.shape[0] < 2 or x.shape[1] < 2:
        raise ValueError(f"ratings have shape {x.shape}; expected (n_targets >= 2, k_raters >= 2)")
    if not np.isfinite(x).all():
        r, c = np.argwhere(~np.isfinite(x))[0]
        raise ValueError(f"ratings[{r}, {c}] is {x[r, c]}; expected finite numbers "
                         "(drop targets with missing ratings first)")
    return x


def icc_table(ratings, confidence: float = 0.95) -> pd.DataFrame:
    """Intraclass correlations of a complete (targets x raters) table.

    Parameters
    ----------
    ratings : array_like, shape (n_targets, k_raters)
        One row per target, one column per rater; complete and finite.
    confidence : float
        Level of the confidence intervals (McGraw & Wong 1996, their Table 7).

    Returns
    -------
    DataFrame
        Six rows (``ICC1, ICC2, ICC3, ICC1k, ICC2k, ICC3k``; Shrout & Fleiss's
        ICC(1,1) ... ICC(3,k)) with columns ``Type, Description, ICC, F, df1,
        df2, pval, CI_low, CI_high``.  ``F`` tests ICC = 0: MSR/MSW for the
        one-way forms, MSR/MSE for the two-way forms.
    """
    x = _as_ratings(ratings)
    if not 0 < confidence < 1:
        raise ValueError(f"confidence {confidence!r}; expected a level between 0 and 1")
    n, k = x.shape
    ms_r, ms_c, ms_e, ms_w = (np.float64(v) for v in _mean_squares(x))
    forms = {name: np.float64(v) for name, v in _icc_forms(x).items()}
    q = 1 - (1 - confidence) / 2
    df1, df_w, df_e = n - 1, n * (k - 1), (n - 1) * (k - 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        f_w, f_e = ms_r / ms_w, ms_r / ms_e
        # One-way and consistency forms: exact F-based limits.
        f1l, f1u = f_w / stats.f.ppf(q, df1, df_w), f_w * stats.f.ppf(q, df_w, df1)
        f3l, f3u = f_e / stats.f.ppf(q, df1, df_e), f_e * stats.f.ppf(q, df_e, df1)
        # Absolute agreement: Satterthwaite's approximate df (McGraw & Wong, Table 7).
        r2 = forms["ICC2"]
        a = k * r2 / (n * (1 - r2))
        b = 1 + k * r2 * (n - 1) / (n * (1 - r2))
        v = (a * ms_c + b * ms_e) ** 2 / ((a * ms_c) ** 2 / (k - 1) + (b * ms_e) ** 2 / df_e)
        fu, fl = stats.f.ppf(q, df1, v), stats.f.ppf(q, v, df1)
        l2 = n * (ms_r - fu * ms_e) / (fu * (k * ms_c + (k * n - k - n) * ms_e) + n * ms_r)
        u2 = n * (fl * ms_r - ms_e) / (k * ms_c + (k * n - k - n) * ms_e + n * fl * ms_r)
        ci = {
            "ICC1": ((f1l - 1) / (f1l + k - 1), (f1u - 1) / (f1u + k - 1)),
            "ICC2": (l2, u2),
            "ICC3": ((f3l - 1) / (f3l + k - 1), (f3u - 1) / (f3u + k - 1)),
            "ICC1k": (1 - 1 / f1l, 1 - 1 / f1u),
            "ICC2k": (l2 * k / (1 + l2 * (k - 1)), u2 * k / (1 + u2 * (k - 1))),
            "ICC3k": (1 - 1 / f3l, 1 - 1 / f3u),
        }
    rows = []
    for name, description in _FORMS:
        one_way = name.startswith("ICC1")
        f, d2 = (f_w, df_w) if one_way else (f_e, df_e)
        rows.append({
            "Type": name, "Description": description, "ICC": float(forms[name]), "F": float(f),
            "df1": df1, "df2": d2, "pval": float(stats.f.sf(f, df1, d2)),
            "CI_low": float(ci[name][0]), "CI_high": float(ci[name][1]),
        })
    return pd.DataFrame(rows)


def _pair(measured, predicted) -> np.ndarray:
    m = np.asarray(measured, dtype=float).ravel()
    p = np.asarray(predicted, dtype=float).ravel()
    if m.shape != p.shape:
        raise ValueError(f"measured has {m.size} values and predicted {p.size}; "
                         "expected the same number")
    return np.column_stack([m, p])


def icc(measured, predicted, confidence: float = 0.95) -> pd.DataFrame:
    """Single-measure ICCs between a measured and a predicted curve (2 raters).

    Parameters
    ----------
    measured, predicted : array_like, same shape
        Any shape; the values are paired element by element (flattened), so a
        (N, 72) cycle gives an (N * 72 targets x 2 raters) table.
    confidence : float
        Level of the confidence intervals.

    Returns
    -------
    DataFrame
        Rows ``ICC1, ICC2, ICC3`` of :func:`icc_table`.  ``ICC2`` (absolute
        agreement) is the figure this package reports as "ICC".

    Notes
    -----
    The F tests, p-values and intervals of :func:`icc_table` assume independent
    targets.  The samples of one curve are not: 50 samples of a smooth stride carry
    the information of far fewer (neighbouring samples move together), so for curves
    the p-values are too small and the intervals too narrow.  Read the ICC itself;
    compare models across runners (:meth:`ValidationResults.comparisons`).
    """
    table = icc_table(_pair(measured, predicted), confidence)
    return table.iloc[:3].reset_index(drop=True)


def _pooled_sd(x: np.ndarray) -> np.ndarray:
    """Pooled SD of the raters of ``x`` (..., n, k): sqrt of their mean variance."""
    return np.sqrt(x.var(axis=-2, ddof=1).mean(axis=-1))


def sem(measured, predicted, icc_value: float | None = None) -> float:
    """Standard error of measurement, the paper's eq. (8).

    ``SEM = sigma_c * sqrt(1 - ICC)`` with ``sigma_c`` the pooled SD of the
    measured and predicted values (square root of the mean of their two
    variances, ddof 1) and ICC the absolute-agreement ICC(2,1) unless
    ``icc_value`` is given.  Same units as the data (deg for angles).
    """
    x = _pair(measured, predicted)
    if icc_value is None:
        icc_value = float(icc_table(x)["ICC"].iloc[1])
    if not icc_value <= 1:
        raise ValueError(f"icc_value {icc_value!r}; expected an ICC <= 1")
    return float(_pooled_sd(x) * np.sqrt(1 - icc_value))
