"""save_generator / load_generator: identical predictions, clear errors, atomic writes."""

import json

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

import biomotion.model._persistence as persistence
from biomotion import (BioMotionGenerator, DataError, NotFittedError, Observations,
                       load_generator, save_generator)


def _cohort(seed=0, n_subjects=6, N=10):
    rng = np.random.default_rng(seed)
    modes = rng.standard_normal((3, N, 72))
    W, rows = [], []
    for s in range(n_subjects):
        sex = "MF"[s % 2]
        h = rng.normal(1.7, 0.07)
        for v in (3.0, 3.5, 4.0, 4.5):
            W.append(10 * (v - 3.7) * modes[0] + 8 * (sex == "F") * modes[1]
                     + 60 * (h - 1.7) * modes[2] + rng.normal(0, 1, (N, 72)))
            rows.append(dict(subject=s, trial=v, sex=sex, age=25 + s, height_m=h,
                             weight_kg=22 * h * h + s, speed_m_s=v,
                             stride_duration_s=0.8 - 0.05 * v))
    return Observations(np.array(W), pd.DataFrame(rows))


# In-range inputs: those of two training observations (a man and a woman).
INPUTS = _cohort().meta.iloc[[4, 5]][["age", "sex", "height_m", "weight_kg", "speed_m_s"]]


@pytest.fixture(scope="module")
def gen():
    return BioMotionGenerator(regression="pls", pa_iterations=200).fit(_cohort())


def test_round_trip_predicts_identically(gen, tmp_path):
    path = tmp_path / "model.npz"
    save_generator(gen, path)
    loaded = load_generator(path)
    assert_allclose(loaded.predict(INPUTS), gen.predict(INPUTS), rtol=1e-12, atol=1e-12)
    assert_allclose(loaded.predict_scores(INPUTS), gen.predict_scores(INPUTS), rtol=1e-12)
    assert_allclose(loaded.predict_duration(INPUTS), gen.predict_duration(INPUTS), rtol=1e-12)
    one = INPUTS.iloc[1].to_dict()
    c0, c1 = gen.cycle(**one), loaded.cycle(**one)
    assert_allclose(c1.values, c0.values, rtol=1e-12)
    assert c1.stride_duration_s == pytest.approx(c0.stride_duration_s, rel=1e-12)
    assert loaded.summary() == gen.summary()
    pd.testing.assert_frame_equal(loaded.regression_.anova_table(), gen.regression_.anova_table())
    pd.testing.assert_frame_equal(loaded.parallel_.to_frame(), gen.parallel_.to_frame())
    assert loaded.input_ranges_ == gen.input_ranges_
    # Plain arrays only: readable without pickle.
    with np.load(path, allow_pickle=False) as z:
        assert all(z[k].dtype != object for k in z.files)
        meta = json.loads(str(z["meta"]))
    assert meta["format_version"] == persistence.FORMAT_VERSION
    assert meta["parameters"]["pa_iterations"] == 200


def test_fixed_components_model_round_trips(tmp_path):
    g = BioMotionGenerator(regression="pls", n_components=2).fit(_cohort(seed=1))
    save_generator(g, tmp_path / "m.npz")
    loaded = load_generator(tmp_path / "m.npz")
    assert loaded.parallel_ is None and loaded.n_components_ == 2
    assert_allclose(loaded.predict(INPUTS), g.predict(INPUTS), rtol=1e-12)


def test_mean_only_model_round_trips(tmp_path):
    """Pure noise: parallel analysis keeps no PC, the model is w0 (still saved and loaded)."""
    obs = _cohort(seed=2)
    rng = np.random.default_rng(0)
    noise = Observations(rng.standard_normal(obs.W.shape), obs.meta)
    with pytest.warns(UserWarning, match="retained no component"):
        g = BioMotionGenerator(regression="pls", pa_iterations=100).fit(noise)
    assert g.n_components_ == 0
    assert_allclose(g.predict(INPUTS)[0], noise.W.mean(axis=0), atol=1e-12)
    save_generator(g, tmp_path / "mean.npz")
    assert_allclose(load_generator(tmp_path / "mean.npz").predict(INPUTS), g.predict(INPUTS),
                    rtol=1e-12)


def _rewrite(src, dst, **changes):
    with np.load(src, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta"]))
    meta.update(changes)
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(dst, **arrays)


def test_newer_damaged_and_foreign_files_raise(gen, tmp_path):
    good = tmp_path / "good.npz"
    save_generator(gen, good)
    newer = tmp_path / "newer.npz"
    _rewrite(good, newer, format_version=persistence.FORMAT_VERSION + 1)
    with pytest.raises(DataError, match=rf"newer.npz: format_version {persistence.FORMAT_VERSION + 1} is newer .*upgrade"):
        load_generator(newer)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(DataError, match=r"truncated.npz: .*damaged, truncated"):
        load_generator(truncated)
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, x=np.arange(3))
    with pytest.raises(DataError, match="foreign.npz: no 'meta' entry"):
        load_generator(foreign)
    other = tmp_path / "other.npz"
    _rewrite(good, other, format="something-else")
    with pytest.raises(DataError, match="other.npz: format 'something-else'"):
        load_generator(other)
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    with pytest.raises(DataError, match="notes.txt"):
        load_generator(text)
    with pytest.raises(DataError, match="file not found"):
        load_generator(tmp_path / "missing.npz")
    broken = tmp_path / "broken.npz"
    with np.load(good, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if k != "affine_coef"}
    np.savez(broken, **arrays)
    with pytest.raises(DataError, match="broken.npz: incomplete model file"):
        load_generator(broken)


def test_write_is_atomic(gen, tmp_path, monkeypatch):
    path = tmp_path / "model.npz"
    path.write_bytes(b"previous model")

    def fail(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(persistence.np, "savez_compressed", fail)
    with pytest.raises(OSError, match="disk full"):
        save_generator(gen, path)
    assert path.read_bytes() == b"previous model"
    assert [p.name for p in tmp_path.iterdir()] == ["model.npz"]
    with pytest.raises(NotFittedError):
        save_generator(BioMotionGenerator(regression="pls"), tmp_path / "x.npz")


def test_statistical_choices_and_gender_table_round_trip(tmp_path):
    g = BioMotionGenerator(regression="pls", pa_iterations=50, pa_method="correlation", gender_test="trial",
                           pls_scale=False).fit(_cohort(seed=2))
    save_generator(g, tmp_path / "m.npz")
    loaded = load_generator(tmp_path / "m.npz")
    assert loaded.get_params() == g.get_params()
    assert_allclose(loaded.pca_.scale_, g.pca_.scale_)
    assert_allclose(loaded.predict(INPUTS), g.predict(INPUTS), rtol=1e-12, atol=1e-12)
    pd.testing.assert_frame_equal(loaded.gender_table(), g.gender_table())
    assert loaded.parallel_.null == "identity" and loaded.summary() == g.summary()
    with pytest.raises(ValueError, match="refit the generator"):
        loaded.gender_table(mixed=True)


def test_model_written_before_the_statistical_choices_loads_as_fitted(gen, tmp_path):
    """A file without pa_null / gender_test / pls_scale, the PCA scale, the runner-level
    table or the contact model (format 1 as first written) loads with the choices it was
    fitted with, and contact timing from the force-plate fallback."""
    path = tmp_path / "old.npz"
    save_generator(gen, path)
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if k not in ("pca_scale", "quadratic_coef")
                  and not k.startswith(("gender_table_", "contact_", "style_"))}
    meta = json.loads(str(arrays["meta"]))
    meta["format_version"] = 1
    del meta["style"]
    for key in ("pa_null", "gender_test", "pls_scale", "regression", "band_level",
                "style_components"):
        del meta["parameters"][key]
    for key in ("gender_table_columns", "contact_source", "contact_n_fitted", "mixed"):
        del meta[key]
    for key in ("gender_test", "scale"):
        del meta["regression"][key]
    del meta["parallel"]["null"]
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez_compressed(path, **arrays)
    old = load_generator(path)
    assert (old.pa_null, old.gender_test, old.pls_scale) == ("identity", "trial", True)
    assert_allclose(old.predict(INPUTS), gen.predict(INPUTS), rtol=1e-12, atol=1e-12)
    assert list(old.gender_table().columns) == ["PC", "component", "p_trial", "in_model"]
    assert old.contact_.source_ == "Hamner & Delp (2013) force plates"
