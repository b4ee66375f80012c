"""The simulated lab: plan (Table 1, protocol), files, truth, and steps 1-3 recovering it.

Most tests use one small cohort (4 runners, 2 women) made once per session; the
default 18-runner cohort is exercised in tests/test_datasets.py.
"""

import json
import os

import numpy as np
import pandas as pd
import pytest

import biomotion
from biomotion.cli import main as cli_main
from biomotion.datasets._calibration import EFFECTS, load_cycle_model, stance_peaks
from biomotion.datasets._lab_plan import TABLE1, SimulationPlan

N_SMALL = 4


@pytest.fixture(scope="session")
def small_lab(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "lab"
    result = biomotion.simulate_lab(out, seed=3, n_runners=N_SMALL, n_women=2)
    cohort = biomotion.read_cohort(result.cohort_csv)
    obs, report = biomotion.extract_observations(cohort)
    truth = json.loads(result.truth_json.read_text())
    table = report.table.merge(pd.DataFrame(truth["trials"]), on=["subject", "trial"],
                               suffixes=("", "_truth"))
    table = table.merge(cohort.meta[["subject", "trial", "height_m"]], on=["subject", "trial"])
    return result, obs, report, truth, table


def test_plan_participants_match_table1():
    plan = SimulationPlan.draw(0)
    people = plan.participants
    assert (people.sex == "F").sum() == 9 and len(people) == 18
    for sex, group in people.groupby("sex"):
        for col, (mean, sd, lo, hi) in TABLE1[sex].items():
            x = group[col].to_numpy(float)
            assert x.min() >= lo - 0.01 and x.max() <= hi + 0.01, (sex, col)
            assert abs(x.mean() - mean) < 0.5 * sd, (sex, col, x.mean())
            assert 0.5 < x.std(ddof=1) / sd < 1.6, (sex, col)
    # weight = BMI x height^2 (rounding only)
    np.testing.assert_allclose(people.weight_kg / people.height_m ** 2, people.bmi, atol=0.02)


def test_plan_protocol_and_artefacts():
    plan = SimulationPlan.draw(0)
    assert plan.n_planned == 108
    assert len(plan.trials) == 111 and plan.expected_observations == 105
    counts = plan.trials.artefact.value_counts()
    assert counts["glitch"] == 3
    assert {counts["truncated"], counts["stopped-early"], counts["dropout"]} == {1}
    for subject, g in plan.trials.groupby("subject"):
        v = g.drop_duplicates("trial").set_index("trial").speed_m_s
        # minimum < min-normal < normal < two between normal and maximum < maximum
        assert v["T5"] < v["T6"] < v["T1"] < v["T3"] < v["T4"] < v["T2"], subject
    glitched = plan.trials.index[plan.trials.artefact == "glitch"]
    for i in glitched:  # each glitched trial is followed by its clean repeat
        nxt = plan.trials.loc[i + 1]
        assert nxt.trial == plan.trials.loc[i, "trial"] + "r" and nxt.artefact == ""
        assert nxt.speed_m_s == plan.trials.loc[i, "speed_m_s"]


def test_plan_deterministic_for_a_seed():
    a, b, c = SimulationPlan.draw(7, 5, 2), SimulationPlan.draw(7, 5, 2), SimulationPlan.draw(8, 5, 2)
    pd.testing.assert_frame_equal(a.participants, b.participants)
    pd.testing.assert_frame_equal(a.trials, b.trials)
    assert not a.participants.equals(c.participants)


@pytest.mark.parametrize("kwargs, match", [
    (dict(n_runners=0, n_women=0), "at least 1 runner"),
    (dict(n_runners=4, n_women=5), "n_women=5"),
    (dict(seed=1.5), "seed=1.5; expected a whole number"),
    (dict(seed="1"), "seed='1'"),
    (dict(n_runners=True), "n_runners=True"),
    (dict(fps=0), "fps=0"),
])
def test_bad_requests_write_nothing(tmp_path, kwargs, match):
    with pytest.raises(ValueError, match=match):
        biomotion.simulate_lab(tmp_path / "lab", **kwargs)
    assert list(tmp_path.iterdir()) == []


def test_unwritable_or_existing_folder(tmp_path):
    with pytest.raises(biomotion.DataError, match="does not exist"):
        biomotion.simulate_lab(tmp_path / "missing" / "lab", n_runners=1, n_women=0)
    existing = tmp_path / "lab"
    existing.mkdir()
    (existing / "keep.txt").write_text("mine")
    with pytest.raises(biomotion.DataError, match="folder exists"):
        biomotion.simulate_lab(existing, n_runners=1, n_women=0)
    assert [p.name for p in existing.iterdir()] == ["keep.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lab"]  # no temporary left behind
    # issue 25: overwrite replaces only a lab simulate wrote, never a folder holding keep.txt
    with pytest.raises(biomotion.DataError, match="no truth.json of a simulated lab"):
        biomotion.simulate_lab(existing, n_runners=1, n_women=1, overwrite=True)
    assert [p.name for p in existing.iterdir()] == ["keep.txt"]
    (existing / "keep.txt").unlink()
    biomotion.simulate_lab(existing, n_runners=1, n_women=0, n_failed=0, n_glitched=0,
                           overwrite=True)
    biomotion.simulate_lab(existing, n_runners=1, n_women=1, overwrite=True, n_failed=0,
                           n_glitched=0)
    assert (existing / "cohort.csv").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lab"]


def test_files_follow_the_cohort_schema(small_lab):
    result, _, _, truth, _ = small_lab
    cohort = biomotion.read_cohort(result.cohort_csv)
    assert list(cohort.meta.columns[:8]) == list(biomotion.COHORT_COLUMNS)
    assert len(cohort) == result.n_recordings == len(truth["trials"])
    assert all(cohort.path(i).is_file() for i in range(len(cohort)))
    assert truth["simulated"] is True and truth["effects"] == EFFECTS
    assert "SIMULATED" in result.data_card.read_text()


def test_pipeline_keeps_clean_and_rejects_artefacts_for_the_right_reason(small_lab):
    result, obs, report, _, table = small_lab
    assert len(obs) == result.expected_observations == (table.artefact == "").sum()
    reasons = {"glitch": ("rejected", "outside the range of motion"),
               "truncated": ("failed", "frame line has"),
               "dropout": ("failed", "non-finite value"),
               "stopped-early": ("failed", "too short for one stride"),
               "": ("kept", "closest to their median")}
    for row in table.itertuples():
        status, text = reasons[row.artefact]
        assert row.status == status and text in row.reason, (row.file, row.reason)
        if row.artefact == "glitch":
            assert row.detail in row.reason  # the glitched sensor is the one blamed


def test_foot_strikes_recovered(small_lab):
    result, _, _, truth, table = small_lab
    frame = 1.0 / truth["fps"]
    kept = table[table.status == "kept"]
    # The pipeline's stride starts (touchdown, method "contact") vs the planted touchdowns.
    err = np.array([np.min(np.abs(np.asarray(s) - c)) for s, c in
                    zip(kept.right_foot_strikes_s, kept.chosen_start_s)])
    assert np.median(err) < 1.5 * frame and np.mean(err < 2.5 * frame) >= 0.9, err
    # When the COM test finds no flight the detector falls back to Zeni's event, which
    # comes one contact lag (~7 % of a stride) early: never worse than that.
    assert err.max() < 0.11 * kept.stride_duration_s.max()
    # Zeni's event itself (heel most forward) is planted exactly: recovered to a frame.
    for row in kept.iloc[:4].itertuples():
        motion = biomotion.read_bvh(result.out_dir / row.file)
        zeni = biomotion.detect_foot_strikes(motion, height_m=row.height_m, method="zeni").right_s
        lo, hi = row.steady_zone_s
        planted = [s for s in row.right_heel_forward_s if lo <= s <= hi]
        assert len(planted) >= 2
        assert max(np.min(np.abs(zeni - s)) for s in planted) < frame, row.file


def test_heading_and_offsets_recovered(small_lab):
    result, _, _, _, table = small_lab
    kept = table[table.status == "kept"]
    np.testing.assert_allclose(kept.heading_deg, kept.heading_deg_truth, atol=0.3)
    row = kept[kept.offsets_deg.map(len) > 0].iloc[0]
    motion = biomotion.read_bvh(result.out_dir / row.file)
    _, offsets = biomotion.correct_offsets(motion)
    for seg, planted in row.offsets_deg.items():
        got = [offsets[f"{seg}.{a}"] for a in "zxy"]
        np.testing.assert_allclose(got, planted, atol=0.3, err_msg=seg)


def test_planted_cycle_recovered_per_trial(small_lab):
    _, obs, _, _, table = small_lab
    kept = table[table.status == "kept"].set_index(["subject", "trial"])
    for k, (subject, trial) in enumerate(zip(obs.meta.subject, obs.meta.trial)):
        got = stance_peaks(obs.W[k])
        true = kept.loc[(subject, trial), "true_stance_peaks_deg"]
        for key in ("peak_hip_adduction_deg", "peak_knee_flexion_deg"):
            assert abs(got[key] - true[key]) < 3.5, (subject, trial, key)


def test_same_seed_same_files(tmp_path):
    kw = dict(n_runners=1, n_women=1, n_failed=0, n_glitched=1)
    a = biomotion.simulate_lab(tmp_path / "a", seed=5, **kw)
    b = biomotion.simulate_lab(tmp_path / "b", seed=5, **kw)
    c = biomotion.simulate_lab(tmp_path / "c", seed=6, **kw)
    for name in ("cohort.csv", "truth.json", "S01/S01_T1.bvh"):
        assert (a.out_dir / name).read_bytes() == (b.out_dir / name).read_bytes(), name
    assert (a.out_dir / "S01/S01_T1.bvh").read_bytes() != (c.out_dir / "S01/S01_T1.bvh").read_bytes()


def test_extrapolation_is_linear_outside_the_calibrated_range():
    model = load_cycle_model()
    lo, hi = model.v_lo, model.v_hi
    # beyond v_hi the curve continues along the end tangent: equal steps, equal changes
    a, b, c = model.mean_cycle([hi + 0.5, hi + 1.0, hi + 1.5])
    np.testing.assert_allclose(b - a, c - b, atol=1e-9)
    eps = 1e-4
    slope_in = (model.mean_cycle(hi) - model.mean_cycle(hi - eps)) / eps
    np.testing.assert_allclose((b - a) / 0.5, slope_in, atol=1e-2)
    assert np.isfinite(model.stride_frequency([lo - 1.0, hi + 2.0])).all()


def test_cli_simulate(tmp_path, capsys):
    out = tmp_path / "cli"
    assert cli_main(["simulate", "-o", str(out), "--runners", "1", "--women", "1",
                               "--seed", "2"]) == 0
    assert (out / "cohort.csv").is_file() and "planned trials" in capsys.readouterr().out
    assert cli_main(["simulate", "-o", str(out), "--runners", "1"]) == 2
    assert "folder exists" in capsys.readouterr().err
    assert cli_main(["simulate", "-o", str(tmp_path / "x"), "--runners", "2",
                               "--women", "3"]) == 2
    assert "--women 3 is more than --runners 2" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    assert os.listdir(tmp_path) == ["cli"]
