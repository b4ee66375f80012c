"""MixedCycleModel and pooled cohorts: predictions, bands, cohort levels, masks."""

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

from biomotion import (VARIABLES, MixedCycleModel, MixedEffectsRegression, Observations,
                       PooledCohorts, pool_cohorts)
from biomotion import design_matrix as inputs_from_meta

N = 20
LEG = np.array([v.startswith("RightUpperLeg") or v.startswith("RightLowerLeg") for v in VARIABLES])


def _cohort(rng, n_runners, speeds, observed, level=0.0, prefix="R"):
    """Cycles = mean shape + 4 deg per m/s on the hips + runner style + noise (+ a level)."""
    t = np.arange(N) / N
    shape = np.sin(2 * np.pi * t)[:, None] * np.linspace(5, 30, len(VARIABLES))
    rows, W = [], []
    for r in range(n_runners):
        style = rng.normal(0, 1.0, len(VARIABLES))
        height = rng.normal(1.75, 0.07)
        for v in speeds:
            W.append(shape + 4.0 * v * np.cos(2 * np.pi * t)[:, None] + style + level
                     + rng.normal(0, 0.3, (N, len(VARIABLES))))
            rows.append({"subject": f"{prefix}{r:02d}", "trial": f"v{v}", "sex": "M",
                         "age": 30.0 + r, "height_m": height, "weight_kg": 70.0,
                         "speed_m_s": v, "stride_duration_s": 0.7})
    W = np.stack(W)
    W[..., ~observed] = 0.0
    return Observations(W, pd.DataFrame(rows), observed)


def test_inputs_from_meta_codes_sex_and_unknowns():
    meta = pd.DataFrame({"age": [30, np.nan], "height_m": [1.7, 1.8], "weight_kg": [60, 80],
                         "speed_m_s": [3, 4], "sex": ["F", None]})
    X = inputs_from_meta(meta)
    assert_allclose(X[0], [30, 1.7, 60, 3, 1])
    assert np.isnan(X[1, [0, 4]]).all()


def test_one_cohort_equals_the_regression_of_the_flattened_cycles(rng):
    obs = _cohort(rng, 8, (2.0, 3.0, 4.0), np.ones(len(VARIABLES), bool))
    model = MixedCycleModel(symmetry=False).fit(obs)
    reg = MixedEffectsRegression(degrees=(1, 2)).fit(
        inputs_from_meta(obs.meta), obs.W.reshape(len(obs), -1), obs.meta["subject"])
    assert_allclose(model.predict(obs.meta), reg.predict(inputs_from_meta(obs.meta)).reshape(
        obs.W.shape), atol=1e-9)
    band = model.band()
    assert band.level == 0.9 and band.n_runners == 8
    # the speed effect is recovered: 4 deg per m/s on the cosine
    d = model.predict(obs.meta.iloc[[1]]) - model.predict(obs.meta.iloc[[0]])
    assert_allclose(d[0, :, 0], 4.0 * np.cos(2 * np.pi * np.arange(N) / N), atol=0.3)


def test_unobserved_variables_hold_the_rest_pose(rng):
    obs = _cohort(rng, 6, (2.0, 4.0), LEG)
    pred = MixedCycleModel().fit(obs).predict(obs.meta)
    assert (pred[..., ~LEG] == 0).all() and np.abs(pred[..., LEG]).max() > 1


@pytest.mark.slow
def test_pooling_recovers_a_cohort_level_and_honours_masks(rng):
    full = np.ones(len(VARIABLES), bool)
    a = _cohort(rng, 8, (2.0, 3.0, 4.0, 5.0), full, prefix="A")
    b = _cohort(rng, 20, (2.5,), LEG, level=5.0, prefix="B")
    pooled = pool_cohorts({"a": a, "b": b})
    assert isinstance(pooled, PooledCohorts) and pooled.names == ("a", "b")
    assert pooled.meta["subject"].iloc[-1].startswith("b:")
    assert np.isnan(pooled.W[-1][..., ~LEG]).all()
    for pooling in ("measured", "em"):
        model = MixedCycleModel(pooling=pooling).fit(pooled)
        assert_allclose(model.offsets_[1, LEG], 5.0, atol=1.0)
        assert (model.offsets_[1, ~LEG] == 0).all()
        in_a = model.predict(b.meta.iloc[:1], cohort="a")
        in_b = model.predict(b.meta.iloc[:1], cohort="b")
        assert_allclose((in_b - in_a)[..., LEG], 5.0 * np.ones((1, N, LEG.sum())), atol=1.0)
        assert set(model.bands_) == {"a", "b"}
        assert (model.band("b").half_width[:, ~LEG] == 0).all()
    measured = MixedCycleModel().fit(pooled)
    # variables only cohort "a" measured are fitted on its rows alone
    alone = MixedCycleModel().fit(a)
    other = ~LEG
    assert_allclose(measured.predict(a.meta)[..., other], alone.predict(a.meta)[..., other],
                    atol=1e-9)


def test_errors(rng):
    obs = _cohort(rng, 4, (2.0, 3.0), LEG)
    with pytest.raises(TypeError, match="expected Observations or PooledCohorts"):
        MixedCycleModel().fit(obs.W)
    with pytest.raises(ValueError, match="pooling='x'"):
        MixedCycleModel(pooling="x").fit(obs)
    model = MixedCycleModel().fit(obs)
    with pytest.raises(ValueError, match="cohort='hamner'"):
        model.predict(obs.meta, cohort="hamner")
    with pytest.raises(ValueError, match="at least two"):
        pool_cohorts({"a": obs})
    short = Observations(obs.W[:, :10], obs.meta, obs.observed)
    with pytest.raises(ValueError, match="one common N"):
        pool_cohorts({"a": obs, "b": short})


def test_affine_form_and_input_override(rng):
    full = np.ones(len(VARIABLES), bool)
    a = _cohort(rng, 8, (2.0, 3.0, 4.0, 5.0), full, prefix="A")
    b = _cohort(rng, 12, (2.5,), LEG, level=5.0, prefix="B")
    model = MixedCycleModel().fit(pool_cohorts({"a": a, "b": b}))
    X = inputs_from_meta(b.meta.iloc[:3])
    for cohort in ("a", "b"):
        c, A, Q = model.affine(cohort)
        assert_allclose((c + X @ A + X**2 @ Q).reshape(3, N, -1), model.predict(X, cohort),
                        atol=1e-9)
    # inputs given explicitly: the same fit as from the meta
    same = MixedCycleModel().fit(a, inputs=inputs_from_meta(a.meta))
    assert_allclose(same.predict(a.meta), MixedCycleModel().fit(a).predict(a.meta))
    with pytest.raises(ValueError, match="inputs of shape"):
        MixedCycleModel().fit(a, inputs=np.zeros((2, 5)))
