"""Sampled individuals: the style model, sampling, reproducibility, model files, validation."""

import json
import warnings

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

import biomotion as bm
from biomotion import BioMotionGenerator, Style, StyleModel, load_generator, save_generator
from biomotion.model._inputs import design_from_meta
from biomotion.model._rom import RomLimiter
from test_generator import synthetic_cohort

ONE = {"age": 30.0, "sex": "F", "height_m": 1.68, "weight_kg": 60.0, "speed_m_s": 3.5}


def _fit(cohort, preset="mixed", **params):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return BioMotionGenerator.from_preset(preset, pa_iterations=50, **params).fit(cohort)


@pytest.fixture(scope="module")
def cohort():
    return synthetic_cohort()


@pytest.fixture(scope="module")
def mixed(cohort):
    return _fit(cohort)


@pytest.fixture(scope="module")
def paper(cohort):
    return _fit(cohort, "paper")


def test_style_model_recovers_runner_and_stride_covariance():
    """Deviations u_i + e_ij with known covariances: Sigma_u net of the stride noise."""
    rng = np.random.default_rng(0)
    R, J = 2000, 4
    sd_u, sd_e = np.array([2.0, 1.0, 0.5]), np.array([3.0, 2.0, 2.0])
    u = rng.standard_normal((R, 3)) * sd_u
    D = np.repeat(u, J, axis=0) + rng.standard_normal((R * J, 3)) * sd_e
    groups = np.repeat(np.arange(R), J)
    model = StyleModel().fit(D, groups, "in-sample")
    assert_allclose(np.sqrt(np.diag(model.runner_cov_)), sd_u, rtol=0.15)
    assert_allclose(np.sqrt(np.diag(model.stride_cov_)), sd_e, rtol=0.05)
    # the covariance of the runner means alone holds a quarter of the stride noise
    naive = np.cov(D.reshape(R, J, 3).mean(axis=1).T).diagonal()
    assert_allclose(naive, sd_u**2 + sd_e**2 / J, rtol=0.1)
    assert model.n_runners_ == R and model.available
    # samples of it have the total spread sd_u^2 + sd_e^2
    dev = model.deviations([Style(1, i) for i in range(4000)])
    assert_allclose(dev.std(axis=0), np.sqrt(sd_u**2 + sd_e**2), rtol=0.1)


def test_one_stride_per_runner_is_all_runner_level():
    rng = np.random.default_rng(1)
    model = StyleModel().fit(rng.standard_normal((30, 2)), np.arange(30), "in-sample")
    assert not model.stride_cov_.any()
    assert np.diag(model.runner_cov_).min() > 0.3


def test_samples_are_reproducible_by_seed_and_prefix_stable(mixed):
    a = mixed.sample(ONE, n=5, seed=3)
    b = mixed.sample(ONE, n=5, seed=3)
    c = mixed.sample(ONE, n=3, seed=3)
    d = mixed.sample(ONE, n=5, seed=4)
    for x, y in zip(a, b):
        assert_allclose(x.values, y.values, rtol=0, atol=0)
    for x, y in zip(a, c):  # the same people (to rounding: BLAS blocks 3 and 5 rows apart)
        assert_allclose(x.values, y.values, rtol=0, atol=1e-9)
    assert all(np.abs(x.values - y.values).max() > 1e-3 for x, y in zip(a, d))
    assert [x.style for x in a] == [Style(3, i) for i in range(5)]
    assert all(x.sampled and not np.allclose(x.values, x.mean_values) for x in a)
    assert not mixed.cycle(**ONE).sampled


def test_a_style_is_the_same_person_at_any_speed(mixed):
    style = mixed.sample(ONE, n=2, seed=8)[1].style
    slow = mixed.cycle(**{**ONE, "speed_m_s": 3.0}, style=style)
    fast = mixed.cycle(**{**ONE, "speed_m_s": 4.2}, style=style)
    assert slow.rom_scale == fast.rom_scale == 1.0
    # the person's deviation from the average runner is the same at both speeds
    assert_allclose(slow.values - slow.mean_values, fast.values - fast.mean_values, atol=1e-10)
    assert_allclose(slow.mean_values, mixed.cycle(**{**ONE, "speed_m_s": 3.0}).values,
                    atol=1e-10)
    # and sample() at the same inputs gives the same cycle as cycle(style=)
    again = mixed.sample({**ONE, "speed_m_s": 3.0}, n=2, seed=8)[1]
    assert_allclose(again.values, slow.values, atol=1e-10)
    # another stride draw of the same runner differs a little, another runner more
    other_stride = mixed.cycle(**ONE, style=style.next_stride())
    other_runner = mixed.cycle(**ONE, style=Style(8, 0))
    same = mixed.cycle(**ONE, style=style)
    assert 0 < np.abs(other_stride.values - same.values).mean() \
        < np.abs(other_runner.values - same.values).mean()


def _snapshot(obj):
    return {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in vars(obj).items()}


def _same(before, after):
    assert before.keys() == after.keys()
    for k, v in before.items():
        if isinstance(v, np.ndarray):
            assert np.array_equal(v, after[k]), k
        else:
            assert v is after[k] or v == after[k], k


@pytest.mark.parametrize("which", ["mixed", "paper"])
def test_sampling_writes_nothing_onto_the_fitted_generator(which, mixed, paper):
    """The app shares one fitted generator across sessions: fit alone writes fitted state."""
    gen = {"mixed": mixed, "paper": paper}[which]
    before = _snapshot(gen)
    style_before = _snapshot(gen.style_)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        gen.sample(ONE, n=4, seed=1)
        gen.sample(pd.DataFrame([ONE, {**ONE, "speed_m_s": 8.0}]), seed=2)
        gen.cycle(**ONE, style=Style(5))
        gen.predict(pd.DataFrame([ONE]), styles=[Style(5)])
        bm.speed_ramp(gen, [3.0, 3.5, 4.0], style=Style(5),
                      **{k: v for k, v in ONE.items() if k != "speed_m_s"})
    _same(before, _snapshot(gen))
    _same(style_before, _snapshot(gen.style_))


def test_sampled_cycles_go_through_the_range_of_motion_policy(mixed):
    with pytest.warns(bm.RangeOfMotionWarning, match="sampled individuals left the range"):
        cycles = mixed.sample({**ONE, "speed_m_s": 9.0}, n=20, seed=0)
    limiter = RomLimiter(mixed.n_samples_)
    assert any(c.rom_scale < 1 for c in cycles)
    for c in cycles:
        assert limiter.inside(c.values.ravel())
        assert (c.rom_scale < 1) == bool(c.rom_limited_by)


def test_a_table_of_inputs_gives_one_individual_per_row(mixed):
    table = pd.DataFrame([ONE, {**ONE, "sex": "M", "height_m": 1.8, "speed_m_s": 4.0}])
    cycles = mixed.sample(table, seed=2)
    assert [c.inputs["sex"] for c in cycles] == ["F", "M"]
    assert cycles[1].inputs["height_m"] == 1.8
    assert cycles[1].stride_duration_s < cycles[0].stride_duration_s  # faster
    assert_allclose(cycles[1].values, mixed.cycle(**table.iloc[1].to_dict(),
                                                  style=Style(2, 1)).values, atol=1e-10)


@pytest.mark.parametrize("kwargs, match", [
    ({"n": 0}, r"n=0; expected 1-10000"), ({"n": 10_001}, r"n=10001; expected"),
    ({"n": 2.5}, r"n=2.5; expected a whole number"), ({"n": True}, r"n=True"),
    ({"seed": -1}, r"seed=-1; expected a whole number 0-4294967295"),
    ({"seed": 2**32}, r"seed=4294967296"), ({"seed": 1.0}, r"seed=1.0"),
    ({"seed": "7"}, r"seed='7'"), ({"seed": None}, r"seed=None"),
])
def test_bad_seeds_and_sizes_are_named(mixed, kwargs, match):
    with pytest.raises(ValueError, match=match):
        mixed.sample(ONE, **kwargs)


def test_bad_styles_and_tables_are_named(mixed):
    with pytest.raises(TypeError, match="expected a biomotion.Style"):
        mixed.cycle(**ONE, style=3)
    with pytest.raises(ValueError, match="index=-2"):
        Style(0, -2)
    with pytest.raises(ValueError, match="3 input rows"):
        mixed.sample(pd.DataFrame([ONE] * 3), n=2)
    with pytest.raises(ValueError, match="1 styles for 2 input rows"):
        mixed.predict(pd.DataFrame([ONE] * 2), styles=[Style(0)])
    with pytest.raises(TypeError, match="expected a dict"):
        mixed.sample([ONE])
    with pytest.raises(ValueError, match="height_m=-1"):
        mixed.sample({**ONE, "height_m": -1.0})


@pytest.mark.parametrize("preset", sorted(bm.PRESETS))
def test_every_preset_has_a_leave_one_runner_out_style_model(cohort, preset):
    gen = _fit(cohort, preset)
    assert gen.style_.available and gen.style_.source_ == "leave-one-runner-out"
    assert gen.style_.n_runners_ == cohort.meta["subject"].nunique()
    assert gen.style_.n_components == min(gen.style_loadings_.shape[0], 100)
    assert "style model:" in gen.summary()
    cycles = gen.sample(ONE, n=3, seed=0)
    assert len({round(float(c.values.sum()), 6) for c in cycles}) == 3


def test_style_components_choose_the_space(cohort):
    retained = _fit(cohort, "paper", style_components="retained")
    assert retained.style_.n_components == retained.n_components_
    seven = _fit(cohort, "paper", style_components=retained.n_components_ + 2)
    assert seven.style_.n_components == retained.n_components_ + 2
    with pytest.raises(ValueError, match="style_components=0"):
        _fit(cohort, "paper", style_components=0)
    with pytest.raises(ValueError, match="style_components=1; expected 'retained'"):
        _fit(cohort, "paper", n_components=3, style_components=1)


def test_pls_deviations_are_refits_without_each_runner(cohort):
    """The paper's step 5 refitted without each runner (its choices kept), checked against
    scikit-learn's PLSRegression fitted on the other runners, PC by PC."""
    from sklearn.cross_decomposition import PLSRegression

    men = synthetic_cohort(n_subjects=8, sexes="M")
    gen = _fit(men, "paper", style_components="retained")
    design, _, kept = design_from_meta(men.meta)
    D, groups = gen.step5_.held_out_deviations(men, design, kept, gen.pca_)
    scores = gen.pca_.transform(men.W)
    X = design[:, [j for j, f in enumerate(bm.INPUT_COLUMNS[:4]) if f in kept]]
    reg = gen.regression_
    for runner in np.unique(groups)[:3]:
        held = groups == runner
        for j, k in enumerate(reg.n_pls_components_):
            if k == 0:
                pred = scores[~held, j].mean()
            else:
                pls = PLSRegression(n_components=int(k), scale=True).fit(X[~held], scores[~held, j])
                pred = pls.predict(X[held]).ravel()
            assert_allclose(D[held, j], scores[held, j] - pred, atol=1e-8)


@pytest.mark.slow
def test_validation_samples_come_from_a_fold_refit_without_the_runner(cohort):
    """A fold refit from scratch gives the same sampled individuals for the same seed."""
    res = bm.validate(cohort, "loso", baselines={}, sample_seed=5,
                      generator_params={"pa_iterations": 50})
    samples = res.samples["generator"]
    assert samples.shape == cohort.W.shape
    subjects = cohort.meta["subject"].astype(str)
    names = sorted(subjects.unique())
    test = res.folds[2]
    runner = subjects.iloc[test[0]]
    train = cohort.subset(np.flatnonzero(subjects != runner))
    gen = _fit(train, "mixed")
    assert gen.style_.n_runners_ == len(names) - 1
    styles = [Style(5, names.index(runner), j) for j in range(len(test))]
    meta = cohort.meta.iloc[test][["age", "sex", "height_m", "weight_kg", "speed_m_s"]]
    # (the fold's PCA comes from the cohort's Gram matrix: its trailing components, which the
    # style model spans, agree with a fresh decomposition to about 1e-7 deg)
    assert_allclose(samples[test], gen.predict(meta, styles=styles), atol=1e-6)
    # one individual per runner: its strides share the runner-level draw
    assert not np.allclose(samples[test[0]], samples[test[1]])
    with pytest.raises(ValueError, match="seed=-3"):
        bm.validate(cohort, "loso", baselines={}, sample_seed=-3)
    # without sample_seed the folds fit no style model and sample nothing
    assert not bm.validate(cohort, "loso", baselines={},
                           generator_params={"pa_iterations": 50}).samples


def test_model_file_keeps_the_style_model(mixed, tmp_path):
    path = tmp_path / "m.npz"
    save_generator(mixed, path)
    back = load_generator(path)
    for a, b in zip(mixed.sample(ONE, n=3, seed=9), back.sample(ONE, n=3, seed=9)):
        assert_allclose(a.values, b.values, rtol=0, atol=0)
    assert back.style_.source_ == mixed.style_.source_
    assert back.style_components == "all"


def _rewrite(src, dst, meta_change=None, arrays_change=None, drop=()):
    with np.load(src, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if k not in drop}
    meta = json.loads(str(arrays["meta"]))
    if meta_change:
        meta_change(meta)
    if arrays_change:
        arrays_change(arrays)
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez_compressed(dst, **arrays)


def test_format_3_files_load_without_a_style_model(mixed, tmp_path):
    good, old = tmp_path / "good.npz", tmp_path / "old.npz"
    save_generator(mixed, good)

    def to_v3(meta):
        meta["format_version"] = 3
        del meta["style"]
        del meta["parameters"]["style_components"]
        for band in meta["mixed"]["bands"]:
            del band["curve_multiplier"]  # format 4 too

    _rewrite(good, old, to_v3, drop=("style_runner_cov", "style_stride_cov", "style_loadings"))
    gen = load_generator(old)
    assert_allclose(gen.predict(pd.DataFrame([ONE])), mixed.predict(pd.DataFrame([ONE])),
                    atol=1e-12)
    assert not gen.style_.available
    assert gen.band_.curve_multiplier is None and gen.band_.curve_half_width is None
    with pytest.raises(ValueError, match=r"without a style model \(a model file of format 3"):
        gen.sample(ONE)


def test_damaged_style_entries_are_refused(mixed, tmp_path):
    good = tmp_path / "good.npz"
    save_generator(mixed, good)

    def negative(arrays):
        arrays["style_runner_cov"] = -np.eye(len(arrays["style_runner_cov"]))

    _rewrite(good, tmp_path / "a.npz", arrays_change=negative)
    with pytest.raises(bm.DataError, match="'style_runner_cov' is not a covariance"):
        load_generator(tmp_path / "a.npz")

    def source(meta):
        meta["style"]["source"] = "guessed"

    _rewrite(good, tmp_path / "b.npz", source)
    with pytest.raises(bm.DataError, match="style.source = 'guessed'"):
        load_generator(tmp_path / "b.npz")

    def shape(arrays):
        arrays["style_loadings"] = arrays["style_loadings"][:, :10]

    _rewrite(good, tmp_path / "c.npz", arrays_change=shape)
    with pytest.raises(bm.DataError, match="'style_loadings' has shape"):
        load_generator(tmp_path / "c.npz")
    _rewrite(good, tmp_path / "d.npz", drop=("style_stride_cov",))
    with pytest.raises(bm.DataError, match="missing entry 'style_stride_cov'"):
        load_generator(tmp_path / "d.npz")
