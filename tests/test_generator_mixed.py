"""BioMotionGenerator with regression='mixed': synthesis, bands, pooled cohorts, model files."""

import json
import warnings

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

from biomotion import (VARIABLES, BioMotionGenerator, DataError, MixedCycleModel,
                       Observations, load_generator, pool_cohorts, save_generator)
from biomotion import design_matrix as inputs_from_meta
from _cohorts import synthetic_cohort

INPUTS = pd.DataFrame({"age": [25.0, 40.0], "sex": ["M", "F"], "height_m": [1.80, 1.62],
                       "weight_kg": [75.0, 58.0], "speed_m_s": [3.0, 4.2]})


@pytest.fixture(scope="module")
def cohort():
    return synthetic_cohort()


@pytest.fixture(scope="module")
def mixed(cohort):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return BioMotionGenerator.from_preset("mixed", pa_iterations=50).fit(cohort)


def _leg_cohort(cohort, level=4.0):
    """A second cohort: the right leg only, one speed per runner, its own level."""
    leg = np.array([v.startswith(("RightUpperLeg", "RightLowerLeg")) for v in VARIABLES])
    first = cohort.meta.groupby("subject").head(1).index.to_numpy()
    W = cohort.W[first] + level
    W[..., ~leg] = 0.0
    meta = cohort.meta.iloc[first].reset_index(drop=True).assign(
        subject=lambda m: "L" + m["subject"], stride_duration_s=np.nan)
    return Observations(W, meta, leg & cohort.observed), leg


def test_predictions_are_the_mixed_model_and_the_paper_preset_is_unchanged(cohort, mixed):
    model = MixedCycleModel().fit(cohort)
    assert_allclose(mixed.predict(INPUTS), model.predict(INPUTS), atol=1e-9)
    assert mixed.regression == "mixed" and mixed.regression_.__class__ is MixedCycleModel
    assert BioMotionGenerator.from_preset("paper").regression == "pls"
    assert mixed.n_components_ >= 1 and mixed.parallel_ is not None  # step 4 still shown
    assert mixed.gender_table().empty
    assert mixed.predict_scores(INPUTS).shape == (2, mixed.n_components_)


def test_parallel_analysis_settings_do_not_change_the_mixed_model(cohort, mixed):
    """The app fits and validates a mixed preset once for every iteration count and seed
    (biomotion_app._shared.settings_used): its cycles, band and duration must not move."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        other = BioMotionGenerator.from_preset("mixed", pa_iterations=10,
                                               random_state=123).fit(cohort)
    assert_allclose(other.predict(INPUTS), mixed.predict(INPUTS), rtol=0, atol=1e-12)
    assert_allclose(other.band().half_width, mixed.band().half_width, rtol=0, atol=1e-12)
    assert_allclose(other.predict_duration(INPUTS), mixed.predict_duration(INPUTS),
                    rtol=0, atol=1e-12)


def test_square_speed_term_batch_single_and_cycle_agree(cohort, mixed):
    gen = BioMotionGenerator.from_preset("mixed", pa_iterations=50)
    gen.fit(cohort)
    # force a square term through the map to check every path uses it
    gen._set_affine(gen.affine_coef_, gen.affine_intercept_,
                    np.outer(np.eye(5)[3], np.linspace(0, 1, gen.affine_coef_.shape[1])))
    X = gen.design(INPUTS)
    expect = (X @ gen.affine_coef_ + gen.affine_intercept_
              + X**2 @ gen.quadratic_coef_).reshape(2, gen.n_samples_, -1)
    assert_allclose(gen.synthesize(X), expect, atol=1e-10)
    assert_allclose(gen.synthesize(X[:1]), expect[:1], atol=1e-10)
    one = gen.cycle(25.0, "M", 1.80, 3.0, weight_kg=75.0)
    assert_allclose(one.values, expect[0], atol=1e-10)


def test_cycle_carries_the_band_and_the_csv_holds_it(mixed, tmp_path):
    cycle = mixed.cycle(30.0, "F", 1.68, 3.5, weight_kg=60.0)
    assert cycle.band_level == 0.9 and cycle.band.shape == cycle.values.shape
    assert_allclose(cycle.band, mixed.band_.half_width)
    assert (cycle.band[:, ~mixed.observed_] == 0).all() and cycle.band.max() > 0
    assert_allclose(cycle.upper - cycle.lower, 2 * cycle.band)
    path = tmp_path / "cycle.csv"
    cycle.to_csv(path)
    table = pd.read_csv(path)
    observed = [v for v, o in zip(VARIABLES, mixed.observed_) if o]
    assert list(table.columns[:73]) == ["phase", *VARIABLES]
    first = observed[0]
    assert list(table.columns[73:75]) == [f"{first}_pointwise_lower", f"{first}_pointwise_upper"]
    assert len(table.columns) == 73 + 4 * len(observed)  # pointwise, then whole-curve
    assert list(table.columns) == cycle.frame_columns()
    j = VARIABLES.index(first)
    assert_allclose(table[f"{first}_pointwise_upper"], cycle.values[:, j] + cycle.band[:, j],
                    rtol=1e-9)
    assert_allclose(table[f"{first}_wholecurve_lower"],
                    cycle.values[:, j] - cycle.curve_band[:, j], rtol=1e-9)
    # a whole curve inside its band at 90 % needs a wider band than 90 % of its samples
    assert (cycle.curve_band[:, mixed.observed_] >= cycle.band[:, mixed.observed_]).all()
    paper = BioMotionGenerator.from_preset("paper", pa_iterations=20)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        paper.fit(synthetic_cohort(n_subjects=6))
    plain = paper.cycle(30.0, "F", 1.68, 3.5, weight_kg=60.0)
    assert plain.band is None and plain.frame_columns() == list(plain.to_frame().columns)
    assert paper.band() is None


def test_pooled_cohorts_frames_and_summary(cohort):
    legs, leg = _leg_cohort(cohort)
    pooled = pool_cohorts({"full": cohort, "legs": legs})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        gen = BioMotionGenerator.from_preset("mixed", pa_iterations=30).fit(pooled)
        with pytest.raises(ValueError, match="need regression='mixed'"):
            BioMotionGenerator(regression="pls", pa_iterations=30).fit(pooled)
    assert gen.cohorts_ == ("full", "legs")
    assert gen.pca_.n_observations_ == len(cohort)  # the reference cohort's PCA
    base = gen.predict(INPUTS)
    shifted = gen.predict(INPUTS, cohort="legs")
    assert_allclose((shifted - base)[..., leg & cohort.observed], 4.0, atol=0.8)
    assert_allclose((shifted - base)[..., ~leg], 0.0)
    c = gen.cycle(30.0, "M", 1.75, 3.0, weight_kg=70.0, cohort="legs")
    assert_allclose(c.band, gen.band("legs").half_width)
    text = gen.summary()
    assert "pooled cohorts: full, legs" in text and "variables of full + legs" in text
    with pytest.raises(ValueError, match="cohort='nope'"):
        gen.predict(INPUTS, cohort="nope")


@pytest.mark.parametrize("pooled", [False, True])
def test_model_file_round_trip(cohort, tmp_path, pooled):
    data = pool_cohorts({"full": cohort, "legs": _leg_cohort(cohort)[0]}) if pooled else cohort
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        gen = BioMotionGenerator.from_preset("mixed", pa_iterations=30).fit(data)
    path = tmp_path / "mixed.npz"
    save_generator(gen, path)
    back = load_generator(path)
    for cohort_name in gen.cohorts_:
        assert_allclose(back.predict(INPUTS, cohort=cohort_name),
                        gen.predict(INPUTS, cohort=cohort_name), atol=1e-12)
        assert_allclose(back.band(cohort_name).half_width, gen.band(cohort_name).half_width)
    assert back.summary() == gen.summary()
    assert back.regression == "mixed" and back.mixed_choice_ == gen.mixed_choice_


def _with_meta(**changes):
    def change(meta):
        return np.array(json.dumps({**json.loads(str(meta)), **changes}))
    return change


@pytest.mark.parametrize("member, change, message", [
    ("band_half_width", lambda v: np.full_like(v, 1e300), r"'band_half_width' holds 1e\+300; "
     r"expected widths from 0 to 360"),
    ("band_half_width", lambda v: -v - 1, r"'band_half_width' holds -[\d.]+; expected widths"),
    ("meta", _with_meta(factors=[]), r"entry 'factors' lists \[\] but 'affine_coef' uses age, "
     r"height_m, weight_kg, speed_m_s, gender too"),
])
def test_a_damaged_mixed_model_file_is_refused(mixed, tmp_path, member, change, message):
    """Issue 25: impossible band widths; a factor list that hides inputs the model uses."""
    path = tmp_path / "mixed.npz"
    save_generator(mixed, path)
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays[member] = change(arrays[member])
    np.savez(path, **arrays)
    with pytest.raises(DataError, match=message):
        load_generator(path)


def test_bad_parameters(cohort):
    with pytest.raises(ValueError, match="regression='ridge'"):
        BioMotionGenerator(regression="ridge").fit(cohort)
    with pytest.raises(ValueError, match="band_level=1.5"):
        BioMotionGenerator(regression="mixed", band_level=1.5).fit(cohort)


def test_inputs_the_generator_drops_are_not_used(cohort):
    """One sex in the cohort: the gender factor is dropped, the mixed model never sees it."""
    men = cohort.subset(np.flatnonzero(cohort.meta["sex"].to_numpy() == "M"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        gen = BioMotionGenerator.from_preset("mixed", pa_iterations=30).fit(men)
    assert "gender" not in gen.factors_
    assert (gen.affine_coef_[4] == 0).all()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # INPUTS lie outside the men's ranges
        assert_allclose(gen.predict(INPUTS.assign(sex="M")),
                        gen.predict(INPUTS.assign(sex="F")))
    X = inputs_from_meta(men.meta)
    assert np.isfinite(X).all()
