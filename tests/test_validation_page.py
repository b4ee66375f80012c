"""The Validation page's content is built once per set of runs (biomotion_app/
_validation_content.py): the same tables and sentences as building them from the runs'
reports on every render, handed out as copies, and the predicted runner kept per run and
observation."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import biomotion as bm
from biomotion_app import _shared as sh
from biomotion_app import _validation_content as vc

PA, SEED = 50, 0


@pytest.fixture(scope="module")
def runs(simulated):
    """The leave-one-runner-out runs the page shows at once (stored or computed now)."""
    from biomotion_app import validation as page

    runs = {p: ("simulated-lab", sh.N_SAMPLES, "loso", p, PA, SEED)
            for p in page.instant_presets("loso")}
    for args in runs.values():
        sh.validation_run(*args)
    return runs


def built_on_every_render(runs: dict) -> dict:
    """The page's content as the page built it before the cache, from the reports."""
    reports = {p: sh.validation_report(*args) for p, args in runs.items()}
    res = sh.validation(*next(iter(runs.values())))
    comparisons = vc.comparison_table(reports)
    coverage = vc.coverage_table(reports)
    durations = vc.duration_table({p: r["duration"] for p, r in reports.items()})
    return {"flat_text": vc.flat_text(res), "headline": vc.headline_table(reports).round(3),
            "comparisons": comparisons.round(3),
            "comparison_text": vc.comparison_text(comparisons),
            "observation_icc_text": vc.observation_icc_text(reports),
            "groups": vc.group_table(reports).round(3), "coverage": coverage.round(1),
            "coverage_text": vc.coverage_text(coverage, res.protocol),
            "durations": durations.round(3), "duration_text": vc.duration_text(durations),
            "flat": vc.flat_table(reports).round(3)}


def test_the_content_equals_the_tables_built_from_the_reports(runs):
    content = vc.page_content(runs)
    expected = built_on_every_render(runs)
    for name, value in expected.items():
        if isinstance(value, pd.DataFrame):
            assert len(value), name
            pd.testing.assert_frame_equal(content[name], value, check_exact=True, obj=name)
        else:
            assert content[name] == value, name
    obs = sh.observations("simulated-lab", sh.N_SAMPLES)[0]
    first = sh.validation(*runs["mixed"])
    assert list(content["flat_names"]["variable"]) == list(first.flat_variables)
    assert content["observations"][7] == (f"7: {obs.meta['subject'].iloc[7]} / "
                                          f"{obs.meta['trial'].iloc[7]}")
    for preset, args in runs.items():
        res, report, detail = sh.validation(*args), sh.validation_report(*args), \
            content["detail"][preset]
        assert detail["summary"] == report["summary"] == res.summary()
        pd.testing.assert_frame_equal(detail["worst"], report["worst"].head(10).round(3))
        assert detail["order"] == report["worst"]["observation"].astype(int).tolist()
        curves = res.per_curve.query("model == 'generator' and kind == 'angle' and moving")
        np.testing.assert_array_equal(detail["rmse"], curves["rmse"].to_numpy())
        np.testing.assert_array_equal(detail["sem"], curves["sem"].to_numpy())
        np.testing.assert_array_equal(
            detail["icc"], res.per_observation.query("model == 'generator'")["icc"])
        stats = report["stats"]
        pd.testing.assert_frame_equal(detail["stats"], stats.assign(
            model=stats["model"].map(bm.VALIDATION_MODELS)), check_exact=True)
        assert detail["icc_text"] == vc.icc_comparison(stats)


def test_the_content_is_built_once_and_handed_out_as_copies(runs, monkeypatch):
    first = vc.page_content(runs)
    built = []
    monkeypatch.setattr(vc, "headline_table", lambda reports: built.append(reports))
    first["headline"].iloc[0, 1] = -1.0  # a session's own copy
    first["detail"]["mixed"]["order"].clear()
    again = vc.page_content(runs)
    assert not built, "the content was built again for the same runs"
    assert again["headline"].iloc[0, 1] != -1.0 and again["detail"]["mixed"]["order"]


def test_the_predicted_runner_is_the_synthesised_one_made_once(runs, monkeypatch):
    args = runs["paper"]
    obs = sh.observations("simulated-lab", sh.N_SAMPLES)[0]
    i, stride = 11, 0.7123  # a stride no other test asks for
    row = obs.meta.iloc[i]
    expected = sh.synthesised_motion(sh.validation(*args).predictions["generator"][i], stride,
                                     float(row["height_m"]), float(row["speed_m_s"]),
                                     obs.observed)
    played = vc.played_prediction(args, i, stride)
    np.testing.assert_array_equal(played.values, expected.values)
    assert played.frame_time == expected.frame_time
    made = []
    monkeypatch.setattr(sh, "synthesised_motion", lambda *a: made.append(a))
    np.testing.assert_array_equal(vc.played_prediction(args, i, stride).values, expected.values)
    assert not made, "the played motion was made again"
