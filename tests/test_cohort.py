"""Cohort tables: validation (every problem at once), loading, Hamner and BMC-RIC folders."""

import re

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

import biomotion as bm

LEGS = "\t".join(bm.LEG_COORDINATES)
MOT = (f"trial\nendheader\ntime\t{LEGS}\n0\t0\t-10\t0\t0\t-20\t0\n"
       "0.01\t0\t-12\t0\t0\t-20\t0\n0.02\t0\t-14\t0\t0\t-20\t0\n")
HEADER = "subject,trial,file,sex,age,height_m,weight_kg,speed_m_s\n"


@pytest.fixture
def folder(tmp_path):
    (tmp_path / "trials").mkdir()
    for name in ("a.mot", "b.mot"):
        (tmp_path / "trials" / name).write_text(MOT)
    return tmp_path


def write_csv(folder, body, header=HEADER, name="cohort.csv"):
    p = folder / name
    p.write_text(header + body)
    return p


GOOD = ("s1,1,trials/a.mot,male,30,1.75,70,3.0\n"
        "s2,1,trials/b.mot,F,41,1.62,55.5,\n")


def test_good_cohort_normalises_and_loads(folder):
    c = bm.read_cohort(write_csv(folder, GOOD))
    assert len(c) == 2 and c.name == "cohort" and c.root == folder.resolve()
    assert list(c.meta["sex"]) == ["M", "F"]
    assert np.isnan(c.meta["speed_m_s"].iloc[1])
    assert any("root travel" in n for n in c.notices)
    m = c.load_trial(0)
    assert isinstance(m, bm.Motion) and m.n_frames == 3
    rows = [(row["subject"], load().n_frames) for row, load in c.trials()]
    assert rows == [("s1", 3), ("s2", 3)]


def test_absolute_and_outside_paths(folder, tmp_path_factory):
    other = tmp_path_factory.mktemp("elsewhere")
    (other / "c.mot").write_text(MOT)
    (other / "d.mot").write_text(MOT)
    body = f"s1,1,{other / 'c.mot'},M,30,1.75,70,3\ns2,1,../{other.name}/d.mot,M,30,1.75,70,3\n"
    c = bm.read_cohort(write_csv(folder, body))
    assert c.path(0) == (other / "c.mot").resolve() and c.path(1) == (other / "d.mot").resolve()


def test_age_column_all_empty_is_a_notice(folder):
    body = "s1,1,trials/a.mot,M,,1.75,70,3\ns2,1,trials/b.mot,M,,1.8,72,3\n"
    c = bm.read_cohort(write_csv(folder, body))
    assert c.meta["age"].isna().all()
    assert any("age is empty for every row" in n for n in c.notices)


def test_extra_columns_kept_and_static_file(folder):
    header = HEADER.strip() + ",static_file,notes\n"
    body = "s1,1,trials/a.mot,M,30,1.75,70,3,trials/b.mot,hello\n"
    c = bm.read_cohort(write_csv(folder, body, header))
    assert c.meta["notes"].iloc[0] == "hello"
    assert c.static_path(0) == (folder / "trials" / "b.mot").resolve()


def test_from_frame_does_not_modify_input(folder):
    df = pd.DataFrame({"subject": ["s1"], "trial": [1], "file": ["trials/a.mot"], "sex": ["woman"],
                       "age": [30], "height_m": [1.7], "weight_kg": [60], "speed_m_s": [2.5]})
    before = df.copy()
    c = bm.Cohort.from_frame(df, folder, "x")
    pd.testing.assert_frame_equal(df, before)
    assert c.meta["sex"].iloc[0] == "F" and c.meta["trial"].iloc[0] == "1"


# ------------------------------------------------------------- bad input


def problems_of(excinfo):
    return [str(p) for p in excinfo.value.problems]


def test_all_problems_collected_with_lines(folder):
    body = ("s1,1,trials/a.mot,X,30,175,70,3\n"      # line 2: sex, height in cm
            "s2,1,trials/missing.mot,M,abc,1.8,70000,3\n"  # line 3: file, age text, grams
            "s1,1,trials/b.mot,F,200,1.7,60,30\n"    # line 4: duplicate, age, km/h
            ",2,trials/a.mot,M,30,1.7,,0\n")         # line 5: empty subject, weight, speed 0,
    # and a.mot again
    with pytest.raises(bm.CohortError) as info:
        bm.read_cohort(write_csv(folder, body))
    msg = str(info.value)
    assert "rows are CSV lines, header = line 1" in msg
    got = problems_of(info)
    expected = [
        r"row 2, column 'sex': value 'X'",
        r"row 2, column 'height_m': value '175'.*looks like centimetres: give metres, e\.g\. 1\.75",
        r"row 3, column 'file': value 'trials/missing.mot'.*resolved: .*missing\.mot",
        r"row 3, column 'age': value 'abc': expected a number",
        r"row 3, column 'weight_kg': value '70000'.*looks like grams",
        r"row 4, column 'trial': value 's1/1'.*also on line 2",
        r"row 4, column 'age': value '200'.*3-110",
        r"row 4, column 'speed_m_s': value '30'.*km/h",
        r"row 5, column 'subject'.*non-empty subject",
        r"row 5, column 'weight_kg'.*a number",
        r"row 5, column 'speed_m_s': value '0'",
        # s1 on lines 2 and 4 (ages 200 and heights 175 are reported above, not compared)
        r"row 4, column 'weight_kg': value 60.0: expected one weight_kg for subject 's1'.*"
        r"70 kg on row 2; 60 kg on row 4",
        r"row 5, column 'file': value 'trials/a.mot'.*row 2 names it too",
    ]
    for pattern in expected:
        assert any(re.search(pattern, g) for g in got), (pattern, got)
    assert len(got) == len(expected)


def test_missing_columns_listed(folder):
    p = write_csv(folder, "s1,1,trials/a.mot\n", header="subject,trial,file\n")
    with pytest.raises(bm.CohortError, match="missing: sex, age, height_m, weight_kg, speed_m_s"):
        bm.read_cohort(p)


def test_height_out_of_range(folder):
    with pytest.raises(bm.CohortError, match=r"row 2, column 'height_m': value '3\.1'.*0\.5-2\.5 m"):
        bm.read_cohort(write_csv(folder, "s1,1,trials/a.mot,M,30,3.1,70,3\n"))


def test_partly_empty_age_is_a_problem(folder):
    body = "s1,1,trials/a.mot,M,,1.75,70,3\ns2,1,trials/b.mot,M,33,1.8,72,3\n"
    with pytest.raises(bm.CohortError, match="row 2, column 'age'.*whole column"):
        bm.read_cohort(write_csv(folder, body))


def test_unknown_sex_only_when_allowed(folder):
    p = write_csv(folder, "s1,1,trials/a.mot,,30,1.75,70,3\n")
    with pytest.raises(bm.CohortError, match="row 2, column 'sex'"):
        bm.read_cohort(p)
    c = bm.read_cohort(p, allow_unknown_sex=True)
    assert c.meta["sex"].isna().all() and any("sex unknown" in n for n in c.notices)


def test_unsupported_extension(folder):
    (folder / "trials" / "x.c3d").write_text("")
    with pytest.raises(bm.CohortError, match=r"row 2, column 'file'.*\.bvh, \.mot"):
        bm.read_cohort(write_csv(folder, "s1,1,trials/x.c3d,M,30,1.75,70,3\n"))


def test_missing_csv(tmp_path):
    with pytest.raises(bm.DataError, match="cohort file not found"):
        bm.read_cohort(tmp_path / "nope.csv")


def test_bad_trial_raises_data_error_naming_file(folder):
    (folder / "trials" / "a.mot").write_text("no header\n")
    c = bm.read_cohort(write_csv(folder, GOOD))
    with pytest.raises(bm.DataError, match=r"a\.mot: no 'endheader'"):
        c.load_trial(0)
    assert c.load_trial(1).n_frames == 3  # the other trial still loads


# ------------------------------------------------------------- consistency (issue 25)


def test_a_subjects_rows_agree_within_the_stated_tolerance(folder):
    (folder / "trials" / "c.mot").write_text(MOT)
    # 0.9 year, 2 cm and 3 kg apart: the same runner on another day
    ok = ("s1,1,trials/a.mot,M,30,1.75,70,3\ns1,2,trials/b.mot,m,30.9,1.77,73,4\n"
          "s2,1,trials/c.mot,F,30,1.60,55,3\n")
    assert len(bm.read_cohort(write_csv(folder, ok))) == 3
    from biomotion.core._table_checks import SUBJECT_TOLERANCE

    assert SUBJECT_TOLERANCE == {"sex": 0.0, "age": 1.0, "height_m": 0.02, "weight_kg": 3.0}
    bad = ("s1,1,trials/a.mot,M,29,1.85,70,3\ns1,2,trials/b.mot,F,70,1.20,70,4\n"
           "s1,3,trials/c.mot,M,29,1.85,70,3\n")
    with pytest.raises(bm.CohortError) as info:
        bm.read_cohort(write_csv(folder, bad))
    got = problems_of(info)
    assert len(got) == 3, got  # one error per field, on the row that departs, naming the rows
    assert "row 3, column 'sex': value 'F': expected one sex for subject 's1' in all their " \
           "rows (M on rows 2, 4; F on row 3)" in got[0]
    assert "within 1 year (29 years on rows 2, 4; 70 years on row 3)" in got[1]
    assert "within 0.02 m (1.85 m on rows 2, 4; 1.2 m on row 3)" in got[2]


def test_a_trial_file_is_one_observation(folder):
    body = ("s1,1,trials/a.mot,M,30,1.75,70,3\ns2,1,trials/a.mot,F,30,1.6,55,3\n"
            "s1,2,trials/./a.mot,M,30,1.75,70,3\n")
    with pytest.raises(bm.CohortError) as info:
        bm.read_cohort(write_csv(folder, body))
    got = problems_of(info)
    assert len(got) == 2 and all("row 2 names it too" in g for g in got), got
    assert got[0].startswith("row 3, column 'file'") and got[1].startswith("row 4, column")


def test_observations_table_has_the_same_rules(tmp_path):
    from _cohorts import synthetic

    df = synthetic(n_subjects=2, speeds=(3.0, 4.0), n_samples=8).to_frame()
    twice = pd.concat([df, df.iloc[[0]]], ignore_index=True)
    twice.to_csv(tmp_path / "o.csv", index=False)
    with pytest.raises(bm.CohortError, match=r"row 6, column 'trial'.*unique.*also on line 2"):
        bm.Observations.read_csv(tmp_path / "o.csv")
    df.loc[1, "sex"] = "F" if df.loc[0, "sex"] == "M" else "M"
    df.loc[2, "subject"] = " "
    df.to_csv(tmp_path / "o.csv", index=False)
    with pytest.raises(bm.CohortError) as info:
        bm.Observations.read_csv(tmp_path / "o.csv")
    got = problems_of(info)
    assert any(g.startswith("row 3, column 'sex'") and "one sex for subject 'S00'" in g
               for g in got), got
    assert any(g.startswith("row 4, column 'subject'") and "non-empty" in g for g in got), got


def _lab(tmp_path, speed="3.0", height="1.75", n_frames=None):
    from _cohorts import running_trial

    motion, _ = running_trial(speeds=3.0, n_strides=6)
    bm.write_bvh(motion, tmp_path / "run.bvh")
    (tmp_path / "c.csv").write_text(f"{HEADER}S01,t1,run.bvh,F,30,{height},65,{speed}\n")
    return bm.read_cohort(tmp_path / "c.csv")


@pytest.mark.parametrize("column, value, measured", [("speed_m_s", "3.4", "runs at 3.0"),
                                                     ("height_m", "1.88", "1.75 m tall")])
def test_a_value_somewhat_off_the_trial_is_a_warning_naming_the_row(tmp_path, column, value,
                                                                    measured):
    cohort = _lab(tmp_path, **{"speed" if column == "speed_m_s" else "height": value})
    from biomotion.core._table_checks import RowWarning

    with pytest.warns(RowWarning, match=rf"run\.bvh: row 2 \(S01 t1\): {column} {value} but "
                      rf".*{measured}.* \(\d+ % apart\), more than \d+ %"):
        obs, report = bm.extract_observations(cohort)
    assert list(report.table["status"]) == ["kept"]
    assert obs.meta[column].iloc[0] == float(value)  # the table's value is the runner's


@pytest.mark.parametrize("column, value, bound", [
    ("speed_m_s", "6.0", 30), ("speed_m_s", "2.0", 30), ("height_m", "1.20", 20),
    ("height_m", "2.2", 20)])
def test_a_value_far_off_the_trial_fails_that_trial_only(tmp_path, column, value, bound):
    import warnings

    cohort = _lab(tmp_path, **{"speed" if column == "speed_m_s" else "height": value})
    with pytest.raises(bm.DataError, match=rf"row 2 \(S01 t1\): {column} {float(value):g} but "
                       rf".*expected within {bound} %"):
        cohort.load_trial(0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a hard failure, not a warning as well
        with pytest.raises(bm.DataError, match="no trial kept"):
            bm.extract_observations(cohort)


def test_values_that_fit_the_trial_pass_silently(tmp_path):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        obs, report = bm.extract_observations(_lab(tmp_path, speed="3.1", height="1.78"))
    assert list(report.table["status"]) == ["kept"]
    cohort = _lab(tmp_path, speed="")  # speed measured: nothing to compare
    assert cohort.load_trial(0).n_frames > 0


def test_simulated_lab_speeds_fit_their_trials():
    """The bound's basis: the simulated lab's clean overground trials, measured by root
    travel, lie within 2 % of their table speed (10 % warns)."""
    from biomotion.io._cohort import _travel_speed

    cohort = bm.load_cohort("simulated-lab")
    off = []
    for i in range(len(cohort)):
        try:
            motion = cohort.load_trial(i)
        except bm.DataError:
            continue  # the planted failures
        speed = _travel_speed(motion)
        if speed is not None:
            off.append(speed / cohort.meta["speed_m_s"].iloc[i] - 1)
    assert len(off) >= 95 and np.max(np.abs(off)) < 0.02, np.round([min(off), max(off)], 4)


@pytest.mark.shared
def test_a_mot_height_the_legs_do_not_fit_is_refused(hamner_dir):
    path = hamner_dir / "ik" / "subject01_run200_ik_coords.mot"
    assert bm.read_mot(path, height_m=1.768).skeleton.height == pytest.approx(1.768)
    with pytest.raises(bm.DataError, match=r"on a 1\.2 m skeleton the feet at mid-stance lie "
                       r"0\.3\d m above the floor: this trial's legs fit a body of about 1\.8"):
        bm.read_mot(path, height_m=1.2)


# ------------------------------------------------------------- real data


@pytest.mark.shared
def test_read_hamner(hamner_dir):
    c = bm.read_hamner(hamner_dir)
    assert len(c) == 32 and set(c.meta["sex"]) == {"M"}
    assert c.meta["age"].isna().all()
    assert sorted(set(c.meta["speed_m_s"])) == [2.0, 3.0, 4.0, 5.0]
    row = c.meta.iloc[5]
    assert row["subject"] == "subject02" and row["trial"] == "run300"
    assert_allclose(row["height_m"], 1.819)
    m = c.load_trial(5)
    assert_allclose(m.fps, 120.0, rtol=1e-3)


@pytest.mark.shared
def test_read_bmc_ric(bmc_ric_dir):
    c = bm.read_bmc_ric(bmc_ric_dir)
    assert len(c) == 46
    bmc = c.meta["group"] == "BMC"
    assert (c.meta.loc[bmc, "sex"] == "M").all() and c.meta.loc[~bmc, "sex"].isna().all()
    assert c.meta["height_m"].between(1.6, 1.9).all()
    assert_allclose(c.meta["speed_m_s"], 2.5, atol=0.1)
    s = c.load_trial(0)
    assert isinstance(s, bm.StrideSet) and s.n_strides == 34
