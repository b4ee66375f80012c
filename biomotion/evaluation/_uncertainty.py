"""Runner-level uncertainty: every comparison and coverage with an interval over runners.

Runners, not strides or curve samples, are what a validation samples: a
runner's strides and curves share their style, so figures pooled over them
look far more precise than they are.  Each interval here resamples runners
(a paired bootstrap: both models are scored on the same resampled runners)
and each test counts runners.

- :func:`paired_ratios`: a metric's mean for one model divided by another's,
  with a percentile bootstrap interval over runners, the number of runners on
  which the model did better, a sign test and a Wilcoxon signed-rank test
  over the runners' own means, and a verdict: ``"better"`` or ``"worse"``
  only where the interval excludes 1, else ``"indistinguishable"``.
- :func:`runner_bootstrap_share`: a share (a band's coverage) with its
  interval over runners.

With 8 runners a percentile interval is optimistic (it under-covers for small
samples; Efron & Tibshirani 1993, ch. 13); the sign test and Wilcoxon test
are exact and say the same thing more conservatively.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

__all__ = ["paired_ratios", "runner_bootstrap_share", "N_BOOTSTRAP"]

#: Bootstrap resamples of the runners (seeded: the figures are reproducible).
N_BOOTSTRAP = 2000


def _resamples(n_runners: int, n_boot: int, seed: int) -> np.ndarray:
    """Indices (n_boot, n_runners) of runners drawn with replacement."""
    return np.random.default_rng(seed).integers(0, n_runners, size=(n_boot, n_runners))


def paired_ratios(sums: pd.DataFrame, counts: pd.DataFrame, pairs, n_boot: int = N_BOOTSTRAP,
                  level: float = 0.95, seed: int = 0) -> pd.DataFrame:
    """Each model's pooled mean metric over another's, with runner-level uncertainty.

    Parameters
    ----------
    sums, counts : DataFrame
        One row per runner, one column per model: the sum of the metric over
        that runner's scored units (curves or observations) and their number.
    pairs : iterable of (model, reference)
        The comparisons: ``model``'s mean divided by ``reference``'s.
    n_boot, level, seed :
        Bootstrap resamples of the runners, the interval's level, the seed.

    Returns
    -------
    DataFrame
        One row per pair: ``model, reference, ratio, ci_low, ci_high,
        n_runners, n_better, n_worse, sign_p, wilcoxon_p, verdict``.  The
        ratio is of the pooled means (every unit weighs the same, as in the
        headline figures); the tests compare the runners' own means (lower is
        better: RMSE, SEM).
    """
    runners = sums.index
    idx = _resamples(len(runners), n_boot, seed)
    with np.errstate(invalid="ignore", divide="ignore"):
        pooled = sums.to_numpy(float)[idx].sum(axis=1) / counts.to_numpy(float)[idx].sum(axis=1)
    means = sums / counts
    tail = 100 * (1 - level) / 2
    rows = []
    for model, ref in pairs:
        a, b = sums.columns.get_loc(model), sums.columns.get_loc(ref)
        with np.errstate(invalid="ignore", divide="ignore"):
            boot = pooled[:, a] / pooled[:, b]
        low, high = np.nanpercentile(boot, [tail, 100 - tail])
        diff = (means[model] - means[ref]).to_numpy(float)
        diff = diff[np.isfinite(diff)]
        better, worse = int((diff < 0).sum()), int((diff > 0).sum())
        sign_p = stats.binomtest(better, better + worse, 0.5).pvalue if better + worse else 1.0
        wil_p = (float(stats.wilcoxon(diff).pvalue) if len(diff) >= 2 and np.any(diff != 0)
                 else 1.0)
        verdict = "better" if high < 1 else "worse" if low > 1 else "indistinguishable"
        rows.append({"model": model, "reference": ref,
                     "ratio": float((sums[model].sum() / counts[model].sum())
                                    / (sums[ref].sum() / counts[ref].sum())),
                     "ci_low": float(low), "ci_high": float(high), "n_runners": len(runners),
                     "n_better": better, "n_worse": worse, "sign_p": float(sign_p),
                     "wilcoxon_p": wil_p, "verdict": verdict})
    return pd.DataFrame(rows, columns=["model", "reference", "ratio", "ci_low", "ci_high",
                                       "n_runners", "n_better", "n_worse", "sign_p",
                                       "wilcoxon_p", "verdict"])


def runner_bootstrap_share(hits: pd.Series, counts: pd.Series, n_boot: int = N_BOOTSTRAP,
                           level: float = 0.95, seed: int = 0) -> dict:
    """A pooled share (hits / counts over runners) with its runner-level interval.

    Returns ``{"share", "ci_low", "ci_high", "runner_min", "runner_max", "n_runners"}``.
    """
    h, n = hits.to_numpy(float), counts.to_numpy(float)
    idx = _resamples(len(h), n_boot, seed)
    boot = h[idx].sum(axis=1) / n[idx].sum(axis=1)
    tail = 100 * (1 - level) / 2
    low, high = np.percentile(boot, [tail, 100 - tail])
    per_runner = h / n
    return {"share": float(h.sum() / n.sum()), "ci_low": float(low), "ci_high": float(high),
            "runner_min": float(per_runner.min()), "runner_max": float(per_runner.max()),
            "n_runners": len(h)}
