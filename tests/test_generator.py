"""BioMotionGenerator end to end on a seeded synthetic cohort with known structure."""

import warnings

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose
from sklearn.cross_decomposition import PLSRegression

from biomotion import (LEG_VARIABLES, VARIABLES, BioMotionGenerator, CohortError,
                       Cycle, ExtrapolationWarning, Motion, NotFittedError, Observations,
                       parallel_analysis)

from _cohorts import COHORT_SAMPLES as N, synthetic_cohort


@pytest.fixture(scope="module")
def cohort():
    return synthetic_cohort()


@pytest.fixture(scope="module")
def fitted(cohort):
    return BioMotionGenerator(regression="pls").fit(cohort)


INPUTS = dict(age=[30.0, 41.0], sex=["F", "M"], height_m=[1.66, 1.80], weight_kg=[60.0, 74.0],
              speed_m_s=[3.2, 4.1])


def test_end_to_end_known_structure(cohort, fitted):
    gen = fitted
    assert gen.n_components_ == 6  # the six planted modes
    assert gen.factors_ == ["age", "height_m", "weight_kg", "speed_m_s", "gender"]
    assert gen.notices_ == []
    assert gen.affine_coef_.shape == (5, N * 72)
    assert gen.pca_.explained_variance_ratio_.sum() > 0.9
    assert gen.parallel_.n_retained == 6
    # The generator reuses its PCA's spectrum; same answer as the stand-alone function.
    direct = parallel_analysis(cohort.W, n_iter=1000, random_state=0)
    assert direct.n_retained == 6
    assert_allclose(gen.parallel_.observed, direct.observed, rtol=1e-8, atol=1e-15)
    assert_allclose(gen.parallel_.random, direct.random, rtol=1e-12)
    again = BioMotionGenerator(regression="pls").fit(cohort, pa_reference=gen.parallel_)
    assert again.parallel_.random is gen.parallel_.random
    assert_allclose(again.affine_coef_, gen.affine_coef_, rtol=1e-12, atol=1e-12)
    # Sex was planted on one mode: the paper's trial-level ANOVA finds it on some PC.
    table = gen.gender_table()
    assert (table.p_trial < 0.05).any()
    # Gender terms follow the runner-level test by default (12 runners, strong
    # personal styles: it is not significant here), the trial level in the paper's preset.
    assert_allclose(gen.regression_.gender_pvalues_, table.p_runner)
    assert np.array_equal(gen.regression_.b_ != 0, table.p_runner < 0.05)
    paper = BioMotionGenerator.from_preset("paper").fit(cohort)
    assert np.array_equal(paper.regression_.b_ != 0, table.p_trial < 0.05)
    text = gen.summary()
    for part in ("retained PCs: 6", "PLS components per PC", "trial level", "runner level",
                 "gender terms (eq. 5) on"):
        assert part in text
    # Predictions reproduce the training means per speed (the model is unbiased).
    pred = gen.predict(cohort.meta)
    for v in (2.5, 4.5):
        sel = (cohort.meta.speed_m_s == v).to_numpy()
        err = np.abs(pred[sel].mean(axis=0) - cohort.W[sel].mean(axis=0))
        assert err.max() < 3.0
    # Stride duration: the planted log-linear model is recovered.
    dur = gen.predict_duration(cohort.meta)
    assert_allclose(dur, cohort.meta.stride_duration_s, rtol=0.02)
    assert np.all(pred[:, :, 63:] == 0.0)  # unobserved variables stay neutral


def test_affine_map_equals_stepwise_eq6(cohort, fitted):
    gen = fitted
    reg, pca = gen.regression_, gen.pca_
    meta = cohort.meta
    X = meta[["age", "height_m", "weight_kg", "speed_m_s"]].to_numpy(float)
    scores = pca.transform(cohort.W)  # training scores alpha
    new = pd.DataFrame(INPUTS)
    Xn = new[["age", "height_m", "weight_kg", "speed_m_s"]].to_numpy(float)
    gn = (new.sex == "F").to_numpy(float)
    alpha = np.zeros((2, pca.n_components_))
    for j, k in enumerate(reg.n_pls_components_):  # step 1: PLS per PC (scikit-learn)
        if k:
            alpha[:, j] = PLSRegression(int(k), scale=True).fit(X, scores[:, j]).predict(Xn).ravel()
        else:
            alpha[:, j] = scores[:, j].mean()
    alpha += reg.a_ + np.outer(gn, reg.b_)  # step 2: gender model, eq. (5)
    stepwise = pca.mean_.ravel() + alpha @ pca.components_  # eq. (2)
    assert_allclose(gen.predict(new).reshape(2, -1), stepwise, rtol=1e-10, atol=1e-9)
    assert_allclose(gen.predict_scores(new), alpha, rtol=1e-10, atol=1e-9)
    assert_allclose(reg.predict(Xn, gn), alpha, rtol=1e-10, atol=1e-9)
    buffer = np.empty((2, N * 72))
    d = gen.design(new)
    assert_allclose(gen.synthesize(d, out=buffer).reshape(2, -1), stepwise, rtol=1e-10,
                    atol=1e-9)
    assert_allclose(buffer, stepwise, rtol=1e-10, atol=1e-9)
    assert_allclose(gen.synthesize(d[:1])[0], gen.predict(new)[0], rtol=1e-12, atol=1e-12)


def test_inputs_unchanged_and_deterministic(cohort):
    W, meta = cohort.W.copy(), cohort.meta.copy()
    a = BioMotionGenerator(regression="pls", pa_iterations=200).fit(cohort)
    b = BioMotionGenerator(regression="pls", pa_iterations=200).fit(cohort)
    assert_allclose(cohort.W, W)
    pd.testing.assert_frame_equal(cohort.meta, meta)
    assert_allclose(a.affine_coef_, b.affine_coef_)


@pytest.mark.parametrize("regression", ["pls", "mixed"])
def test_only_fit_writes_fitted_state(cohort, regression):
    """A fitted generator is shared between the app's sessions: predicting, synthesising,
    summarising and writing must not change it (its caches are made in fit)."""
    gen = BioMotionGenerator(regression=regression, pa_iterations=50).fit(cohort)
    before = dict(gen.__dict__)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # far outside the training range on purpose
        for speed in (3.5, 11.0):
            gen.cycle(30, "F", 1.70, speed, weight_kg=60).to_motion(n_cycles=1)
            gen.predict({"age": 30, "sex": "M", "height_m": 1.8, "weight_kg": 80,
                         "speed_m_s": speed})
    gen.summary(), gen.band(), gen.predict_scores(INPUTS), gen.gender_table()
    assert gen.__dict__.keys() == before.keys()
    assert all(gen.__dict__[k] is v for k, v in before.items())
    # a refit decides the range-of-motion fast path (the training box) for its own map
    half = cohort.subset(np.arange(len(cohort) // 2))
    gen.fit(half)
    fresh = BioMotionGenerator(regression=regression, pa_iterations=50).fit(half)
    assert gen._box_safe == fresh._box_safe
    assert_allclose(gen.affine_coef_, fresh.affine_coef_)


def test_the_estimator_protocol_of_scikit_learn():
    from sklearn.base import clone

    gen = BioMotionGenerator.from_preset("paper", pa_iterations=30)
    copy = clone(gen)
    assert copy is not gen and copy.get_params() == gen.get_params()
    assert gen.get_params(deep=True) == gen.get_params(deep=False)
    assert repr(gen) == "BioMotionGenerator(gender_test='trial', pa_iterations=30, regression='pls')"
    assert repr(BioMotionGenerator()) == "BioMotionGenerator()"
    assert gen.set_params(alpha=0.01) is gen and gen.alpha == 0.01
    with pytest.raises(ValueError, match="Invalid parameter 'kaiser'"):
        gen.set_params(kaiser=3)


@pytest.mark.parametrize("kind,pattern,dropped", [
    ("one_sex", "gender does not vary in this cohort \\(only one sex\\)", "gender"),
    ("one_speed", "speed_m_s does not vary in this cohort", "speed_m_s"),
    ("no_age", "age is unknown for every observation", "age"),
])
def test_cohorts_lacking_a_factor_fit_with_a_notice(kind, pattern, dropped):
    if kind == "one_sex":
        obs = synthetic_cohort(n_subjects=8, sexes="F", seed=1)
    elif kind == "one_speed":
        obs = synthetic_cohort(n_subjects=24, speeds=(3.5,), seed=2)
    else:
        obs = synthetic_cohort(n_subjects=8, seed=3)
        obs = Observations(obs.W, obs.meta.assign(age=np.nan), obs.observed)
    with pytest.warns(UserWarning, match=pattern):
        gen = BioMotionGenerator(regression="pls", pa_iterations=200).fit(obs)
    assert dropped not in gen.factors_
    assert any(dropped.split("_")[0] in m for m in gen.notices_)
    assert_allclose(gen.affine_coef_[["age", "height_m", "weight_kg", "speed_m_s",
                                      "gender"].index(dropped)], 0.0)
    inputs = {k: v[0] for k, v in INPUTS.items()}
    inputs.update(speed_m_s=3.5, sex="F")
    if dropped == "age":
        inputs.pop("age")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        out = gen.predict(inputs)
    assert out.shape == (1, N, 72) and np.isfinite(out).all()
    assert "notice:" in gen.summary()
    if dropped == "age":  # unknown ages are accepted by a model without the factor
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ExtrapolationWarning)
            c = gen.cycle(age=None, sex="F", height_m=1.66, speed_m_s=3.5, weight_kg=60.0)
            assert_allclose(c.values, gen.cycle(float("nan"), "F", 1.66, 3.5, 60.0).values)


def test_unknown_sex_drops_the_gender_factor():
    obs = synthetic_cohort(n_subjects=8, seed=6)
    meta = obs.meta.copy()
    meta.loc[meta["subject"] == "S01", "sex"] = np.nan
    with pytest.warns(UserWarning, match="sex is unknown for 5 of 40 observations"):
        gen = BioMotionGenerator(regression="pls", pa_iterations=100).fit(Observations(obs.W, meta, obs.observed))
    assert "gender" not in gen.factors_
    assert_allclose(gen.affine_coef_[4], 0.0)
    # the unknown-sex rows can be predicted (validation does), a wrong code still fails
    inputs = meta[meta["subject"] == "S01"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        assert np.isfinite(gen.predict(inputs)).all()
        c = gen.cycle(age=30, sex=None, height_m=1.7, speed_m_s=3.5, weight_kg=65.0)
        assert_allclose(c.values, gen.cycle(30, "F", 1.7, 3.5, 65.0).values)
    with pytest.raises(ValueError, match="sex='X'"):
        gen.predict(inputs.assign(sex="X"))


def test_cohort_without_stride_durations_takes_calibrated_cadence():
    from biomotion.datasets._calibration import load_cycle_model

    obs = synthetic_cohort(n_subjects=8, seed=7)
    meta = obs.meta.assign(stride_duration_s=np.nan)
    with pytest.warns(UserWarning, match="no stride durations: cadence from the Hamner"):
        gen = BioMotionGenerator(regression="pls", pa_iterations=100).fit(Observations(obs.W, meta, obs.observed))
    inputs = {k: v[0] for k, v in INPUTS.items()}
    expected = 1 / load_cycle_model().stride_frequency(np.array([2.5, 4.5]))
    got = [gen.predict_duration({**inputs, "speed_m_s": v})[0] for v in (2.5, 4.5)]
    # a log-linear fit of the calibrated cadence over the cohort's speeds
    assert_allclose(got, expected, rtol=0.02)
    assert 0.5 < got[1] < got[0] < 0.9  # faster running, shorter strides


def test_partly_missing_age_is_imputed_with_notice():
    obs = synthetic_cohort(n_subjects=8, seed=4)
    meta = obs.meta.copy()
    meta.loc[:4, "age"] = np.nan
    with pytest.warns(UserWarning, match="age is unknown for 5 of 40 observations"):
        gen = BioMotionGenerator(regression="pls", pa_iterations=100).fit(Observations(obs.W, meta, obs.observed))
    assert "age" in gen.factors_


def test_bad_cohort_rows_are_collected():
    obs = synthetic_cohort(n_subjects=4, seed=5)
    meta = obs.meta.copy()
    meta.loc[2, "sex"] = "X"
    meta.loc[3, "height_m"] = np.nan
    with pytest.raises(CohortError, match=r"2 problem\(s\)") as info:
        BioMotionGenerator(regression="pls").fit(Observations(obs.W, meta, obs.observed))
    assert {(p.row, p.column) for p in info.value.problems} == {(2, "sex"), (3, "height_m")}


@pytest.mark.parametrize("change,pattern", [
    (dict(height_m=0.0), r"height_m=0.0 is impossible: expected 0 < height_m <= 2.6 m"),
    (dict(height_m=2.7), "height_m=2.7"),
    (dict(age=300.0), r"age=300.0 is impossible: expected 0 <= age <= 120 years"),
    (dict(age=-1.0), "age=-1.0"),
    (dict(speed_m_s=0.0), "speed_m_s=0.0 .* expected 0 < speed_m_s <= 12 m/s"),
    (dict(speed_m_s=13.0), "speed_m_s=13.0"),
    (dict(weight_kg=-5.0), "weight_kg=-5.0"),
    (dict(bmi=22.0), "exactly one of weight_kg or bmi \\(got both\\)"),
    (dict(weight_kg=None), "exactly one of weight_kg or bmi \\(got neither\\)"),
    (dict(sex="X"), "sex='X'.*expected 'M' or 'F'"),
])
def test_impossible_inputs_raise(fitted, change, pattern):
    args = dict(age=30.0, sex="F", height_m=1.68, speed_m_s=3.5, weight_kg=60.0)
    args.update(change)
    with pytest.raises(ValueError, match=pattern):
        fitted.cycle(**args)


def test_out_of_range_inputs_warn(fitted):
    lo, hi = fitted.input_ranges_["speed_m_s"]
    with pytest.warns(ExtrapolationWarning, match=rf"speed_m_s=7 is outside the training range "
                                                  rf"{lo:g}-{hi:g} m/s"):
        fitted.cycle(age=30, sex="M", height_m=1.75, speed_m_s=7.0, weight_kg=70)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fitted.cycle(age=30, sex="M", height_m=1.75, speed_m_s=3.0, weight_kg=70)


def test_bmi_weight_and_sex_codes_are_equivalent(fitted):
    a = fitted.cycle(30, "F", 1.68, 3.5, weight_kg=60.0)
    b = fitted.cycle(30, 1, 1.68, 3.5, bmi=60.0 / 1.68**2)
    assert_allclose(a.values, b.values, rtol=1e-12)
    assert b.inputs["sex"] == "F" and b.inputs["weight_kg"] == pytest.approx(60.0)
    batch = fitted.predict(pd.DataFrame(INPUTS).assign(sex=[1, 0]))
    assert_allclose(batch, fitted.predict(INPUTS))
    assert_allclose(batch[0], fitted.predict({k: v[0] for k, v in INPUTS.items()})[0])


def test_cycle_to_frame_motion_and_files(fitted, tmp_path):
    c = fitted.cycle(30, "F", 1.68, 3.5, weight_kg=60.0)
    assert isinstance(c, Cycle) and c.values.shape == (N, 72)
    df = c.to_frame()
    assert list(df.columns) == ["phase", *VARIABLES] and len(df) == N
    assert_allclose(df.phase, np.arange(N) / N)
    m = c.to_motion(n_cycles=3, fps=100.0)
    assert isinstance(m, Motion)
    n_frames = round(3 * c.stride_duration_s * 100.0)
    assert m.n_frames == n_frames and m.frame_time == pytest.approx(0.01)
    assert m.skeleton.height == pytest.approx(1.68, rel=1e-6)
    # Seamless loop: the cycle sampled at phase 0 starts every loop, the
    # angles of the first frame equal the cycle's first sample (but for the legs, which
    # hold the feet on the floor: tests/test_foot_lock.py).
    kept = np.setdiff1d(np.arange(3, 72), [VARIABLES.index(v) for v in LEG_VARIABLES])
    assert_allclose(m.values[0, kept], c.values[0, kept], atol=1e-9)
    assert not m.observed[70]
    # The periodic spline reproduces the cycle at its own sample phases.
    fps = N / c.stride_duration_s
    one = c.to_motion(n_cycles=1, fps=fps)
    assert one.n_frames == N
    assert_allclose(one.values[:, kept], c.values[:, kept], atol=1e-9)
    # The root advances exactly the asked speed over each stride ...
    two = c.to_motion(n_cycles=2, fps=fps)
    assert_allclose(two.values[N:, 0] - two.values[:N, 0], 3.5 * N / fps, rtol=1e-12)
    assert_allclose(two.values[N:, 1:3], two.values[:N, 1:3], atol=1e-12)
    # ... the model's own translations (root="model") are the paper's output: a
    # displacement from the rest pose, advancing at the asked speed on the detrended tx.
    paper = c.to_motion(n_cycles=1, fps=fps, root="model")
    assert_allclose(paper.values[:, 1:3], c.values[:, 1:3], atol=1e-9)
    assert_allclose(paper.values[:, 0], c.values[:, 0] + 3.5 * np.arange(N) / fps, atol=1e-9)
    assert_allclose(paper.values[:, 3:], c.values[:, 3:], atol=1e-9)
    with pytest.raises(ValueError, match="root='feet'"):
        c.to_motion(root="feet")
    path = tmp_path / "cycle.csv"
    c.to_csv(path)
    assert_allclose(pd.read_csv(path).to_numpy(), df.to_numpy(), rtol=1e-12)
    bvh = tmp_path / "run.bvh"
    c.to_bvh(bvh, n_cycles=2)
    assert bvh.read_text().startswith("HIERARCHY")


def test_missing_age_for_a_model_with_age(fitted):
    with pytest.raises(ValueError, match="input 'age' is missing"):
        fitted.cycle(None, "F", 1.68, 3.5, weight_kg=60.0)
    with pytest.raises(ValueError, match="input 'age' is missing"):
        fitted.predict(dict(sex="F", height_m=1.68, speed_m_s=3.5, weight_kg=60.0))


def test_errors_before_fit_and_bad_parameters(cohort):
    with pytest.raises(NotFittedError, match=r"call BioMotionGenerator\.fit"):
        BioMotionGenerator(regression="pls").cycle(30, "F", 1.68, 3.5, weight_kg=60)
    with pytest.raises(ValueError, match="n_components='kaiser'"):
        BioMotionGenerator(regression="pls", n_components="kaiser").fit(cohort)
    with pytest.raises(TypeError, match="expected biomotion.Observations"):
        BioMotionGenerator(regression="pls").fit(cohort.W)
    fixed = BioMotionGenerator(regression="pls", n_components=3).fit(cohort)
    assert fixed.n_components_ == 3 and fixed.parallel_ is None


# --------------------------------------------------------------------------- presets and choices

def test_paper_preset_is_the_published_method_and_presets_are_listed(cohort):
    import biomotion

    paper = BioMotionGenerator.from_preset("paper")
    assert (paper.pa_null, paper.gender_test, paper.pls_scale, paper.pa_iterations,
            paper.pa_method, paper.pls_cv) == ("identity", "trial", True, 1000, "covariance",
                                               "loo")
    assert BioMotionGenerator.from_preset("pls-runner").get_params() == \
        BioMotionGenerator(regression="pls").get_params()
    # one default everywhere: the constructor's defaults are DEFAULT_PRESET's
    assert biomotion.DEFAULT_PRESET == "mixed"
    assert BioMotionGenerator().get_params() == \
        BioMotionGenerator.from_preset(biomotion.DEFAULT_PRESET).get_params()
    assert BioMotionGenerator.from_preset("paper", alpha=0.01).alpha == 0.01
    table = biomotion.list_presets()
    assert {"paper", "pls-runner", "matched", "mixed"} <= set(table["name"])
    assert table.set_index("name").loc["paper", "params"]["gender_test"] == "trial"
    with pytest.raises(ValueError, match="preset 'fancy' is unknown"):
        BioMotionGenerator.from_preset("fancy")
    # The paper preset and the default differ only in the gender test here.
    fitted = paper.fit(cohort)
    default = BioMotionGenerator(regression="pls").fit(cohort)
    assert fitted.n_components_ == default.n_components_
    assert_allclose(fitted.regression_.B_, default.regression_.B_)


@pytest.mark.parametrize("null", ["variances", "permutation"])
def test_data_dependent_nulls_in_the_generator(cohort, null):
    gen = BioMotionGenerator(regression="pls", pa_null=null, pa_iterations=60).fit(cohort)
    assert gen.parallel_.null == null
    direct = parallel_analysis(cohort.W, n_iter=60, random_state=0, null=null)
    assert gen.n_components_ == direct.n_retained
    assert_allclose(gen.parallel_.random, direct.random, rtol=1e-12)
    assert f"null: {null}" in gen.summary()


def test_correlation_count_is_applied_to_a_correlation_pca(cohort):
    """pa_method='correlation': the decomposition is the correlation PCA, and the affine
    map still returns cycles in degrees."""
    gen = BioMotionGenerator(regression="pls", pa_method="correlation", pa_iterations=40).fit(cohort)
    direct = parallel_analysis(cohort.W, n_iter=40, random_state=0, method="correlation")
    assert gen.n_components_ == direct.n_retained
    assert gen.pca_.scale and not np.allclose(gen.pca_.scale_[:, :63], 1.0)
    assert_allclose(gen.parallel_.observed[:10], direct.observed[:10], rtol=1e-8)
    # Eq. (2) in the data's units: w0 + alpha V diag(sd) equals the affine map.
    d = gen.design(pd.DataFrame(INPUTS))
    alpha = gen.regression_.predict(d[:, :4], d[:, 4])
    assert_allclose(gen.synthesize(d).reshape(2, -1),
                    gen.pca_.mean_.ravel() + alpha @ gen.pca_.loadings_, atol=1e-9)
    assert_allclose(gen.pca_.inverse_transform(gen.pca_.transform(cohort.W)),
                    gen.pca_.reconstruct(cohort.W), atol=1e-9)
    with pytest.raises(ValueError, match="use pa_null='identity'"):
        BioMotionGenerator(regression="pls", pa_method="correlation", pa_null="variances").fit(cohort)


def test_unscaled_pls_and_the_gender_table(cohort):
    gen = BioMotionGenerator(regression="pls", pls_scale=False).fit(cohort)
    assert "(inputs centred, not scaled)" in gen.summary()
    table = gen.gender_table(mixed=True)
    assert list(table.PC) == [f"PC{j + 1}" for j in range(gen.n_components_)]
    for column in ("p_trial", "p_runner", "p_mixed", "runner_icc", "in_model"):
        assert column in table
    assert (table.n_runners == 12).all() and (table.df_runner == 10).all()


def test_cycle_contact_time_is_a_number():
    """A merge dropped ``@property`` from ``Cycle.contact_time_s`` (the app's Generator
    page then raised on ``1000 * cycle.contact_time_s``)."""
    cycle = Cycle(values=np.zeros((50, 72)), stride_duration_s=0.7,
                  inputs={"height_m": 1.75, "speed_m_s": 3.5}, observed=np.ones(72, bool))
    assert isinstance(cycle.contact_time_s, float)
    assert cycle.contact_time_s == pytest.approx(cycle.contact_phases().right_toe_off * 0.7)


def test_the_frame_count_is_one_rule(fitted):
    """The CLI bounds the frames by the count to_motion writes (one rounding, not two)."""
    cycle = fitted.cycle(age=30, sex="F", height_m=1.68, speed_m_s=3.5, weight_kg=60)
    for n_cycles, fps in ((1, 10.0), (3, 119.0), (4, 120.0), (7, 333.3)):
        assert cycle.to_motion(n_cycles, fps, root="model").n_frames == \
            cycle.n_frames(n_cycles, fps) == max(2, round(n_cycles * cycle.stride_duration_s
                                                          * fps))
