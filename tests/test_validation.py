"""ICC / SEM metrics and the validation protocols."""

import json
import warnings

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

import biomotion
from biomotion.evaluation import _metrics, _validation
from biomotion.model import _generator
from biomotion import Observations, VARIABLES, icc, icc_table, sem, validate

from _cohorts import synthetic

# Shrout & Fleiss (1979), Table 2: 6 targets x 4 judges, and their Table 4 values.
SF_RATINGS = np.array([[9, 2, 5, 8], [6, 1, 3, 2], [8, 4, 6, 8],
                       [7, 1, 2, 6], [10, 5, 6, 9], [6, 2, 4, 7]], float)
SF_VALUES = {"ICC1": 0.17, "ICC2": 0.29, "ICC3": 0.71,
             "ICC1k": 0.44, "ICC2k": 0.62, "ICC3k": 0.91}


class RecordingGenerator:
    """Stand-in generator: predicts the training mean, records what it was fitted on."""

    fitted_on: list = []
    parallel_ = None
    factors_ = ("age", "height_m", "weight_kg", "speed_m_s", "gender")

    def __init__(self, **params):
        self.params = params

    def fit(self, obs, pa_reference=None):
        type(self).fitted_on.append(obs.meta[["subject", "trial"]].copy())
        self.mean_ = obs.W.mean(axis=0)
        self.duration_ = obs.meta["stride_duration_s"].mean()
        return self

    def _fit(self, obs, pa_reference=None, gram=None, style=True):  # validate's entry
        return self.fit(obs)

    def band(self):
        return None

    def predict(self, inputs):
        return np.repeat(self.mean_[None], len(inputs), axis=0)

    def predict_with_duration(self, inputs, range_of_motion=True):
        return self.predict(inputs), np.full(len(inputs), self.duration_)


@pytest.fixture
def recording(monkeypatch):
    RecordingGenerator.fitted_on = []
    monkeypatch.setattr(_generator, "BioMotionGenerator", RecordingGenerator, raising=False)
    return RecordingGenerator


# --------------------------------------------------------------------------- metrics

def test_shrout_fleiss_table():
    table = icc_table(SF_RATINGS).set_index("Type")
    for name, value in SF_VALUES.items():
        assert_allclose(table.loc[name, "ICC"], value, atol=0.01, err_msg=name)
    # Their F tests: F = MSR/MSW = 1.79 (one-way), MSR/MSE = 11.03 (two-way).
    assert_allclose(table.loc["ICC1", "F"], 1.79, atol=0.01)
    assert_allclose(table.loc["ICC3", "F"], 11.03, atol=0.01)
    assert table.loc["ICC2", ["df1", "df2"]].tolist() == [5, 15]
    assert (table["CI_low"] < table["ICC"]).all() and (table["ICC"] < table["CI_high"]).all()


@pytest.mark.filterwarnings("ignore::DeprecationWarning", "ignore::FutureWarning")
def test_against_pingouin(rng):
    pg = pytest.importorskip("pingouin")  # GPL-3: a test-time cross-check only
    x = rng.normal(size=(30, 3)) + rng.normal(size=(30, 1)) * 2 + [0, 0.5, 1]
    long = pd.DataFrame([(i, j, x[i, j]) for i in range(30) for j in range(3)],
                        columns=["target", "rater", "score"])
    ref = pg.intraclass_corr(long, "target", "rater", "score")
    ours = icc_table(x)
    assert_allclose(ours["ICC"], ref["ICC"], rtol=1e-10)
    assert_allclose(ours["F"], ref["F"], rtol=1e-10)
    assert_allclose(ours["pval"], ref["pval"], rtol=1e-8)
    ref_ci = np.vstack(ref["CI95"].to_numpy())  # pingouin rounds its limits to 2 decimals
    assert_allclose(ours[["CI_low", "CI_high"]], ref_ci, atol=0.0051)


def test_identical_curves():
    t = np.linspace(0, 1, 50, endpoint=False)
    curve = 30 * np.sin(2 * np.pi * t) + 10
    table = icc(curve, curve)
    assert_allclose(table["ICC"], 1.0, atol=1e-12)
    assert table["Type"].tolist() == ["ICC1", "ICC2", "ICC3"]
    assert sem(curve, curve) == pytest.approx(0.0, abs=1e-12)


def test_constant_offset_known_answer():
    """y = x + d: consistency is perfect, agreement is s^2 / (s^2 + d^2 / 2)."""
    x = np.array([1.0, 4.0, 2.0, 8.0, 5.0, 7.0])
    d = 3.0
    s2 = x.var(ddof=1)
    table = icc(x, x + d).set_index("Type")
    expected = s2 / (s2 + d ** 2 / 2)
    assert_allclose(table.loc["ICC2", "ICC"], expected, rtol=1e-12)
    assert_allclose(table.loc["ICC3", "ICC"], 1.0, rtol=1e-12)
    assert_allclose(sem(x, x + d), np.sqrt(s2 * (1 - expected)), rtol=1e-12)
    # Curve reversed around its mean: MSR = MSC = 0, so ICC(3,1) = -1 and
    # ICC(2,1) = -MSE / (MSE - 2 MSE / n) = -n / (n - 2).
    reversed_ = icc(x, 2 * x.mean() - x).set_index("Type")["ICC"]
    assert_allclose(reversed_["ICC3"], -1.0, rtol=1e-12)
    assert_allclose(reversed_["ICC2"], -len(x) / (len(x) - 2), rtol=1e-12)


def test_sem_given_icc_and_inputs_unchanged(rng):
    m = rng.normal(size=(10, 4))
    p = m + rng.normal(scale=0.2, size=m.shape)
    before = (m.copy(), p.copy())
    pooled = np.sqrt((m.var(ddof=1) + p.var(ddof=1)) / 2)
    assert_allclose(sem(m, p, icc_value=0.75), pooled * 0.5, rtol=1e-12)
    assert_allclose(m, before[0]) and assert_allclose(p, before[1])


def test_batched_forms_match_table(rng):
    x = rng.normal(size=(3, 5, 12, 2))
    batched = _metrics._icc_forms(x)
    for i, j in [(0, 0), (2, 4), (1, 3)]:
        table = icc_table(x[i, j]).set_index("Type")["ICC"]
        for name in SF_VALUES:
            assert_allclose(batched[name][i, j], table[name], rtol=1e-12)


def test_metric_errors():
    with pytest.raises(ValueError, match="expected the same number"):
        icc(np.ones(5), np.ones(4))
    with pytest.raises(ValueError, match=r"ratings\[1, 0\] is nan"):
        icc_table([[1, 2], [np.nan, 3], [2, 2]])
    with pytest.raises(ValueError, match="expected \\(n_targets >= 2"):
        icc_table([[1, 2, 3]])
    with pytest.raises(ValueError, match="expected an ICC <= 1"):
        sem([1, 2, 3], [1, 2, 4], icc_value=1.5)


# --------------------------------------------------------------------------- protocols

def test_loso_folds_never_train_on_the_held_out_subject(recording):
    obs = synthetic(n_subjects=5)
    res = validate(obs, "loso", n_jobs=1)  # one thread: fits recorded in fold order
    assert res.n_folds == 5 and len(recording.fitted_on) == 5
    for test_idx, trained in zip(res.folds, recording.fitted_on):
        held_out = set(obs.meta["subject"].iloc[test_idx])
        assert len(held_out) == 1
        assert held_out.isdisjoint(trained["subject"])
        assert len(trained) + len(test_idx) == len(obs)
    assert sorted(np.concatenate(res.folds)) == list(range(len(obs)))


def test_loo_folds_and_progress(recording):
    obs = synthetic(n_subjects=3)
    calls = []
    res = validate(obs, "loo", progress=lambda done, total: calls.append((done, total)),
                   n_jobs=1)
    assert res.n_folds == len(obs) == 9
    assert calls == [(i, 9) for i in range(1, 10)]
    assert all(len(t) == 8 for t in recording.fitted_on)
    for test_idx, trained in zip(res.folds, recording.fitted_on):
        key = tuple(obs.meta.loc[test_idx[0], ["subject", "trial"]])
        assert key not in set(map(tuple, trained.to_numpy()))


def test_baselines_on_the_same_folds(recording):
    from sklearn.linear_model import LinearRegression

    obs = synthetic(n_subjects=8)  # enough runners for a full-rank OLS in every fold
    res = validate(obs, "loso")
    X = obs.meta[["age", "height_m", "weight_kg", "speed_m_s"]].to_numpy()
    X = np.column_stack([X, (obs.meta["sex"] == "F").to_numpy(float)])
    Y = obs.W.reshape(len(obs), -1)
    for test_idx in res.folds:
        train = np.setdiff1d(np.arange(len(obs)), test_idx)
        assert_allclose(res.predictions["mean_cycle"][test_idx],
                        np.broadcast_to(obs.W[train].mean(0), (len(test_idx),) + obs.W.shape[1:]))
        ols = LinearRegression().fit(X[train], Y[train]).predict(X[test_idx])
        assert_allclose(res.predictions["least_squares"][test_idx].reshape(len(test_idx), -1),
                        ols, atol=1e-8)
    # The stand-in generator predicts the training mean, so it ties the mean baseline.
    assert_allclose(res.predictions["generator"], res.predictions["mean_cycle"])


def test_exactly_linear_data_is_recovered_by_least_squares(recording):
    obs = synthetic(n_subjects=5, noise=0.0, style=0.0)
    res = validate(obs, "loo")
    per_obs = res.per_observation.set_index("model")
    assert_allclose(per_obs.loc["least_squares", "icc"], 1.0, atol=1e-9)
    curves = res.per_curve[res.per_curve["model"] == "least_squares"]
    assert_allclose(curves["sem"], 0.0, atol=1e-6)
    assert (per_obs.loc["mean_cycle", "icc"] < 0.999).all()


def test_excluded_variables_and_translations_apart(recording):
    obs = synthetic(n_subjects=3)
    W = obs.W.copy()
    j_flat = VARIABLES.index("LeftHand.y")
    W[:, :, j_flat] = 0.0
    observed = np.ones(72, bool)
    observed[VARIABLES.index("Head.x")] = False
    res = validate(Observations(W, obs.meta, observed), "loso")
    assert res.excluded == {"Head.x": "unobserved", "LeftHand.y": "no variance"}
    scored = set(res.per_curve["variable"])
    assert "LeftHand.y" not in scored and "Head.x" not in scored and len(scored) == 70
    trans = res.per_curve[res.per_curve["kind"] == "translation"]
    assert set(trans["variable"]) == {"Pelvis.tx", "Pelvis.ty", "Pelvis.tz"}
    assert set(trans["unit"]) == {"m"}
    assert "icc_translation" in res.per_observation


def test_per_observation_icc_is_over_all_angle_values(recording):
    obs = synthetic(n_subjects=3)
    res = validate(obs, "loo")
    i = 4
    angles = [j for j, v in enumerate(VARIABLES) if not v.startswith("Pelvis.t")]
    expected = icc(obs.W[i][:, angles], res.predictions["generator"][i][:, angles])
    row = res.per_observation.query("model == 'generator' and observation == @i").iloc[0]
    assert_allclose(row["icc"], expected["ICC"].iloc[1], rtol=1e-10)
    assert_allclose(row["icc_consistency"], expected["ICC"].iloc[2], rtol=1e-10)
    curve = res.per_curve.query("model == 'generator' and observation == @i "
                                "and variable == 'RightLowerLeg.z'").iloc[0]
    j = VARIABLES.index("RightLowerLeg.z")
    assert_allclose(curve["sem"], sem(obs.W[i][:, j], res.predictions["generator"][i][:, j]),
                    rtol=1e-10)


def test_summary_json_and_histograms(recording):
    obs = synthetic(n_subjects=4)
    res = validate(obs, "loso")
    text = res.summary()
    for needle in ("leave-one-subject-out", "ICC(2,1) per observation", "SEM per curve",
                   "baseline: grand mean cycle", "baseline: least squares", "0.829", "14.230",
                   "4 folds"):
        assert needle in text, needle
    data = json.loads(res.to_json())
    assert data["protocol"] == "loso" and data["n_folds"] == 4
    assert {r["model"] for r in data["stats"]} == set(biomotion.VALIDATION_MODELS)
    # every comparison of the generator with a baseline, with its interval over runners
    assert {(r["model"], r["reference"]) for r in data["comparisons"]} == {
        ("generator", b) for b in biomotion.BASELINES}
    assert all(r["ci_low"] <= r["ratio"] <= r["ci_high"] for r in data["comparisons"])
    assert "RMSE of each model / each reference" in text
    assert text.index("RMSE deg") < text.index("SEM deg")  # RMSE leads
    hist = res.histogram("icc")
    assert hist.groupby("model")["count"].sum().tolist() == [len(obs)] * len(res.models)
    n_angle_curves = (res.per_curve.query("model == 'generator'")["kind"] == "angle").sum()
    assert res.histogram("sem", bins=5).groupby("model")["count"].sum().eq(n_angle_curves).all()
    per_var = res.per_variable("generator").set_index("variable")
    knee = res.per_curve.query("model == 'generator' and variable == 'RightLowerLeg.z'")
    assert_allclose(per_var.loc["RightLowerLeg.z", "sem"], knee["sem"].mean())
    assert res.baselines == tuple(biomotion.BASELINES)
    stats = res.stats().set_index(["metric", "model"])
    curve_sem = res.per_curve.query("model == 'least_squares' and kind == 'angle'")["sem"]
    assert_allclose(stats.loc[("sem_per_curve_deg", "least_squares"), "p95"],
                    np.percentile(curve_sem, 95))


def test_external_holdout(recording):
    obs = synthetic(n_subjects=4, seed=1)
    other = synthetic(n_subjects=2, seed=2)
    res = validate(obs, holdout=other)
    assert res.protocol == "external" and res.n_folds == 1
    assert len(recording.fitted_on[0]) == len(obs)
    assert res.n_observations == len(other)
    with pytest.raises(ValueError, match="expected the same N"):
        validate(obs, holdout=synthetic(n_subjects=2, n_samples=10))


def test_protocol_errors(recording):
    obs = synthetic(n_subjects=2, speeds=(3.0,))
    with pytest.raises(ValueError, match="expected 'loo' or 'loso'"):
        validate(obs, "kfold")
    with pytest.raises(ValueError, match="fewer than 3 training observations"):
        validate(obs, "loso")


# --------------------------------------------------------------------------- real generator

def test_generator_loo_end_to_end_and_pa_reuse():
    obs = synthetic(n_subjects=6, noise=0.5, style=0.5)
    params = {"regression": "pls", "pa_iterations": 30, "random_state": 3}
    res = validate(obs, "loo", generator_params=params, range_of_motion=False)  # synthetic
    stats = res.stats().set_index(["metric", "model"])["mean"]
    # Cycles are linear in the inputs: the generator must beat the mean cycle.
    assert stats[("sem_per_curve_deg", "generator")] < 0.8 * stats[("sem_per_curve_deg",
                                                                     "mean_cycle")]
    assert stats[("icc_per_observation", "generator")] > stats[("icc_per_observation",
                                                                 "mean_cycle")]
    # Reusing the random PA curves across folds changes nothing: refit two folds afresh.
    for fold in (0, 7):
        test_idx = res.folds[fold]
        train = obs.subset(np.setdiff1d(np.arange(len(obs)), test_idx))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # held-out speeds may lie outside the fold
            gen = biomotion.BioMotionGenerator(**params).fit(train)
            expected = gen.predict(obs.meta.iloc[test_idx][_validation._INPUTS],
                                   range_of_motion=False)
        assert_allclose(res.predictions["generator"][test_idx], expected, atol=1e-9)



@pytest.mark.parametrize("protocol", ["loo", "loso"])
@pytest.mark.parametrize("preset", ["pls-runner", "paper"])
def test_fast_folds_equal_refitting_everything(protocol, preset):
    """The folds' shortcuts (reused random curves, Gram matrix cut from the cohort's,
    threads) change no prediction: every fold refitted from scratch agrees."""
    obs = synthetic(n_subjects=6, noise=0.5, style=0.5)
    params = {"pa_iterations": 30, "random_state": 3}
    res = validate(obs, protocol, preset=preset, generator_params=params)
    one = validate(obs, protocol, preset=preset, generator_params=params, n_jobs=1)
    assert_allclose(one.predictions["generator"], res.predictions["generator"], rtol=0, atol=0)
    for test_idx in res.folds:
        train = obs.subset(np.setdiff1d(np.arange(len(obs)), test_idx))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # held-out speeds may lie outside the fold
            gen = biomotion.BioMotionGenerator.from_preset(preset, **params).fit(train)
            held = obs.meta.iloc[test_idx][_validation._INPUTS]
            expected = gen.predict(held)
            duration = gen.predict_duration(held)
        assert_allclose(res.predictions["generator"][test_idx], expected, atol=1e-9)
        part = res.duration.query("model == 'generator'").set_index("observation")
        assert_allclose(part.loc[test_idx, "predicted_s"], duration, rtol=1e-12)


@pytest.mark.slow
def test_fast_folds_at_paper_size():
    """The simulated lab (105 x 3600): three loo folds refitted from scratch with an SVD."""
    from threadpoolctl import threadpool_limits

    from biomotion.model._pca import MotionPCA

    obs, _ = biomotion.load_observations("simulated-lab")
    res = validate(obs, "loo", preset="pls-runner")
    for fold in (0, 104):
        test_idx = res.folds[fold]
        train = obs.subset(np.setdiff1d(np.arange(len(obs)), test_idx))
        with warnings.catch_warnings(), threadpool_limits(1, "blas"):
            warnings.simplefilter("ignore")
            gen = biomotion.BioMotionGenerator(regression="pls").fit(train)
            svd = MotionPCA(solver="svd").fit(train.W)
            expected = gen.predict(obs.meta.iloc[test_idx][_validation._INPUTS])
        assert_allclose(res.predictions["generator"][test_idx], expected, atol=1e-8)
        k = gen.n_components_
        assert_allclose(np.abs((svd.components_[:k] * gen.pca_.components_).sum(axis=1)), 1.0,
                        atol=1e-10)


def test_moving_curves_headline_flat_apart_and_joint_groups(recording):
    obs = synthetic(n_subjects=4)
    W = obs.W.copy()
    flat = ["RightToe.z", "LeftHand.x", "RightLowerLeg.y"]
    for name in flat:
        j = VARIABLES.index(name)
        W[:, :, j] = 0.3 * np.sin(np.arange(W.shape[1]))[None] + 0.01 * j  # SD ~ 0.2 deg
    res = validate(Observations(W, obs.meta), "loso")
    assert set(res.flat_variables) == set(flat)
    curves = res.per_curve[res.per_curve["kind"] == "angle"]
    assert set(curves.loc[~curves["moving"], "variable"]) == set(flat)
    stats = res.stats().set_index(["metric", "model"])["mean"]
    gen = curves[curves["model"] == "generator"]
    assert_allclose(stats[("sem_per_curve_deg", "generator")], gen.loc[gen.moving, "sem"].mean())
    assert_allclose(stats[("sem_per_curve_deg_flat", "generator")],
                    gen.loc[~gen.moving, "sem"].mean())
    assert_allclose(stats[("sem_per_curve_deg_all", "generator")], gen["sem"].mean())
    knees = gen[gen.variable.str.contains("LowerLeg") & gen.moving]
    assert_allclose(stats[("rmse_deg_knee", "generator")], knees["rmse"].mean())
    assert set(gen.loc[gen.variable == "RightUpperLeg.z", "group"]) == {"hip"}
    text = res.summary()
    for needle in ("flat curves apart: 3", "Headline, moving angles", "RMSE per joint group",
                   "hip", "arms", "Stride duration"):
        assert needle in text, needle
    assert biomotion.joint_group("Pelvis.tx") == "" and biomotion.joint_group("T8.z") == "trunk"


def test_stride_duration_scored_beside_speed_only():
    obs = synthetic(n_subjects=6)
    meta = obs.meta.copy()
    rng = np.random.default_rng(0)
    meta["stride_duration_s"] = (0.8 * np.exp(-0.12 * (meta["speed_m_s"] - 3.5))
                                 * np.exp(rng.normal(0, 0.01, len(meta))))
    obs = Observations(obs.W, meta)
    res = validate(obs, "loso", generator_params={"pa_iterations": 30})
    table = res.duration_stats().set_index("model")
    assert list(table.index) == ["generator", "speed_only"]
    speed = res.duration[res.duration.model == "speed_only"]
    err = speed.predicted_s - speed.measured_s
    assert_allclose(table.loc["speed_only", "rmse_ms"], 1000 * np.sqrt((err**2).mean()))
    ss = ((speed.measured_s - speed.measured_s.mean()) ** 2).sum()
    assert_allclose(table.loc["speed_only", "r2"], 1 - (err**2).sum() / ss)
    # the speed-only model of fold 0, by hand
    test_idx = res.folds[0]
    train = np.setdiff1d(np.arange(len(obs)), test_idx)
    A = np.column_stack([np.ones(len(train)), meta.speed_m_s.to_numpy()[train]])
    coef = np.linalg.lstsq(A, np.log(meta.stride_duration_s.to_numpy()[train]), rcond=None)[0]
    assert_allclose(speed.set_index("observation").loc[test_idx, "predicted_s"],
                    np.exp(coef[0] + coef[1] * meta.speed_m_s.to_numpy()[test_idx]))
    assert table.loc["speed_only", "r2"] > 0.9  # duration is planted on speed alone
    data = json.loads(res.to_json())
    assert {r["model"] for r in data["duration"]} == {"generator", "speed_only"}
    no_durations = Observations(obs.W, meta.assign(stride_duration_s=np.nan))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        empty = validate(no_durations, "loso", generator_params={"pa_iterations": 30})
    assert empty.duration_stats().empty
    assert "not scored" in empty.summary()


def test_two_rater_statistics_equal_the_general_forms(rng):
    a = rng.normal(0, 3, (7, 40, 5)) + 10
    b = a + rng.normal(0.5, 1, a.shape)
    fast = _metrics._pair_stats(a, b, axis=1)
    x = np.stack([a, b], axis=-1).transpose(0, 2, 1, 3)  # (7, 5, 40 targets, 2 raters)
    forms = _metrics._icc_forms(x)
    for name in ("ICC1", "ICC2", "ICC3"):
        assert_allclose(fast[name], forms[name], rtol=1e-12)
    assert_allclose(fast["sd"], _metrics._pooled_sd(x), rtol=1e-12)
    assert_allclose(fast["rmse"], np.sqrt(((a - b) ** 2).mean(axis=1)), rtol=1e-12)
    assert_allclose(fast["ICC2"][0, 0], icc(a[0, :, 0], b[0, :, 0])["ICC"].iloc[1], rtol=1e-10)
