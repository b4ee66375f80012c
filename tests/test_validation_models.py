"""validate(): several models on the same folds, the speed-only baseline, pooling, band coverage."""

import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

from biomotion import (BASELINES, BioMotionGenerator, Observations, VARIABLES, pool_cohorts,
                       validate)
from _cohorts import synthetic


@pytest.fixture(scope="module")
def cohort():
    return synthetic(n_subjects=6, speeds=(2.5, 3.0, 3.5, 4.5))


@pytest.fixture(scope="module")
def results(cohort):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return validate(cohort, preset="mixed", compare=("paper",),
                        generator_params={"pa_iterations": 20}, n_jobs=1)


def test_every_model_on_the_same_loso_folds(cohort, results):
    assert results.protocol == "loso"  # the headline protocol is the default
    assert results.models == ("generator", "paper", *BASELINES)
    assert results.labels["paper"].startswith("paper preset")
    subjects = cohort.meta["subject"].to_numpy()
    for train_idx, test_idx in ((np.flatnonzero(subjects != s), np.flatnonzero(subjects == s))
                                for s in np.unique(subjects)):
        train = cohort.subset(train_idx)
        held = cohort.meta.iloc[test_idx]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            paper = BioMotionGenerator.from_preset("paper").fit(train)
            mixed = BioMotionGenerator.from_preset("mixed", pa_iterations=20).fit(train)
            expect_paper, expect_mixed = paper.predict(held), mixed.predict(held)
        assert_allclose(results.predictions["paper"][test_idx], expect_paper, atol=1e-8)
        assert_allclose(results.predictions["generator"][test_idx], expect_mixed, atol=1e-8)
        # least squares on speed, by numpy's lstsq on [1, speed] (no standardisation)
        v = cohort.meta["speed_m_s"].to_numpy(float)
        coef = np.linalg.lstsq(np.column_stack([np.ones(len(train_idx)), v[train_idx]]),
                               train.W.reshape(len(train), -1), rcond=None)[0]
        speed_only = (np.column_stack([np.ones(len(test_idx)), v[test_idx]]) @ coef)
        assert_allclose(results.predictions["least_squares_speed"][test_idx],
                        speed_only.reshape(len(test_idx), *cohort.W.shape[1:]), atol=1e-9)


def test_band_coverage_is_the_share_of_measured_samples_inside(cohort, results):
    cov = results.band_coverage.set_index(["model", "kind", "group"])["coverage"]
    assert set(results.band_coverage["model"]) == {"generator"}  # PLS has no band
    angles = np.array([not v.startswith("Pelvis.t") for v in VARIABLES])
    subjects = cohort.meta["subject"].to_numpy()
    inside = []
    for s in np.unique(subjects):
        rows = subjects == s
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            gen = BioMotionGenerator.from_preset("mixed", pa_iterations=20).fit(
                cohort.subset(np.flatnonzero(~rows)))
            err = np.abs(cohort.W[rows] - gen.predict(cohort.meta[rows]))
        inside.append((err <= gen.band_.half_width)[..., angles])
    assert_allclose(cov[("generator", "pointwise", "all")], np.concatenate(inside).mean())
    assert "Prediction band" in results.summary()
    table = results.table()
    assert list(table.index) == list(results.models)
    assert_allclose(table.loc["mean_cycle", "vs_mean_cycle"], 1.0)


def test_pooling_adds_a_model_and_needs_the_mixed_one(cohort):
    other = synthetic(n_subjects=5, speeds=(3.0,), seed=3)
    other = Observations(other.W, other.meta.assign(subject="O" + other.meta["subject"]),
                         other.observed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        res = validate(cohort, preset="mixed", pool_with={"other": other},
                       generator_params={"pa_iterations": 20}, n_jobs=1)
        assert res.models[:2] == ("generator", "generator+pooled")
        assert "pooled with other" in res.labels["generator+pooled"]
        subjects = cohort.meta["subject"].to_numpy()
        rows = subjects == subjects[0]
        gen = BioMotionGenerator.from_preset("mixed", pa_iterations=20).fit(
            pool_cohorts({"cohort": cohort.subset(np.flatnonzero(~rows)), "other": other}))
        assert_allclose(res.predictions["generator+pooled"][rows],
                        gen.predict(cohort.meta[rows]), atol=1e-8)
        with pytest.raises(ValueError, match="needs a regression='mixed' model"):
            validate(cohort, preset="paper", pool_with={"other": other})
    with pytest.raises(ValueError, match="distinct preset names"):
        validate(cohort, compare=("paper", "paper"))
    with pytest.raises(ValueError, match="unknown"):
        validate(cohort, compare=("fancy",))
