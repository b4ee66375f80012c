"""What a newcomer meets first (issue 14): version, readable objects, progress, units, the cache."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pandas as pd
import pytest

import biomotion as bm
from biomotion.cli import main
from _cohorts import running_trial, synthetic

COHORT_HEADER = "subject,trial,file,sex,age,height_m,weight_kg,speed_m_s"


def _run(capsys, argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def trial_folder(tmp_path):
    motion, _ = running_trial(speeds=3.0, n_strides=6)
    bm.write_bvh(motion, tmp_path / "run.bvh")
    (tmp_path / "cohort.csv").write_text(f"{COHORT_HEADER}\nS01,t1,run.bvh,F,30,1.75,65,3.0\n")
    return tmp_path


def test_version(capsys):
    code, out, _ = _run(capsys, ["--version"])
    assert code == 0 and out.strip() == f"biomotion {bm.__version__}"


def test_concise_repr_and_summary(rng):
    obs = synthetic(n_subjects=4, speeds=(2.5, 3.5), n_samples=16)
    text = repr(obs)
    assert text == ("Observations(n=8 (4 F, 4 M), N=16 samples, 72 of 72 variables observed, "
                    "4 subjects)")
    summary = obs.summary()
    assert summary.startswith(text) and "speed_m_s: 2.5-3.5 m/s" in summary
    assert len(summary) < 800 and "array" not in summary
    strides = bm.StrideSet(rng.normal(size=(3, 20, 72)), np.arange(72) < 9, source="/x/t.csv")
    assert repr(strides) == "StrideSet(3 strides x 20 samples, 9 of 72 variables observed, from 't.csv')"
    assert "stride durations: not recorded" in strides.summary()
    report = bm.CleaningReport(pd.DataFrame({"status": ["kept", "failed", "rejected"]}))
    assert repr(report) == "CleaningReport(3 trials: 1 kept, 1 rejected, 1 failed)"


def test_bmc_ric_report_has_no_nan_and_fit_says_a_trial_was_rejected(tmp_path, capsys):
    _, report = bm.load_observations("bmc-ric")
    text = report.summary()
    assert "nan" not in text
    assert "stride duration not recorded" in text and "not applicable" in text
    code, _, err = _run(capsys, ["fit", "bmc-ric", "-o", tmp_path / "m.npz",
                                 "--pa-iterations", "20"])
    assert code == 0, err
    assert re.search(r"bmc-ric: 45 of 46 trials kept, 1 rejected \(range of motion\) and 0 "
                     r"failed \(\w+ treadmill: rejected\)", err), err
    code, _, err = _run(capsys, ["generate", "--model", tmp_path / "m.npz", "--age", 30, "--sex",
                                 "M", "--height", 1.75, "--weight", 70, "--speed", 2.5, "-o",
                                 tmp_path / "run.bvh"])
    assert code == 0, err
    assert "measured 9 of the 72 variables" in err and "the other 63 BVH channels" in err


def test_report_counts_are_whole_numbers(trial_folder, capsys):
    code, _, err = _run(capsys, ["cycles", trial_folder / "cohort.csv", "-o",
                                 trial_folder / "c.csv"])
    assert code == 0, err
    row = pd.read_csv(trial_folder / "c_report.csv", dtype=str, keep_default_na=False).iloc[0]
    assert row["n_strides"].isdigit() and row["n_steady"].isdigit() and \
        row["chosen_stride"].isdigit(), row.to_dict()
    assert row["rom_frame"] == ""


def test_progress_only_when_asked_or_on_a_terminal(trial_folder, capsys, monkeypatch):
    cohort = trial_folder / "cohort.csv"
    code, _, err = _run(capsys, ["cycles", cohort, "-o", trial_folder / "a.csv"])
    assert code == 0 and "trial 1/1" not in err  # capsys: not a terminal
    code, _, err = _run(capsys, ["cycles", cohort, "-o", trial_folder / "b.csv", "--progress"])
    assert code == 0 and "\rtrial 1/1\n" in err
    monkeypatch.setattr("sys.stderr.isatty", lambda: True, raising=False)
    obs = synthetic(n_subjects=4, speeds=(2.5, 3.5), n_samples=16)
    obs.to_csv(trial_folder / "obs.csv")
    code, _, err = _run(capsys, ["fit", trial_folder / "obs.csv", "-o", trial_folder / "m.npz",
                                 "--pa-iterations", "5", "--progress"])
    assert code == 0 and "fitting: PCA, parallel analysis (5 iterations)" in err
    code, _, err = _run(capsys, ["validate", trial_folder / "obs.csv", "--protocol", "loso",
                                 "--pa-iterations", "5", "--progress"])
    assert code == 0 and "\rfold 4/4\n" in err
    code, _, err = _run(capsys, ["validate", trial_folder / "obs.csv", "--protocol", "loso",
                                 "--pa-iterations", "5", "--no-progress"])
    assert code == 0 and "fold" not in err


def test_simulate_progress_and_readable_summary(tmp_path, capsys):
    code, out, err = _run(capsys, ["simulate", "-o", tmp_path / "lab", "--runners", "1",
                                   "--women", "1", "--progress"])
    assert code == 0, err
    assert "recording 6/6" in err or re.search(r"recording (\d+)/\1\n", err), err
    assert "{" not in out and "planned trials" in out
    assert re.search(r"\d+ recordings: the \d+ planned plus \d+ clean repeat", out), out


def test_length_unit_option(tmp_path, capsys):
    motion, _ = running_trial(speeds=3.0, n_strides=6)
    bm.write_bvh(motion, tmp_path / "metres.bvh", length_unit="m")
    code, _, err = _run(capsys, ["strides", tmp_path / "metres.bvh"])
    assert code == 2 and "length_unit='m'" in err
    code, out, err = _run(capsys, ["strides", tmp_path / "metres.bvh", "--length-unit", "m"])
    assert code == 0 and "chosen: stride" in out, err
    (tmp_path / "cohort.csv").write_text(f"{COHORT_HEADER}\nS01,t1,metres.bvh,F,30,1.75,65,3.0\n")
    code, out, err = _run(capsys, ["cycles", tmp_path / "cohort.csv", "-o", tmp_path / "o.csv",
                                   "--length-unit", "m"])
    assert code == 0 and "1 kept" in out, err


def test_cache_shows_and_clears_only_its_entries(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("BIOMOTION_CACHE", str(tmp_path / "cache"))
    code, out, _ = _run(capsys, ["cache"])
    assert code == 0 and "(not created yet)" in out and "0 entries" in out
    old = tmp_path / "cache" / "0.0.9-0123456789ab"
    (old / "observations").mkdir(parents=True)
    (old / "observations" / "x.csv").write_bytes(b"x" * 2048)
    mine = tmp_path / "cache" / "my-notes"
    mine.mkdir()
    lookalike = tmp_path / "cache" / "1.0-abcdefabcdef"  # the name of an entry, not its contents
    (lookalike / "thesis").mkdir(parents=True)
    code, out, _ = _run(capsys, ["cache"])
    assert code == 0 and f"cache: {tmp_path / 'cache'}" in out
    assert "0.0.9-0123456789ab: 0.0 MB (older version: unused)" in out and "1 entry" in out
    code, out, _ = _run(capsys, ["cache", "--clear"])
    assert code == 0 and "removed 1 entry" in out
    assert not old.exists() and mine.exists() and (lookalike / "thesis").is_dir()


def test_validate_lists_every_warning_and_counts_one_fold(capsys):
    obs = synthetic(n_subjects=4, speeds=(2.5, 3.5), n_samples=16)
    other = synthetic(n_subjects=3, speeds=(3.0,), n_samples=16, seed=1)
    results = bm.validate(obs, "loo", holdout=other, generator_params={"pa_iterations": 5})
    text = dataclasses.replace(results, notes=("first note", "second note", "third note")
                               ).summary()
    assert "  1 fold, 3 held-out observations" in text
    assert "3 distinct warning(s) while fitting the folds:" in text
    assert all(f"  - {n} note" in text for n in ("first", "second", "third"))
    assert "e.g." not in text


def test_height_in_cm_names_the_option(tmp_path, capsys):
    code, _, err = _run(capsys, ["generate", "--model", tmp_path / "m.npz", "--age", 30, "--sex",
                                 "F", "--height", 168, "--weight", 60, "--speed", 3.5, "-o",
                                 tmp_path / "r.bvh"])
    assert code == 2
    assert "argument --height: 168; expected metres; this looks like centimetres" in err
    assert "height_m" not in err
