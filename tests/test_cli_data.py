"""CLI: ``biomotion strides`` and ``biomotion cycles``."""

import json

import numpy as np
import pandas as pd
import pytest

from biomotion import Observations, write_bvh
from biomotion.cli import main
from _cohorts import running_trial


@pytest.fixture
def trial_bvh(tmp_path):
    m, truth = running_trial(speeds=3.0)
    write_bvh(m, tmp_path / "run.bvh")
    return tmp_path / "run.bvh", truth


def test_strides_json(trial_bvh, capsys):
    path, truth = trial_bvh
    # the synthetic heel's forward maximum is its touchdown: Zeni's events are exact here
    assert main(["strides", str(path), "--json", "--method", "zeni"]) == 0
    out = json.loads(capsys.readouterr().out)
    found = np.array(out["right_foot_strikes_s"])
    assert np.abs(found - truth["right_s"][: len(found)]).max() < 0.01
    assert len(out["left_foot_strikes_s"]) >= 7
    assert out["steady_speed_m_s"] == pytest.approx(3.0, abs=0.02)
    assert out["candidates"][out["chosen"]]["chosen"] is True
    assert out["stride_duration_s"] == pytest.approx(0.7234, abs=2e-3)


def test_strides_json_toe_offs_contact_times_full_precision(trial_bvh, capsys):
    from biomotion import align_heading, analyse_strides, read_bvh

    path, _ = trial_bvh
    assert main(["strides", str(path), "--json"]) == 0
    text = capsys.readouterr().out
    out = json.loads(text)
    assert out["method"] == "heel-speed" and out["stride_choice"] == "median"
    a = analyse_strides(align_heading(read_bvh(path))[0])
    # every number exactly as the library has it: no field rounded and others not
    assert out["right_toe_offs_s"] == a.strikes.right_toe_offs_s.tolist()
    assert out["left_toe_offs_s"] == a.strikes.left_toe_offs_s.tolist()
    assert out["right_foot_strikes_s"] == a.strikes.right_s.tolist()
    for row, (_, ref) in zip(out["candidates"], a.candidates.iterrows()):
        for key in ("start_s", "duration_s", "contact_time_s", "toe_off_phase",
                    "left_strike_phase", "left_toe_off_phase"):
            assert row[key] == (None if np.isnan(ref[key]) else float(ref[key]))
    chosen = out["candidates"][out["chosen"]]
    assert 0.15 < chosen["contact_time_s"] < 0.4 and 0 < chosen["toe_off_phase"] < 0.5
    assert "NaN" not in text  # NaN is not JSON: it is written as null


def test_strides_middle_choice(trial_bvh, capsys):
    path, _ = trial_bvh
    assert main(["strides", str(path), "--json", "--stride", "middle"]) == 0
    out = json.loads(capsys.readouterr().out)
    c = out["candidates"]
    mids = [0.5 * (r["start_s"] + r["end_s"]) for r in c]
    centre = 0.5 * (c[0]["start_s"] + c[-1]["end_s"])
    steady = [i for i, r in enumerate(c) if r["steady"]]
    assert out["stride_choice"] == "middle"
    assert out["chosen"] == min(steady, key=lambda i: abs(mids[i] - centre))
    assert "middle of the running sequence" in out["reason"]


def test_strides_table(trial_bvh, capsys):
    assert main(["strides", str(trial_bvh[0]), "--height", "1.75"]) == 0
    out = capsys.readouterr().out
    assert "right foot strikes (s)" in out and "chosen: stride" in out


@pytest.mark.parametrize("name, content, match", [
    ("missing.bvh", None, "not found"),
    ("notes.txt", "hello", "unsupported trial type"),
    ("empty.bvh", "HIERARCHY\n", "empty.bvh"),
])
def test_strides_bad_input_exit_2(tmp_path, capsys, name, content, match):
    if content is not None:
        (tmp_path / name).write_text(content)
    assert main(["strides", str(tmp_path / name)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("biomotion: error:") and match in err and "Traceback" not in err


def test_strides_too_short_exit_2(tmp_path, capsys):
    m, _ = running_trial(n_strides=1)
    write_bvh(m.with_values(m.values[:60]), tmp_path / "short.bvh")
    assert main(["strides", str(tmp_path / "short.bvh")]) == 2
    assert "too short for one stride" in capsys.readouterr().err


def test_cycles_writes_observations_and_report(tmp_path, trial_bvh, capsys):
    path, _ = trial_bvh
    (tmp_path / "bad.bvh").write_text("HIERARCHY\nROOT Hips\n{\n")
    (tmp_path / "cohort.csv").write_text(
        "subject,trial,file,sex,age,height_m,weight_kg,speed_m_s\n"
        f"s1,a,{path.name},F,30,1.75,60,\n"
        "s2,a,bad.bvh,M,30,1.80,75,3.0\n")
    out = tmp_path / "W.csv"
    assert main(["cycles", str(tmp_path / "cohort.csv"), "-o", str(out), "--samples", "30",
                 "--report", str(tmp_path / "rep.csv")]) == 0
    text = capsys.readouterr().out
    assert "1 kept" in text and "1 failed" in text and "bad.bvh" in text
    obs = Observations.read_csv(out)
    assert obs.W.shape[:2] == (1, 30)
    assert obs.meta.loc[0, "speed_m_s"] == pytest.approx(3.0, abs=0.02)
    rep = pd.read_csv(tmp_path / "rep.csv")
    assert rep["status"].tolist() == ["kept", "failed"]


def test_cycles_bad_cohort_exit_2_and_nothing_written(tmp_path, capsys):
    (tmp_path / "cohort.csv").write_text(
        "subject,trial,file,sex,age,height_m,weight_kg,speed_m_s\n"
        "s1,a,nowhere.bvh,F,30,175,60,3\n")
    out = tmp_path / "W.csv"
    assert main(["cycles", str(tmp_path / "cohort.csv"), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "nowhere.bvh" in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize("args, warned", [
    (["--speed", "12"], "--speed 12 is not used: this trial is overground (its root travels), "
                        "so its speed is measured (3.00 m/s)"),
    (["--speed", "1e-300"], "--speed 1e-300 is not used: this trial is overground"),
    (["--height", "1.9"], "--height 1.9 is not used: the BVH file has its own skeleton "
                          "(1.75 m tall)"),
])
def test_strides_names_an_option_the_trial_cannot_use(trial_bvh, capsys, args, warned):
    """Issue 25: strides --speed on an overground trial was ignored without a word."""
    path, _ = trial_bvh
    assert main(["strides", str(path), *args]) == 0
    err = capsys.readouterr().err
    assert f"biomotion: warning: {warned}" in err, err


def test_strides_warns_about_a_speed_no_one_runs_at(tmp_path, capsys):
    m, _ = running_trial(speeds=3.0, treadmill=True)
    write_bvh(m, tmp_path / "belt.bvh")
    assert main(["strides", str(tmp_path / "belt.bvh"), "--speed", "1e-300"]) == 0
    err = capsys.readouterr().err
    assert "--speed 1e-300 m/s is slower than any running (below 0.5 m/s)" in err, err
    assert main(["strides", str(tmp_path / "belt.bvh"), "--speed", "3.0"]) == 0
    assert "warning" not in capsys.readouterr().err
