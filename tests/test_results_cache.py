"""ValidationResults computes its statistics once: the same figures as selecting every
(metric, model) afresh with pandas, memoised per results object, never shared mutably."""

import warnings

import numpy as np
import pandas as pd
import pytest

import biomotion as bm
from biomotion.evaluation._results import _METRICS

from _cohorts import synthetic


def reference_values(res, model, table, column, subset):
    """The selection as it was written before the memo (one pandas mask per call)."""
    df = res.per_observation if table == "obs" else res.per_curve
    rows = df["model"] == model
    if column not in df:
        return pd.Series(dtype=float)
    if subset in ("angle", "translation"):
        rows &= df["kind"] == subset
    elif subset == "moving":
        rows &= (df["kind"] == "angle") & df["moving"]
    elif subset == "flat":
        rows &= (df["kind"] == "angle") & ~df["moving"]
    elif subset is not None and subset.startswith("group:"):
        rows &= (df["kind"] == "angle") & df["moving"] & (df["group"] == subset[6:])
    return df.loc[rows, column]


def reference_stats(res):
    """stats() as it was computed before the memo."""
    rows = []
    for key, _, table, column, subset in _METRICS:
        for model in res.models:
            v = reference_values(res, model, table, column, subset).to_numpy(float)
            v = v[np.isfinite(v)]
            if v.size == 0:
                row = {"n": 0, "mean": np.nan, "sd": np.nan, "p5": np.nan, "p95": np.nan}
            else:
                row = {"n": int(v.size), "mean": float(v.mean()),
                       "sd": float(v.std(ddof=1)) if v.size > 1 else np.nan,
                       "p5": float(np.percentile(v, 5)), "p95": float(np.percentile(v, 95))}
            rows.append({"metric": key, "model": model, **row})
    return pd.DataFrame(rows)


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """A seeded small validation (the paper preset and a baseline-rich loso), and the same
    read back from its file (Arrow string columns, as the app's stored runs)."""
    obs = synthetic(n_subjects=5, noise=0.5, style=0.5, seed=4)
    W = obs.W.copy()  # a few nearly flat angles (SD well under 1 deg), reported apart
    W[:, :, 10:14] = 5.0 + 0.1 * np.random.default_rng(4).standard_normal(W[:, :, 10:14].shape)
    obs = bm.Observations(W, obs.meta)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # held-out speeds may lie outside a fold
        res = bm.validate(obs, "loso", preset="paper",
                          generator_params={"pa_iterations": 30, "random_state": 3})
    back = bm.load_validation(bm.save_validation(res, tmp_path_factory.mktemp("v") / "v.npz"))
    return res, back


@pytest.mark.parametrize("which", [0, 1], ids=["computed", "read back"])
def test_stats_equal_the_selection_made_afresh(results, which):
    res = results[which]
    assert res.flat_variables and (res.per_curve["kind"] == "translation").any()
    pd.testing.assert_frame_equal(res.stats(), reference_stats(res), check_exact=True)
    for key, _, table, column, subset in _METRICS:
        for model in res.models:
            pd.testing.assert_series_equal(res._values(model, table, column, subset),
                                           reference_values(res, model, table, column,
                                                            subset), check_exact=True)


def test_comparisons_and_histograms_use_the_same_rows(results):
    res = results[1]
    for metric in ("rmse_per_curve_deg", "sem_per_curve_deg_flat", "rmse_deg_knee"):
        spec = {k: rest for k, _, *rest in _METRICS}[metric]
        frame = res.per_curve
        parts = {m: frame.loc[reference_values(res, m, *spec).index] for m in res.models}
        by_runner = {m: p.groupby("subject", sort=False)[spec[1]] for m, p in parts.items()}
        sums = pd.DataFrame({m: g.sum() for m, g in by_runner.items()})
        counts = pd.DataFrame({m: g.count() for m, g in by_runner.items()})
        got = res.comparisons(metric, n_boot=200)
        pairs = list(zip(got["model"], got["reference"]))
        expected = bm.paired_ratios(sums, counts, pairs, 200, 0.95, 0).assign(metric=metric)
        pd.testing.assert_frame_equal(got, expected, check_exact=True)
    sem = res.histogram("sem", bins=7, curves="flat")
    pooled = np.concatenate([reference_values(res, m, "curve", "sem", "flat").to_numpy(float)
                             for m in res.models])
    assert sem["count"].sum() == np.isfinite(pooled).sum()


def test_stats_computed_once_and_handed_out_as_copies(results, monkeypatch):
    res = results[0]
    first = res.stats()
    calls = []
    monkeypatch.setattr(type(res), "_values", lambda *a: calls.append(a))
    first.loc[:, "mean"] = -1.0  # a caller's copy: the memo is untouched
    again = res.stats()
    assert not calls, "stats() selected the rows again"
    assert again is not first and (again["mean"] != -1.0).any()
    pd.testing.assert_frame_equal(again, reference_stats(res), check_exact=True)
    assert res.table("rmse_per_curve_deg").loc["generator", "mean"] == pytest.approx(
        again.set_index(["metric", "model"]).loc[("rmse_per_curve_deg", "generator"), "mean"],
        rel=0, abs=0)
