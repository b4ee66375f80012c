"""The Streamlit app through streamlit.testing.v1.AppTest: every page, main widgets, uploads.

Streamlit's caches live in the process, so the cohort is read and the model
fitted once for the whole file; the model uses few parallel-analysis
iterations (a sidebar setting) to stay fast.
"""

from __future__ import annotations

import io
import json
import re
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from streamlit.runtime.media_file_manager import MediaFileManager
from streamlit.testing.v1 import AppTest
from streamlit.testing.v1 import app_test as app_test_module

import biomotion as bm

from _app import APP, app, make_zip, rejected, upload

ROOT = Path(__file__).resolve().parents[1]
PAGES = ["data", "pca", "parallel", "regression", "validation", "generator", "quiz", "own_data"]


class RecordingFiles(MediaFileManager):
    """Media manager that keeps each download's generator, by file name, for the tests."""

    deferred: dict = {}

    def add_deferred(self, data_callable, mimetype, coordinates, file_name=None, **kwargs):
        RecordingFiles.deferred[file_name] = data_callable
        return super().add_deferred(data_callable, mimetype, coordinates, file_name, **kwargs)


@pytest.fixture(autouse=True)
def record_downloads(monkeypatch):
    RecordingFiles.deferred = {}
    monkeypatch.setattr(app_test_module, "MediaFileManager", RecordingFiles)
    return RecordingFiles.deferred


def download(name: str) -> str:
    data = RecordingFiles.deferred[name]()
    return data.decode() if isinstance(data, bytes) else data


def no_problem(at: AppTest) -> None:
    assert not at.exception, [e.value for e in at.exception]
    assert not at.error, [e.value for e in at.error]


@pytest.mark.parametrize("page", [pytest.param(p, marks=pytest.mark.slow) if p == "validation" else p
                                  for p in PAGES])  # the validation page validates at once
def test_every_page_opens_with_its_teaching_box(page):
    at = app(page)
    no_problem(at)
    assert at.title[0].value
    box = [m.value for m in at.markdown if m.value.startswith("**")]
    for heading in ("What you see", "Try this", "Watch out"):
        text = next((b for b in box if b.startswith(f"**{heading}**")), None)
        assert text is not None, f"{page}: no '{heading}' in the teaching box"
        assert len(text.split()) >= 15, f"{page}: '{heading}' says too little: {text!r}"


def _shown_text(at: AppTest) -> str:
    """Every element's protobuf (text, tables, figure specs) on the page, as text."""
    def walk(node):
        proto = getattr(node, "proto", None)
        if proto is not None:
            yield str(proto)
        for child in getattr(node, "children", {}).values():
            yield from walk(child)

    # Plotly's JSON writes "/" as \u002f (escaped once more by the protobuf's text form).
    return re.sub(r"\\+u002f", "/", "\n".join(walk(at._tree)))


@pytest.mark.slow  # every page, a validation among them
def test_no_server_path_on_any_page(monkeypatch, tmp_path):
    """Issue 13: the raw-trial figure's title showed the trial's path in the server cache."""
    import tempfile

    folders = {str(bm.cache_dir()), str(ROOT), str(Path.home()), tempfile.gettempdir()}
    at = app()
    at.toggle(key="data_load_raw").set_value(True).run() if at.toggle else None
    for page in PAGES:
        at.switch_page(f"biomotion_app/{page}.py").run()
        no_problem(at)
        shown = _shown_text(at)
        assert "Chosen stride" in shown or page != "data"
        for folder in folders:
            assert folder + "/" not in shown, f"{page} shows a server path under {folder}"


def test_variables_read_by_their_anatomical_names():
    at = app()
    box = at.selectbox(key="data_variable")
    assert box.value == "RightLowerLeg.z"
    assert "Right knee flexion/extension (RightLowerLeg.z)" in box.options
    assert bm.variable_label("RightLowerLeg.z") in _shown_text(at)  # the figure's axis
    at.switch_page("biomotion_app/generator.py").run()
    no_problem(at)
    dictionary = pd.read_csv(io.StringIO(download("runner_cycle_dictionary.csv")))
    cycle = pd.read_csv(io.StringIO(download("runner_cycle.csv")))
    described = set(dictionary["column"])
    assert described == set(cycle.columns) - {"phase"}  # the band's columns too (mixed)
    assert {"RightLowerLeg.z_pointwise_lower", "RightLowerLeg.z_pointwise_upper"} <= described
    rows = dictionary.set_index("column")
    knee = rows.loc["RightLowerLeg.z"]
    assert (knee["name"], knee["unit"]) == ("Right knee flexion/extension", "deg")
    upper = rows.loc["RightLowerLeg.z_pointwise_upper"]
    assert (upper["variable"], upper["unit"]) == ("RightLowerLeg.z", "deg")
    assert upper["note"].startswith("upper edge of the pointwise 90 % prediction band")
    assert rows.loc["RightLowerLeg.z_wholecurve_lower", "note"].startswith(
        "lower edge of the whole-curve 90 % prediction band")


def test_data_page_shows_the_cohort(simulated):
    at = app()
    no_problem(at)
    metrics = {m.label: m.value for m in at.metric}
    assert metrics["Trials"] == str(len(simulated))
    assert metrics["Participants"] == str(simulated.meta["subject"].nunique())
    table = at.dataframe[0].value
    assert list(table["subject"]) == list(simulated.meta["subject"])
    at.selectbox(key="data_trial").select_index(3).run()
    no_problem(at)
    assert "Chosen stride" in " ".join(m.value for m in at.markdown)
    candidates = download("candidates_3.csv")
    assert "start_s" in candidates.splitlines()[0]
    assert "<html>" in download("curves_RightLowerLeg.z.html")[:200].lower()
    report = pd.read_csv(io.StringIO(download("cleaning_report.csv")))
    assert set(report["status"]) <= {"kept", "rejected", "failed"}


def test_fresh_machine_opens_without_simulating(tmp_path, monkeypatch):
    """A fresh clone shows the lab from the bundle; raw trials are made only on request."""
    monkeypatch.setenv("BIOMOTION_CACHE", str(tmp_path))
    at = app()
    no_problem(at)
    assert {m.label: m.value for m in at.metric}["Observations kept"] == "105"
    assert not at.toggle(key="data_load_raw").value
    assert "Chosen stride" not in " ".join(m.value for m in at.markdown)
    assert not any(tmp_path.iterdir())  # nothing generated
    at.toggle(key="data_load_raw").set_value(True).run()
    no_problem(at)
    assert "Chosen stride" in " ".join(m.value for m in at.markdown)


def test_pca_sliders_change_the_runner():
    at = app("pca")
    at.slider(key="pca_s0").set_value(2.0).run()
    no_problem(at)
    assert at.slider(key="pca_s0").value == 2.0
    at.selectbox(key="pca_pc").select(2).run()
    at.radio(key="pca_display").set_value("points").run()
    no_problem(at)
    corr = at.dataframe[-1].value
    assert list(corr.columns)[:2] == ["age", "sex (1 = woman)"]
    assert np.all(np.abs(corr.to_numpy(float)) <= 1 + 1e-9)


def test_parallel_analysis_runs_with_chosen_settings():
    at = app("parallel")
    at.number_input(key="pa_iter").set_value(30)
    at.selectbox(key="pa_quantile").set_value(0.5)
    at.button[0].click().run()  # the form's Run button
    no_problem(at)
    table = pd.read_csv(io.StringIO(download("parallel_analysis.csv")))
    retained = int(table["retained"].sum())
    assert {m.label: m.value for m in at.metric}["Components retained"] == str(retained)
    assert "30 iterations, quantile 0.5" in at.code[0].value


@pytest.mark.parametrize("page", ["parallel", "validation"])
def test_revisit_with_the_same_settings(page):
    """Issue 13: a second visit with the same settings, in the same session or another one
    on the same server, replayed a progress bar drawn from inside a cached function
    (CacheReplayClosureError)."""
    for _session in range(2):
        at = app(page)
        no_problem(at)
        at.switch_page("biomotion_app/data.py").run()
        at.switch_page(f"biomotion_app/{page}.py").run()
        no_problem(at)
        assert at.metric or at.code


def test_progress_cache_computes_once_and_reports_progress_only_then():
    from biomotion_app._progress_cache import ProgressCache

    cache, calls, seen = ProgressCache(max_entries=2), [], []

    def compute(progress):
        calls.append(1)
        progress(1, 1)
        return len(calls)

    assert cache.get_or_compute("a", compute, lambda d, t: seen.append((d, t))) == 1
    assert cache.get_or_compute("a", compute, lambda d, t: seen.append((d, t))) == 1
    assert seen == [(1, 1)]
    cache.get_or_compute("b", compute, lambda d, t: None)
    cache.get_or_compute("c", compute, lambda d, t: None)
    assert "a" not in cache and len(cache) == 2  # least recently used dropped
    with pytest.raises(ZeroDivisionError):
        cache.get_or_compute("d", lambda p: 1 / 0)
    assert "d" not in cache


def test_regression_shows_the_mixed_model_then_the_papers_fit():
    """Issue 11: with the mixed model (the app's default) the page shows what its
    cross-validation chose, then the paper preset's step 5 with a note saying so."""
    from biomotion_app import _shared as sh

    at = app("regression")
    no_problem(at)
    assert at.selectbox(key="model_preset").value == "mixed"
    gen = sh.generator("simulated-lab", sh.N_SAMPLES, "mixed", 50, 0)
    choice = pd.read_csv(io.StringIO(download("mixed_choice.csv")))
    assert list(choice["speed effect degree"]) == [m["degree"] for m in gen.mixed_choice_]
    assert list(choice["runners"]) == [18]
    assert any("has no PLS step" in i.value and "*paper*" in i.value for i in at.info)
    # The step-by-step sections are the paper preset's: its trial-level gender terms.
    paper = pd.read_csv(io.StringIO(download("gender_tests.csv")))
    np.testing.assert_array_equal(paper["in_model"], paper["p_trial"] < 0.05)
    expected = sh.generator("simulated-lab", sh.N_SAMPLES, "paper", 50, 0).gender_table()
    np.testing.assert_allclose(paper["p_trial"], expected["p_trial"])
    assert "preset *paper*" in " ".join(m.value for m in at.markdown)
    # The effects are the mixed model's (its speed effect is quadratic here: said so).
    effects = pd.read_csv(io.StringIO(download("effects_RightLowerLeg.z.csv")))
    from biomotion_app.regression import reference_runner

    ref = reference_runner(sh.observations("simulated-lab", sh.N_SAMPLES)[0].meta)
    j = bm.variable_index("RightLowerLeg.z")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        step = (gen.cycle(**{**ref, "speed_m_s": ref["speed_m_s"] + 1}).values[:, j]
                - gen.cycle(**ref).values[:, j])
    row = effects.set_index("input change").loc["speed +1 m/s"]
    np.testing.assert_allclose(row["largest change (deg)"], step[np.argmax(np.abs(step))],
                               atol=5e-4)
    quadratic = np.any(gen.quadratic_coef_[bm.FACTORS.index("speed_m_s")] != 0)
    shown = " ".join(m.value for m in at.markdown)
    assert ("whose effect its cross-validation made quadratic" in shown) == quadratic


def test_regression_tables_and_effects_in_degrees():
    at = app("regression")
    at.selectbox(key="model_preset").set_value("pls-runner").run()
    no_problem(at)
    assert not any("has no PLS step" in i.value for i in at.info)
    anova = pd.read_csv(io.StringIO(download("gender_anova.csv")))
    assert {"PC", "term", "Pr(>F)", "signif"} <= set(anova.columns)
    coef = pd.read_csv(io.StringIO(download("coefficients.csv")))
    assert {"PLS components", "a (men)", "b (women - men)"} <= set(coef.columns)
    tests = pd.read_csv(io.StringIO(download("gender_tests.csv")))
    assert list(tests.columns) == ["PC", "b", "p_trial", "p_runner", "runner_icc", "in_model"]
    # The pls-runner preset's gender terms follow the runner-level test; the paper's the trial's.
    np.testing.assert_array_equal(tests["in_model"], tests["p_runner"] < 0.05)
    shown = " ".join(m.value for m in at.markdown)
    assert "runner-level test" in shown and "not between a runner's trials" in shown
    at.selectbox(key="model_preset").set_value("paper").run()
    no_problem(at)
    paper = pd.read_csv(io.StringIO(download("gender_tests.csv")))
    np.testing.assert_array_equal(paper["in_model"], paper["p_trial"] < 0.05)
    assert paper["in_model"].any()  # the simulated lab: significant at trial level
    assert "preset *paper*" in " ".join(m.value for m in at.markdown)
    at.toggle(key="reg_mixed").set_value(True).run()
    no_problem(at)
    mixed = pd.read_csv(io.StringIO(download("gender_tests.csv")))
    assert "p_mixed" in mixed.columns and mixed["p_mixed"].between(0, 1).all()
    at.selectbox(key="model_preset").set_value("pls-runner").run()
    effects = pd.read_csv(io.StringIO(download("effects_RightLowerLeg.z.csv")))
    assert list(effects["input change"])[:3] == ["height +10 cm", "weight +10 kg",
                                                 "speed +1 m/s"]
    # Independently: 0.1 m x B[height] carried through the components V (eqs. 4 and 2).
    from biomotion_app import _shared as sh
    from biomotion_app.regression import input_effects, reference_runner

    gen = sh.generator("simulated-lab", sh.N_SAMPLES, "pls-runner", 50, 0)
    names = [f for f in bm.CONTINUOUS_INPUTS if f in gen.factors_]
    k = gen.n_components_
    V = gen.pca_.components_[:k].reshape(k, sh.N_SAMPLES, 72)
    expected = np.tensordot(0.1 * gen.regression_.B_[:, names.index("height_m")], V, axes=1)
    meta = sh.observations("simulated-lab", sh.N_SAMPLES)[0].meta
    curves, _ = input_effects(gen, reference_runner(meta), "RightLowerLeg.z")
    np.testing.assert_allclose(curves["height +10 cm"],
                               expected[:, bm.variable_index("RightLowerLeg.z")], atol=1e-6)


@pytest.mark.slow  # a validation per setting
def test_validation_runs_at_once_and_on_every_setting_change():
    at = app("validation")
    no_problem(at)
    assert not [b for b in at.button if not b.key.startswith("val_run_")], \
        "validation runs without a button (only the slow presets wait for one)"
    assert at.radio(key="val_protocol").value == "loso"  # leave one runner out by default
    assert "leave-one-subject-out" in at.code[0].value
    stats = pd.read_csv(io.StringIO(download("validation_stats.csv")))
    assert len(stats["model"].unique()) == 1 + len(bm.BASELINES)  # the generator, the baselines
    worst = pd.read_csv(io.StringIO(download("worst_predicted.csv")))
    assert worst["rmse_deg"].is_monotonic_decreasing and (worst["rmse_deg"] > 0).all()
    beside = " ".join(i.value for i in at.info)
    assert "mean cycle" in beside and "not a score to beat" in beside
    at.radio(key="val_protocol").set_value("loo").run()
    no_problem(at)
    assert "leave-one-out" in at.code[0].value
    # Leaving one observation out, the mixed model (its own CV in each of 105 folds) waits
    # for a button; the PLS presets and the baselines run at once.
    assert at.button(key="val_run_mixed")
    headline = pd.read_csv(io.StringIO(download("validation_headline.csv")))
    assert list(headline["model"])[:2] == ["generator, pls-runner preset",
                                           "generator, paper preset"]


@pytest.mark.slow
def test_validation_lists_both_presets_over_moving_curves():
    """Issue 15: every preset that runs at once, beside the baselines, over the moving
    curves (flat ones apart, by name), with RMSE per joint group and stride duration;
    the slow presets wait for a button."""
    at = app("validation")
    no_problem(at)
    headline = pd.read_csv(io.StringIO(download("validation_headline.csv"))).set_index("model")
    # Every model beside every baseline: mixed, pls-runner, paper, then every baseline.
    assert list(headline.index) == ["generator, mixed preset", "generator, pls-runner preset",
                                    "generator, paper preset",
                                    *(b.label for b in bm.BASELINES.values())]
    assert list(headline.columns)[:2] == ["RMSE per curve (deg)",
                                          "SEM per curve (deg, the paper's Fig. 5)"]
    comparisons = pd.read_csv(io.StringIO(download("validation_comparisons.csv")))
    assert set(comparisons["verdict"]) <= {"better", "worse", "indistinguishable"}
    groups = pd.read_csv(io.StringIO(download("validation_groups.csv"))).set_index("model")
    assert list(groups.index) == list(headline.index)
    assert {f"{m} {g}{u}" for m, u in (("SEM", " (deg)"), ("ICC", ""), ("RMSE", " (deg)"))
            for g in bm.JOINT_GROUPS} <= set(groups.columns)
    obs, _ = bm.load_observations("simulated-lab")
    for preset in ("mixed", "pls-runner", "paper"):  # recomputed by the library, apart
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = bm.validate(obs, "loso", preset=preset,
                              generator_params={"pa_iterations": 50, "random_state": 0})
        s = res.stats().set_index(["metric", "model"])["mean"]
        row = headline.loc[f"generator, {preset} preset"]
        np.testing.assert_allclose(row["RMSE per curve (deg)"],
                                   s[("rmse_per_curve_deg", "generator")], atol=5e-4)
        np.testing.assert_allclose(row["SEM per curve (deg, the paper's Fig. 5)"],
                                   s[("sem_per_curve_deg", "generator")], atol=5e-4)
        # each comparison with its interval over runners, as the library computes it
        mine = comparisons[comparisons["model"] == f"generator, {preset} preset"]
        lib = res.comparisons().query("model == 'generator'")
        assert list(mine["against"]) == [bm.BASELINES[b].label for b in lib["reference"]]
        np.testing.assert_allclose(mine["RMSE ratio"], lib["ratio"], atol=5e-4)
        np.testing.assert_allclose(mine["95 % interval, high"], lib["ci_high"], atol=5e-4)
        assert list(mine["verdict"]) == list(lib["verdict"])
        # Per joint group: the library's SEM; the ICC as a mean over the group's curves.
        np.testing.assert_allclose(groups.loc[f"generator, {preset} preset", "SEM knee (deg)"],
                                   s[("sem_deg_knee", "generator")], atol=5e-4)
        curves = res.per_curve[(res.per_curve["model"] == "generator")
                               & res.per_curve["moving"] & (res.per_curve["kind"] == "angle")]
        hip = curves[curves["variable"].str.contains("UpperLeg")]
        np.testing.assert_allclose(groups.loc[f"generator, {preset} preset", "ICC hip"],
                                   hip["icc"].mean(), atol=5e-4)
        if preset == "mixed":
            coverage_lib = res.band_coverage.set_index(["kind", "group"])
    np.testing.assert_allclose(headline.loc[bm.VALIDATION_MODELS["mean_cycle"],
                                            "SEM per curve (deg, the paper's Fig. 5)"],
                               s[("sem_per_curve_deg", "mean_cycle")], atol=5e-4)
    # The bands' coverage: only the mixed model has bands, pointwise and whole-curve.
    coverage = pd.read_csv(io.StringIO(download("validation_band_coverage.csv")))
    assert list(coverage["model"]) == ["generator, mixed preset"] * 2
    assert list(coverage["band"]) == ["pointwise", "whole-curve"]
    for row in coverage.to_dict("records"):
        lib = coverage_lib.loc[row["band"]]
        for group in ("all", *bm.JOINT_GROUPS):
            np.testing.assert_allclose(row[group], 100 * lib.loc[group, "coverage"], atol=0.05)
        np.testing.assert_allclose(row["moving"], 100 * lib.loc["moving", "coverage"],
                                   atol=0.05)
        # inside its interval over runners
        assert row["95 % interval, low"] <= row["moving"] <= row["95 % interval, high"]
    assert 85 < coverage["moving"].iloc[0] < 95 and 85 < coverage["moving"].iloc[1] < 95
    # The paper's ICC per observation, with what it cannot tell apart, read from this run.
    note = next(i.value for i in at.info if "ICC per observation" in i.value)
    mean_cycle_icc = s[("icc_per_observation", "mean_cycle")]
    assert f"**{mean_cycle_icc:.3f} for the mean cycle**" in note
    assert "cannot tell a model from the mean cycle" in note
    shown = " ".join(m.value for m in at.markdown)
    n_flat = len(res.flat_variables)
    assert f"The **{n_flat} nearly flat curves** are kept apart" in shown
    assert bm.variable_name(res.flat_variables[0]).lower() in shown
    flat = pd.read_csv(io.StringIO(download("flat_curves.csv")))
    assert sorted(flat["variable"]) == sorted(res.flat_variables)
    duration = pd.read_csv(io.StringIO(download("validation_duration.csv"))).set_index("model")
    d = res.duration_stats().set_index("model")
    np.testing.assert_allclose(duration.loc["generator, paper preset", "rmse_ms"],
                               d.loc["generator", "rmse_ms"], atol=5e-3)
    np.testing.assert_allclose(duration.loc[bm.DURATION_MODELS["speed_only"], "r2"],
                               d.loc["speed_only", "r2"], atol=5e-4)
    assert "speed-only model" in shown
    # The matched preset is not run at once: a button, and a note on why.
    assert at.button(key="val_run_matched")
    assert any("not run at once" in c.value for c in at.caption)
    from biomotion_app import _shared as sh
    assert not sh.validation_done("simulated-lab", sh.N_SAMPLES, "loso", "matched", 50, 0)
    # The detail section follows the chosen model.
    at.selectbox(key="val_model").set_value("paper").run()
    no_problem(at)
    assert "leave-one-subject-out" in at.code[0].value


def test_a_mixed_model_is_fitted_and_validated_once_for_every_seed():
    """Students who each pick a seed share one mixed fit and validation (its predictions do
    not depend on the seed or the iterations); the paper preset's depend on both."""
    from biomotion_app import _shared as sh

    key = sh.validation_key("simulated-lab", 50, "loso", "mixed", 1000, 0)
    assert sh.validation_key("simulated-lab", 50, "loso", "mixed", 50, 7) == key
    assert sh.settings_free("mixed") and not sh.settings_free("paper")
    # the paper preset's: by the PCs each fold retains (seeds that retain the same share it)
    assert sh.validation_key("simulated-lab", 50, "loso", "paper", 50, 7)[4] == "pcs"
    assert sh.validation_key("simulated-lab", 50, "loso", "matched", 50, 7)[-2:] == (200, 7)
    assert sh.settings_used("pls-runner", 200, 3) == (200, 3)


@pytest.mark.slow
def test_validation_runs_a_slow_preset_on_request():
    """The matched preset (its null simulated in every fold) runs only when asked for, then
    joins the table; on BMC-RIC (45 x 450) that takes seconds."""
    at = AppTest.from_file(APP, default_timeout=300)
    at.session_state["model_pa_iterations"] = 50
    at.session_state["cohort"] = "bmc-ric"
    at.run()
    at.switch_page("biomotion_app/validation.py").run()
    no_problem(at)
    headline = pd.read_csv(io.StringIO(download("validation_headline.csv")))
    assert "generator, matched preset" not in set(headline["model"])
    at.button(key="val_run_matched").click().run()
    no_problem(at)
    headline = pd.read_csv(io.StringIO(download("validation_headline.csv"))).set_index("model")
    assert "generator, matched preset" in headline.index
    assert not [b for b in at.button if b.key == "val_run_matched"]  # shown, no button now
    obs, _ = bm.load_observations("bmc-ric")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bm.validate(obs, "loso", preset="matched", generator_params={"random_state": 0})
    np.testing.assert_allclose(headline.loc["generator, matched preset", "RMSE per curve (deg)"],
                               res.stats().set_index(["metric", "model"]).loc[
                                   ("rmse_per_curve_deg", "generator"), "mean"], atol=5e-4)
    at.selectbox(key="val_model").set_value("matched").run()
    no_problem(at)


def test_quiz_keeps_score_and_reveals_both_curves():
    at = app("quiz")
    no_problem(at)
    assert at.metric[0].value == "no guess yet"
    real = at.session_state["quiz_round"]["real"]
    at.button(key=f"quiz_guess_{'AB'[real]}").click().run()
    no_problem(at)
    assert at.session_state["quiz_score"] == {"right": 1, "total": 1}
    assert at.success[0].value.startswith("Right:")
    assert at.button(key="quiz_guess_A").disabled  # one guess per pair
    shown = _shown_text(at)
    assert "real (measured)" in shown and "synthetic (sampled individual)" in shown
    at.button(key="quiz_next").click().run()
    no_problem(at)
    real = at.session_state["quiz_round"]["real"]
    at.button(key=f"quiz_guess_{'AB'[1 - real]}").click().run()
    no_problem(at)
    assert at.session_state["quiz_score"] == {"right": 1, "total": 2}
    assert at.metric[0].value == "1 of 2 (50 %), p = 0.75"  # p of 1 or 2 right by guessing
    assert "was the measured stride" in at.warning[0].value


def test_quiz_shows_the_leave_one_runner_out_prediction():
    from biomotion_app import _shared as sh
    from biomotion_app import quiz

    at = app("quiz")
    i = at.session_state["quiz_round"]["observation"]
    res = sh.validation("simulated-lab", sh.N_SAMPLES, "loso", sh.DEFAULT_PRESET, 50, 0)
    obs = sh.observations("simulated-lab", sh.N_SAMPLES)[0]
    held_out = [f for f in res.folds if i in f][0]
    # The fold that predicted observation i left out every stride of its runner.
    assert set(obs.meta["subject"].iloc[held_out]) == {obs.meta["subject"].iloc[i]}
    assert (obs.meta["subject"] == obs.meta["subject"].iloc[i]).sum() == len(held_out)
    assert quiz.full_body(obs.observed)


@pytest.mark.slow  # validates BMC-RIC
def test_time_normalised_cohort_animates_at_predicted_cadence():
    """BMC-RIC has no stride durations or sexes for some runners: pages still work."""
    at = AppTest.from_file(APP, default_timeout=300)
    at.session_state["model_pa_iterations"] = 50
    at.session_state["cohort"] = "bmc-ric"
    at.run()
    at.switch_page("biomotion_app/pca.py").run()
    no_problem(at)
    at.switch_page("biomotion_app/validation.py").run()
    no_problem(at)
    assert "leave-one" in at.code[0].value
    at.switch_page("biomotion_app/quiz.py").run()  # lower limbs only: no point-light quiz
    no_problem(at)
    assert "does not observe the whole body" in at.info[0].value


def test_generator_inputs_warning_and_bvh_download():
    at = app("generator")
    no_problem(at)
    at.slider(key="gen_height_m").set_value(1.70)
    at.slider(key="gen_speed_m_s").set_value(3.0).run()
    no_problem(at)
    assert not at.warning
    at.number_input(key="gen_cycles").set_value(2)
    at.number_input(key="gen_fps").set_value(60).run()
    text = download("runner.bvh")
    assert text.startswith("HIERARCHY") and "\nMOTION\n" in text
    stride = float(at.metric[0].value.split()[0])
    frames = int(text.split("Frames:")[1].split()[0])
    assert frames == round(2 * stride * 60)
    assert "Frame Time: 0.0166666" in text
    cycle = pd.read_csv(io.StringIO(download("runner_cycle.csv")))
    assert cycle.shape == (50, 73 + 4 * 72)  # phase, 72 variables, each one's two bands' edges
    # Outside the training range: a visible warning, still a runner.
    at.slider(key="gen_age").set_value(89.0).run()
    no_problem(at)
    assert any("outside the training range" in w.value for w in at.warning)


def test_generator_draws_the_band_and_exports_it():
    """Issue 11: the mixed model's 90 % band around each predicted curve, in the CSV (as
    bm.csv_text writes it), its coverage shown only once measured by a validation."""
    from biomotion_app import _shared as sh

    at = app("generator")
    no_problem(at)
    gen = sh.generator("simulated-lab", sh.N_SAMPLES, "mixed", 50, 0)
    inputs = {k: at.slider(key=f"gen_{k}").value for k in ("age", "height_m", "weight_kg",
                                                          "speed_m_s")}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cycle = gen.cycle(sex=at.radio(key="gen_sex").value, **inputs)
    text = download("runner_cycle.csv")
    assert text == bm.csv_text(cycle.to_frame())
    frame = pd.read_csv(io.StringIO(text))
    np.testing.assert_allclose(frame["RightLowerLeg.z_pointwise_upper"] - frame["RightLowerLeg.z"],
                               cycle.band[:, bm.variable_index("RightLowerLeg.z")], atol=1e-9)
    assert (frame["RightLowerLeg.z_pointwise_lower"] < frame["RightLowerLeg.z_pointwise_upper"]).all()
    traces = json.loads(at.get("plotly_chart")[-1].proto.spec)["data"]
    band = [t for t in traces if t.get("name") == "90 % prediction band"]
    assert len(band) == len(at.multiselect(key="gen_curves").value)  # one per panel
    knee = next(t for t in band if t["xaxis"] == "x2")  # the second panel: the right knee
    np.testing.assert_allclose(knee["y"][:50], cycle.upper[:, bm.variable_index(
        "RightLowerLeg.z")], atol=1e-9)
    caption = next(c.value for c in at.caption if "pointwise 90 % prediction band" in c.value)
    key = ("simulated-lab", sh.N_SAMPLES, "mixed", 50, 0)
    if sh.band_coverage(*key) is None:  # not validated yet on this server: no figure
        assert "covers" not in caption
        at.button(key="gen_coverage").click().run()
        no_problem(at)
    measured = sh.band_coverage(*key)
    caption = next(c.value for c in at.caption if "pointwise 90 % prediction band" in c.value)
    point = measured.loc[("pointwise", "moving")]
    assert (f"covers {100 * point['coverage']:.1f} % of held-out runners' samples** (95 % "
            f"interval over runners {100 * point['ci_low']:.1f}") in caption
    assert f"whole-curve band {100 * measured.loc[('whole-curve', 'moving'), 'coverage']:.1f}" \
        in caption
    assert not [b for b in at.button if b.key == "gen_coverage"]
    # The paper's method has no band: no band columns, and the page says so.
    at.selectbox(key="model_preset").set_value("paper").run()
    no_problem(at)
    assert pd.read_csv(io.StringIO(download("runner_cycle.csv"))).shape == (50, 73)
    assert any("gives no prediction band" in c.value for c in at.caption)
    traces = json.loads(at.get("plotly_chart")[-1].proto.spec)["data"]
    assert not [t for t in traces if "prediction band" in str(t.get("name"))]


def test_generator_bvh_reads_back(tmp_path):
    app("generator")  # renders the page, which registers the download
    path = tmp_path / "runner.bvh"
    path.write_text(download("runner.bvh"))
    motion = bm.read_bvh(path)
    assert motion.n_frames == int(download("runner.bvh").split("Frames:")[1].split()[0])


def test_generator_shows_contact_timing_and_the_files_physics():
    """Issue 10: contact timing, the range-of-motion policy and bm.contact_report of the
    written motion on the Generator page."""
    from biomotion_app import _shared as sh

    at = app("generator")
    no_problem(at)
    at.slider(key="gen_speed_m_s").set_value(3.5).run()
    no_problem(at)
    gen = sh.generator("simulated-lab", sh.N_SAMPLES, sh.DEFAULT_PRESET, 50, 0)
    inputs = {k: at.slider(key=f"gen_{k}").value for k in ("age", "height_m", "weight_kg",
                                                          "speed_m_s")}
    cycle = gen.cycle(sex=at.radio(key="gen_sex").value, **inputs)
    metrics = {m.label: m.value for m in at.metric}
    held = cycle.contact_phases()  # the written file's: issue 22
    assert metrics["Contact time"] == f"{1000 * cycle.contact_time_s:.0f} ms"
    assert metrics["Duty factor"] == f"{held.duty_factor:.2f}"
    assert metrics["Flight"] == f"{100 * held.flight_fraction:.0f} %"
    assert any("fitted on the cohort's own toe-offs" in c.value for c in at.caption)
    assert any("kept at 100 %" in c.value for c in at.caption)
    physics = pd.read_csv(io.StringIO(download("runner_physics.csv")))
    report = bm.contact_report(cycle.to_motion(n_cycles=3,
                                               fps=2 * cycle.n_samples / cycle.stride_duration_s))
    assert len(physics) == (report["kind"] == "stance").sum() >= 4
    assert (physics["floor at mid-stance (cm)"].abs() < 1).all()
    assert (physics["slide (% of speed)"].abs() < 3).all()
    np.testing.assert_allclose(physics["flight acceleration (g)"].dropna(), 1, atol=0.15)
    # the file's stances last what the page says, within a frame of the table's frame rate
    frame_ms = 1000 * cycle.stride_duration_s / (2 * cycle.n_samples)
    right = physics[physics["foot"] == "right"]["contact (ms)"]
    assert (np.abs(right - 1000 * cycle.contact_time_s) <= frame_ms + 0.01).all()  # 3 decimals
    assert (physics[["hip change (deg)", "knee change (deg)", "ankle change (deg)"]] >= 0).all().all()
    corrections = pd.read_csv(io.StringIO(download("runner_corrections.csv")))
    assert len(corrections) == 18 and (corrections["largest change (deg)"] < 10).all()
    # Far outside the training range the pose is shrunk to the range of motion, and shown
    # (the default preset's straight line leaves the table at 7.5 m/s; the mixed model's
    # shrunk speed effect does not).
    at.selectbox(key="model_preset").set_value("pls-runner").run()
    gen = sh.generator("simulated-lab", sh.N_SAMPLES, "pls-runner", 50, 0)
    at.slider(key="gen_speed_m_s").set_value(7.5).run()
    no_problem(at)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fast = gen.cycle(sex=at.radio(key="gen_sex").value, **{**inputs, "speed_m_s": 7.5})
    assert any(issubclass(w.category, bm.RangeOfMotionWarning) for w in caught)
    assert fast.rom_scale < 1
    note = next(w.value for w in at.warning if "Pose kept at" in w.value)
    assert f"Pose kept at {100 * fast.rom_scale:.0f} %" in note
    assert bm.variable_name(fast.rom_limited_by).lower() in note
    assert "before the range-of-motion limit" in _shown_text(at)


def test_animated_runner_has_its_feet_on_the_floor():
    """The 3-D runner plays cycle.to_motion (feet locked on the floor): each foot is marked in
    contact for about its stance, and the loop stays in place."""
    from biomotion_app import _shared as sh

    gen = sh.generator("simulated-lab", sh.N_SAMPLES, "pls-runner", 50, 0)
    cycle = gen.cycle(age=30, sex="F", height_m=1.68, weight_kg=60, speed_m_s=3.5)
    motion = sh.in_place(cycle)[0]
    assert motion.n_frames == cycle.n_samples
    # In place: the root's net travel over the loop is about zero, as the cycle's own.
    assert abs(motion.values[-1, 0] - motion.values[0, 0]) < 0.1
    marks = bm.foot_contacts(motion.values, motion.skeleton)
    right = np.isfinite(marks[:, 0, 0]).mean()
    left = np.isfinite(marks[:, 1, 0]).mean()
    stance = cycle.contact.right_toe_off
    assert abs(right - stance) < 0.1 and abs(left - (cycle.contact.left_toe_off
                                                    - cycle.contact.left_strike)) < 0.1


def test_generator_greys_out_inputs_the_model_does_not_use():
    """BMC-RIC's sexes are partly unknown, so the model has no gender factor: the sex input
    is disabled and nothing warns about it (issue 10, unused inputs)."""
    at = AppTest.from_file(APP, default_timeout=300)
    at.session_state["model_pa_iterations"] = 50
    at.session_state["cohort"] = "bmc-ric"
    at.run()
    at.switch_page("biomotion_app/generator.py").run()
    no_problem(at)
    assert at.radio(key="gen_sex").disabled
    assert not at.slider(key="gen_age").disabled
    assert any(c.value.startswith("sex: not used by this model") for c in at.caption)
    assert not any("not used" in w.value for w in at.warning)


def test_random_runner_sets_plausible_inputs():
    at = app("generator")
    at.button(key="gen_random").click().run()
    no_problem(at)
    height = at.slider(key="gen_height_m").value
    assert 1.2 <= height <= 2.2


# --------------------------------------------------------------------- uploads

def test_good_upload_becomes_the_cohort(good_upload):
    at = upload(app("own_data"), *good_upload)
    assert not at.exception and not at.error, [e.value for e in at.error]
    assert at.session_state["cohort"] == "upload: cohort"
    assert "is now the cohort in use" in at.success[0].value
    at.switch_page("biomotion_app/data.py").run()
    no_problem(at)
    assert {m.label: m.value for m in at.metric}["Trials"] == "8"
    at.switch_page("biomotion_app/generator.py").run()
    no_problem(at)


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["mixed", "paper"])
def test_every_page_with_each_method_twice_across_cohorts(preset, good_upload):
    """Issue 11: every page runs with the mixed model (the default) and the paper's, twice,
    on the simulated lab, BMC-RIC and an uploaded cohort (four runners: the mixed model's
    cross-validation has few folds)."""
    at = app()
    at.selectbox(key="model_preset").set_value(preset).run()
    cohorts = ["simulated-lab", "bmc-ric"]
    for round_ in range(2):
        for cohort in cohorts:
            at.selectbox(key="cohort").set_value(cohort).run()
            for page in PAGES:
                at.switch_page(f"biomotion_app/{page}.py").run()
                no_problem(at)
                assert at.title[0].value, (preset, cohort, page)
                if page == "regression":  # the paper's step 5 always shown, a note if not ours
                    assert any(h.value.startswith("Leave-one-out R²") for h in at.subheader)
                    assert any("has no PLS step" in i.value for i in at.info) == (
                        preset == "mixed")
        if round_ == 0:
            at = upload(at, *good_upload)
            no_problem(at)
            assert at.session_state["cohort"] == "upload: cohort"
            cohorts = ["upload: cohort", "simulated-lab"]
    assert at.selectbox(key="model_preset").value == preset  # kept across pages and cohorts


def test_upload_wrong_file_types(good_upload):
    zip_bytes, csv = good_upload
    members = {"notes.docx": b"x", "t.c3d": b"x"}
    with zipfile.ZipFile(io.BytesIO(zip_bytes)) as z:
        members.update({n: z.read(n) for n in z.namelist()})
    table = rejected(upload(app("own_data"), make_zip(members), csv), "notes.docx", "t.c3d")
    assert list(table.columns) == ["file", "row", "problem", "fix"]


def test_upload_zip_without_trials():
    rejected(upload(app("own_data"), make_zip({"readme.txt": b"hello"}), b"subject\n"),
             "no trial")


def test_upload_not_a_zip():
    rejected(upload(app("own_data"), b"this is not a zip"), "not a readable zip")


def test_upload_path_escape_is_refused(good_upload):
    rejected(upload(app("own_data"), make_zip({"../evil.bvh": b"x", "/abs.bvh": b"x"}),
                    good_upload[1]), "../evil.bvh", "absolute path")


def test_upload_csv_missing_columns(good_upload):
    csv = pd.read_csv(io.BytesIO(good_upload[1])).drop(columns=["height_m"])
    rejected(upload(app("own_data"), good_upload[0], csv.to_csv(index=False).encode()),
             "height_m")


def test_upload_csv_impossible_value(good_upload):
    csv = pd.read_csv(io.BytesIO(good_upload[1]))
    csv.loc[2, "height_m"] = 7.5
    table = rejected(upload(app("own_data"), good_upload[0], csv.to_csv(index=False).encode()),
                     "7.5")
    assert table is not None and "height_m" in set(table["column"])


def test_upload_broken_bvh(good_upload):
    csv = pd.read_csv(io.BytesIO(good_upload[1])).head(4)
    members = {f: b"HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n" for f in csv["file"]}
    at = upload(app("own_data"), make_zip(members), csv.to_csv(index=False).encode())
    rejected(at, csv["file"].iloc[0])


def test_upload_over_the_size_limit(good_upload, monkeypatch):
    from biomotion_app import _upload

    monkeypatch.setattr(_upload, "MAX_UPLOAD_BYTES", 1000)
    rejected(upload(app("own_data"), *good_upload), "over the 0.000954 MB limit")


def test_unpack_keeps_members_inside_the_folder(tmp_path, good_upload):
    from biomotion_app import _upload

    csv_path = _upload.unpack(*good_upload[:1], "c.zip", good_upload[1], root=tmp_path)
    assert csv_path.parent.parent == tmp_path
    files = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert all(tmp_path in p.resolve().parents for p in files)
    with pytest.raises(_upload.UploadError) as err:
        _upload.unpack(make_zip({"a/../../x.bvh": b"1"}), "c.zip", b"x", root=tmp_path)
    assert "'..'" in err.value.to_frame()["problem"].iloc[0]
