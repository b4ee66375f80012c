"""Steps 1-3 on a cohort: kept, rejected and failed trials."""

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

from biomotion import DataError, Observations, VARIABLES, read_cohort, write_bvh
from biomotion.steps._pipeline import CleaningReport, REPORT_COLUMNS, extract_observations
from _cohorts import running_trial

KNEE = VARIABLES.index("RightLowerLeg.z")
HEADER = "subject,trial,file,sex,age,height_m,weight_kg,speed_m_s\n"


def _cohort(tmp_path, glitch_frame=250):
    good, _ = running_trial(standing_s=1.0, speeds=[2.0, 2.6, 3, 3, 3, 3, 3, 2.5],
                            heading_deg=25.0, offsets={"RightUpperLeg.z": 3.0})
    write_bvh(good, tmp_path / "good.bvh")
    second, _ = running_trial(stride_s=0.69, speeds=3.4)
    write_bvh(second, tmp_path / "second.bvh")
    bad = second.values.copy()
    bad[glitch_frame, KNEE] = 45.0  # hyperextended knee: a sensor glitch inside the steady part
    write_bvh(second.with_values(bad), tmp_path / "glitch.bvh")
    text = (tmp_path / "good.bvh").read_text()
    (tmp_path / "truncated.bvh").write_text(text[: len(text) // 2])
    rows = [("s1", "t1", "good.bvh", "M", 30, 1.75, 70, ""),
            ("s2", "t1", "second.bvh", "F", 25, 1.75, 60, ""),
            ("s3", "t1", "glitch.bvh", "F", 40, 1.75, 65, ""),
            ("s4", "t1", "truncated.bvh", "M", 35, 1.75, 80, "")]
    (tmp_path / "cohort.csv").write_text(HEADER + "".join(",".join(map(str, r)) + "\n"
                                                         for r in rows))
    return read_cohort(tmp_path / "cohort.csv")


def test_pipeline_keeps_rejects_and_skips(tmp_path):
    obs, report = extract_observations(_cohort(tmp_path), n_samples=40)
    assert isinstance(obs, Observations) and obs.W.shape == (2, 40, len(VARIABLES))
    t = report.table.set_index("subject")
    assert list(report.table.columns) == list(REPORT_COLUMNS)
    assert t["status"].to_dict() == {"s1": "kept", "s2": "kept", "s3": "rejected",
                                     "s4": "failed"}
    assert t.loc["s3", "rom_variable"] == "RightLowerLeg.z"
    assert t.loc["s3", "rom_frame"] == 250 and t.loc["s3", "rom_value_deg"] == pytest.approx(45)
    assert "right knee" in t.loc["s3", "reason"] and "frame 250" in t.loc["s3", "reason"]
    assert "truncated.bvh" in t.loc["s4", "reason"]
    # s1: offset and heading found, speed measured (cohort speed empty), steady part only
    assert t.loc["s1", "max_abs_offset_deg"] == pytest.approx(3.0, abs=1e-3)
    assert t.loc["s1", "heading_deg"] == pytest.approx(25.0, abs=0.05)
    assert t.loc["s1", "n_steady"] < t.loc["s1", "n_strides"]
    meta = obs.meta.set_index("subject")
    assert meta.loc["s1", "speed_m_s"] == pytest.approx(3.0, abs=0.02)
    assert meta.loc["s2", "stride_duration_s"] == pytest.approx(0.69, abs=1e-3)
    text = report.summary()
    assert "2 kept, 1 rejected" in text and "1 failed" in text


def test_offsets_removed_from_observation(tmp_path):
    obs, _ = extract_observations(_cohort(tmp_path))
    clean, _ = running_trial(speeds=3.0)
    from biomotion.steps._strides import analyse_strides
    ref = analyse_strides(clean).stride
    hip = VARIABLES.index("RightUpperLeg.z")
    # the planted 3 deg hip offset is gone: the stride matches the clean trial's
    assert_allclose(obs.W[0, :, hip], ref[:, hip], atol=0.05)


def test_on_error_raise(tmp_path):
    with pytest.raises(DataError, match="truncated.bvh"):
        extract_observations(_cohort(tmp_path), on_error="raise")
    with pytest.raises(ValueError, match="on_error"):
        extract_observations(_cohort(tmp_path), on_error="ignore")


class _FakeCohort:
    """Duck-typed cohort of in-memory trials (a loader may raise)."""

    def __init__(self, trials):
        self.trials = trials
        self.name = "fake"
        self.meta = pd.DataFrame([{"subject": f"s{i}", "trial": "t", "file": f"f{i}", "sex": "M",
                                   "age": 30, "height_m": 1.75, "weight_kg": 70,
                                   "speed_m_s": np.nan} for i in range(len(trials))])

    def __len__(self):
        return len(self.trials)

    def static_path(self, i):
        return None

    def load_trial(self, i):
        t = self.trials[i]
        if isinstance(t, Exception):
            raise t
        return t


def test_too_short_trial_is_reported_not_fatal():
    m, _ = running_trial()
    short = m.with_values(m.values[:50])
    obs, report = extract_observations(_FakeCohort([m, short, DataError("gone", "f2")]))
    assert len(obs) == 1
    assert report.table["status"].tolist() == ["kept", "failed", "failed"]
    assert "too short for one stride" in report.table["reason"][1]


def test_nothing_kept_raises_with_report():
    with pytest.raises(DataError, match="(?s)no trial kept.*f0: gone"):
        extract_observations(_FakeCohort([DataError("gone", "f0")]))


def _knee_strides(rng, k: int):
    """k pre-normalised strides (100 samples) of a knee-only cycle, each offset by N(0, 1) deg."""
    observed = np.zeros(len(VARIABLES), bool)
    observed[KNEE] = True
    ph = np.arange(100) / 100
    values = np.zeros((k, 100, len(VARIABLES)))
    values[:, :, KNEE] = -40 * (1 - np.cos(2 * np.pi * ph)) + rng.normal(0, 1, (k, 1))
    return values, observed, ph


def test_strideset_trials(rng):
    from biomotion import StrideSet

    values, observed, ph = _knee_strides(rng, 5)
    values[2, :, KNEE] = -40 * (1 - np.cos(2 * np.pi * ph)) + np.median(values[:, 0, KNEE])
    strides = StrideSet(values, observed, "table.txt", durations=np.full(5, 0.8))
    obs, report = extract_observations(_FakeCohort([strides]))
    assert obs.W.shape == (1, 50, len(VARIABLES)) and obs.observed[KNEE]
    assert report.table.loc[0, "chosen_stride"] == 2
    assert obs.meta.loc[0, "stride_duration_s"] == 0.8


def test_strideset_drops_glitched_strides_and_rejects_only_when_none_left(rng):
    from biomotion import StrideSet

    values, observed, _ = _knee_strides(rng, 6)
    values[1, 40:45, KNEE] = 60.0  # hyperextension: outside the knee's range of motion
    table = StrideSet(values, observed, "table.txt", durations=np.full(6, 0.8))
    glitched = StrideSet(np.repeat(values[1:2], 6, axis=0), observed, "bad.txt")
    obs, report = extract_observations(_FakeCohort([table, glitched]))
    t = report.table
    assert t["status"].tolist() == ["kept", "rejected"]
    assert t.loc[0, "chosen_stride"] != 1 and t.loc[0, "n_steady"] == 5
    assert "1 stride(s) dropped" in t.loc[0, "reason"] and "RightLowerLeg.z" in t.loc[0, "reason"]
    assert t.loc[1, "rom_variable"] == "RightLowerLeg.z" and t.loc[1, "rom_value_deg"] == pytest.approx(60.0)
    assert len(obs) == 1


def test_report_csv_is_atomic(tmp_path):
    report = CleaningReport(pd.DataFrame([{c: 1 for c in REPORT_COLUMNS}]))
    report.to_csv(tmp_path / "r.csv")
    assert list(pd.read_csv(tmp_path / "r.csv").columns) == list(REPORT_COLUMNS)
    with pytest.raises(FileNotFoundError):
        report.to_csv(tmp_path / "missing" / "r.csv")


def test_real_hamner_cohort(hamner_dir):
    from biomotion import read_hamner

    cohort = read_hamner(hamner_dir)
    sub = type(cohort).from_frame(cohort.meta.iloc[16:19], cohort.root, "hamner-subset")
    obs, report = extract_observations(sub)
    assert len(report.table) == 3
    assert set(report.table["status"]) <= {"kept", "rejected"}
    kept = report.table[report.table["status"] == "kept"]
    assert len(obs) == len(kept)
    assert obs.meta["stride_duration_s"].between(0.55, 0.9).all()
    assert (obs.meta["speed_m_s"] == kept["speed_m_s"].to_numpy()).all()


def test_observations_keep_contact_phases(tmp_path, rng):
    from biomotion import CONTACT_COLUMNS, META_COLUMNS, StrideSet

    obs, report = extract_observations(_cohort(tmp_path))
    cols = list(obs.meta.columns)
    at = cols.index("stride_duration_s")
    assert cols[at + 1:at + 5] == list(CONTACT_COLUMNS)
    meta = obs.meta.set_index("subject")
    assert meta[list(CONTACT_COLUMNS)].notna().all().all()
    assert meta["toe_off_phase"].between(0.2, 0.6).all()
    assert_allclose(meta["contact_time_s"], meta["toe_off_phase"] * meta["stride_duration_s"],
                    rtol=1e-9)
    t = report.table.set_index("subject")
    assert_allclose(t.loc[meta.index, "contact_time_s"], meta["contact_time_s"])
    # they round-trip through the observations CSV
    obs.to_csv(tmp_path / "obs.csv")
    back = Observations.read_csv(tmp_path / "obs.csv")
    pd.testing.assert_frame_equal(back.meta[list(CONTACT_COLUMNS)], obs.meta[list(CONTACT_COLUMNS)])
    # a pre-normalised table has no events: NaN, not a guess
    values, observed, _ = _knee_strides(rng, 3)
    sobs, _ = extract_observations(_FakeCohort([StrideSet(values, observed, "t.txt")]))
    assert sobs.meta[list(CONTACT_COLUMNS)].isna().all().all()
    # an older table without the columns reads with them as NaN
    old = Observations(obs.W, obs.meta[list(META_COLUMNS)], obs.observed)
    assert old.meta[list(CONTACT_COLUMNS)].isna().all().all()


def test_stride_choice_middle_in_the_pipeline(tmp_path, rng):
    from biomotion import StrideSet

    cohort = _cohort(tmp_path)
    _, median = extract_observations(cohort)
    _, middle = extract_observations(cohort, stride_choice="middle")
    kept = middle.table[middle.table["status"] == "kept"]
    assert kept["reason"].str.contains("middle of the running sequence").all()
    assert (median.table["status"] == middle.table["status"]).all()
    values, observed, _ = _knee_strides(rng, 5)
    _, r = extract_observations(_FakeCohort([StrideSet(values, observed, "t.txt")]),
                                stride_choice="middle")
    assert r.table.loc[0, "chosen_stride"] == 2 and "middle" in r.table.loc[0, "reason"]
    with pytest.raises(ValueError, match="stride_choice"):
        extract_observations(cohort, stride_choice="best")
