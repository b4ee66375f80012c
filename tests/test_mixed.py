"""MixedEffectsRegression: within-runner effects vs statsmodels, ridge vs scikit-learn, CV by refits."""

import numpy as np
import pandas as pd
import pytest
import statsmodels.formula.api as smf
from numpy.testing import assert_allclose
from sklearn.linear_model import Ridge

from biomotion import MixedEffectsRegression
from biomotion.model._mixed import runner_level


def _cohort(rng, n_runners=12, n_trials=4, n_out=3, confound=0.0, noise=0.1):
    """Runners x speeds; runner-level height; y = 1 + 0.8 v + 2 (h - 1.75) + u_i + e."""
    runner = np.repeat(np.arange(n_runners), n_trials)
    u = rng.normal(0, 1.0, (n_runners, n_out))
    height = rng.normal(1.75, 0.07, n_runners)
    # confound > 0: runners with a large u run faster (biases a pooled slope)
    base_speed = 3.5 + confound * u[:, 0]
    speed = base_speed[runner] + np.tile(np.linspace(-1, 1, n_trials), n_runners)
    X = np.column_stack([height[runner], speed])
    Y = (1.0 + 0.8 * speed[:, None] + 2.0 * (height[runner, None] - 1.75) + u[runner]
         + rng.normal(0, noise, (len(runner), n_out)))
    return X, Y, runner


def test_runner_level_columns(rng):
    X, _, runner = _cohort(rng)
    assert runner_level(X, runner).tolist() == [True, False]
    X[:, 0] = np.nan  # unknown for everyone: still runner-level
    assert runner_level(X, runner).tolist() == [True, False]


def test_within_slope_matches_fixed_effects_ols(rng):
    """beta is the slope of OLS with one dummy per runner (statsmodels), even when confounded."""
    X, Y, runner = _cohort(rng, confound=0.8)
    model = MixedEffectsRegression(penalties=(np.inf,)).fit(X, Y, runner)
    sd = X[:, 1].std()
    for j in range(Y.shape[1]):
        df = pd.DataFrame({"y": Y[:, j], "v": X[:, 1], "runner": runner})
        fe = smf.ols("y ~ v + C(runner)", df).fit().params["v"]
        assert_allclose(model.coef_within_[0, j] / sd, fe, rtol=1e-10)
    # the pooled slope is biased by the confounding; the within slope is not
    pooled = np.polyfit(X[:, 1], Y[:, 0], 1)[0]
    assert abs(model.coef_within_[0, 0] / sd - 0.8) < 0.05 < abs(pooled - 0.8)


def test_runner_ridge_matches_sklearn_on_runner_intercepts(rng):
    X, Y, runner = _cohort(rng)
    lam = 3.0
    model = MixedEffectsRegression(penalties=(lam,)).fit(X, Y, runner)
    beta = model.coef_within_[0] / X[:, 1].std()
    r = np.array([(Y[runner == g] - np.outer(X[runner == g, 1] - X[:, 1].mean(), beta)).mean(0)
                  for g in range(12)])
    h = X[::4, 0]
    z = (h - h.mean()) / h.std()
    ref = Ridge(alpha=lam).fit(z[:, None], r)
    assert_allclose(model.coef_runner_[0], ref.coef_[:, 0], rtol=1e-10)
    assert_allclose(model.intercept_, ref.intercept_, rtol=1e-10)
    new = np.array([[1.80, 4.0]])
    expect = ref.predict([[(1.80 - h.mean()) / h.std()]]) + (4.0 - X[:, 1].mean()) * beta
    assert_allclose(model.predict(new), expect, rtol=1e-10)


def test_cross_validation_equals_explicit_refits(rng):
    """The Gram-matrix CV error and residuals equal refitting without each runner."""
    X, Y, runner = _cohort(rng, n_runners=8, n_out=5, noise=0.5)
    penalties, degrees = (0.0, 1.0, np.inf), (1, 2)
    flip = {"negate": lambda A: -A}
    mask = np.ones(Y.shape, bool)
    mask[runner >= 5, 3:] = False  # a second "cohort" without the last two outputs
    Yfilled = np.where(mask, Y, 0.0)
    model = MixedEffectsRegression(penalties, degrees).fit(X, Yfilled, runner, transforms=flip,
                                                           mask=mask)
    for a, transform in enumerate((lambda A: A, flip["negate"])):
        for b, d in enumerate(degrees):
            for c, p in enumerate(penalties):
                err = 0.0
                for g in range(8):
                    tr, te = runner != g, runner == g
                    one = MixedEffectsRegression((p,), (d,)).fit(X[tr], transform(Yfilled[tr]),
                                                                 runner[tr])
                    diff = (one.predict(X[te]) - Yfilled[te])[mask[te]]
                    err += (diff**2).sum()
                assert_allclose(model.cv_table_[a, b, c], err / mask.sum(), rtol=1e-8)
    assert model.transform_ == "none"  # negating the outputs never helps
    a = (0, degrees.index(model.degree_), penalties.index(model.penalty_))
    assert model.cv_table_[a] == np.nanmin(model.cv_table_)
    assert np.isnan(model.cv_residuals_[~mask]).all()
    g = 3
    one = MixedEffectsRegression((model.penalty_,), (model.degree_,)).fit(
        X[runner != g], Yfilled[runner != g], runner[runner != g])
    assert_allclose(model.cv_residuals_[runner == g], Y[runner == g] - one.predict(X[runner == g]),
                    rtol=1e-8, atol=1e-10)


def test_cv_shrinks_an_input_that_only_names_the_runner(rng):
    """Height with no effect: CV drops it (large penalty); with a strong effect it keeps it."""
    X, Y, runner = _cohort(rng, n_runners=10, noise=0.3)
    Y_no = Y - 2.0 * (X[:, [0]] - 1.75)
    assert MixedEffectsRegression().fit(X, Y_no, runner).penalty_ >= 30
    Y_strong = Y_no + 60.0 * (X[:, [0]] - 1.75)
    strong = MixedEffectsRegression().fit(X, Y_strong, runner)
    assert strong.penalty_ <= 3


def test_missing_runner_inputs_are_filled_with_the_mean(rng):
    X, Y, runner = _cohort(rng)
    X[runner < 3, 0] = np.nan
    model = MixedEffectsRegression(penalties=(1.0,)).fit(X, Y, runner)
    assert_allclose(model.fill_[0], np.nanmean(X[runner >= 3, 0][::4]))
    assert np.isfinite(model.predict([[np.nan, 3.0]])).all()


def test_few_runners_skip_cv(rng):
    X, Y, runner = _cohort(rng, n_runners=3)
    model = MixedEffectsRegression().fit(X, Y, runner)
    assert model.penalty_ == np.inf and model.degree_ == 1 and model.cv_residuals_ is None


def test_errors(rng):
    X, Y, runner = _cohort(rng)
    with pytest.raises(ValueError, match="one common n"):
        MixedEffectsRegression().fit(X[:-1], Y, runner)
    with pytest.raises(ValueError, match="non-negative penalties"):
        MixedEffectsRegression(penalties=(-1.0,)).fit(X, Y, runner)
    with pytest.raises(ValueError, match="degrees >= 1"):
        MixedEffectsRegression(degrees=(0,)).fit(X, Y, runner)
    bad = Y.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="fill unmeasured cells"):
        MixedEffectsRegression().fit(X, bad, runner)
    Xbad = X.copy()
    Xbad[0, 1] = np.nan
    with pytest.raises(ValueError, match="trial-level input"):
        MixedEffectsRegression().fit(Xbad, Y, runner)
    with pytest.raises(ValueError, match="mask"):
        MixedEffectsRegression().fit(X, Y, runner, mask=np.ones((2, 2), bool))


def test_polynomial_form_reproduces_the_predictions(rng):
    X, Y, runner = _cohort(rng, noise=0.5)
    X = np.column_stack([X, rng.normal(size=len(X))])  # a second within-runner input
    model = MixedEffectsRegression(penalties=(1.0,), degrees=(2,)).fit(X, Y, runner)
    c, L, Q = model.polynomial()
    new = np.column_stack([rng.normal(1.75, 0.1, 6), rng.uniform(2, 5, 6), rng.normal(size=6)])
    assert_allclose(c + new @ L + new**2 @ Q, model.predict(new), rtol=1e-9, atol=1e-9)
    assert (Q[0] == 0).all()  # height is runner-level: linear only
