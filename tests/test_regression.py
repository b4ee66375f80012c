"""ScoreRegression: PLS vs scikit-learn, component choice, gender ANOVA vs statsmodels."""

import numpy as np
import pandas as pd
import pytest
import statsmodels.formula.api as smf
from numpy.testing import assert_allclose
from sklearn.cross_decomposition import PLSRegression
from sklearn.model_selection import LeaveOneGroupOut, LeaveOneOut, cross_val_predict
from statsmodels.stats.anova import anova_lm

from biomotion import (BioMotionGenerator, NotFittedError, ScoreRegression, gender_anova,
                       gender_tests, grouped_pls_r2, loo_pls_r2)


def _inputs(rng, n=40):
    """age, height, weight, speed with the correlations of a real cohort."""
    height = rng.normal(1.72, 0.08, n)
    weight = 22 * height**2 + rng.normal(0, 5, n)
    return np.column_stack([rng.uniform(20, 50, n), height, weight, rng.uniform(2.5, 5, n)])


def _sklearn_loo_r2(X, y, K):
    ss = np.sum((y - y.mean()) ** 2)
    means = np.array([np.delete(y, i).mean() for i in range(len(y))])
    out = [1 - np.sum((y - means) ** 2) / ss]
    for k in range(1, K + 1):
        pred = cross_val_predict(PLSRegression(k, scale=True), X, y, cv=LeaveOneOut()).ravel()
        out.append(1 - np.sum((y - pred) ** 2) / ss)
    return np.array(out)


def test_loo_curves_equal_refitting_sklearn(rng):
    X = _inputs(rng, n=25)
    Y = np.column_stack([X @ [0.1, 30, 0.2, 4] + rng.normal(0, 2, 25), rng.normal(0, 3, 25)])
    X[:, 0] = np.round(X[:, 0])
    X[3:, 0] = X[3, 0]  # age constant in most folds: scikit-learn's std = 1 rule
    ours = loo_pls_r2(X, Y, 4)
    for j in range(2):
        assert_allclose(ours[j], _sklearn_loo_r2(X, Y[:, j], 4), atol=1e-9)


def test_grouped_curves_equal_refitting_sklearn(rng):
    X = _inputs(rng, n=30)
    groups = np.repeat(np.arange(6), 5)  # 6 runners x 5 trials
    Y = np.column_stack([X @ [0.1, 30, 0.2, 4] + rng.normal(0, 2, 30), rng.normal(0, 3, 30)])
    ours = grouped_pls_r2(X, Y, groups, 4)
    for j in range(2):
        y = Y[:, j]
        ss = np.sum((y - y.mean()) ** 2)
        means = np.array([y[groups != g].mean() for g in groups])
        want = [1 - np.sum((y - means) ** 2) / ss]
        for k in range(1, 5):
            pred = cross_val_predict(PLSRegression(k, scale=True), X, y, groups=groups,
                                     cv=LeaveOneGroupOut()).ravel()
            want.append(1 - np.sum((y - pred) ** 2) / ss)
        assert_allclose(ours[j], want, atol=1e-9)


def test_subject_grouped_choice_ignores_runner_identity(rng):
    """A score that only follows runners' heights (6 runners) looks predictable
    leave-one-out, not leave-one-runner-out."""
    runners = np.repeat(np.arange(6), 6)
    height = rng.normal(1.75, 0.07, 6)[runners]
    X = np.column_stack([height, rng.uniform(2, 5, 36)])
    style = rng.normal(0, 1, 6)[runners]  # a personal style, unrelated to the inputs
    y = (style + rng.normal(0, 0.1, 36))[:, None]
    loo = ScoreRegression().fit(X, None, y)
    grouped = ScoreRegression(cv="group").fit(X, None, y, groups=runners)
    assert loo.r2_curves_[0, 1] > grouped.r2_curves_[0, 1]
    assert grouped.n_pls_components_[0] == 0
    with pytest.raises(ValueError, match="needs groups"):
        ScoreRegression(cv="group").fit(X, None, y)
    with pytest.raises(ValueError, match="pls_cv='x'"):
        BioMotionGenerator(regression="pls", pls_cv="x").fit(_tiny_observations(rng))


def test_input_selection_keeps_the_informative_input(rng):
    runners = np.repeat(np.arange(8), 4)
    height = rng.normal(1.75, 0.07, 8)[runners]
    weight = 22 * height**2 + rng.normal(0, 4, 8)[runners]
    speed = rng.uniform(2, 5, 32)
    X = np.column_stack([height, weight, speed])
    y = (3 * speed + rng.normal(0, 0.3, 32))[:, None]  # speed only
    reg = ScoreRegression(cv="group", select_inputs=True).fit(X, None, y, groups=runners)
    assert reg.inputs_used_.tolist() == [[False, False, True]]
    assert reg.B_[0, :2].tolist() == [0.0, 0.0] and reg.B_[0, 2] == pytest.approx(3, abs=0.2)
    plain = ScoreRegression(cv="group").fit(X, None, y, groups=runners)
    assert plain.inputs_used_[0].all()


def _tiny_observations(rng):
    from biomotion import Observations

    meta = pd.DataFrame({"subject": [f"S{i // 2}" for i in range(8)], "trial": list("ab") * 4,
                         "sex": ["M", "F"] * 4, "age": 30.0, "height_m": rng.normal(1.7, 0.05, 8),
                         "weight_kg": 70.0, "speed_m_s": [3.0, 4.0] * 4,
                         "stride_duration_s": 0.7})
    return Observations(rng.standard_normal((8, 5, 72)), meta)


def test_coefficients_and_predictions_match_sklearn(rng):
    X = _inputs(rng)
    g = (rng.random(40) < 0.5).astype(float)
    Y = np.column_stack([X @ [0.2, 50, 0.3, 6] + rng.normal(0, 1, 40),
                         X @ [0.0, -20, 0.1, 3] + rng.normal(0, 1, 40)])
    X_before, Y_before = X.copy(), Y.copy()
    reg = ScoreRegression(alpha=1e-12).fit(X, g, Y)  # gender never significant
    for j, k in enumerate(reg.n_pls_components_):
        assert k >= 1
        pls = PLSRegression(int(k), scale=True).fit(X, Y[:, j])
        assert_allclose(reg.B_[j], np.ravel(pls.coef_), rtol=1e-10)
        assert_allclose(reg.predict(X, g)[:, j], pls.predict(X).ravel(), rtol=1e-10)
    # eq. (6): alpha_hat = [a - B X0] + [B b] [X gender] (+ Y0)
    manual = reg.intercept_ + reg.a_ - reg.B_ @ reg.x_mean_ + X @ reg.B_.T + np.outer(g, reg.b_)
    assert_allclose(reg.predict(X, g), manual, atol=1e-12)
    assert_allclose(X, X_before)
    assert_allclose(Y, Y_before)


def test_component_choice_known_answers(rng):
    n = 60
    z = rng.standard_normal(n)
    X = np.column_stack([z + rng.normal(0, 0.1, n), z + rng.normal(0, 0.1, n)])
    Y = np.column_stack([3 * z + rng.normal(0, 0.5, n),  # one latent of the two inputs
                         rng.standard_normal(n),  # pure noise
                         X @ [6.0, -4.0] + rng.normal(0, 0.1, n)])  # needs both directions
    reg = ScoreRegression().fit(X, None, Y)
    assert reg.n_pls_components_.tolist() == [1, 0, 2]
    assert reg.r2_curves_.shape == (3, 3)
    assert_allclose(reg.B_[1], 0.0)
    capped = ScoreRegression(max_pls_components=1).fit(X, None, Y)
    assert capped.n_pls_components_.tolist() == [1, 0, 1]


def test_gender_anova_matches_statsmodels(rng):
    n = 50
    g = np.r_[np.zeros(30), np.ones(20)]
    E = rng.standard_normal((n, 3)) + np.outer(g, [0.0, 1.5, 0.3])
    ours = gender_anova(E, g)
    for j in range(3):
        df = pd.DataFrame({"E": E[:, j], "gender": g})
        ref = anova_lm(smf.ols("E ~ gender", data=df).fit(), typ=1)
        mine = ours[ours.component == j + 1].set_index("term")
        for term_ref, term in (("gender", "gender"), ("Residual", "Residual")):
            for col in ("df", "sum_sq", "mean_sq"):
                assert_allclose(mine.loc[term, col], ref.loc[term_ref, col], rtol=1e-10)
        assert_allclose(mine.loc["gender", "F"], ref.loc["gender", "F"], rtol=1e-10)
        assert_allclose(mine.loc["gender", "PR(>F)"], ref.loc["gender", "PR(>F)"], rtol=1e-8)


def test_gender_model_zeroed_unless_significant(rng):
    n = 60
    X = _inputs(rng, n)
    g = np.r_[np.zeros(30), np.ones(30)]
    Y = np.column_stack([rng.normal(0, 1, n) + 3 * g, rng.normal(0, 1, n)])
    Y -= Y.mean(axis=0)
    reg = ScoreRegression().fit(X, g, Y)
    p = reg.gender_pvalues_
    assert p[0] < 1e-6 and p[1] > 0.05
    assert reg.b_[1] == 0 and reg.a_[1] == 0
    E = Y - reg.intercept_ - (X - reg.x_mean_) @ reg.B_.T
    assert_allclose(reg.a_[0], E[g == 0, 0].mean(), atol=1e-12)
    assert_allclose(reg.b_[0], E[g == 1, 0].mean() - E[g == 0, 0].mean(), atol=1e-12)
    assert_allclose(reg.b_[0], 3.0, atol=0.8)
    table = reg.anova_table()
    assert list(table.columns) == ["PC", "term", "Df", "Sum Sq", "Mean Sq", "F value",
                                   "Pr(>F)", "signif"]
    assert table.term.tolist() == ["Gender", "Residuals"] * 2
    assert table.Df.tolist() == [1, n - 2, 1, n - 2]
    assert table.signif.tolist()[0] == "***" and table.signif.tolist()[2] == ""
    assert "PC" in reg.summary()


def test_single_sex_and_no_inputs(rng):
    Y = rng.standard_normal((20, 2))
    reg = ScoreRegression().fit(np.zeros((20, 0)), np.zeros(20), Y)
    assert reg.anova_.empty and np.all(reg.b_ == 0)
    assert reg.n_pls_components_.tolist() == [0, 0]
    assert_allclose(reg.predict(np.zeros((3, 0))), np.tile(Y.mean(axis=0), (3, 1)))


def test_errors(rng):
    with pytest.raises(NotFittedError, match=r"call ScoreRegression\.fit"):
        ScoreRegression().predict(np.zeros((1, 4)))
    X = _inputs(rng, 10)
    with pytest.raises(ValueError, match="coded 0 \\(man\\) or 1 \\(woman\\)"):
        ScoreRegression().fit(X, np.full(10, 2.0), rng.standard_normal((10, 2)))
    X[0, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        ScoreRegression().fit(X, None, rng.standard_normal((10, 2)))


# --------------------------------------------------------------------------- runner-level tests

def _runners(rng, effect, n_runners=18, trials=6, runner_sd=1.0, trial_sd=0.5, c=3):
    """Residual-like outcomes: runner intercepts + trial noise, sex of half the runners.

    ``effect`` (women minus men) is planted on the first column only.
    """
    g_runner = np.r_[np.zeros(n_runners // 2), np.ones(n_runners - n_runners // 2)]
    intercepts = rng.normal(0, runner_sd, (n_runners, c))
    intercepts[:, 0] += effect * g_runner
    groups = np.repeat([f"R{i:02d}" for i in range(n_runners)], trials)
    E = np.repeat(intercepts, trials, axis=0) + rng.normal(0, trial_sd, (n_runners * trials, c))
    return E, np.repeat(g_runner, trials), groups


def test_runner_level_test_matches_statsmodels_on_runner_means(rng):
    E, g, groups = _runners(rng, effect=1.5)
    table = gender_tests(E, g, groups, mixed=True)
    means = pd.DataFrame(E).groupby(groups).mean()
    sex = pd.Series(g).groupby(groups).first()
    for j in range(3):
        df = pd.DataFrame({"E": means[j].to_numpy(), "gender": sex.to_numpy()})
        ref = anova_lm(smf.ols("E ~ gender", data=df).fit(), typ=1)
        assert_allclose(table.F_runner[j], ref.loc["gender", "F"], rtol=1e-10)
        assert_allclose(table.p_runner[j], ref.loc["gender", "PR(>F)"], rtol=1e-8)
        assert table.df_runner[j] == 16 and table.df_trial[j] == 106
        # Balanced design: the MixedLM's REML estimate of the sex effect is the
        # difference of runner means, and its Wald z^2 the runner-level F.
        assert_allclose(table.b_mixed[j], table.b_runner[j], rtol=1e-6)
        mixed = smf.mixedlm("E ~ gender", pd.DataFrame({"E": E[:, j], "gender": g}),
                            groups=groups).fit(reml=True)
        assert_allclose(table.p_mixed[j], mixed.pvalues["gender"], rtol=1e-6)
        if mixed.cov_re.iloc[0, 0] > 0:
            assert_allclose(table.z_mixed[j] ** 2, table.F_runner[j], rtol=1e-3)
    # the planted between-runner effect is found at runner level, the others not
    assert table.p_runner[0] < 0.01 and table.p_mixed[0] < 0.01
    assert (table.p_runner[1:] > 0.05).all()
    assert (table.runner_icc > 0.6).all()  # a runner's trials are far from independent


def test_trial_level_test_is_too_liberal_when_sex_varies_between_runners():
    """No sex effect at all, 200 seeded cohorts: the runner-level test keeps its level."""
    trial, runner = [], []
    for seed in range(200):
        E, g, groups = _runners(np.random.default_rng(seed), effect=0.0, c=1)
        t = gender_tests(E, g, groups)
        trial.append(t.p_trial[0] < 0.05)
        runner.append(t.p_runner[0] < 0.05)
    assert np.mean(runner) < 0.10  # nominal 5 %
    assert np.mean(trial) > 0.40   # six trials per runner counted as six people


def test_gender_terms_follow_the_chosen_test(rng):
    E, g, groups = _runners(rng, effect=0.0, c=2, runner_sd=2.0)
    E[:, 1] += 3.0 * g  # a real, large effect on the second score
    X = _inputs(rng, len(E))
    by_trial = ScoreRegression(gender_test="trial").fit(X, g, E, groups)
    by_runner = ScoreRegression(gender_test="runner").fit(X, g, E, groups)
    table = by_runner.gender_table_
    assert_allclose(by_runner.gender_pvalues_, table.p_runner)
    assert_allclose(by_trial.gender_pvalues_, table.p_trial)
    assert np.array_equal(by_runner.b_ != 0, table.p_runner < 0.05)
    assert by_runner.b_[1] != 0
    assert "p runner" in by_runner.summary() and "runner level" in by_runner.summary()
    with pytest.raises(ValueError, match="needs groups"):
        ScoreRegression(gender_test="runner").fit(X, g, E)
    with pytest.raises(ValueError, match="gender_test='anova'"):
        ScoreRegression(gender_test="anova").fit(X, g, E, groups)
    bad = groups.copy()
    bad[0] = groups[-1]  # a man's trial filed under a woman
    with pytest.raises(ValueError, match="both sexes"):
        gender_tests(E, g, bad)


@pytest.mark.parametrize("scale", [True, False])
def test_pls_scaling_choice_matches_sklearn(rng, scale):
    X = _inputs(rng, n=30)
    Y = np.column_stack([X @ [0.1, 30, 0.2, 4] + rng.normal(0, 2, 30), rng.normal(0, 3, 30)])
    for j in range(2):
        ref = [1 - np.sum((Y[:, j] - np.array([np.delete(Y[:, j], i).mean()
                                               for i in range(30)])) ** 2)
               / np.sum((Y[:, j] - Y[:, j].mean()) ** 2)]
        for k in range(1, 5):
            pred = cross_val_predict(PLSRegression(k, scale=scale), X, Y[:, j],
                                     cv=LeaveOneOut()).ravel()
            ref.append(1 - np.sum((Y[:, j] - pred) ** 2) / np.sum((Y[:, j] - Y[:, j].mean()) ** 2))
        assert_allclose(loo_pls_r2(X, Y, 4, scale=scale)[j], ref, atol=1e-9)
    reg = ScoreRegression(scale=scale, max_pls_components=2).fit(X, None, Y)
    for j, k in enumerate(reg.n_pls_components_):
        if k:
            pls = PLSRegression(int(k), scale=scale).fit(X, Y[:, j])
            assert_allclose(reg.predict(X)[:, j], pls.predict(X).ravel(), rtol=1e-9)
    groups = np.repeat(np.arange(10), 3)
    ref = grouped_pls_r2(X, Y, groups, 2, scale=scale)
    pred = cross_val_predict(PLSRegression(2, scale=scale), X, Y[:, 0], groups=groups,
                             cv=LeaveOneGroupOut()).ravel()
    assert_allclose(ref[0, 2], 1 - np.sum((Y[:, 0] - pred) ** 2)
                    / np.sum((Y[:, 0] - Y[:, 0].mean()) ** 2), atol=1e-9)
