"""Are generated runners as varied as real ones, and hard to tell from them?

Stateless checks of a set of synthesised cycles against real held-out
strides (each shape (n, N, 72), row ``o`` of one the synthetic counterpart of
row ``o`` of the other, e.g. ``validate(..., sample_seed=s).samples``), each
returning a tidy DataFrame:

- :func:`c2st`: a classifier two-sample test (Lopez-Paz & Oquab 2017): a
  random forest on the first principal components tries to tell real from
  synthetic under runner-grouped cross-validation; 0.5 is indistinguishable;
- :func:`nearest_distance_ratio`: each synthetic cycle's distance to the
  nearest real stride of another runner, over the same distance for the real
  stride it stands for; near 1 the samples are as new as a new runner, far
  below 1 they copy training runners;
- :func:`spread_ratio`: per curve sample, the SD of the synthetic set around
  its own speed trend over the real set's; 1 is as varied as real runners;
- :func:`energy_test`: the energy distance (Szekely & Rizzo 2004) between
  the two sets in PC space, with a permutation p-value.

Ratios carry a runner-level bootstrap interval (runners resampled with their
strides).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["c2st", "nearest_distance_ratio", "spread_ratio", "energy_test"]


def _flat(*sets) -> list[np.ndarray]:
    out = [np.asarray(s, dtype=float).reshape(len(s), -1) for s in sets]
    if len({a.shape[1] for a in out}) != 1:
        raise ValueError(f"sets of shapes {[np.shape(s) for s in sets]}; expected cycles of "
                         "one shape (n, N, 72)")
    for a in out:
        if len(a) < 2 or not np.isfinite(a).all():
            raise ValueError("each set needs at least 2 finite cycles")
    return out


def _pc_scores(reference: np.ndarray, *others: np.ndarray, n_components: int):
    """Scores of the sets on the first principal components of ``reference``."""
    from sklearn.decomposition import PCA

    k = int(min(n_components, len(reference) - 1, reference.shape[1]))
    pca = PCA(n_components=k, svd_solver="full").fit(reference)
    return [pca.transform(reference)] + [pca.transform(o) for o in others]


def _runner_interval(values: np.ndarray, groups, stat, n_boot: int, seed: int):
    """Percentile 95 % interval of ``stat`` over runners resampled with replacement."""
    rng = np.random.default_rng(seed)
    codes = np.unique(np.asarray(groups), return_inverse=True)[1]
    rows = [np.flatnonzero(codes == g) for g in range(codes.max() + 1)]
    boot = [stat(values[np.concatenate([rows[i] for i in
                                        rng.integers(len(rows), size=len(rows))])])
            for _ in range(n_boot)]
    return tuple(float(q) for q in np.nanpercentile(boot, [2.5, 97.5]))


def c2st(real, synthetic, groups, *, n_components: int = 10, n_splits: int = 6,
         n_estimators: int = 300, random_state: int = 0) -> pd.DataFrame:
    """Classifier two-sample test: how well a random forest tells real from synthetic.

    Parameters
    ----------
    real, synthetic : array_like, shape (n, N, 72) and (m, N, 72)
    groups : array_like, shape (n + m,)
        Runner of each row of ``real`` then ``synthetic`` (a synthetic cycle
        takes the runner whose inputs it was made for): the folds never split
        a runner, so the classifier cannot win by recognising one.
    n_components : int
        Principal components of the pooled cycles the forest sees (fitted on
        each training fold).
    n_splits : int
        Folds of ``GroupKFold`` (at most the number of runners).

    Returns
    -------
    DataFrame, one row
        ``accuracy`` (held-out, pooled over folds; 0.5 is chance),
        ``fold_sd``, ``n_real``, ``n_synthetic``, ``n_components``, ``n_splits``.
    """
    from sklearn.decomposition import PCA
    from sklearn.ensemble import RandomForestClassifier
    from sklearn.model_selection import GroupKFold
    from sklearn.pipeline import make_pipeline

    R, S = _flat(real, synthetic)
    X = np.vstack([R, S])
    y = np.r_[np.zeros(len(R)), np.ones(len(S))]
    groups = np.asarray(groups)
    if len(groups) != len(X):
        raise ValueError(f"{len(groups)} groups for {len(X)} cycles; expected one per row of "
                         "real then synthetic")
    splits = int(min(n_splits, len(np.unique(groups))))
    if splits < 2:
        raise ValueError("c2st needs cycles of at least 2 runners (groups)")
    right = np.zeros(len(X), bool)
    per_fold = []
    for train, test in GroupKFold(n_splits=splits).split(X, y, groups):
        k = int(min(n_components, len(train) - 1))
        clf = make_pipeline(PCA(n_components=k, svd_solver="full"),
                            RandomForestClassifier(n_estimators=n_estimators,
                                                   random_state=random_state, n_jobs=1))
        clf.fit(X[train], y[train])
        right[test] = clf.predict(X[test]) == y[test]
        per_fold.append(right[test].mean())
    return pd.DataFrame([{"accuracy": float(right.mean()), "fold_sd": float(np.std(per_fold)),
                          "n_real": len(R), "n_synthetic": len(S),
                          "n_components": int(n_components), "n_splits": splits}])


def nearest_distance_ratio(real, synthetic, groups, *, n_components: int = 10,
                           n_boot: int = 2000, seed: int = 0) -> pd.DataFrame:
    """Distance to the nearest real stride of another runner: synthetic over real.

    Row ``o`` of ``synthetic`` stands for row ``o`` of ``real`` (same runner's
    inputs, e.g. a held-out observation and its sampled individual); both are
    compared with the real strides of every *other* runner (the training set
    of leave-one-runner-out), in the real set's first principal components.

    Returns
    -------
    DataFrame, one row
        ``median_ratio`` (per observation ``d_synthetic / d_real``),
        ``ci_low``, ``ci_high`` (runner bootstrap of the median), ``share_below_0.5``,
        ``n``.
    """
    R, S = _flat(real, synthetic)
    groups = np.asarray(groups)
    if len(R) != len(S) or len(groups) != len(R):
        raise ValueError(f"real {len(R)}, synthetic {len(S)}, groups {len(groups)}; expected "
                         "one synthetic cycle and one runner per real stride")
    zr, zs = _pc_scores(R, S, n_components=n_components)
    ratio = np.empty(len(R))
    for o in range(len(R)):
        others = zr[groups != groups[o]]
        d_real = np.linalg.norm(others - zr[o], axis=1).min()
        d_syn = np.linalg.norm(others - zs[o], axis=1).min()
        ratio[o] = d_syn / d_real if d_real > 0 else np.nan
    lo, hi = _runner_interval(ratio, groups, np.nanmedian, n_boot, seed)
    return pd.DataFrame([{"median_ratio": float(np.nanmedian(ratio)), "ci_low": lo,
                          "ci_high": hi, "share_below_0.5": float(np.nanmean(ratio < 0.5)),
                          "n": len(R)}])


def _trend_residual_sd(X: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """SD (ddof = 2) of each column around its least-squares line on speed (ddof = 1 around
    its mean when every speed is the same)."""
    # The line's closed form: thousands of bootstrap resamples call this (lstsq is 30x slower).
    r = X - X.mean(axis=0)
    s = speed - speed.mean()
    moving = np.ptp(speed) > 0
    if moving:
        r = r - np.outer(s, s @ r / (s @ s))
    return np.sqrt((r ** 2).sum(axis=0) / max(len(X) - 1 - moving, 1))


def spread_ratio(real, synthetic, speed, groups, cells=None, *, tolerance: float = 0.3,
                 n_boot: int = 2000, seed: int = 0) -> pd.DataFrame:
    """Spread around the speed trend, synthetic over real, per curve sample.

    Each set's cycles are regressed on speed (a line, per curve sample); the
    ratio is the synthetic residual SD over the real one.  Row ``o`` of both
    sets has speed ``speed[o]`` and runner ``groups[o]``.

    Parameters
    ----------
    cells : array_like of bool, shape (N, 72) or (72,), optional
        The curve samples to compare (e.g. the moving angles); default all
        with a real spread.
    tolerance : float
        ``share_within`` counts ratios within ``1 +- tolerance``.

    Returns
    -------
    DataFrame, one row
        ``median_ratio``, ``ci_low``, ``ci_high`` (runner bootstrap),
        ``share_within`` (of the cells), ``n_cells``.
    """
    R, S = _flat(real, synthetic)
    speed = np.asarray(speed, dtype=float)
    groups = np.asarray(groups)
    if not (len(R) == len(S) == len(speed) == len(groups)):
        raise ValueError("real, synthetic, speed and groups need one row per observation")
    shape = np.shape(real)[1:]
    mask = np.ones(shape, bool) if cells is None else np.broadcast_to(np.asarray(cells, bool),
                                                                      shape)
    mask = mask.reshape(-1)

    def median(rows):
        sd_r = _trend_residual_sd(R[rows][:, mask], speed[rows])
        sd_s = _trend_residual_sd(S[rows][:, mask], speed[rows])
        ok = sd_r > 0
        return np.median(sd_s[ok] / sd_r[ok])

    sd_r = _trend_residual_sd(R[:, mask], speed)
    sd_s = _trend_residual_sd(S[:, mask], speed)
    ok = sd_r > 0
    ratio = sd_s[ok] / sd_r[ok]
    lo, hi = _runner_interval(np.arange(len(R)), groups, median, n_boot, seed)
    return pd.DataFrame([{"median_ratio": float(np.median(ratio)), "ci_low": lo, "ci_high": hi,
                          "share_within": float(np.mean(np.abs(ratio - 1) <= tolerance)),
                          "n_cells": int(ok.sum())}])


def _energy(Z: np.ndarray, n: int) -> float:
    """Energy distance of rows ``Z[:n]`` and ``Z[n:]`` from their pairwise distances."""
    from scipy.spatial.distance import cdist

    A, B = Z[:n], Z[n:]
    return float(2 * cdist(A, B).mean() - cdist(A, A).mean() - cdist(B, B).mean())


def energy_test(real, synthetic, groups=None, *, n_components: int = 10,
                n_permutations: int = 999, seed: int = 0) -> pd.DataFrame:
    """Energy distance between the two sets in the real set's PC space, with a p-value.

    ``E = 2 E|X - Y| - E|X - X'| - E|Y - Y'|`` (V-statistic; 0 when the
    distributions are equal), and the share of ``n_permutations`` random
    relabellings of the pooled cycles with a distance at least as large
    (the observed labelling counted as one of them).

    Parameters
    ----------
    groups : array_like, shape (n,), optional
        Runner of each row, when row ``o`` of ``synthetic`` stands for row ``o``
        of ``real``: a relabelling then swaps a whole runner's real and synthetic
        rows or none (strides of one runner are not independent, so swapping
        single rows would make the p-value too small); default single rows.

    Returns
    -------
    DataFrame, one row
        ``energy_distance``, ``p_value``, ``n_permutations``, ``n_components``.
    """
    R, S = _flat(real, synthetic)
    zr, zs = _pc_scores(R, S, n_components=n_components)
    Z = np.vstack([zr, zs])
    n = len(R)
    observed = _energy(Z, n)
    rng = np.random.default_rng(seed)
    if groups is None:
        def relabel():
            return Z[rng.permutation(len(Z))]
    else:
        codes = np.unique(np.asarray(groups), return_inverse=True)[1]
        if len(codes) != n or len(S) != n:
            raise ValueError("groups= needs one synthetic cycle and one runner per real stride")

        def relabel():
            swap = (rng.random(codes.max() + 1) < 0.5)[codes]
            return np.vstack([np.where(swap[:, None], zs, zr), np.where(swap[:, None], zr, zs)])
    exceed = sum(_energy(relabel(), n) >= observed for _ in range(int(n_permutations)))
    return pd.DataFrame([{"energy_distance": observed,
                          "p_value": (exceed + 1) / (int(n_permutations) + 1),
                          "n_permutations": int(n_permutations),
                          "n_components": zr.shape[1]}])
